//! Line-artefact counts for comparing methods on the same frames.
//!
//! These are the numbers the paper's user study looks at by eye (§5.1,
//! Figure 15): broken outlines, staircase "L" corners, jaggies and temporal
//! jitter. They work on finished frames, so every method (including the
//! peers, which have no feature lines of their own) is measured the same
//! way. An outline pixel is one whose colour the caller calls dark (the
//! source's outline colours, [`Outline`]).
//!
//! - [`dark_components`]: 8-connected pieces of outline; more than in the
//!   source means an outline broke.
//! - [`l_corners`]: staircase "L" corner pixels (a thickened line).
//! - [`jaggies`]: the feature lines are extracted from the *frame* with
//!   the source's outline colours (paper §3, [`crate::lines::extract()`]) and
//!   each line's non-monotonic span triplets are counted exactly as the
//!   jaggy metric `E_qj` counts them (eq. 4, Figure 8:
//!   [`crate::optimize::metrics::jaggy::nonmonotonic_triplets`]).
//! - [`flicker`]: outline pixels that blink for one frame.
//! - [`shimmer`]: pixels of any colour that blink for one frame (issue
//!   15): the whole-sprite counterpart of [`flicker`], compared on the
//!   RGBA value (every fully transparent pixel counts as one value).
//!   [`per_inbetween`] and [`shimmer_rate`] turn both counts into the
//!   issue's units: per in-between frame, and for shimmer also per 100
//!   opaque pixels of the source, so sprites of every size weigh alike.
//! - [`dark_blocks`]: 2×2 blocks of outline pixels (a line grown two
//!   pixels thick); compared with the source's own. [`outline_blocks`]
//!   counts only those not inside a dark area of the source as the
//!   line-free fill grows it (a grown visor's blocks are the artist's,
//!   issue 17).
//! - [`size_error`]: for the scale motions (issue 17), how far the last
//!   frame's opaque box is from the source's box scaled as asked.
//! - [`invariant_failures`]: frames whose lines fail the optimizer's
//!   structure check ([`crate::optimize::check_invariants`]: connected,
//!   at their junctions, one pixel wide); the report shows it for method
//!   `optimized` (issue 17).
//!
//! [`count_sequence`] gathers them for a whole tween, and
//! [`turn_input`] / [`nod_input`] build the two test motions of the
//! quality report (issue 2 and 3, "Quality to report"): a rigid turn about
//! the sprite centre and a nod, with anchors picked automatically
//! ([`auto_anchors`]); [`scale_input`] builds the two scale motions of
//! issue 17 (grow 1.5× and squash 1.3× wide, 0.7× high, both about the
//! bottom centre, with `"deformation": "stretch"`).

use crate::arap::Easing;
use crate::error::Result;
use crate::geom::{Pixel, Point};
use crate::lines::{FeatureSource, extract};
use crate::pipeline::{KeyPose, Method, TweenInput};
use crate::raster::warp::Canvas;
use crate::raster::{Rgba, Sprite, is_opaque};

pub mod selout;

fn dark_mask(img: &Sprite, is_dark: &impl Fn(Rgba) -> bool) -> Vec<bool> {
    img.pixels()
        .iter()
        .map(|c| is_opaque(*c) && is_dark(*c))
        .collect()
}

fn at(mask: &[bool], img: &Sprite, p: Pixel) -> bool {
    img.index(p).is_some_and(|i| mask[i])
}

/// Number of 8-connected components of outline pixels. More components in a
/// frame than in the source means an outline broke.
pub fn dark_components(img: &Sprite, is_dark: impl Fn(Rgba) -> bool) -> usize {
    let mask = dark_mask(img, &is_dark);
    let mut seen = vec![false; mask.len()];
    let mut count = 0;
    let mut stack = Vec::new();
    for p in img.positions() {
        let Some(i) = img.index(p) else { continue };
        if !mask[i] || seen[i] {
            continue;
        }
        count += 1;
        seen[i] = true;
        stack.push(p);
        while let Some(q) = stack.pop() {
            for r in q.neighbours8() {
                if let Some(j) = img.index(r)
                    && mask[j]
                    && !seen[j]
                {
                    seen[j] = true;
                    stack.push(r);
                }
            }
        }
    }
    count
}

