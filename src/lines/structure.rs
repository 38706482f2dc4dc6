//! Line art found by structure, not by one darkness threshold (issue 16).
//!
//! The paper (§3, "Preprocessing") keeps near-black pixels as feature
//! pixels. Much pixel art is drawn otherwise: with a *selective outline*
//! (each stretch of outline a darker shade of the colour it borders) or with
//! inner lines in a dark colour of their own. What all such lines share is
//! their structure: a run one pixel thin that is **darker than what lies on
//! both sides of it**, whatever its hue, connected to more such pixels. This
//! module finds those pixels; [`super::extract::dark_mask`] adds them to the
//! dark-cluster pixels of [`FeatureSource::Auto`](crate::lines::FeatureSource::Auto)
//! (an explicit threshold or a mask layer is used as given).
//!
//! # The test, pixel by pixel ([`thin_dark`])
//! For an opaque pixel `p` and each of the four axes through it
//! (horizontal, vertical, both diagonals), look at the two neighbours
//! across `p` on that axis. A neighbour is **lighter** when it is
//! transparent (the outside of the silhouette) or when its luma
//! ([`luma`], Rec. 601 weights) exceeds `p`'s by at least [`MIN_STEP`] and
//! `p`'s luma is at most [`MAX_RATIO`] of it. `p` is *thin and dark* when,
//! on some axis, both neighbours are lighter and at least one of them is
//! opaque: `p` is then a one-pixel run across that axis (a line seen
//! across), or the silhouette's boundary pixel darker than the interior
//! next to it (the outline ring, whatever its colours).
//!
//! # The silhouette's ring ([`ring_lines`], coloured line art only)
//! The pixel test misses stretches of a sel-out outline: where the interior
//! next to it is dark too (the step to a dark fill is below [`MIN_STEP`]),
//! where two shades of the ring meet (the L-corner guard below dropped the
//! lighter one as a staircase filler) and along one-pixel strands (an
//! antenna has transparent pixels on both sides, no opaque one). So the
//! boundary ring (opaque pixels with a transparent side neighbour) is taken
//! as a whole: a ring pixel is line art when its luma is below, and at most
//! [`RING_RATIO`] of, at least half of its opaque 8-neighbours off the ring
//! (the interior it borders), or when it has transparent pixels on both
//! sides on some axis (a strand). The first rule applies only where the
//! silhouette has an outline at all: at least half of the ring pixels with
//! an interior neighbour pass it. These pixels are kept whatever the
//! dithering and staircase guards say. Taking every opaque pixel with a
//! transparent *8*-neighbour as the ring instead (so the fillers of a
//! 4-connected staircase join it) made the turn's broken sel-out lines 48 →
//! 322: interior pixels that touch the outside diagonally behind an
//! 8-connected outline were taken, and a line mixing outline and fill
//! colours breaks when it is redrawn. With the side-neighbour ring (kept):
//! 48 → 16 (sel-out ×0.45), 133 → 50 (unseen), together with
//! [`crate::fill::connect`]. Rejected: the small-detail guard below also
//! for coloured line art (off the ring): details lost sel-out 3.57 →
//! 3.41, unseen 3.39 → 3.10, but broken 16 → 25 and 51 → 56.
//!
//! # Guards ([`with_structure`])
//! * **Dithering**: a checkerboard's dark pixels pass the test (their four
//!   side neighbours are lighter) and touch each other diagonally. A
//!   candidate with no candidate side neighbour and at least three candidate
//!   diagonal neighbours is dithering, not line art, and is dropped (a
//!   diagonal line has two).
//! * **Connection**: lines connect. 8-connected groups of candidates
//!   (together with the dark-cluster pixels they touch) smaller than
//!   [`MIN_GROUP`] pixels are dropped: specks of texture, lone dark pixels.
//! * **Small details** (near-black outline art only): a candidate whose
//!   colour is used by at most [`DETAIL_PIXELS`] pixels of the sprite,
//!   all within a box shorter than [`DETAIL_LINE_SPAN`] both ways (an eye,
//!   a highlight, a button), is a detail, not a line, and is left to the
//!   fill: drawn as a line it was redrawn along a polyline and lost
//!   pixels. Small details lost per frame on the 23 shared sprites' 30°
//!   turn (black outlines, `optimized`): 3.83 with the threshold alone,
//!   5.00 with structure and no guard, 4.71 with this guard (4.01 by colour
//!   count alone, but that also drops a 5-pixel mouth drawn in its own
//!   colour; 4.83 by group size).
//! * **One pixel thin**: a candidate is only added where it does not
//!   complete a 2×2 block with the pixels already chosen, so it never turns
//!   a dark-cluster line into a block that the cleaning
//!   ([`super::extract::clean`]) would remove; lines found by the threshold
//!   stay exactly as before.
//!
//! # Figures it was tuned on
//! Luma differences between a sel-out outline and its fill are large: the
//! report's recolouring ([`crate::quality::selout`]) gives luma ratios 0.45
//! and 0.6. Adjacent shades of one ramp in the 23 shared sprites differ by
//! luma ratios of about 0.75 to 0.9 and their one-pixel bands are rarely
//! darker than *both* sides. [`MAX_RATIO`] = 0.8 and [`MIN_STEP`] = 8 sit
//! between: on the 23 shared sprites (black outlines) the structure adds
//! few pixels beyond the dark cluster, and on their sel-out versions it
//! finds the outline ring (numbers in the issue-16 report, `pixtween
//! quality DIR --selout`). [`MIN_GROUP`] = 4 removes dark specks (shading
//! texture) while a short inner line such as a mouth (3 pixels plus the
//! outline it touches) survives.

