//! Steady fill: one-frame colour blinks between the lines are held still
//! (issue 15, method `optimized`).
//!
//! The fill of each frame is a nearest-neighbour sample of the deformed
//! source ([`super::sample`], paper §3), taken frame by frame. Where a
//! colour boundary, a dithered patch or a one-pixel detail moves across a
//! pixel, the nearest source pixel changes from frame to frame, and a pixel
//! may show colour `A`, then `B`, then `A` again: a one-frame *blink*, the
//! whole-sprite shimmer of [`crate::quality::shimmer`]. The paper asks for
//! temporal coherence of the lines (§4.1, the `E_tc` term); this stage
//! gives the fill the same care, after the frames are filled.
//!
//! [`steady_blinks`] walks the in-between frames in order, `n = 1 … N − 2`
//! (keyframes and locked frames are left alone), and for each pixel `i`
//! compares frame `n` with the already steadied frame `n − 1` and the
//! frame `n + 1`. When frames `n − 1` and `n + 1` agree on a colour `A`
//! and frame `n` shows another, the pixel takes `A` again, provided that
//!
//! 1. the pixel is fill in all three frames (on no drawn line of frame `n`,
//!    `n − 1` or `n + 1`; lines belong to the optimizer, whose own
//!    temporal term decides their motion), the *added lines* excepted
//!    (below);
//! 2. `A` is already beside the pixel in frame `n`, on its side of the
//!    lines: one of its 8-neighbours there is no line pixel and has colour
//!    `A`, and when that neighbour is a diagonal one, neither of the two
//!    pixels the diagonal step passes between is a line pixel (a step
//!    crosses an 8-connected line only between two of its pixels, so no
//!    colour is carried across a line, and holding `A` only moves
//!    the edge between `A` and `B` back to where frames `n ± 1` have it;
//!    the diagonal steps let a dither, whose colours touch only at
//!    corners, be held);
//! 3. `A` is *plausible* at the pixel in frame `n`: its source point `p`
//!    (from [`crate::raster::warp::inverse_map`]) lies within
//!    [`Steady::tolerance`] of the centre of a non-line source pixel of
//!    colour `A` (outside the sprite counts as transparent; an unmapped
//!    pixel allows only transparency). So the held colour is one the
//!    sample could have taken had the boundary been a little further on:
//!    no colour the source lacks, and no colour from far away;
//! 4. when `B` is a *guarded* colour, `B` stays in the frame: another
//!    pixel among the 8 around it that is neither a line pixel nor itself
//!    held keeps `B`. The guarded colours are the *small* ones (used by at
//!    most [`super::details::MAX_PIXELS`] source pixels: the details'
//!    colours) and the *line* colours (of a source feature-line or
//!    dark-area pixel). A one-pixel detail or a thin stroke that moves (an
//!    eye highlight, a cheek, a sel-out line) shows up at a new pixel every
//!    frame, which is a blink at every pixel it visits; holding those
//!    would erase it from the frame. A lone blink of any other colour (a
//!    dither's, a shading band's corner) is held;
//! 5. the small colours keep their pieces: the held pixels are applied in
//!    8-connected groups ([`pieces_kept`]), and a group that changes the
//!    number of 8-connected pieces of a small colour it takes away or
//!    brings, in its box grown by [`GUARD_MARGIN`], is applied only when
//!    that number is not further than before from the numbers frames
//!    `n − 1` and `n + 1` have there: a detail is neither doubled nor
//!    erased, but a dot only frame `n` shows is taken out.
//! 6. with `"deformation": "stretch"` ([`Steady::keep_outline_blocks`],
//!    issue 17), a group of held pixels that would complete a 2×2 block
//!    of outline-coloured pixels frame `n` does not have without it is
//!    refused ([`completes_block`]; the outline colours are those at or
//!    below the features' threshold, or the source feature pixels'
//!    colours). A block all four of whose pixels are dark in the frame's
//!    line-free fill ([`super::sample::area_colour`]) is a grown dark
//!    area's and is allowed, as [`crate::quality::outline_blocks`]
//!    excuses it. Three dark pixels of the four are an L corner, which
//!    the hold closed: refusing it leaves the L corner. Measured on the 23
//!    shared sprites (`pixtween quality`, optimized, 2×2 outline blocks in
//!    the worst frame, Σ; L corners Σ): grow 1.5× 11 → 8 blocks, L
//!    corners 1545 → 1539; squash 1.3×0.7 10 → 10 (its blocks are not
//!    the steady fill's: 10 with the steady fill off too). On for every
//!    motion it took the rigid turn's L corners from 1933 to 1940 and the
//!    nod's from 1986 to 1989 (blocks there are not measured), so rigid
//!    motions are left as they were.
//! 7. *a little beyond the tolerance* ([`Steady::reach`], 1.25): a pixel
//!    whose `A` fails rule 3 is held all the same when `A` lies within the
//!    reach of its source point, that point is no pixel centre (an exact
//!    copy stays exact), neither `A` nor `B` is a small colour or an
//!    outline colour, `B` stays beside the pixel (another pixel among the
//!    8 around it, neither a line pixel nor held, keeps `B`, as rule 4
//!    asks of the guarded colours) and, when `A` or `B` is a line colour,
//!    that colour's pixels in the 5×5 window around the pixel fall into no
//!    more 8-connected pieces and gain no L corner ([`shape_kept`]). Most
//!    blinks rule 3 refused (a diagnostic count on the shared sprites'
//!    turn: 108 of 131 in five sprites) had `A` between 1.0 and 1.2
//!    source pixels away: the sample sits on the middle of a one-pixel
//!    band of `B` (a shading stroke, the edge of a band), whose
//!    neighbours are a whole pixel off, so the band's edge steps across
//!    the pixel for one frame. Measured with `pixtween quality --selout`
//!    (optimized; turn / nod / grow / squash shimmer; small details lost
//!    per frame on the black, sel-out and unseen turn): before,
//!    2.03 / 0.72 / 2.59 / 1.93, 2.40 / 3.56 / 3.37; the reach 1.25 for
//!    every colour (`B` staying beside): 1.93 / 0.66 / 2.40 / 1.84, but
//!    2.43 details lost and 4 more L corners on the black turn; outline
//!    colours left out: 1.93, L corners as before, 2.43 details lost; small
//!    and line colours left out too: 2.02 (the gain is in the added lines'
//!    colours, the structure pass's shading strokes, where they lie in the
//!    fill); small and outline colours left out (line colours held):
//!    1.96 / 0.68 / 2.41 / 1.85, details 2.40 / 3.56 / 3.37, but 4 more L
//!    corners of the unseen sel-out lines and one more outline blink on
//!    the squash; with the line colours' shape kept (kept):
//!    **1.98 / 0.69 / 2.47 / 1.89**, details 2.40 / 3.56 / 3.37, outline
//!    flicker, L corners, broken lines and 2×2 blocks as before, but for
//!    the 4 L corners of the unseen sel-out lines (2203 → 2207, with every
//!    reach tried). Without `B` staying beside (large colours): 1.92, not
//!    worth a stroke erased. On the sprites not tuned on (the 23 mirrored
//!    and recoloured): 2.04 / 0.87 / 2.35 / 1.72 → **2.00 / 0.85 / 2.25 /
//!    1.71**, details 2.22 / 3.30 / 3.54 as before.
//!
//! On the 23 shared sprites (30° turn, 7 frames) rules 1–4 (rule 2 with
//! 4-neighbours only, rule 4 for every colour) took the shimmer of
//! `optimized` from 3.99 to 2.58 blinks per in-between frame per 100
//! pixels, and on the nod from 1.82 to 1.12; without rules 2 and 4: 2.17
//! and 0.93 (one-pixel details vanished from whole frames of the demo). A
//! stricter rule 4 (the number of `B` pixels in the 5×5 window may not
//! fall below that of frames `n ± 1`) held fewer blinks (3.10 and 1.33).
//!
//! Rules 2 (diagonal steps), 4 (guarded colours only) and 5 came later
//! (measured with the stillness step and carried details in place; turn /
//! nod / grow / squash shimmer, then small details lost per frame of the
//! black-outline turn and broken lines of the sel-out and unseen sel-out
//! turn of `quality --selout`): before, 2.21 / 0.79 / 2.77 / 2.12, 2.43,
//! 17 / 50; diagonal steps alone (allowed when one of the two pixels
//! between is no line pixel) 2.14 / 0.74 / 2.72 / 2.09, 2.43, 17 / 49;
//! rule 4 for every colour dropped (guarding none): 1.76 shimmer but 3.00
//! details lost and 56 unseen breaks; guarding the small colours only:
//! 1.95, 53 unseen breaks; the small and line colours (kept): 2.04, 2.46
//! details lost, 51; with rule 5 and those diagonal steps: 2.00 / 0.68 /
//! 2.61 / 1.93, 2.39, 17 / 49, but one more break of an unseen sel-out
//! line in the nod (21 → 22) and 6 more L corners of the dark inner lines
//! (`quality --selout`'s fourth version); with diagonal steps only where
//! neither pixel between is a line pixel (kept): **2.02 / 0.72 / 2.62 /
//! 1.94, 2.39, 17 / 49**, nod 21 breaks as before. Rule 4 dropped and rule 5 on
//! every colour instead: 2.15 turn shimmer (thin shading strokes move
//! with the sprite as details do, and rule 5 refuses their holds). With
//! rule 4 guarding the small colours only, refusing to hold a small colour
//! at all (as `A`) loses fewer details (2.35) but holds fewer blinks
//! (2.17). On the sprites not tuned on (the 23 mirrored and recoloured):
//! 2.18 / 0.91 / 2.58 / 1.93, 2.30, 29 / 43 before, 2.04 / 0.84 / 2.35 /
//! 1.73, 2.20, 29 / 42 after.
//!
//! # Added lines
//! Since issue 16 the structure pass ([`crate::lines::structure`]) adds to
//! near-black outline art lines of other colours (dark-blue inner lines,
//! shading strokes: [`added_lines`], the lines none of whose source pixels
//! is at or below the features' threshold). The outline metrics do not see
//! them (their colours are not outline colours), but their one-frame
//! steps are blinks of the whole sprite, and leaving every line pixel alone
//! took the turn's shimmer from 2.58 to 2.98. So the pixels of added lines
//! are held like fill (rules 2–5 as above; a source pixel of an added line
//! counts for rule 3), with one more rule: the held pixels are applied in
//! 8-connected groups, and a group that moves an added line's pixels (a
//! pixel on it in frame `n` and not in `n − 1`, or the other way round) is
//! applied only when, in its box grown by [`GUARD_MARGIN`], the line pixels
//! do not fall into more 8-connected pieces nor gain L corners
//! ([`crate::quality::l_corners`]). A line's staircase step that moved one
//! pixel for one frame goes back whole; half of such a step (the other
//! half refused by rules 2–4) would break or thicken the line and is
//! refused. Measured on the 23 shared sprites (turn / nod shimmer, per
//! in-between frame per 100 px; the outline metrics do not move):
//! 2.98 / 1.24 with added lines left alone, 2.69 / 1.11 held without the
//! guard (but the added lines' colours then fell into 3 more pieces over
//! the turn's frames), 2.86 / 1.25 with the guard judged on every pixel of
//! an added line's colours (fill of those colours included), 2.78 / 1.17
//! with the guard on the lines' own pixels (kept). Outline lines, the
//! optimizer's, are still left alone.
//!
//! A tolerance below 1 leaves a frame whose source points are all pixel
//! centres (the rest pose, an integer translation) untouched: the only
//! source pixel within the tolerance of a centre is the pixel itself,
//! whose colour the frame already shows.
//!
//! The walk is sequential in frame order (frame `n` reads the steadied
//! frame `n − 1`), so the result is the same however the frames before it
//! were computed.