/// Number of staircase "L" corners: an outline pixel with an outline
/// neighbour beside it and one above or below it, while the pixel that would
/// close the 2×2 square is not outline. Such a pixel could be removed without
/// breaking the line: pixel artists avoid it, because it thickens the line.
pub fn l_corners(img: &Sprite, is_dark: impl Fn(Rgba) -> bool) -> usize {
    let mask = dark_mask(img, &is_dark);
    l_corners_of(img.positions(), |p| at(&mask, img, p))
}

/// The staircase "L" corners of [`l_corners`] among `pixels`, where `on`
/// says which pixels are outline (the pixels not in `pixels` are counted
/// only as neighbours). Shared with [`crate::raster::legalize`], which
/// counts them on a frame's line pixels.
pub fn l_corners_of(pixels: impl Iterator<Item = Pixel>, on: impl Fn(Pixel) -> bool) -> usize {
    pixels
        .filter(|p| on(*p))
        .filter(|p| {
            [(1, 1), (1, -1), (-1, 1), (-1, -1)]
                .iter()
                .any(|&(dx, dy)| {
                    on(p.offset(dx, 0)) && on(p.offset(0, dy)) && !on(p.offset(dx, dy))
                })
        })
        .count()
}

/// Number of 2×2 blocks of outline pixels (each block counted once by its
/// top-left pixel): a line doubled into a two-pixel-thick stair.
pub fn dark_blocks(img: &Sprite, is_dark: impl Fn(Rgba) -> bool) -> usize {
    let mask = dark_mask(img, &is_dark);
    img.positions()
        .filter(|p| {
            at(&mask, img, *p)
                && at(&mask, img, p.offset(1, 0))
                && at(&mask, img, p.offset(0, 1))
                && at(&mask, img, p.offset(1, 1))
        })
        .count()
}

/// 2×2 blocks of outline pixels in `frame` that are not inside a dark
/// area (issue 17). `areas` is the frame's *line-free fill*
/// ([`crate::fill::fill_without_lines`]: every pixel coloured from the
/// nearest non-line source pixel through the frame's inverse map, so the
/// source's dark areas — a visor, a shadow — grow and shrink as areas and
/// no line is drawn). A block is excused when all four of its pixels are
/// dark there: a grown visor must grow, and its blocks are the artist's. A
/// line doubled into a two-pixel stair lies where the line-free fill has
/// the interior or nothing, and counts.
pub fn outline_blocks(frame: &Sprite, areas: &Sprite, is_dark: impl Fn(Rgba) -> bool) -> usize {
    let mask = dark_mask(frame, &is_dark);
    let area = dark_mask(areas, &is_dark);
    frame
        .positions()
        .filter(|p| {
            let quad = [*p, p.offset(1, 0), p.offset(0, 1), p.offset(1, 1)];
            quad.iter().all(|q| at(&mask, frame, *q)) && !quad.iter().all(|q| at(&area, areas, *q))
        })
        .count()
}

/// The opaque pixels' box `(left, top, right, bottom)`, inclusive; `None`
/// for a fully transparent image.
pub fn opaque_box(img: &Sprite) -> Option<(i32, i32, i32, i32)> {
    img.positions()
        .filter(|p| img.is_opaque_at(*p))
        .fold(None, |b, p| {
            Some(match b {
                None => (p.x, p.y, p.x, p.y),
                Some((l, t, r, bo)) => (l.min(p.x), t.min(p.y), r.max(p.x), bo.max(p.y)),
            })
        })
}

