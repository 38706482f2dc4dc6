//! Outline ends that run into a dark area (an eye, a visor, a filled
//! shadow) stay joined to it.
//!
//! A dark area that is not a feature line is moved by the fill
//! ([`super::sample`]), the line by its rasterizer, so in a deformed frame
//! the two can part by a pixel. [`attachments`] finds, once per tween, each
//! open line end that touches such an area in the source; every frame then
//! [`draw_attachments`]: a Bresenham segment from the line's end in that
//! frame to the area pixel moved into that frame, in the area's colour.
//!
//! # One pixel wide beside a grown area ([`thin_beside_areas`], issue 17)
//! Under `"deformation": "stretch"` the grown or squashed area and the
//! line redrawn at the new size can also lie *alongside* each other: a
//! line end that met the area at a corner in the source runs two pixels
//! under it (`cr_elephant`'s feet), a pixel the settling or an attachment
//! painted dark closes a square with the area (`cr_snapping_turtle`'s
//! mouth). Each makes a 2×2 block of outline colours that the line-free
//! fill does not have all dark (the blocks of
//! [`crate::quality::outline_blocks`]). After the attachments each such
//! block, first in row-major order, loses pixels by the cheapest of:
//!
//! * a dark pixel of the fill (no drawn line's) painted in the colour most
//!   of its non-dark, non-line 8-neighbours on its side show (a diagonal
//!   neighbour only across two non-dark pixels);
//! * a free line end (no junction, one line's) cut back to the block's
//!   pixel, at most [`MAX_CUT`] pixels and the line kept two pixels long,
//!   the cut pixels painted the same way (the frame's lines keep them: the
//!   optimizer's result and its checks are untouched, only the image);
//!
//! either followed, when it leaves an L corner, by one more such pixel
//! beside it that takes the corner out. A pixel is never taken when its
//! dark 8-neighbours would fall apart (no outline breaks), nor when it
//! has a small detail's colour. Ranked by the blocks left in the 6×6
//! window, then whether L corners ([`crate::quality::l_corners`]) are
//! added, the pixels painted, the L corner change, fill before cut, row
//! order: the frame alone decides. A block whose four pixels map back to
//! a 2×2 block of the source's outline colours, in place, is the artist's
//! and is left (so the rest pose and whole-pixel moves stay exact), as is
//! a block made only of line pixels (the lines' legality is
//! [`crate::raster::legalize`]'s).
//!
//! Measured (`pixtween quality /work/shared/sprites --selout`, method
//! `optimized`, 2×2 outline blocks in the worst frame Σ over 23 sprites;
//! L corners Σ): grow 1.5× 8 → 0 blocks (L 1539 → 1540, jaggies 360 →
//! 360, flicker 6168 → 6170, shimmer 2.59 → 2.59), squash 1.3×0.7 11 → 2
//! (L 1487 → 1480, jaggies 266 → 268, flicker 2948 → 2954, shimmer 1.93
//! → 1.94), broken outlines 0 → 0; on the variants not tuned on
//! (`/tmp/s5/variants`) grow 7 → 0 (L 1538 → 1540), squash 12 → 2 (L
//! 1475 → 1467), broken 0 → 0. Rigid requests do not
//! run it. Left: a block of three line pixels and a pixel the
//! connectivity repair bridged (`cr_butterfly` squash, [`super::connect`])
//! and one of four line pixels at three junctions (`tx_car_side` squash).

use std::collections::{HashMap, HashSet};

use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::lines::bresenham::bresenham as bresenham_segment;
use crate::raster::bresenham::RasterLine;
use crate::raster::{Rgba, Sprite, is_opaque};

/// Where an open line end touches a non-line dark area in the source: the
/// line (index), which end (`false` = first pixel, `true` = last) and the
/// dark-area pixel it touches. Dark areas are moved by the fill, lines by
/// the rasterizer; [`draw_attachments`] joins them again in every frame so
/// an outline that runs into a dark area does not break away from it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    pub line: usize,
    pub at_end: bool,
    pub area_pixel: Pixel,
}