use crate::raster::{Rgba, Sprite, is_opaque};

/// A lighter neighbour's luma exceeds the pixel's by at least this much.
pub const MIN_STEP: i32 = 8;
/// …and the pixel's luma is at most this fraction of the neighbour's.
pub const MAX_RATIO: f64 = 0.8;
/// A ring pixel is darker than an interior neighbour when its luma is at
/// most this fraction of the neighbour's (module doc, "The silhouette's
/// ring").
pub const RING_RATIO: f64 = 0.85;
/// Smallest 8-connected group of line pixels kept.
pub const MIN_GROUP: usize = 4;
/// A colour used by at most this many pixels of the sprite is a small
/// detail (an eye, a highlight, a button: issue 16), not line art, in
/// near-black outline art ([`Style::DarkOutline`]).
pub const DETAIL_PIXELS: usize = 12;
/// …unless its pixels reach this far (the longer side of their box): a
/// mouth or a fold drawn in a colour of its own is a line, an eye or a
/// highlight is compact.
pub const DETAIL_LINE_SPAN: i32 = 5;

/// Rec. 601 luma of an opaque colour, 0..=255.
pub fn luma(c: Rgba) -> i32 {
    (299 * i32::from(c[0]) + 587 * i32::from(c[1]) + 114 * i32::from(c[2]) + 500) / 1000
}

/// What the structure pass found, for `pixtween inspect`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StructureStats {
    /// Thin dark pixels (the pixel test of the module doc).
    pub candidates: usize,
    /// …of which on the silhouette's boundary (a transparent side neighbour).
    pub ring: usize,
    /// Ring pixels (module doc, "The silhouette's ring") that the pixel
    /// test had not found.
    pub ring_added: usize,
    /// Dropped as dithering.
    pub dither: usize,
    /// Dropped as staircase fillers: an L corner lighter than both arms.
    pub fillers: usize,
    /// Dropped in groups smaller than [`MIN_GROUP`].
    pub specks: usize,
    /// Not added because it touches a dark-cluster pixel
    /// ([`Style::DarkOutline`]).
    pub touching: usize,
    /// Not added because it would complete a 2×2 block.
    pub blocks: usize,
    /// Not added because its colour is a small detail's
    /// ([`Style::DarkOutline`]: used by at most [`DETAIL_PIXELS`] pixels).
    pub details: usize,
    /// Added to the dark-cluster pixels (not already among them).
    pub added: usize,
    /// Pixels of the silhouette's boundary (an opaque pixel with a
    /// transparent side neighbour), and how many of them are dark-cluster
    /// pixels.
    pub boundary: usize,
    pub boundary_dark: usize,
    /// Distinct colours of all feature candidates kept (dark cluster and
    /// structure together).
    pub colours: usize,
}