/// How far `frame`'s opaque box is from `source`'s scaled by `sx`, `sy`:
/// the larger of the width and height differences, in pixels (the target
/// width of a box of `w` pixels is `sx·w`). `None` when either is empty.
pub fn size_error(source: &Sprite, frame: &Sprite, sx: f64, sy: f64) -> Option<f64> {
    let (l, t, r, b) = opaque_box(source)?;
    let (fl, ft, fr, fb) = opaque_box(frame)?;
    let want_w = sx * f64::from(r - l + 1);
    let want_h = sy * f64::from(b - t + 1);
    let dw = (f64::from(fr - fl + 1) - want_w).abs();
    let dh = (f64::from(fb - ft + 1) - want_h).abs();
    Some(dw.max(dh))
}

/// Outline flicker over a sequence: pixels whose outline state differs from
/// both neighbouring frames while those two agree (a one-frame blink), summed
/// over every inner frame.
pub fn flicker(frames: &[Sprite], is_dark: impl Fn(Rgba) -> bool) -> usize {
    let masks: Vec<Vec<bool>> = frames.iter().map(|f| dark_mask(f, &is_dark)).collect();
    masks
        .windows(3)
        .map(|w| {
            (0..w[1].len().min(w[0].len()).min(w[2].len()))
                .filter(|&i| w[0][i] == w[2][i] && w[1][i] != w[0][i])
                .count()
        })
        .sum()
}

/// Whole-sprite shimmer over a sequence: pixels whose RGBA value differs
/// from both neighbouring frames while those two agree (a one-frame blink
/// of any colour), summed over every inner frame. Fully transparent pixels
/// all count as one value, whatever their RGB.
pub fn shimmer(frames: &[Sprite]) -> usize {
    let value = |c: Rgba| {
        if is_opaque(c) {
            c
        } else {
            crate::raster::TRANSPARENT
        }
    };
    frames
        .windows(3)
        .map(|w| {
            let (a, b, c) = (w[0].pixels(), w[1].pixels(), w[2].pixels());
            (0..a.len().min(b.len()).min(c.len()))
                .filter(|&i| {
                    let (x, y, z) = (value(a[i]), value(b[i]), value(c[i]));
                    x == z && y != x
                })
                .count()
        })
        .sum()
}

/// A count over a sequence of `frames` frames per in-between frame (the
/// `frames − 2` frames that have both neighbours); 0 for fewer than 3.
pub fn per_inbetween(count: usize, frames: usize) -> f64 {
    if frames < 3 {
        0.0
    } else {
        count as f64 / (frames - 2) as f64
    }
}

/// [`shimmer`] in the unit: blinks per in-between frame per 100
/// opaque pixels of the source; 0 for a transparent source.
pub fn shimmer_rate(blinks: usize, frames: usize, source_opaque: usize) -> f64 {
    if source_opaque == 0 {
        0.0
    } else {
        per_inbetween(blinks, frames) * 100.0 / source_opaque as f64
    }
}

/// Which colours count as outline when counting artefacts: the source's
/// feature colours.
#[derive(Clone, Debug, PartialEq)]
pub struct Outline {
    /// The threshold the source's feature lines were extracted with (dark =
    /// opaque with R, G and B at or below it); `None` for a mask.
    pub threshold: Option<u8>,
    /// The colours of the source's feature pixels, sorted (used when there
    /// is no threshold).
    pub colours: Vec<Rgba>,
}

impl Outline {
    /// The outline of `source` as extracted with `features` (paper §3).
    pub fn of_source(source: &Sprite, features: &FeatureSource) -> Result<Outline> {
        let set = extract(source, features)?;
        let mut colours: Vec<Rgba> = source
            .positions()
            .filter(|p| set.is_feature(*p))
            .map(|p| source.get(p))
            .collect();
        colours.sort_unstable();
        colours.dedup();
        Ok(Outline {
            threshold: set.threshold,
            colours,
        })
    }

    /// True for an outline colour.
    pub fn is_dark(&self, c: Rgba) -> bool {
        is_opaque(c)
            && match self.threshold {
                Some(t) => c[0] <= t && c[1] <= t && c[2] <= t,
                None => self.colours.binary_search(&c).is_ok(),
            }
    }