/// Every attachment of `features`, in line order (first end, then last).
pub fn attachments(features: &FeatureSet) -> Vec<Attachment> {
    let mut out = Vec::new();
    for (m, line) in features.lines.iter().enumerate() {
        if line.closed || line.pixels.is_empty() {
            continue;
        }
        let ends = [
            (false, line.pixels[0], line.start_junction),
            (true, line.pixels[line.pixels.len() - 1], line.end_junction),
        ];
        for (at_end, p, junction) in ends {
            if junction.is_some() || (at_end && line.pixels.len() == 1) {
                continue;
            }
            if let Some(q) = p
                .neighbours8()
                .into_iter()
                .find(|q| features.is_dark_area(*q))
            {
                out.push(Attachment {
                    line: m,
                    at_end,
                    area_pixel: q,
                });
            }
        }
    }
    out
}

/// Draws, for each attachment, a Bresenham segment from the line's end pixel
/// in this frame to `targets[i]` (the attachment's dark-area pixel moved into
/// this frame, canvas coordinates), in that pixel's source colour. When the
/// two already touch this only repaints the area pixel itself.
///
/// With `shortest` (under `"deformation": "stretch"`, issue 17) the join
/// is only as long as it must be: nothing is drawn when the line's end
/// already touches a pixel of the area's colour that is no line's, and the
/// segment stops at the first pixel that touches one. A grown or squashed
/// area is larger or smaller than the source's, and its moved pixel lies
/// inside it rather than at its edge: the whole segment ran along the
/// area's edge beside it, a two-pixel-thick band. Measured (the scale
/// sections of `pixtween quality /work/shared/sprites`, method
/// `optimized`, 2×2 outline blocks in the worst frame, Σ over the 23
/// sprites): grow 20 → 11, squash 26 → 13, broken outlines 0 → 0.
pub fn draw_attachments(
    frame: &mut Sprite,
    source: &Sprite,
    lines: &[RasterLine],
    attachments: &[Attachment],
    targets: &[Pixel],
    shortest: bool,
) {
    let line_pixels: std::collections::HashSet<Pixel> = lines
        .iter()
        .flat_map(|l| l.pixels.iter().copied())
        .collect();
    let on_line = |q: Pixel| line_pixels.contains(&q);
    for (a, target) in attachments.iter().zip(targets) {
        let Some(line) = lines.get(a.line) else {
            continue;
        };
        let end = if a.at_end {
            line.pixels.last()
        } else {
            line.pixels.first()
        };
        let Some(&end) = end else { continue };
        let colour = source.get(a.area_pixel);
        // A pixel of the area: its colour, and no line's pixel.
        let area_at =
            |frame: &Sprite, q: Pixel| frame.contains(q) && frame.get(q) == colour && !on_line(q);
        let touches =
            |frame: &Sprite, p: Pixel| p.neighbours8().into_iter().any(|q| area_at(frame, q));
        if shortest && touches(frame, end) {
            continue;
        }
        for p in bresenham_segment(end, *target).into_iter().skip(1) {
            if shortest && area_at(frame, p) {
                break;
            }
            frame.set(p, colour);
            if shortest && touches(frame, p) {
                break;
            }
        }
    }
}

/// What [`thin_beside_areas`] may change of one block pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Thin {
    /// A dark pixel of the fill (no drawn line's) takes a colour of its
    /// non-dark neighbours.
    Fill,
    /// A line's free end pixel is taken off the line (the pixel before it
    /// is its new end) and takes a colour of its non-dark neighbours.
    Cut { line: usize, at_end: bool },
}

/// What undoes a chain of [`Thinning::apply_chain`]: each pixel, how it
/// was taken and what it showed.
type Undo = Vec<(Pixel, Thin, Rgba)>;

/// One frame's thinning ([`thin_beside_areas`]): what is dark, what is
/// line, and what has been cut off the lines so far.
struct Thinning<'a> {
    lines: &'a [RasterLine],
    features: &'a FeatureSet,
    /// The source's outline colours, as `key` gives them (no threshold).
    outline: Vec<Rgba>,
    /// The colours of at most [`super::details::MAX_PIXELS`] source pixels.
    small: Vec<Rgba>,
    key: &'a dyn Fn(Rgba) -> Rgba,
    /// How many lines hold each drawn pixel.
    holders: HashMap<Pixel, usize>,
    /// Pixels cut off each line's first and last end so far.
    cut: Vec<(usize, usize)>,
    off: HashSet<Pixel>,
}