const AXES: [(i32, i32); 4] = [(1, 0), (0, 1), (1, 1), (1, -1)];

/// The thin dark pixels of `sprite`, row-major (module doc).
pub fn thin_dark(sprite: &Sprite) -> Vec<bool> {
    let lighter = |p: Rgba, q: Rgba| {
        if !is_opaque(q) {
            return true;
        }
        let (lp, lq) = (luma(p), luma(q));
        lq - lp >= MIN_STEP && f64::from(lp) <= MAX_RATIO * f64::from(lq)
    };
    sprite
        .positions()
        .map(|p| {
            let c = sprite.get(p);
            is_opaque(c)
                && AXES.iter().any(|&(dx, dy)| {
                    let (a, b) = (sprite.get(p.offset(dx, dy)), sprite.get(p.offset(-dx, -dy)));
                    (is_opaque(a) || is_opaque(b)) && lighter(c, a) && lighter(c, b)
                })
        })
        .collect()
}

/// The silhouette ring's line pixels (module doc, "The silhouette's
/// ring"), row-major; none in [`Style::DarkOutline`].
pub fn ring_lines(sprite: &Sprite, style: Style) -> Vec<bool> {
    let n = sprite.pixels().len();
    if style == Style::DarkOutline {
        return vec![false; n];
    }
    let clear = |p: crate::geom::Pixel| !sprite.is_opaque_at(p);
    let ring: Vec<bool> = sprite
        .positions()
        .map(|p| {
            sprite.is_opaque_at(p)
                && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|&(dx, dy)| clear(p.offset(dx, dy)))
        })
        .collect();
    let on_ring = |p: crate::geom::Pixel| sprite.index(p).is_some_and(|i| ring[i]);
    let mut strands = vec![false; n];
    let mut darker = vec![false; n];
    let (mut edge, mut edge_darker) = (0usize, 0usize);
    for (i, p) in sprite.positions().enumerate() {
        if !ring[i] {
            continue;
        }
        strands[i] = AXES
            .iter()
            .any(|&(dx, dy)| clear(p.offset(dx, dy)) && clear(p.offset(-dx, -dy)));
        let lp = f64::from(luma(sprite.get(p)));
        let inner: Vec<f64> = p
            .neighbours8()
            .iter()
            .filter(|q| sprite.is_opaque_at(**q) && !on_ring(**q))
            .map(|q| f64::from(luma(sprite.get(*q))))
            .collect();
        let lighter = inner
            .iter()
            .filter(|&&lq| lp < lq && lp <= RING_RATIO * lq)
            .count();
        darker[i] = !inner.is_empty() && 2 * lighter >= inner.len();
        if !inner.is_empty() {
            edge += 1;
            edge_darker += usize::from(darker[i]);
        }
    }
    // An outline ring only where the silhouette has one.
    let outlined = edge > 0 && 2 * edge_darker >= edge;
    strands
        .iter()
        .zip(&darker)
        .map(|(s, d)| *s || (outlined && *d))
        .collect()
}

/// How the structure's pixels join the dark-cluster pixels (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Near-black outline art: the dark cluster's lines are kept exactly,
    /// and structure adds lines of other colours only where they do not
    /// touch them (8-neighbours).
    DarkOutline,
    /// Coloured line art: the structure alone (`dark` is empty).
    Coloured,
}