    /// How to extract feature lines from a frame with these colours: the
    /// source's threshold, or a mask of the outline-coloured pixels.
    pub fn feature_source(&self, frame: &Sprite) -> FeatureSource {
        match self.threshold {
            Some(t) => FeatureSource::Threshold(t),
            None => {
                let mut mask = Sprite::new(frame.width(), frame.height());
                for p in frame.positions() {
                    if self.is_dark(frame.get(p)) {
                        mask.set(p, [0, 0, 0, 255]);
                    }
                }
                FeatureSource::Mask(mask)
            }
        }
    }
}

/// Jaggies of a finished frame: the non-monotonic span triplets (eq. 4) of
/// every feature line extracted from the frame with `outline`'s colours
/// (module doc).
pub fn jaggies(img: &Sprite, outline: &Outline) -> Result<usize> {
    let set = extract(img, &outline.feature_source(img))?;
    Ok(set
        .lines
        .iter()
        .map(|l| crate::optimize::metrics::jaggy::nonmonotonic_triplets(&l.pixels))
        .sum())
}

/// The artefact counts of one tween (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct SequenceCounts {
    /// Outline components of the source.
    pub source_components: usize,
    /// L corners and jaggies of the source, for reference.
    pub source_l_corners: usize,
    pub source_jaggies: usize,
    /// Per frame: outline components beyond the source's (broken outlines).
    pub extra_components: Vec<usize>,
    /// Per frame: L corners.
    pub l_corners: Vec<usize>,
    /// Per frame: jaggies.
    pub jaggies: Vec<usize>,
    /// One-frame outline blinks over the whole sequence.
    pub flicker: usize,
    /// True when no frame has a colour the source lacks.
    pub palette_ok: bool,
    /// 2×2 outline blocks of the source, and per frame.
    pub source_blocks: usize,
    pub blocks: Vec<usize>,
    /// For a scale motion: [`size_error`] of the last frame (set by the
    /// caller, which knows the target).
    pub size_error: Option<f64>,
    /// For a scale motion, per frame: [`outline_blocks`] beyond the
    /// source's own (set by the caller, which has the frames' inverse
    /// maps).
    pub outline_blocks: Option<Vec<usize>>,
    /// For the line methods' optimized lines: the frames whose lines fail
    /// [`crate::optimize::check_invariants`] (set by the caller, which has
    /// the lines; `None` when not measured).
    pub invariant_failures: Option<usize>,
    /// One-frame blinks of any pixel's value over the whole sequence
    /// ([`shimmer`]), the number of frames, and the source's opaque pixels.
    pub shimmer: usize,
    pub frames: usize,
    pub source_opaque: usize,
}

impl SequenceCounts {
    /// Extra components summed over the frames.
    pub fn broken(&self) -> usize {
        self.extra_components.iter().sum()
    }

    /// The most extra components in one frame.
    pub fn worst_broken(&self) -> usize {
        self.extra_components.iter().copied().max().unwrap_or(0)
    }

    pub fn total_l_corners(&self) -> usize {
        self.l_corners.iter().sum()
    }

    pub fn total_jaggies(&self) -> usize {
        self.jaggies.iter().sum()
    }

    /// Outline flicker per in-between frame ([`per_inbetween`]).
    pub fn flicker_per_frame(&self) -> f64 {
        per_inbetween(self.flicker, self.frames)
    }

    /// Outline flicker per in-between frame per 100 opaque source pixels
    /// (the scale the table uses for both).
    pub fn flicker_rate(&self) -> f64 {
        shimmer_rate(self.flicker, self.frames, self.source_opaque)
    }

    /// Whole-sprite shimmer per in-between frame per 100 opaque source
    /// pixels ([`shimmer_rate`]).
    pub fn shimmer_per_frame(&self) -> f64 {
        shimmer_rate(self.shimmer, self.frames, self.source_opaque)
    }

    /// The most [`outline_blocks`] in one frame (0 when not measured).
    pub fn worst_outline_blocks(&self) -> usize {
        self.outline_blocks
            .as_ref()
            .and_then(|b| b.iter().copied().max())
            .unwrap_or(0)
    }