impl Thinning<'_> {
    fn dark_colour(&self, c: Rgba) -> bool {
        let c = (self.key)(c);
        is_opaque(c)
            && match self.features.threshold {
                Some(t) => c[0] <= t && c[1] <= t && c[2] <= t,
                None => self.outline.binary_search(&c).is_ok(),
            }
    }

    fn dark_at(&self, img: &Sprite, q: Pixel) -> bool {
        img.contains(q) && self.dark_colour(img.get(q))
    }

    fn on_line(&self, q: Pixel) -> bool {
        self.holders.contains_key(&q) && !self.off.contains(&q)
    }

    /// How the dark pixel `r` of `img` may be taken out, and the colour it
    /// takes: `None` when it may not (a junction, a line's inner pixel, a
    /// small detail's colour, a pixel whose dark neighbours it joins, no
    /// non-dark colour beside it on its side).
    fn candidate(&self, img: &Sprite, r: Pixel) -> Option<(Thin, Rgba)> {
        let shown = (self.key)(img.get(r));
        if !self.dark_at(img, r)
            || (self.small.binary_search(&shown).is_ok()
                && self.outline.binary_search(&shown).is_err())
        {
            return None;
        }
        let kind = if self.on_line(r) {
            if self.holders.get(&r) != Some(&1) {
                return None;
            }
            (self.lines.iter().enumerate()).find_map(|(m, l)| {
                let f = self.features.lines.get(m)?;
                let (a, z) = *self.cut.get(m)?;
                let n = l.pixels.len().checked_sub(a + z)?;
                if f.closed || n <= 2 {
                    None
                } else if f.start_junction.is_none() && l.pixels[a] == r {
                    Some(Thin::Cut {
                        line: m,
                        at_end: false,
                    })
                } else if f.end_junction.is_none() && l.pixels[l.pixels.len() - 1 - z] == r {
                    Some(Thin::Cut {
                        line: m,
                        at_end: true,
                    })
                } else {
                    None
                }
            })?
        } else {
            Thin::Fill
        };
        if !simple_dark(r, &|q| self.dark_at(img, q)) {
            return None;
        }
        // A colour of this side: a neighbour's across no dark pixel (a
        // diagonal step passes between two pixels, neither dark).
        let colour = super::majority_neighbour(img, r, &|c| c, |q, c| {
            let (dx, dy) = (q.x - r.x, q.y - r.y);
            !self.dark_colour(c)
                && !self.on_line(q)
                && (dx == 0
                    || dy == 0
                    || !(self.dark_at(img, r.offset(dx, 0)) || self.dark_at(img, r.offset(0, dy))))
        })?;
        Some((kind, colour))
    }

    /// The ways to take the block pixel `r` out: the pixel alone (fill),
    /// or a line's end cut back to it (at most [`MAX_CUT`] pixels, the
    /// line kept at least two pixels long), in painting order.
    fn chains(&self, r: Pixel) -> Vec<Vec<Pixel>> {
        if !self.on_line(r) {
            return vec![vec![r]];
        }
        if self.holders.get(&r) != Some(&1) {
            return Vec::new();
        }
        let mut out = Vec::new();
        for (m, l) in self.lines.iter().enumerate() {
            let (Some(f), Some(&(a, z))) = (self.features.lines.get(m), self.cut.get(m)) else {
                continue;
            };
            let Some(k) = l.pixels.iter().position(|q| *q == r) else {
                continue;
            };
            let n = l.pixels.len();
            if f.closed || k < a || k + z >= n {
                continue;
            }
            if f.start_junction.is_none() && k - a < MAX_CUT && n - z - (k + 1) >= 2 {
                out.push(l.pixels[a..=k].to_vec());
            }
            if f.end_junction.is_none() && n - z - k <= MAX_CUT && k >= a + 2 {
                out.push(l.pixels[k..n - z].iter().rev().copied().collect());
            }
        }
        out
    }

    /// Paints the pixels of `chain` in order, each as [`Thinning::candidate`]
    /// allows (a cut pixel taken off its line); `None`, with nothing
    /// changed, when one may not be. Returns the change of the L corners
    /// and what undoes it.
    fn apply_chain(&mut self, img: &mut Sprite, chain: &[Pixel]) -> Option<(i64, Undo)> {
        let mut undo = Vec::new();
        let mut delta = 0;
        for &r in chain {
            let Some((kind, colour)) = self.candidate(img, r) else {
                self.undo_chain(img, undo);
                return None;
            };
            let before = corners_around(r, &|q| self.dark_at(img, q));
            undo.push((r, kind, img.get(r)));
            img.set(r, colour);
            if let Thin::Cut { line, at_end } = kind {
                if let Some(c) = self.cut.get_mut(line) {
                    if at_end {
                        c.1 += 1;
                    } else {
                        c.0 += 1;
                    }
                }
                self.off.insert(r);
            }
            delta += corners_around(r, &|q| self.dark_at(img, q)) as i64 - before as i64;
        }
        Some((delta, undo))
    }

    /// Undoes [`Thinning::apply_chain`].
    fn undo_chain(&mut self, img: &mut Sprite, undo: Undo) {
        for (r, kind, was) in undo.into_iter().rev() {
            img.set(r, was);
            if let Thin::Cut { line, at_end } = kind {
                if let Some(c) = self.cut.get_mut(line) {
                    if at_end {
                        c.1 -= 1;
                    } else {
                        c.0 -= 1;
                    }
                }
                self.off.remove(&r);
            }
        }
    }
}