/// `dark` (the dark-cluster pixels, row-major) with the structure's line
/// pixels added (module doc), and what was found.
pub fn with_structure(
    sprite: &Sprite,
    dark: Vec<bool>,
    style: Style,
) -> (Vec<bool>, StructureStats) {
    let (w, h) = (sprite.width() as i32, sprite.height() as i32);
    let idx = |x: i32, y: i32| (x >= 0 && y >= 0 && x < w && y < h).then(|| (y * w + x) as usize);
    let mut cand = thin_dark(sprite);
    let mut stats = StructureStats {
        candidates: cand.iter().filter(|b| **b).count(),
        ..Default::default()
    };
    let on = |m: &[bool], x: i32, y: i32| idx(x, y).is_some_and(|i| m[i]);
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let p = crate::geom::Pixel::new(x, y);
            if !sprite.is_opaque_at(p) {
                continue;
            }
            if [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|&(dx, dy)| !sprite.is_opaque_at(p.offset(dx, dy)))
            {
                stats.boundary += 1;
                stats.boundary_dark += usize::from(dark[i]);
                stats.ring += usize::from(cand[i]);
            }
        }
    }
    let ring_line = ring_lines(sprite, style);
    stats.ring_added = ring_line
        .iter()
        .zip(&cand)
        .filter(|(r, c)| **r && !**c)
        .count();
    // Dithering.
    stats.dither = drop_candidates(&mut cand, w, h, |x, y, _, before| {
        let count = |dirs: [(i32, i32); 4]| {
            dirs.iter()
                .filter(|&&(dx, dy)| on(before, x + dx, y + dy))
                .count()
        };
        count([(1, 0), (-1, 0), (0, 1), (0, -1)]) == 0
            && count([(1, 1), (-1, 1), (1, -1), (-1, -1)]) >= 3
    });
    // Staircase fillers: an L corner lighter than both its arms.
    stats.fillers = drop_candidates(&mut cand, w, h, |x, y, i, before| {
        let lp = luma(sprite.pixels()[i]);
        let darker_arm = |dx: i32, dy: i32| {
            idx(x + dx, y + dy).is_some_and(|j| before[j] && luma(sprite.pixels()[j]) < lp)
        };
        [(1, 1), (1, -1), (-1, 1), (-1, -1)]
            .iter()
            .any(|&(dx, dy)| darker_arm(dx, 0) && darker_arm(0, dy) && !on(before, x + dx, y + dy))
    });
    // The ring's pixels stay, whatever the guards above said of them.
    for (c, r) in cand.iter_mut().zip(&ring_line) {
        *c |= *r;
    }
    // Connection: groups of candidates ∪ dark pixels.
    let joint: Vec<bool> = cand.iter().zip(&dark).map(|(c, d)| *c || *d).collect();
    let mut group = vec![usize::MAX; joint.len()];
    let mut sizes = Vec::new();
    for start in 0..joint.len() {
        if !joint[start] || group[start] != usize::MAX {
            continue;
        }
        let g = sizes.len();
        let mut n = 0;
        let mut stack = vec![start];
        group[start] = g;
        while let Some(i) = stack.pop() {
            n += 1;
            let (x, y) = ((i as i32) % w, (i as i32) / w);
            for (dx, dy) in crate::geom::NEIGHBOURS8 {
                if let Some(j) = idx(x + dx, y + dy)
                    && joint[j]
                    && group[j] == usize::MAX
                {
                    group[j] = g;
                    stack.push(j);
                }
            }
        }
        sizes.push(n);
    }
    // Per colour: pixels using it and their box, for the small-detail guard.
    let mut boxes: std::collections::HashMap<Rgba, (usize, i32, i32, i32, i32)> =
        std::collections::HashMap::new();
    for p in sprite.positions() {
        let e = boxes
            .entry(sprite.get(p))
            .or_insert((0, p.x, p.y, p.x, p.y));
        *e = (
            e.0 + 1,
            e.1.min(p.x),
            e.2.min(p.y),
            e.3.max(p.x),
            e.4.max(p.y),
        );
    }
    let detail = |c: Rgba| {
        boxes.get(&c).is_some_and(|&(n, l, t, r, b)| {
            n <= DETAIL_PIXELS && (r - l + 1).max(b - t + 1) < DETAIL_LINE_SPAN
        })
    };
    let dark_in = dark.clone();
    let mut out = dark;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if !cand[i] || out[i] {
                continue;
            }
            if style == Style::DarkOutline
                && crate::geom::NEIGHBOURS8
                    .iter()
                    .any(|&(dx, dy)| on(&dark_in, x + dx, y + dy))
            {
                stats.touching += 1;
                continue;
            }
            if sizes[group[i]] < MIN_GROUP {
                stats.specks += 1;
                continue;
            }
            if style == Style::DarkOutline && detail(sprite.pixels()[i]) {
                stats.details += 1;
                continue;
            }
            let blocks = [(-1, -1), (0, -1), (-1, 0), (0, 0)]
                .iter()
                .any(|&(ox, oy)| {
                    let (bx, by) = (x + ox, y + oy);
                    [(0, 0), (1, 0), (0, 1), (1, 1)]
                        .iter()
                        .filter(|&&(dx, dy)| (bx + dx, by + dy) != (x, y))
                        .all(|&(dx, dy)| on(&out, bx + dx, by + dy))
                });
            if blocks {
                stats.blocks += 1;
                continue;
            }
            out[i] = true;
            stats.added += 1;
        }
    }
    let mut colours: Vec<Rgba> = sprite
        .pixels()
        .iter()
        .zip(&out)
        .filter(|(_, m)| **m)
        .map(|(c, _)| *c)
        .collect();
    colours.sort_unstable();
    colours.dedup();
    stats.colours = colours.len();
    (out, stats)
}