use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::raster::bresenham::RasterLine;
use crate::raster::{Rgba, Sprite, TRANSPARENT, is_opaque};

/// The settings of [`steady_blinks`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steady {
    /// How far (source pixels, from the sample point to a pixel centre) a
    /// held colour may be (module doc, rule 3). Below 1 (module doc); the
    /// default, 0.99, was chosen by measurement on the shared sprites (0.8
    /// and 0.9 hold fewer blinks; the whole-sprite shimmer of the 30° turn
    /// fell from 3.99 to 2.48, 2.33 and 2.17 per in-between frame per 100
    /// pixels at 0.8, 0.9 and 0.99).
    pub tolerance: f64,
    /// How far (source pixels) a held colour may be under rule 7 (module
    /// doc): beyond [`Steady::tolerance`], for a pixel whose sample is no
    /// pixel centre and whose blink colour stays beside it. At or below the
    /// tolerance rule 7 is off.
    pub reach: f64,
    /// Hold the added lines' pixels like fill (module doc, "Added lines").
    pub hold_added_lines: bool,
    /// Refuse a hold that completes a 2×2 block of outline-coloured pixels
    /// outside a dark area (module doc, rule 6). On for
    /// `"deformation": "stretch"`, off for rigid motions.
    pub keep_outline_blocks: bool,
}

impl Default for Steady {
    fn default() -> Self {
        Steady {
            tolerance: 0.99,
            reach: 1.25,
            hold_added_lines: true,
            keep_outline_blocks: false,
        }
    }
}

/// One frame as [`steady_blinks`] sees it.
#[derive(Clone, Copy, Debug)]
pub struct SteadyFrame<'a> {
    /// The frame's inverse map (canvas pixels, row-major).
    pub map: &'a [Option<Point>],
    /// The lines drawn into the frame (canvas coordinates).
    pub lines: &'a [RasterLine],
    /// False for a keyframe or a locked frame: never changed.
    pub free: bool,
}

/// The key of a frame's own colours: every fully transparent pixel is
/// [`TRANSPARENT`].
pub fn same_colour(c: Rgba) -> Rgba {
    if is_opaque(c) { c } else { TRANSPARENT }
}

/// True when `colour` (a colour as `key` gives it) is plausible at source
/// point `p` (module doc, rule 3): a non-line source pixel whose key is
/// that colour has its centre within `tolerance` of `p`.
pub fn plausible(
    source: &Sprite,
    features: &FeatureSet,
    (p, colour): (Option<Point>, Rgba),
    tolerance: f64,
    key: &dyn Fn(Rgba) -> Rgba,
) -> bool {
    plausible_off(
        source,
        &|q| features.is_feature(q),
        (p, colour),
        tolerance,
        key,
    )
}

/// [`plausible`] with the source pixels that do not count given by
/// `excluded` (the line pixels the frame's lines own).
fn plausible_off(
    source: &Sprite,
    excluded: &dyn Fn(Pixel) -> bool,
    (p, colour): (Option<Point>, Rgba),
    tolerance: f64,
    key: &dyn Fn(Rgba) -> Rgba,
) -> bool {
    let Some(p) = p else {
        return colour == TRANSPARENT;
    };
    let c = p.to_pixel();
    let reach = tolerance.ceil() as i32;
    let t2 = tolerance * tolerance;
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            let q = c.offset(dx, dy);
            if excluded(q) || key(source.get(q)) != colour {
                continue;
            }
            if (q.center() - p).length_squared() <= t2 {
                return true;
            }
        }
    }
    false
}