    /// The most 2×2 outline blocks in one frame beyond the source's.
    pub fn worst_extra_blocks(&self) -> usize {
        self.blocks
            .iter()
            .map(|b| b.saturating_sub(self.source_blocks))
            .max()
            .unwrap_or(0)
    }
}

/// The frames of `t` whose lines fail [`crate::optimize::check_invariants`]
/// against the source's line structure; `None` for a method without lines.
pub fn invariant_failures(t: &crate::pipeline::Tween) -> Option<usize> {
    let topology = crate::optimize::Topology::new(&t.features);
    let lines = t.lines.as_ref()?;
    Some(
        (lines.frames.iter())
            .filter(|f| crate::optimize::check_invariants(f, &topology).is_err())
            .count(),
    )
}

/// Counts the artefacts of `frames` against `source` (module doc).
pub fn count_sequence(
    source: &Sprite,
    frames: &[Sprite],
    outline: &Outline,
) -> Result<SequenceCounts> {
    let dark = |c: Rgba| outline.is_dark(c);
    let source_components = dark_components(source, dark);
    let palette = source.palette();
    let mut out = SequenceCounts {
        source_components,
        source_l_corners: l_corners(source, dark),
        source_jaggies: jaggies(source, outline)?,
        extra_components: Vec::with_capacity(frames.len()),
        l_corners: Vec::with_capacity(frames.len()),
        jaggies: Vec::with_capacity(frames.len()),
        flicker: flicker(frames, dark),
        palette_ok: true,
        source_blocks: dark_blocks(source, dark),
        blocks: Vec::with_capacity(frames.len()),
        size_error: None,
        outline_blocks: None,
        invariant_failures: None,
        shimmer: shimmer(frames),
        frames: frames.len(),
        source_opaque: source.pixels().iter().filter(|c| is_opaque(**c)).count(),
    };
    for f in frames {
        out.extra_components
            .push(dark_components(f, dark).saturating_sub(source_components));
        out.l_corners.push(l_corners(f, dark));
        out.jaggies.push(jaggies(f, outline)?);
        out.blocks.push(dark_blocks(f, dark));
        if f.pixels()
            .iter()
            .any(|c| is_opaque(*c) && palette.binary_search(c).is_err())
        {
            out.palette_ok = false;
        }
    }
    Ok(out)
}

/// Three anchors picked automatically for the quality motions: the opaque
/// pixels nearest to the silhouette's centroid, to the middle of its top
/// row and to the middle of its bottom row (ties: first in row-major
/// order), as pixel centres, duplicates removed. Empty for a fully
/// transparent sprite.
pub fn auto_anchors(sprite: &Sprite) -> Vec<Point> {
    let opaque: Vec<Pixel> = sprite
        .positions()
        .filter(|p| sprite.is_opaque_at(*p))
        .collect();
    let centres: Vec<Point> = opaque.iter().map(|p| p.center()).collect();
    let Some(c) = crate::geom::centroid(&centres) else {
        return Vec::new();
    };
    let top = opaque.iter().map(|p| p.y).min().unwrap_or(0);
    let bottom = opaque.iter().map(|p| p.y).max().unwrap_or(0);
    let nearest = |target: Point| {
        let mut best: Option<(f64, Pixel)> = None;
        for p in &opaque {
            let d = (p.center() - target).length_squared();
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, *p));
            }
        }
        best.map(|(_, p)| p)
    };
    let mut out: Vec<Pixel> = Vec::new();
    for target in [
        c,
        Point::new(c.x, f64::from(top)),
        Point::new(c.x, f64::from(bottom)),
    ] {
        if let Some(p) = nearest(target)
            && !out.contains(&p)
        {
            out.push(p);
        }
    }
    out.into_iter().map(|p| p.center()).collect()
}

/// The centre of the sprite's rectangle, the pivot of the rigid turn.
pub fn sprite_centre(sprite: &Sprite) -> Point {
    Point::new(
        (f64::from(sprite.width()) - 1.0) / 2.0,
        (f64::from(sprite.height()) - 1.0) / 2.0,
    )
}