/// Drops every candidate (`w`×`h`, row-major) for which `drop(x, y, i,
/// before)` holds, judged against the candidates as they were before this
/// pass (`before`), so the order of the scan does not matter. Returns how
/// many were dropped.
fn drop_candidates(
    cand: &mut [bool],
    w: i32,
    h: i32,
    drop: impl Fn(i32, i32, usize, &[bool]) -> bool,
) -> usize {
    let before = cand.to_vec();
    let mut dropped = 0;
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            if before[i] && drop(x, y, i, &before) {
                cand[i] = false;
                dropped += 1;
            }
        }
    }
    dropped
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask_rows(s: &Sprite, m: &[bool]) -> Vec<String> {
        let w = s.width() as usize;
        m.chunks(w)
            .map(|r| r.iter().map(|b| if *b { '#' } else { '.' }).collect())
            .collect()
    }

    #[test]
    fn a_coloured_ring_and_an_inner_line_are_found() {
        // Green fill, dark-green ring, a dark-red inner line.
        let s = Sprite::from_ascii(
            &["dddddd", "dggggd", "drrrrd", "dggggd", "dggggd", "dddddd"],
            &[
                ('d', [20, 90, 20, 255]),
                ('g', [60, 200, 60, 255]),
                ('r', [90, 10, 10, 255]),
            ],
        );
        let (m, st) = with_structure(&s, vec![false; 36], Style::Coloured);
        assert_eq!(
            mask_rows(&s, &m),
            ["######", "#....#", "######", "#....#", "#....#", "######"]
        );
        assert_eq!(st.colours, 2);
        assert_eq!(st.ring, 20);
    }

    #[test]
    fn dithering_and_ramps_are_not_lines() {
        let s = Sprite::from_ascii(
            &[
                "abababab", "babababa", "abababab", "babababa", "ccccdddd", "eeeeffff",
            ],
            &[
                ('a', [100, 100, 100, 255]),
                ('b', [160, 160, 160, 255]),
                ('c', [200, 200, 200, 255]),
                ('d', [170, 170, 170, 255]),
                ('e', [140, 140, 140, 255]),
                ('f', [110, 110, 110, 255]),
            ],
        );
        // Pad with an opaque frame so the silhouette boundary is not the test.
        let (m, _) = with_structure(&s, vec![false; 48], Style::Coloured);
        let inner: Vec<bool> = (1..3)
            .flat_map(|y| (1..7).map(move |x| (x, y)))
            .map(|(x, y)| m[y * 8 + x])
            .collect();
        assert!(inner.iter().all(|b| !b), "{:?}", mask_rows(&s, &m));
    }
}