/// True when `p` is a pixel centre (to rounding): a sample of an exact
/// copy (the rest pose, an integer translation), which rule 7 leaves alone.
fn at_centre(p: Point) -> bool {
    (p.to_pixel().center() - p).length_squared() < 1e-12
}

/// Which feature lines the fill holds like fill (module doc, "Added
/// lines"): in near-black outline art (the features have a threshold),
/// the lines none of whose source pixels is at or below it, that is the
/// lines of other colours that the structure pass added
/// ([`crate::lines::structure`]).
pub fn added_lines(source: &Sprite, features: &FeatureSet) -> Vec<bool> {
    let Some(t) = features.threshold else {
        return vec![false; features.lines.len()];
    };
    features
        .lines
        .iter()
        .map(|l| {
            l.pixels.iter().all(|&p| {
                let c = source.get(p);
                !is_opaque(c) || c[0] > t || c[1] > t || c[2] > t
            })
        })
        .collect()
}

/// A mask of the canvas: the drawn line pixels of a frame, of the lines
/// `keep` selects (by index).
fn line_mask(
    width: u32,
    height: u32,
    lines: &[RasterLine],
    keep: &dyn Fn(usize) -> bool,
) -> Vec<bool> {
    let (w, h) = (width as i32, height as i32);
    let mut mask = vec![false; (w * h) as usize];
    for (k, l) in lines.iter().enumerate() {
        if !keep(k) {
            continue;
        }
        for p in &l.pixels {
            if p.x >= 0 && p.y >= 0 && p.x < w && p.y < h {
                mask[(p.y * w + p.x) as usize] = true;
            }
        }
    }
    mask
}

/// Holds the one-frame blinks of the fill still (module doc). `frames`
/// and `info` are in frame order and of the same length; every frame has
/// the same size. Colours are compared as `key` maps them (the frame's own
/// colour, normalised, for [`same_colour`]; a layered run tweens a sprite
/// of provenance colours and compares the colours they stand for), and a
/// held pixel takes frame `n − 1`'s value as it is.
pub fn steady_blinks(
    frames: &mut [Sprite],
    info: &[SteadyFrame<'_>],
    (source, features): (&Sprite, &FeatureSet),
    settings: &Steady,
    key: &dyn Fn(Rgba) -> Rgba,
) {
    let n_frames = frames.len().min(info.len());
    if n_frames < 3 {
        return;
    }
    let (w, h) = (frames[0].width(), frames[0].height());
    if frames.iter().any(|f| f.width() != w || f.height() != h) {
        return;
    }
    let added = if settings.hold_added_lines {
        added_lines(source, features)
    } else {
        vec![false; features.lines.len()]
    };
    let firm = |k: usize| !added.get(k).copied().unwrap_or(false);
    let masks: Vec<Vec<bool>> = info
        .iter()
        .map(|f| line_mask(w, h, f.lines, &firm))
        .collect();
    // The source pixels of the lines the fill leaves alone.
    let mut firm_source = features.feature_mask.clone();
    for (l, a) in features.lines.iter().zip(&added) {
        if *a {
            for &p in &l.pixels {
                if p.x >= 0
                    && p.y >= 0
                    && (p.x as u32) < features.width
                    && (p.y as u32) < features.height
                {
                    firm_source[p.y as usize * features.width as usize + p.x as usize] = false;
                }
            }
        }
    }
    let loose_of = |k: usize| added.get(k).copied().unwrap_or(false);
    let loose: Vec<Vec<bool>> = info
        .iter()
        .map(|f| line_mask(w, h, f.lines, &loose_of))
        .collect();
    let excluded = |q: Pixel| {
        q.x >= 0
            && q.y >= 0
            && (q.x as u32) < features.width
            && (q.y as u32) < features.height
            && firm_source[q.y as usize * features.width as usize + q.x as usize]
    };
    let (small, line_colours) = guarded_colours(source, features, key);
    let guarded =
        |c: Rgba| small.binary_search(&c).is_ok() || line_colours.binary_search(&c).is_ok();
    let is_small = |c: Rgba| small.binary_search(&c).is_ok();
    let outline = outline_colours(source, features, key);
    let is_dark = |c: Rgba| match features.threshold {
        Some(t) => is_opaque(c) && c[0] <= t && c[1] <= t && c[2] <= t,
        None => outline.binary_search(&c).is_ok(),
    };
    // Rule 7 leaves the small colours and the outline colours alone.
    let outer = |c: Rgba| is_small(c) || is_dark(c);
    for n in 1..n_frames - 1 {
        if !info[n].free {
            continue;
        }
        let (before, rest) = frames.split_at_mut(n);
        let (current, after) = rest.split_at_mut(1);
        let (prev, cur, next) = (&before[n - 1], &mut current[0], &after[0]);
        let mut changes: Vec<(Pixel, Rgba)> = Vec::new();
        // The pixels held under rule 7 only.
        let mut far = vec![false; cur.pixels().len()];
        for p in cur.positions() {
            let Some(i) = cur.index(p) else { continue };
            let a = key(prev.pixels()[i]);
            if a != key(next.pixels()[i]) || a == key(cur.pixels()[i]) {
                continue;
            }
            if masks[n - 1][i] || masks[n][i] || masks[n + 1][i] {
                continue;
            }
            // Rule 2: `A` beside the pixel, in a neighbour that is no line
            // pixel, reached by a step that crosses no line (module doc).
            let off_line = |q: Pixel| cur.index(q).is_some_and(|j| !masks[n][j]);
            let shows_a = |q: Pixel| {
                cur.index(q)
                    .is_some_and(|j| !masks[n][j] && key(cur.pixels()[j]) == a)
            };
            let beside = crate::geom::NEIGHBOURS8.iter().any(|&(dx, dy)| {
                shows_a(p.offset(dx, dy))
                    && (dx == 0
                        || dy == 0
                        || (off_line(p.offset(dx, 0)) && off_line(p.offset(0, dy))))
            });
            if !beside {
                continue;
            }
            let sample = info[n].map.get(i).copied().flatten();
            if plausible_off(source, &excluded, (sample, a), settings.tolerance, key) {
                changes.push((p, prev.pixels()[i]));
            } else if settings.reach > settings.tolerance
                && sample.is_some_and(|q| !at_centre(q))
                && !outer(a)
                && !outer(key(cur.pixels()[i]))
                && plausible_off(source, &excluded, (sample, a), settings.reach, key)
            {
                // Rule 7: within the reach, when `B` stays beside.
                far[i] = true;
                changes.push((p, prev.pixels()[i]));
            }
        }
        // Rule 4: a pixel keeps its blink colour `B`, when `B` is a small
        // colour or a line colour, if no other pixel around it
        // (8-neighbours) keeps `B`: the blink is then a small detail or a
        // thin stroke that moved, and holding it would erase it from the
        // frame.
        let changing: Vec<bool> = {
            let mut m = vec![false; cur.pixels().len()];
            for (p, _) in &changes {
                if let Some(i) = cur.index(*p) {
                    m[i] = true;
                }
            }
            m
        };
        let accepted: Vec<(Pixel, Rgba)> = changes
            .into_iter()
            .filter(|&(p, a)| {
                let b = key(cur.get(p));
                let far = cur.index(p).is_some_and(|i| far[i]);
                let kept = (!guarded(b) && !far)
                    || p.neighbours8().into_iter().any(|q| {
                        cur.index(q).is_some_and(|j| {
                            !changing[j] && !masks[n][j] && key(cur.pixels()[j]) == b
                        })
                    });
                // Rule 7: a line colour keeps its pieces and gains no L
                // corner around the pixel.
                kept && (!far
                    || [key(a), b]
                        .iter()
                        .all(|&c| !guarded(c) || shape_kept(cur, (p, key(a)), c, key)))
            })
            .collect();
        let cur_map = info[n].map;
        let lines = added
            .iter()
            .any(|a| *a)
            .then_some((loose[n - 1].as_slice(), loose[n].as_slice()));
        apply_keeping_lines(
            cur,
            accepted,
            lines,
            &Around {
                frames: (prev, next),
                key,
                small: &is_small,
                dark: &is_dark,
                area_dark: &|q: Pixel| {
                    let m = cur_map.get(q.y.max(0) as usize * w as usize + q.x.max(0) as usize);
                    q.x >= 0
                        && q.y >= 0
                        && (q.x as u32) < w
                        && is_dark(key(super::sample::area_colour(
                            source,
                            features,
                            m.copied().flatten(),
                        )))
                },
                keep_blocks: settings.keep_outline_blocks,
            },
        );
    }
}

/// The frames around the one [`apply_keeping_lines`] steadies, and how
/// its colours are compared.
struct Around<'a> {
    /// Frames `n − 1` (steadied) and `n + 1`.
    frames: (&'a Sprite, &'a Sprite),
    key: &'a dyn Fn(Rgba) -> Rgba,
    /// The small colours (module doc, rule 5).
    small: &'a dyn Fn(Rgba) -> bool,
    /// The outline colours (module doc, rule 6), as `key` gives them.
    dark: &'a dyn Fn(Rgba) -> bool,
    /// True for a pixel that is outline-coloured in the frame's line-free
    /// fill ([`super::sample::area_colour`]): inside a dark area.
    area_dark: &'a dyn Fn(Pixel) -> bool,
    /// [`Steady::keep_outline_blocks`].
    keep_blocks: bool,
}