/// A square canvas around the sprite large enough for any rotation about
/// its centre (the circle through the sprite's corners), plus `margin`
/// pixels each side, with the sprite centred.
pub fn turn_canvas(sprite: &Sprite, margin: u32) -> Canvas {
    let (w, h) = (f64::from(sprite.width()), f64::from(sprite.height()));
    let side = (w.hypot(h)).ceil() as u32 + 2 * margin;
    let c = sprite_centre(sprite);
    let mid = (f64::from(side) - 1.0) / 2.0;
    Canvas {
        width: side,
        height: side,
        offset_x: (mid - c.x).round() as i32,
        offset_y: (mid - c.y).round() as i32,
    }
}

fn two_keys(anchors: &[Point], pose: Vec<Point>, frames: u32) -> Vec<KeyPose> {
    vec![
        KeyPose {
            frame: 0,
            pose: anchors.to_vec(),
            easing: Easing::Linear,
        },
        KeyPose {
            frame: frames.max(2) - 1,
            pose,
            easing: Easing::Linear,
        },
    ]
}

/// The rigid-turn motion of the quality report: the [`auto_anchors`] turned
/// rigidly by `angle` (radians, positive turns +x towards +y) about the
/// [`sprite_centre`], from the rest pose at frame 0 to frame `frames − 1`,
/// linear easing, on a [`turn_canvas`] with a margin of 3, automatic
/// outline threshold.
pub fn turn_input(sprite: &Sprite, angle: f64, frames: u32, method: Method) -> TweenInput {
    let anchors = auto_anchors(sprite);
    let c = sprite_centre(sprite);
    let pose = anchors.iter().map(|p| c + (*p - c).rotate(angle)).collect();
    report_input(sprite, anchors, pose, frames, method)
}

/// A report motion: rest pose at frame 0, `pose` at `frames - 1`, on a
/// [`turn_canvas`] with a margin of 3, automatic outline threshold.
fn report_input(
    sprite: &Sprite,
    anchors: Vec<Point>,
    pose: Vec<Point>,
    frames: u32,
    method: Method,
) -> TweenInput {
    TweenInput {
        source: sprite.clone(),
        keyframes: two_keys(&anchors, pose, frames),
        anchors,
        method,
        features: FeatureSource::Auto,
        canvas: turn_canvas(sprite, 3),
        weights: Default::default(),
        deformation: Default::default(),
    }
}

/// The nod of the quality report: the top anchor of [`auto_anchors`] swung
/// sideways by `angle` about the centre anchor, the other anchors fixed;
/// otherwise as [`turn_input`].
pub fn nod_input(sprite: &Sprite, angle: f64, frames: u32, method: Method) -> TweenInput {
    let anchors = auto_anchors(sprite);
    let mut pose = anchors.clone();
    if let (Some(&centre), Some(top)) = (anchors.first(), pose.get_mut(1)) {
        *top = centre + (*top - centre).rotate(angle);
    }
    report_input(sprite, anchors, pose, frames, method)
}

/// Anchors for the scale motions: [`auto_anchors`] plus the opaque pixels
/// nearest to the middle of the silhouette's left and right edges (at the
/// centroid's height), so that the anchors span the plane and a squash is
/// a non-uniform fit ([`crate::arap::stretch`]: anchors on one line only
/// ever give a uniform scale).
pub fn spread_anchors(sprite: &Sprite) -> Vec<Point> {
    let mut anchors = auto_anchors(sprite);
    let Some((l, _, r, _)) = opaque_box(sprite) else {
        return anchors;
    };
    let cy = anchors.first().map_or(0.0, |c| c.y);
    for target in [Point::new(f64::from(l), cy), Point::new(f64::from(r), cy)] {
        let best = sprite
            .positions()
            .filter(|p| sprite.is_opaque_at(*p))
            .map(|p| p.center())
            .min_by(|a, b| {
                (*a - target)
                    .length_squared()
                    .total_cmp(&(*b - target).length_squared())
            });
        if let Some(p) = best
            && !anchors.contains(&p)
        {
            anchors.push(p);
        }
    }
    anchors
}