/// The most pixels [`thin_beside_areas`] cuts off a line's end for one
/// block.
pub const MAX_CUT: usize = 3;

/// Under `"deformation": "stretch"` (issue 17): the 2×2 blocks of outline
/// colours that a line makes beside a grown or squashed dark area, taken
/// out (module doc).
///
/// `sample` is the frame's line-free fill ([`super::fill_without_lines`]),
/// `map` its inverse map, `lines` the lines drawn into `img`, `key` the
/// colour a pixel value stands for. Returns the pixels changed.
pub fn thin_beside_areas(
    img: &mut Sprite,
    sample: &Sprite,
    (source, features): (&Sprite, &FeatureSet),
    lines: &[RasterLine],
    map: &[Option<Point>],
    key: &dyn Fn(Rgba) -> Rgba,
) -> usize {
    let mut outline: Vec<Rgba> = (source.positions())
        .filter(|p| features.is_feature(*p))
        .map(|p| key(source.get(p)))
        .collect();
    outline.sort_unstable();
    outline.dedup();
    let mut counts: HashMap<Rgba, usize> = HashMap::new();
    for c in source.pixels() {
        *counts.entry(key(*c)).or_default() += 1;
    }
    let mut small: Vec<Rgba> = (counts.into_iter())
        .filter(|&(c, n)| is_opaque(c) && n <= super::details::MAX_PIXELS)
        .map(|(c, _)| c)
        .collect();
    small.sort_unstable();
    let mut holders: HashMap<Pixel, usize> = HashMap::new();
    for l in lines {
        for p in &l.pixels {
            *holders.entry(*p).or_default() += 1;
        }
    }
    let mut t = Thinning {
        lines,
        features,
        outline,
        small,
        key,
        holders,
        cut: vec![(0, 0); lines.len()],
        off: HashSet::new(),
    };
    // A block that is the artist's: its four pixels come from a 2×2 block
    // of outline colours of the source, in place (the rest pose, a
    // whole-pixel move).
    let from_source_block = |t: &Thinning<'_>, quad: &[Pixel; 4]| {
        let src: Vec<Option<Pixel>> = (quad.iter())
            .map(|q| {
                (sample.index(*q))
                    .and_then(|i| map.get(i).copied().flatten())
                    .map(Point::to_pixel)
            })
            .collect();
        let Some(s) = src[0] else { return false };
        let want = [s, s.offset(1, 0), s.offset(0, 1), s.offset(1, 1)];
        src.iter().zip(&want).all(|(a, b)| *a == Some(*b))
            && want.iter().all(|q| t.dark_at(source, *q))
    };
    let block_at = |t: &Thinning<'_>, img: &Sprite, p: Pixel| {
        let quad = [p, p.offset(1, 0), p.offset(0, 1), p.offset(1, 1)];
        quad.iter().all(|q| t.dark_at(img, *q))
            && !quad.iter().all(|q| t.dark_at(sample, *q))
            && !from_source_block(t, &quad)
    };
    let mut changed = 0;
    let mut stuck: HashSet<Pixel> = HashSet::new();
    // Each step paints at least one dark pixel of a block non-dark and
    // none dark, so this ends.
    loop {
        let found = (img.positions()).find(|p| !stuck.contains(p) && block_at(&t, img, *p));
        let Some(b) = found else { break };
        let quad = [b, b.offset(1, 0), b.offset(0, 1), b.offset(1, 1)];
        // Blocks in the 6×6 window around this one: what a step leaves.
        let blocks_near = |t: &Thinning<'_>, img: &Sprite| {
            (-2..=2)
                .flat_map(|dy| (-2..=2).map(move |dx| b.offset(dx, dy)))
                .filter(|p| block_at(t, img, *p))
                .count()
        };
        // Ranked by: blocks left near, adds L corners, pixels painted, L
        // corner change, kind, pixel (row-major).
        type Rank = (usize, bool, usize, i64, Thin, Pixel);
        let mut best: Option<(Rank, Vec<Pixel>)> = None;
        for &r in &quad {
            for chain in t.chains(r) {
                let Some((delta, undo)) = t.apply_chain(img, &chain) else {
                    continue;
                };
                let kind = undo.first().map_or(Thin::Fill, |u| u.1);
                let mut consider = |rank: Rank, pixels: Vec<Pixel>| {
                    if best.as_ref().is_none_or(|(b, _)| rank < *b) {
                        best = Some((rank, pixels));
                    }
                };
                let left = blocks_near(&t, img);
                consider(
                    (left, delta > 0, chain.len(), delta, kind, r),
                    chain.clone(),
                );
                // An L corner the step leaves may go with one more pixel
                // beside it.
                if delta > 0 {
                    for r2 in r.neighbours8() {
                        let Some((delta2, undo2)) = t.apply_chain(img, &[r2]) else {
                            continue;
                        };
                        let left2 = blocks_near(&t, img);
                        t.undo_chain(img, undo2);
                        let total = delta + delta2;
                        if total < delta {
                            let mut pixels = chain.clone();
                            pixels.push(r2);
                            consider((left2, total > 0, pixels.len(), total, kind, r), pixels);
                        }
                    }
                }
                t.undo_chain(img, undo);
            }
        }
        match best.and_then(|(_, pixels)| t.apply_chain(img, &pixels).map(|u| u.1.len())) {
            Some(n) => {
                changed += n;
                stuck.clear();
            }
            None => {
                stuck.insert(b);
            }
        }
    }
    changed
}

/// Whether taking the dark pixel `p` out keeps its dark 8-neighbours one
/// 8-connected piece among themselves (so no outline breaks there).
fn simple_dark(p: Pixel, dark: &dyn Fn(Pixel) -> bool) -> bool {
    let ring: Vec<Pixel> = p.neighbours8().into_iter().filter(|q| dark(*q)).collect();
    if ring.is_empty() {
        return false;
    }
    let mut seen = vec![false; ring.len()];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(i) = stack.pop() {
        for j in 0..ring.len() {
            if !seen[j] && ring[i].is_8_neighbour(ring[j]) {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    seen.iter().all(|s| *s)
}

/// Staircase "L" corner pixels (as [`crate::quality::l_corners`] counts
/// them) among `p` and its 8-neighbours: the only pixels whose count a
/// change of `p` can change.
fn corners_around(p: Pixel, dark: &dyn Fn(Pixel) -> bool) -> usize {
    crate::quality::l_corners_of(std::iter::once(p).chain(p.neighbours8()), dark)
}