/// Applies `changes` to `frame` in 8-connected groups, each group only
/// when it keeps the small colours' pieces around it (module doc, rule 5:
/// [`pieces_kept`]) and, with `lines` (the added lines' pixels of frames
/// `n − 1` and `n`), leaves the added lines no more broken and no thicker
/// around it (module doc, "Added lines"): in the group's box grown by
/// [`GUARD_MARGIN`], the 8-connected pieces of those pixels may not grow
/// in number, nor the pixels that have a line neighbour beside and one
/// above or below without the pixel that closes the square (the L corners
/// of [`crate::quality::l_corners`]).
fn apply_keeping_lines(
    frame: &mut Sprite,
    changes: Vec<(Pixel, Rgba)>,
    lines: Option<(&[bool], &[bool])>,
    around: &Around<'_>,
) {
    let no_lines = vec![false; frame.pixels().len()];
    let (before_lines, lines) = lines.unwrap_or((&no_lines, &no_lines));
    // The added lines' pixels of the frame as it is being steadied: a held
    // pixel leaves the line when it is on it here, and joins it when the
    // colour it takes was on it in the frame before.
    let mut line: Vec<bool> = lines.to_vec();
    let mut left: Vec<(Pixel, Rgba)> = changes;
    while let Some(first) = left.pop() {
        let mut group = vec![first];
        let mut k = 0;
        while k < group.len() {
            let g = group[k].0;
            let mut i = 0;
            while i < left.len() {
                let q = left[i].0;
                if (q.x - g.x).abs() <= 1 && (q.y - g.y).abs() <= 1 {
                    group.push(left.swap_remove(i));
                } else {
                    i += 1;
                }
            }
            k += 1;
        }
        if around.keep_blocks && completes_block(frame, &group, around) {
            continue;
        }
        let on = |p: Pixel, before: bool| {
            frame
                .index(p)
                .is_some_and(|i| if before { before_lines[i] } else { lines[i] })
        };
        let flips = group.iter().any(|&(p, _)| on(p, true) != on(p, false));
        let (mut x0, mut y0, mut x1, mut y1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
        for (p, _) in &group {
            (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
        }
        let m = GUARD_MARGIN;
        let window = (x0 - m, y0 - m, x1 + m, y1 + m);
        if !pieces_kept(frame, &group, window, around) {
            continue;
        }
        if !flips {
            for (p, a) in group {
                frame.set(p, a);
            }
            continue;
        }
        let before = window_counts(frame, window, &line);
        let old: Vec<bool> = group
            .iter()
            .map(|(p, _)| frame.index(*p).is_some_and(|i| line[i]))
            .collect();
        for &(p, _) in &group {
            if let Some(i) = frame.index(p) {
                line[i] = before_lines[i];
            }
        }
        let after = window_counts(frame, window, &line);
        if after.0 > before.0 || after.1 > before.1 {
            for ((p, _), o) in group.iter().zip(old) {
                if let Some(i) = frame.index(*p) {
                    line[i] = o;
                }
            }
        } else {
            for (p, a) in group {
                frame.set(p, a);
            }
        }
    }
}

/// True when holding `group` in `frame` would complete a 2×2 block of
/// outline-coloured pixels the frame does not have without it (module doc,
/// rule 6; the blocks of [`crate::quality::dark_blocks`]): a block among
/// those that hold a pixel of the group darkened by it.
fn completes_block(frame: &Sprite, group: &[(Pixel, Rgba)], around: &Around<'_>) -> bool {
    let (key, dark) = (around.key, around.dark);
    let held = |q: Pixel| group.iter().find(|(p, _)| *p == q).map(|(_, a)| *a);
    let dark_before = |q: Pixel| frame.index(q).is_some_and(|_| dark(key(frame.get(q))));
    let dark_after = |q: Pixel| match held(q) {
        Some(a) => dark(key(a)),
        None => dark_before(q),
    };
    group.iter().any(|&(p, a)| {
        if !dark(key(a)) || dark_before(p) {
            return false;
        }
        [(-1, -1), (0, -1), (-1, 0), (0, 0)]
            .iter()
            .any(|&(dx, dy)| {
                let corner = p.offset(dx, dy);
                let quad = [
                    corner,
                    corner.offset(1, 0),
                    corner.offset(0, 1),
                    corner.offset(1, 1),
                ];
                quad.iter().all(|&q| dark_after(q)) && !quad.iter().all(|&q| (around.area_dark)(q))
            })
    })
}

/// True when holding `group` in `frame` keeps the small colours in place
/// around it (module doc, rule 5): for every small colour the group takes
/// away or brings, the number of its 8-connected pieces in `window` is
/// unchanged, or no further than before from the numbers frames `n − 1`
/// and `n + 1` have there (between the two counts no distance).
fn pieces_kept(
    frame: &mut Sprite,
    group: &[(Pixel, Rgba)],
    window: (i32, i32, i32, i32),
    around: &Around<'_>,
) -> bool {
    let key = around.key;
    let mut colours: Vec<Rgba> = Vec::new();
    for &(p, a) in group {
        colours.push(key(frame.get(p)));
        colours.push(key(a));
    }
    colours.retain(|c| (around.small)(*c));
    if colours.is_empty() {
        return true;
    }
    colours.sort_unstable();
    colours.dedup();
    let old: Vec<Rgba> = group.iter().map(|&(p, _)| frame.get(p)).collect();
    let before: Vec<usize> = colours
        .iter()
        .map(|&c| colour_pieces(frame, window, c, key))
        .collect();
    for &(p, a) in group {
        frame.set(p, a);
    }
    let after: Vec<usize> = colours
        .iter()
        .map(|&c| colour_pieces(frame, window, c, key))
        .collect();
    for (&(p, _), o) in group.iter().zip(old) {
        frame.set(p, o);
    }
    let (prev, next) = around.frames;
    colours
        .iter()
        .zip(before.iter().zip(&after))
        .all(|(&c, (&b, &a))| {
            if a == b {
                return true;
            }
            let (u, v) = (
                colour_pieces(prev, window, c, key),
                colour_pieces(next, window, c, key),
            );
            let (lo, hi) = (u.min(v), u.max(v));
            let off = |x: usize| if x < lo { lo - x } else { x.saturating_sub(hi) };
            off(a) <= off(b)
        })
}

/// The 8-connected pieces of the pixels of `frame` inside `window`
/// (inclusive, clipped to the frame) whose colour `key` maps to `colour`.
fn colour_pieces(
    frame: &Sprite,
    (x0, y0, x1, y1): (i32, i32, i32, i32),
    colour: Rgba,
    key: &dyn Fn(Rgba) -> Rgba,
) -> usize {
    let (x0, y0) = (x0.max(0), y0.max(0));
    let x1 = x1.min(frame.width() as i32 - 1);
    let y1 = y1.min(frame.height() as i32 - 1);
    window_pieces((x0, y0, x1, y1), |p| key(frame.get(p)) == colour)
}

/// The 8-connected pieces of the pixels `at` accepts inside `window`
/// (inclusive; pixels outside it are never visited).
fn window_pieces((x0, y0, x1, y1): (i32, i32, i32, i32), at: impl Fn(Pixel) -> bool) -> usize {
    if x1 < x0 || y1 < y0 {
        return 0;
    }
    let inside = |p: Pixel| p.x >= x0 && p.y >= y0 && p.x <= x1 && p.y <= y1;
    let w = (x1 - x0 + 1) as usize;
    let slot = |p: Pixel| (p.y - y0) as usize * w + (p.x - x0) as usize;
    let mut seen = vec![false; w * (y1 - y0 + 1) as usize];
    let mut pieces = 0;
    let mut stack = Vec::new();
    for y in y0..=y1 {
        for x in x0..=x1 {
            let p = Pixel::new(x, y);
            if seen[slot(p)] || !at(p) {
                continue;
            }
            pieces += 1;
            seen[slot(p)] = true;
            stack.push(p);
            while let Some(q) = stack.pop() {
                for r in q.neighbours8() {
                    if inside(r) && !seen[slot(r)] && at(r) {
                        seen[slot(r)] = true;
                        stack.push(r);
                    }
                }
            }
        }
    }
    pieces
}

/// The colours (as `key` gives them) that rules 4 and 5 guard (module
/// doc), each list sorted: the *small* colours, used by at most
/// [`super::details::MAX_PIXELS`] source pixels (the details' colours),
/// and the *line* colours, those of a source feature-line or dark-area
/// pixel.
fn guarded_colours(
    source: &Sprite,
    features: &FeatureSet,
    key: &dyn Fn(Rgba) -> Rgba,
) -> (Vec<Rgba>, Vec<Rgba>) {
    let mut counts: Vec<(Rgba, usize)> = Vec::new();
    let mut lines: Vec<Rgba> = Vec::new();
    for p in source.positions() {
        let c = key(source.get(p));
        match counts.iter_mut().find(|e| e.0 == c) {
            Some(e) => e.1 += 1,
            None => counts.push((c, 1)),
        }
        let k = p.y as usize * features.width as usize + p.x as usize;
        let on_line = (p.x as u32) < features.width
            && (features.feature_mask.get(k).copied().unwrap_or(false)
                || features.dark_areas.get(k).copied().unwrap_or(false));
        if on_line {
            lines.push(c);
        }
    }
    let mut small: Vec<Rgba> = (counts.iter())
        .filter(|e| e.1 <= super::details::MAX_PIXELS)
        .map(|e| e.0)
        .collect();
    small.sort_unstable();
    lines.sort_unstable();
    lines.dedup();
    (small, lines)
}

/// The colours (as `key` gives them) of the source's feature-line pixels,
/// sorted: the outline colours of rule 6 when the features have no
/// threshold (as [`crate::quality::Outline`] takes them).
fn outline_colours(
    source: &Sprite,
    features: &FeatureSet,
    key: &dyn Fn(Rgba) -> Rgba,
) -> Vec<Rgba> {
    let mut colours: Vec<Rgba> = source
        .positions()
        .filter(|p| features.is_feature(*p))
        .map(|p| key(source.get(p)))
        .collect();
    colours.sort_unstable();
    colours.dedup();
    colours
}

/// True when `p` taking colour `a` (as `key` gives it) leaves the pixels
/// of `colour` in the 5×5 window around `p` in no more 8-connected pieces
/// and with no more L corners than before (module doc, rule 7).
fn shape_kept(
    frame: &Sprite,
    (p, a): (Pixel, Rgba),
    colour: Rgba,
    key: &dyn Fn(Rgba) -> Rgba,
) -> bool {
    let window = (p.x - 2, p.y - 2, p.x + 2, p.y + 2);
    let count = |held: bool| {
        let shows = |q: Pixel| {
            frame.index(q).is_some()
                && if held && q == p {
                    a == colour
                } else {
                    key(frame.get(q)) == colour
                }
        };
        let (x0, y0, x1, y1) = window;
        let at = |q: Pixel| q.x >= x0 && q.y >= y0 && q.x <= x1 && q.y <= y1 && shows(q);
        let mut corners = 0;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let q = Pixel::new(x, y);
                if at(q)
                    && [(1, 1), (1, -1), (-1, 1), (-1, -1)]
                        .iter()
                        .any(|&(dx, dy)| {
                            at(q.offset(dx, 0)) && at(q.offset(0, dy)) && !at(q.offset(dx, dy))
                        })
                {
                    corners += 1;
                }
            }
        }
        (window_pieces(window, at), corners)
    };
    let (before, after) = (count(false), count(true));
    after.0 <= before.0 && after.1 <= before.1
}