/// The bottom centre of the silhouette's box (the feet): the pivot of the
/// scale motions.
pub fn bottom_centre(sprite: &Sprite) -> Point {
    let (l, _, r, b) = opaque_box(sprite).unwrap_or((0, 0, 0, 0));
    Point::new(f64::from(l + r) / 2.0, f64::from(b))
}

/// A canvas holding the sprite both at rest and scaled by `sx`, `sy`
/// about `pivot`, plus `margin` pixels each side.
pub fn scale_canvas(sprite: &Sprite, sx: f64, sy: f64, pivot: Point, margin: u32) -> Canvas {
    let span = |len: u32, s: f64, p: f64| {
        let (lo, hi) = (-0.5, f64::from(len) - 0.5);
        let (a, b) = (p + s * (lo - p), p + s * (hi - p));
        (lo.min(a).min(b), hi.max(a).max(b))
    };
    let (x0, x1) = span(sprite.width(), sx, pivot.x);
    let (y0, y1) = span(sprite.height(), sy, pivot.y);
    let m = f64::from(margin);
    Canvas {
        width: (x1 - x0 + 2.0 * m).ceil() as u32,
        height: (y1 - y0 + 2.0 * m).ceil() as u32,
        offset_x: (m - x0 - 0.5).ceil() as i32,
        offset_y: (m - y0 - 0.5).ceil() as i32,
    }
}

/// A scale motion of the quality report (issue 17): the [`spread_anchors`]
/// scaled by `sx` across and `sy` down about the [`bottom_centre`], rest
/// pose at frame 0 to the scaled pose at `frames − 1`, linear, with
/// `"deformation": "stretch"`, on a [`scale_canvas`] with a margin of 3.
pub fn scale_input(sprite: &Sprite, sx: f64, sy: f64, frames: u32, method: Method) -> TweenInput {
    let anchors = spread_anchors(sprite);
    let feet = bottom_centre(sprite);
    let pose = anchors
        .iter()
        .map(|p| Point::new(feet.x + sx * (p.x - feet.x), feet.y + sy * (p.y - feet.y)))
        .collect();
    let mut input = report_input(sprite, anchors, pose, frames, method);
    input.canvas = scale_canvas(sprite, sx, sy, feet, 3);
    input.deformation = crate::arap::Deformation::Stretch;
    input
}

/// The methods of a comparison, in the order of the paper's discussion:
/// what editors do, the classic peers (RotSprite, and cleanEdge, what game
/// engines ship), the paper's initial sequence, the
/// user study's down-sampling, and the paper's method.
pub const COMPARED_METHODS: [Method; 6] = [
    Method::Nearest,
    Method::Rotsprite,
    Method::Cleanedge,
    Method::Bresenham,
    Method::Downsample,
    Method::Optimized,
];