/// How far around a group of held pixels [`apply_keeping_lines`] looks.
pub const GUARD_MARGIN: i32 = 2;

/// The 8-connected pieces and the L corners of the `on_line` pixels of
/// `frame` inside `(x0, y0, x1, y1)` (inclusive; pixels outside are not
/// counted).
fn window_counts(
    frame: &Sprite,
    (x0, y0, x1, y1): (i32, i32, i32, i32),
    line: &[bool],
) -> (usize, usize) {
    let inside = |p: Pixel| p.x >= x0 && p.y >= y0 && p.x <= x1 && p.y <= y1;
    let at = |p: Pixel| inside(p) && frame.index(p).is_some_and(|i| line[i]);
    let mut corners = 0;
    for y in y0..=y1 {
        for x in x0..=x1 {
            let p = Pixel::new(x, y);
            if !at(p) {
                continue;
            }
            if [(1, 1), (1, -1), (-1, 1), (-1, -1)]
                .iter()
                .any(|&(dx, dy)| {
                    at(p.offset(dx, 0)) && at(p.offset(0, dy)) && !at(p.offset(dx, dy))
                })
            {
                corners += 1;
            }
        }
    }
    (window_pieces((x0, y0, x1, y1), at), corners)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::{FeatureSource, extract};

    const A: Rgba = [200, 40, 40, 255];
    const B: Rgba = [40, 200, 40, 255];
    const K: Rgba = [0, 0, 0, 255];

    /// A 4×1 source `A A B B` (no dark pixels, so no lines).
    fn source() -> (Sprite, FeatureSet) {
        let s = Sprite::from_ascii(&["aabb"], &[('a', A), ('b', B)]);
        let f = extract(&s, &FeatureSource::Threshold(20)).unwrap_or_else(|e| panic!("{e}"));
        (s, f)
    }

    fn row(colours: &[Rgba]) -> Sprite {
        Sprite::from_pixels(colours.len() as u32, 1, colours.to_vec())
            .unwrap_or_else(|| panic!("size"))
    }

    /// A map where canvas pixel 1 samples `(x, 0)` and the others nothing.
    fn map(x: f64, len: usize) -> Vec<Option<Point>> {
        let mut m = vec![None; len];
        m[1] = Some(Point::new(x, 0.0));
        m
    }

    fn frame<'a>(map: &'a [Option<Point>], lines: &'a [RasterLine], free: bool) -> SteadyFrame<'a> {
        SteadyFrame { map, lines, free }
    }

    fn run(frames: &mut [Sprite], info: &[SteadyFrame<'_>]) {
        let (s, f) = source();
        steady_blinks(frames, info, (&s, &f), &Steady::default(), &same_colour);
    }

    /// [`run`] on three frames: `m0` (no lines, not free) before and after
    /// the middle frame's map, lines and freedom.
    fn run_between(
        frames: &mut [Sprite],
        m0: &[Option<Point>],
        (map, lines, free): (&[Option<Point>], &[RasterLine], bool),
    ) {
        run(
            frames,
            &[
                frame(m0, &[], false),
                frame(map, lines, free),
                frame(m0, &[], false),
            ],
        );
    }

    /// The A|B edge one pixel to the left in frame 1 only.
    fn hop() -> Vec<Sprite> {
        vec![row(&[A, A, B, B]), row(&[A, B, B, B]), row(&[A, A, B, B])]
    }

    #[test]
    fn an_edge_that_hops_for_one_frame_is_held() {
        // Canvas pixel 1 samples 1.6 in frame 1: nearest is B (pixel 2),
        // but A's pixel 1 is 0.6 away.
        let (m0, m1) = (map(1.0, 4), map(1.6, 4));
        let mut frames = hop();
        run_between(&mut frames, &m0, (&m1, &[], true));
        assert_eq!(frames[1], row(&[A, A, B, B]));
    }

    #[test]
    fn far_colours_fixed_frames_lasting_changes_and_lone_details_are_kept() {
        let (m0, near, far) = (map(1.0, 4), map(1.6, 4), map(2.6, 4));
        // A is 1.6 away from 2.6: not plausible.
        let mut frames = hop();
        run_between(&mut frames, &m0, (&far, &[], true));
        assert_eq!(frames[1], row(&[A, B, B, B]));
        // A keyframe (not free) is never changed.
        let mut frames = hop();
        run_between(&mut frames, &m0, (&near, &[], false));
        assert_eq!(frames[1], row(&[A, B, B, B]));
        // A → B → B is a change, not a blink.
        let mut frames = vec![row(&[A, A, B, B]), row(&[A, B, B, B]), row(&[A, B, B, B])];
        run_between(&mut frames, &m0, (&near, &[], true));
        assert_eq!(frames[1], row(&[A, B, B, B]));
        // A lone B pixel is a detail passing by (rule 4): kept.
        let mut frames = vec![row(&[A, A, A, A]), row(&[A, B, A, A]), row(&[A, A, A, A])];
        run_between(&mut frames, &m0, (&near, &[], true));
        assert_eq!(frames[1], row(&[A, B, A, A]));
    }

    #[test]
    fn a_sample_on_a_pixel_centre_only_ever_shows_that_pixel() {
        // At an integer position the only colour within 0.99 is the
        // pixel's own, so a frame of an integer translation is kept.
        let (s, f) = source();
        let (m0, centre) = (map(1.0, 4), map(2.0, 4));
        let mut frames = hop();
        run_between(&mut frames, &m0, (&centre, &[], true));
        assert_eq!(frames[1], row(&[A, B, B, B]));
        assert!(plausible(
            &s,
            &f,
            (Some(Point::new(2.0, 0.0)), B),
            0.99,
            &same_colour
        ));
        assert!(!plausible(
            &s,
            &f,
            (Some(Point::new(2.0, 0.0)), A),
            0.99,
            &same_colour
        ));
        assert!(plausible(
            &s,
            &f,
            (Some(Point::new(2.0, 0.0)), A),
            1.0,
            &same_colour
        ));
        assert!(plausible(&s, &f, (None, TRANSPARENT), 0.99, &same_colour));
        assert!(!plausible(&s, &f, (None, A), 0.99, &same_colour));
        // Beyond the sprite is transparent.
        assert!(plausible(
            &s,
            &f,
            (Some(Point::new(3.4, 0.0)), TRANSPARENT),
            0.99,
            &same_colour
        ));
        assert!(!plausible(
            &s,
            &f,
            (Some(Point::new(2.4, 0.0)), TRANSPARENT),
            0.99,
            &same_colour
        ));
    }

    /// A 26×1 source: 13 pixels of `A`, then 13 of `B` (colours too large
    /// to be small, no lines), and 3×3 frames whose centre samples
    /// `(12.6, 0)`: `B` is nearest, `A` is 0.6 away.
    fn large_source() -> (Sprite, FeatureSet) {
        let row = format!("{}{}", "a".repeat(13), "b".repeat(13));
        let s = Sprite::from_ascii(&[row.as_str()], &[('a', A), ('b', B)]);
        let f = extract(&s, &FeatureSource::Threshold(20)).unwrap_or_else(|e| panic!("{e}"));
        (s, f)
    }

    fn centre_map() -> Vec<Option<Point>> {
        let mut m = vec![None; 9];
        m[4] = Some(Point::new(12.6, 0.0));
        m
    }

    fn grid(rows: &[&str]) -> Sprite {
        Sprite::from_ascii(rows, &[('a', A), ('b', B), ('k', K)])
    }

    /// Frames `around` / `middle` / `around`, the middle one free with
    /// `lines`, steadied on [`large_source`].
    fn steady_middle(around: &Sprite, middle: &Sprite, lines: &[RasterLine]) -> Sprite {
        let (s, f) = large_source();
        let m = centre_map();
        let info = [
            frame(&m, &[], false),
            frame(&m, lines, true),
            frame(&m, &[], false),
        ];
        let mut frames = vec![around.clone(), middle.clone(), around.clone()];
        steady_blinks(
            &mut frames,
            &info,
            (&s, &f),
            &Steady::default(),
            &same_colour,
        );
        frames.swap_remove(1)
    }

    /// Issue 17: a 26×6 source, a 13×6 dark area `K` beside 13×6 of `B`
    /// (no feature line: the dark area is too thick), and 3×3 frames whose
    /// centre samples `(12.6, 2)` (so `K`, 0.6 away, is plausible there).
    /// Frames `around` / `middle` / `around` are steadied with and without
    /// rule 6.
    fn steady_dark(around: &Sprite, middle: &Sprite, keep: bool) -> Sprite {
        let rows: Vec<String> = (0..6)
            .map(|_| format!("{}{}", "k".repeat(13), "b".repeat(13)))
            .collect();
        let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
        let s = Sprite::from_ascii(&rows, &[('k', K), ('b', B)]);
        let f = extract(&s, &FeatureSource::Threshold(20)).unwrap_or_else(|e| panic!("{e}"));
        assert!(f.feature_mask.iter().all(|m| !m), "no feature line");
        let mut m = vec![None; 9];
        m[4] = Some(Point::new(12.6, 2.0));
        let info = [
            frame(&m, &[], false),
            frame(&m, &[], true),
            frame(&m, &[], false),
        ];
        let settings = Steady {
            keep_outline_blocks: keep,
            ..Steady::default()
        };
        let mut frames = vec![around.clone(), middle.clone(), around.clone()];
        steady_blinks(&mut frames, &info, (&s, &f), &settings, &same_colour);
        frames.swap_remove(1)
    }

    #[test]
    fn a_hold_that_completes_a_dark_block_is_refused() {
        // The centre blinks from `K` to `B` for one frame; holding `K`
        // would close the 2×2 block of `K` at the top left, which the
        // middle frame does not have: refused under rule 6, held without.
        let around = grid(&["kkb", "kkb", "bbb"]);
        let middle = grid(&["kkb", "kbb", "bbb"]);
        assert_eq!(steady_dark(&around, &middle, false), around);
        assert_eq!(steady_dark(&around, &middle, true), middle);
        // A hold of `K` that closes no block is made under rule 6 too.
        let around = grid(&["kbb", "kkb", "bbb"]);
        let middle = grid(&["kbb", "kbb", "bbb"]);
        assert_eq!(steady_dark(&around, &middle, true), around);
    }

    #[test]
    fn a_lone_blink_of_a_large_colour_is_held() {
        // Rule 4 guards only small and line colours: a lone `B` pixel of a
        // colour the source uses for 13 pixels is a blink, not a detail.
        let around = grid(&["aaa", "aaa", "aaa"]);
        let middle = grid(&["aaa", "aba", "aaa"]);
        assert_eq!(steady_middle(&around, &middle, &[]), around);
    }

    /// Frames `around` / `middle` / `around` on `source`, the middle one
    /// free, its centre sampling `sample`, steadied with `settings`.
    fn steady_sampled(
        (s, f): (&Sprite, &FeatureSet),
        (around, middle): (&Sprite, &Sprite),
        sample: Point,
        settings: &Steady,
    ) -> Sprite {
        let mut m = vec![None; 9];
        m[4] = Some(sample);
        let info = [
            frame(&m, &[], false),
            frame(&m, &[], true),
            frame(&m, &[], false),
        ];
        let mut frames = vec![around.clone(), middle.clone(), around.clone()];
        steady_blinks(&mut frames, &info, (s, f), settings, &same_colour);
        frames.swap_remove(1)
    }

    #[test]
    fn a_colour_just_beyond_the_tolerance_is_held_while_the_blink_colour_stays_beside() {
        // Rule 7. The centre samples (13.1, 0) of `large_source`: `B`
        // (pixel 13) is 0.1 away, `A` (pixel 12) 1.1, beyond the tolerance
        // 0.99 and within the reach 1.25.
        let (s, f) = large_source();
        let held = |around: &Sprite, middle: &Sprite, x: f64, settings: &Steady| {
            steady_sampled((&s, &f), (around, middle), Point::new(x, 0.0), settings)
        };
        let on = Steady::default();
        // The A|B edge steps into the centre for one frame, `B` stays in
        // the column beside it: held.
        let around = grid(&["aab", "aab", "aab"]);
        let middle = grid(&["aab", "abb", "aab"]);
        assert_eq!(held(&around, &middle, 13.1, &on), around);
        // Rule 7 off (the reach at the tolerance): kept.
        let off = Steady {
            reach: 0.99,
            ..Steady::default()
        };
        assert_eq!(held(&around, &middle, 13.1, &off), middle);
        // A lone `B` (no pixel beside keeps it: a stroke passing): kept.
        let plain = grid(&["aaa", "aaa", "aaa"]);
        let lone = grid(&["aaa", "aba", "aaa"]);
        assert_eq!(held(&plain, &lone, 13.1, &on), lone);
        // `A` 1.3 away is beyond the reach: kept.
        assert_eq!(held(&around, &middle, 13.3, &on), middle);
        // A sample on a pixel centre (an exact copy) is left as it is,
        // however wide the reach.
        let wide = Steady {
            reach: 1.5,
            ..Steady::default()
        };
        assert_eq!(held(&around, &middle, 13.0, &wide), middle);
        assert_eq!(held(&around, &middle, 13.3, &wide), around);
    }

    #[test]
    fn rule_seven_leaves_outline_colours_alone() {
        // As above with a dark `K` area in place of `A`: `K` 1.1 away is
        // an outline colour, never held from beyond the tolerance.
        let rows: Vec<String> = (0..6)
            .map(|_| format!("{}{}", "k".repeat(13), "b".repeat(13)))
            .collect();
        let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
        let s = Sprite::from_ascii(&rows, &[('k', K), ('b', B)]);
        let f = extract(&s, &FeatureSource::Threshold(20)).unwrap_or_else(|e| panic!("{e}"));
        assert!(f.feature_mask.iter().all(|m| !m), "no feature line");
        let around = grid(&["kkb", "kkb", "kkb"]);
        let middle = grid(&["kkb", "kbb", "kkb"]);
        let at = |x: f64| {
            steady_sampled(
                (&s, &f),
                (&around, &middle),
                Point::new(x, 2.0),
                &Steady::default(),
            )
        };
        assert_eq!(at(13.1), middle);
        // Within the tolerance it is held as before (rules 1–4).
        assert_eq!(at(12.6), around);
    }

    #[test]
    fn a_diagonal_neighbour_counts_unless_a_line_cuts_the_step() {
        // `A` is only diagonally beside the centre in the middle frame (a
        // dither's pattern): held.
        let around = grid(&["abb", "bab", "bbb"]);
        let middle = grid(&["abb", "bbb", "bbb"]);
        assert_eq!(steady_middle(&around, &middle, &[]), around);
        // A line through both pixels between the centre and that neighbour
        // separates them: `A` is across the line, the blink stays; so it
        // does when a line passes through one of them.
        let cut = grid(&["akb", "kbb", "bbb"]);
        let line = RasterLine {
            pixels: vec![Pixel::new(1, 0), Pixel::new(0, 1)],
            colours: vec![K, K],
        };
        assert_eq!(steady_middle(&around, &cut, &[line]), cut);
        let touch = grid(&["akb", "bbb", "bbb"]);
        let line = RasterLine {
            pixels: vec![Pixel::new(1, 0)],
            colours: vec![K],
        };
        assert_eq!(steady_middle(&around, &touch, &[line]), touch);
    }

    #[test]
    fn holds_keep_the_pieces_of_small_colours() {
        // `D` is small (2 source pixels); `A` and `B` are not.
        const D: Rgba = [250, 250, 60, 255];
        let rows = |r: &str| Sprite::from_ascii(&[r], &[('a', A), ('b', B), ('d', D)]);
        let small = |c: Rgba| c == D;
        let check = |frame: &str, (prev, next): (&str, &str), group: &[(i32, Rgba)]| {
            let mut f = rows(frame);
            let (p, q) = (rows(prev), rows(next));
            let around = Around {
                frames: (&p, &q),
                key: &same_colour,
                small: &small,
                dark: &|_| false,
                area_dark: &|_| false,
                keep_blocks: false,
            };
            let g: Vec<(Pixel, Rgba)> = group.iter().map(|&(x, c)| (Pixel::new(x, 0), c)).collect();
            let kept = pieces_kept(&mut f, &g, (0, 0, 6, 0), &around);
            assert_eq!(f, rows(frame), "the frame is left as it was");
            kept
        };
        // Bringing `D` back where it would make a second piece, while the
        // frames around have one: refused.
        assert!(!check("adaaaaa", ("adaaaaa", "adaaaaa"), &[(4, D)]));
        // Taking away the only `D` the frames around also show: refused; a
        // `D` only this frame has (a one-frame dot): taken away.
        assert!(!check("adaaaaa", ("adaaaaa", "aadaaaa"), &[(1, A)]));
        assert!(check("adaaaaa", ("aaaaaaa", "aaaaaaa"), &[(1, A)]));
        // Colours that are not small are not counted.
        assert!(check("abaaaaa", ("abaaaaa", "abaaaaa"), &[(4, B)]));
        assert_eq!(
            colour_pieces(&rows("dadadda"), (0, 0, 6, 0), D, &same_colour),
            3
        );
        assert_eq!(
            colour_pieces(&rows("dadadda"), (1, 0, 3, 0), D, &same_colour),
            1
        );
    }

    const C: Rgba = [60, 60, 160, 255];

    /// A 5×3 source: `A` above, a horizontal line of colour `C` (darker
    /// than both sides, but above the threshold 20: a line the structure
    /// pass added) in the middle row, `B` below.
    fn added_source() -> (Sprite, FeatureSet) {
        let s = Sprite::from_ascii(
            &["aaaaa", "ccccc", "bbbbb"],
            &[('a', A), ('b', B), ('c', C)],
        );
        let pixels: Vec<Pixel> = (0..5).map(|x| Pixel::new(x, 1)).collect();
        let mut feature_mask = vec![false; 15];
        for p in &pixels {
            feature_mask[(p.y * 5 + p.x) as usize] = true;
        }
        let f = FeatureSet {
            width: 5,
            height: 3,
            threshold: Some(20),
            feature_mask,
            dark_areas: vec![false; 15],
            junctions: Vec::new(),
            lines: vec![crate::lines::FeatureLine {
                polyline: vec![pixels[0].center(), pixels[4].center()],
                pixels,
                closed: false,
                start_junction: None,
                end_junction: None,
                through_junctions: Vec::new(),
            }],
        };
        (s, f)
    }

    /// A frame of the 5×3 canvas: the line through `line`, `A` above it and
    /// `B` below, as the fill draws it.
    fn line_frame(line: &[(i32, i32)]) -> (Sprite, Vec<RasterLine>) {
        let mut img = Sprite::from_ascii(&["aaaaa", "aaaaa", "bbbbb"], &[('a', A), ('b', B)]);
        for x in 0..5 {
            // Below the line is B.
            if let Some(&(_, y)) = line.iter().find(|(lx, _)| *lx == x) {
                for yy in y + 1..3 {
                    img.set(Pixel::new(x, yy), B);
                }
            }
        }
        let pixels: Vec<Pixel> = line.iter().map(|&(x, y)| Pixel::new(x, y)).collect();
        for p in &pixels {
            img.set(*p, C);
        }
        let colours = vec![C; pixels.len()];
        (img, vec![RasterLine { pixels, colours }])
    }

    fn identity_map() -> Vec<Option<Point>> {
        (0..15)
            .map(|i| Some(Point::new(f64::from(i % 5), f64::from(i / 5))))
            .collect()
    }

    #[test]
    fn an_added_line_that_dips_for_one_frame_is_held_whole() {
        let straight = [(0, 1), (1, 1), (2, 1), (3, 1), (4, 1)];
        let dip = [(0, 1), (1, 1), (2, 2), (3, 1), (4, 1)];
        let (f0, l0) = line_frame(&straight);
        let (f1, l1) = line_frame(&dip);
        let m = identity_map();
        let (s, f) = added_source();
        assert_eq!(added_lines(&s, &f), vec![true]);
        let info = [
            frame(&m, &l0, false),
            frame(&m, &l1, true),
            frame(&m, &l0, false),
        ];
        let mut frames = vec![f0.clone(), f1.clone(), f0.clone()];
        steady_blinks(
            &mut frames,
            &info,
            (&s, &f),
            &Steady::default(),
            &same_colour,
        );
        assert_eq!(frames[1], f0);
        // Without the added lines held (the rule before), the dip stays.
        let off = Steady {
            hold_added_lines: false,
            ..Steady::default()
        };
        let mut frames = vec![f0.clone(), f1.clone(), f0.clone()];
        steady_blinks(&mut frames, &info, (&s, &f), &off, &same_colour);
        assert_eq!(frames[1], f1);
        // A line at the threshold's darkness is an outline line: not added.
        let mut dark = f.clone();
        dark.threshold = Some(160);
        assert_eq!(added_lines(&s, &dark), vec![false]);
    }

    #[test]
    fn a_hold_that_would_thicken_an_added_line_is_refused() {
        // Frames 0 and 2 dip, frame 1 is straight; the pixel (2, 1) cannot
        // take `A` back (it samples nothing), so holding (2, 2) alone would
        // give the line an L corner: refused.
        let straight = [(0, 1), (1, 1), (2, 1), (3, 1), (4, 1)];
        let dip = [(0, 1), (1, 1), (2, 2), (3, 1), (4, 1)];
        let (f0, l0) = line_frame(&dip);
        let (f1, l1) = line_frame(&straight);
        let mut m1 = identity_map();
        m1[7] = None;
        let m = identity_map();
        let (s, f) = added_source();
        let info = [
            frame(&m, &l0, false),
            frame(&m1, &l1, true),
            frame(&m, &l0, false),
        ];
        let mut frames = vec![f0.clone(), f1.clone(), f0.clone()];
        steady_blinks(
            &mut frames,
            &info,
            (&s, &f),
            &Steady::default(),
            &same_colour,
        );
        assert_eq!(frames[1], f1);
        // The guard's counts: one piece, and the L corner it refused.
        let mut line = vec![false; 15];
        for x in 0..5 {
            line[5 + x] = true;
        }
        assert_eq!(window_counts(&f1, (0, 0, 4, 2), &line), (1, 0));
        line[12] = true;
        assert_eq!(window_counts(&f1, (0, 0, 4, 2), &line), (1, 1));
        line[7] = false;
        assert_eq!(window_counts(&f1, (0, 0, 4, 2), &line), (1, 0));
        line[6] = false;
        assert_eq!(window_counts(&f1, (0, 0, 4, 2), &line), (2, 0));
    }

    #[test]
    fn no_colour_is_carried_across_a_line_and_line_pixels_are_the_lines() {
        let line = |x: i32| RasterLine {
            pixels: vec![Pixel::new(x, 0)],
            colours: vec![K],
        };
        let (m0, near) = (map(1.0, 5), map(1.6, 5));
        let at3 = [line(3)];
        // A line at x = 3 in frame 1, away from pixel 1: held.
        let mut frames = vec![
            row(&[A, A, B, B, B]),
            row(&[A, B, B, K, B]),
            row(&[A, A, B, B, B]),
        ];
        run_between(&mut frames, &m0, (&near, &at3, true));
        assert_eq!(frames[1], row(&[A, A, B, K, B]));
        // Pixel 2 blinks B while A is only across the line at x = 1: kept.
        let at1 = [line(1)];
        let m2 = {
            let mut m = vec![None; 5];
            m[2] = Some(Point::new(1.6, 0.0));
            m
        };
        let mut frames = vec![
            row(&[A, A, A, B, B]),
            row(&[A, K, B, B, B]),
            row(&[A, A, A, B, B]),
        ];
        run_between(&mut frames, &m0, (&m2, &at1, true));
        assert_eq!(frames[1], row(&[A, K, B, B, B]));
        // A pixel on a line in a neighbouring frame is the line's.
        let mut frames = hop();
        let m4 = map(1.6, 4);
        run(
            &mut frames,
            &[
                frame(&m4, &at1, false),
                frame(&m4, &[], true),
                frame(&m4, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, B, B, B]));
    }
}