/// [`COMPARED_METHODS`] split into those this build runs and those it
/// lacks (see [`crate::pipeline::IMPLEMENTED_METHODS`]).
pub fn available_methods() -> (Vec<Method>, Vec<Method>) {
    COMPARED_METHODS
        .iter()
        .partition(|m| crate::pipeline::IMPLEMENTED_METHODS.contains(m))
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    const K: Rgba = [0, 0, 0, 255];

    fn img(rows: &[&str]) -> Sprite {
        Sprite::from_ascii(rows, &[('#', K), ('o', [200, 100, 50, 255])])
    }

    fn dark(c: Rgba) -> bool {
        c == K
    }

    #[test]
    fn components_count_8_connected_outline_pieces() {
        assert_eq!(dark_components(&img(&["#..", ".#.", "..#"]), dark), 1);
        assert_eq!(dark_components(&img(&["#.#", "...", "#o#"]), dark), 4);
        assert_eq!(dark_components(&img(&["ooo"]), dark), 0);
    }

    #[test]
    fn l_corners_are_staircase_doubles_not_blocks() {
        assert_eq!(l_corners(&img(&["##.", ".##"]), dark), 2);
        assert_eq!(l_corners(&img(&["#..", ".#.", "..#"]), dark), 0);
        assert_eq!(l_corners(&img(&["##", "##"]), dark), 0);
    }

    #[test]
    fn outline_blocks_excuse_dark_areas_not_doubled_lines() {
        // A frame with a grown dark area (left) and a line doubled into a
        // two-pixel stair (right); the line-free fill has the area only.
        let frame = img(&["###.##..", "###.###.", "###..##."]);
        let areas = img(&["###.oooo", "###.oooo", "###.oooo"]);
        assert_eq!(dark_blocks(&frame, dark), 6);
        assert_eq!(outline_blocks(&frame, &areas, dark), 2);
        assert_eq!(outline_blocks(&frame, &frame, dark), 0);
    }

    #[test]
    fn flicker_counts_one_frame_blinks() {
        let a = img(&["#.."]);
        let b = img(&[".#."]);
        assert_eq!(flicker(&[a.clone(), b.clone(), a.clone()], dark), 2);
        assert_eq!(flicker(&[a.clone(), a.clone(), b.clone()], dark), 0);
        assert_eq!(flicker(&[a], dark), 0);
    }

    #[test]
    fn shimmer_counts_one_frame_blinks_of_any_colour() {
        let a = img(&["#o.", "oo#"]);
        // Frame b: an interior pixel changes colour (o → #), an outline
        // pixel becomes transparent, a transparent pixel changes its RGB
        // only (not a blink).
        let mut b = a.clone();
        b.set(Pixel::new(1, 1), K);
        b.set(Pixel::new(2, 1), crate::raster::TRANSPARENT);
        b.set(Pixel::new(2, 0), [9, 9, 9, 0]);
        assert_eq!(shimmer(&[a.clone(), b.clone(), a.clone()]), 2);
        // Outline flicker sees only the outline pixel changing state at
        // (2, 1) and the interior pixel turning dark at (1, 1).
        assert_eq!(flicker(&[a.clone(), b.clone(), a.clone()], dark), 2);
        // A change that stays is no blink; neither is a ramp a → b → c.
        assert_eq!(shimmer(&[a.clone(), b.clone(), b.clone()]), 0);
        let mut c = b.clone();
        c.set(Pixel::new(1, 1), [1, 2, 3, 255]);
        assert_eq!(shimmer(&[a.clone(), b.clone(), c]), 0);
        // Two blinks in five frames: frames 1 and 3 differ from 0, 2, 4.
        assert_eq!(
            shimmer(&[a.clone(), b.clone(), a.clone(), b.clone(), a.clone()]),
            6
        );
        assert_eq!(shimmer(&[a.clone(), b]), 0);
    }

    #[test]
    fn shimmer_rate_is_per_inbetween_frame_per_100_opaque_pixels() {
        // 6 blinks over 5 frames (3 in-betweens) of a 4-pixel sprite:
        // 2 per frame, 50 per 100 pixels.
        assert_eq!(per_inbetween(6, 5), 2.0);
        assert_eq!(shimmer_rate(6, 5, 4), 50.0);
        assert_eq!(shimmer_rate(6, 2, 4), 0.0);
        assert_eq!(shimmer_rate(6, 5, 0), 0.0);
        let a = img(&["#o.", "oo#"]);
        let mut b = a.clone();
        b.set(Pixel::new(0, 1), K);
        let outline = Outline {
            threshold: None,
            colours: vec![K],
        };
        let c = count_sequence(&a, &[a.clone(), b.clone(), a.clone(), a.clone()], &outline)
            .expect("counts");
        assert_eq!((c.shimmer, c.frames, c.source_opaque), (1, 4, 5));
        assert_eq!(c.shimmer_per_frame(), 10.0);
        assert_eq!(c.flicker_per_frame(), 0.5);
    }
}
