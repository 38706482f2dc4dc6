//! The initial lines of a frame made to pass the optimizer's structure
//! check before the optimizer sees them (issue 17, second part).
//!
//! The paper's initial sequence (§3, "Keyframe-based animation") draws each
//! deformed polyline by Bresenham on its own, and §4.2 then keeps every line
//! one pixel wide and its topology as in the source. Where junctions lie a
//! pixel or two apart and the lines between them are a few pixels long (a
//! buckle, a hinge, the point where a wing meets the body), a turn, a nod or
//! a squash rounds the short lines onto each other's pixels: a 2×2 block of
//! line pixels, or a line running through the pixel of a junction it does
//! not hold. The optimizer's width repair ([`crate::optimize`],
//! "Legality") only applies operators its legality rules allow, and around
//! such a cluster most pixels are fixed (junctions, line ends, tips), so
//! the fault stayed to the end: `examples/line_invariants` counted turn 8,
//! nod 8 and squash 11 frames of 161 failing
//! [`crate::optimize::check_invariants`] on the 23 shared sprites, every one
//! of them already in the initial raster.
//!
//! [`legalize`] repairs the raster where it has such a *fault* (a 2×2 block
//! of line pixels, all lines together, a line holding a junction pixel
//! that is not its own, or a line visiting a pixel twice), with the
//! smallest local edits, each taken only if it lowers the frame's number
//! of faults:
//!
//! 1. delete a free pixel (not a junction's, not a line end, held by this
//!    line alone) whose two path neighbours touch: the step is cut (of
//!    two such, the one farther from the line's deformed polyline);
//! 2. move such a pixel to another pixel that touches both path
//!    neighbours, is on no line and is no junction's, the one nearest the
//!    line's deformed polyline;
//! 3. move a free line end (no junction there) to another pixel next to
//!    the pixel before it, on no line and no junction's, nearest the
//!    polyline's end;
//! 4. delete a free line end (the line stays at least two pixels long);
//! 5. move a junction pixel of the fault to a neighbour on no line and no
//!    junction's, where every line holding the junction still reaches it
//!    from both its path neighbours (the junction and its lines move one
//!    pixel together; a line that held it without owning it keeps its
//!    pixel, which is then no junction's).
//!
//! An edit must leave every line it changes a line of the source's
//! structure (connected, at its junctions in order), and among the edits
//! of the first fault (row-major blocks first, then the
//! foreign junctions in line order) the one leaving the fewest faults is
//! taken, then the one adding the fewest non-monotonic span triplets to
//! its lines (the jaggies of `E_qj`, eq. 4), then the fewest staircase
//! "L" corners of all lines, then the earliest kind above,
//! then the nearest to the polyline, then line and path order: the result
//! depends on the frame only. A fault no edit lowers is left (and tried
//! again after the next edit). Lines that repeat a pixel (a fold) are cut first
//! by [`super::bresenham::collapse_folds`]. A frame without faults is left
//! byte for byte, so rigid tweens without them are unchanged.
//!
//! It runs after the optimizer and its corner cut ([`crate::pipeline`],
//! stage 4) on every frame of method `optimized` that is not locked, so
//! that only the frames the optimizer left faulty change: run on the
//! initial raster instead, it repaired the same faults (27 → 5 frames)
//! but in many more frames than the optimizer would have, and the
//! optimizer then settled elsewhere (30° turn jaggies 413 → 415–433
//! in the variants tried, and the rigid Bresenham goldens changed).
//!
//! Measured on the 23 shared sprites, method `optimized`, 161 frames per
//! motion (`cargo run --release --example line_invariants --
//! /work/shared/sprites`, and the line under each table of `pixtween
//! quality`): failing frames turn 8 → 0, nod 8 → 2, grow 0 → 0, squash
//! 11 → 2. Left: blocks whose every pixel is a junction's or a frozen
//! line's (`cr_book` nod, `gk_lilwiz` squash), three junctions in one
//! 2×2 block whose free pixel has nowhere to go (`tx_car_side` squash)
//! and a line through a neighbouring junction that no edit frees
//! (`tx_car_side` nod). The rest of the report: turn L corners / jaggies
//! 1933 / 413 → 1932 / 412, nod 1993 / 323 → 1985 / 324, outline flicker
//! and shimmer within 0.01, broken outlines 0 → 0.

use std::collections::{BTreeSet, HashMap};

use super::bresenham::{RasterLine, collapse_folds};
use crate::geom::{Pixel, Point, distance_to_polyline};
use crate::lines::FeatureSet;
use crate::optimize::metrics::jaggy::nonmonotonic_triplets;

/// One place where the frame breaks the structure check.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fault {
    /// The top-left pixel of a 2×2 block of line pixels.
    Block(Pixel),
    /// Line `.0` holds the pixel `.1` of a junction it does not hold in
    /// the source.
    Foreign(usize, Pixel),
    /// Line `.0` visits the pixel `.1`, no junction of its own, twice.
    Repeat(usize, Pixel),
}

/// The junction pixels each line holds in the source's structure.
fn own_junctions(features: &FeatureSet, junctions: &[Pixel]) -> Vec<Vec<Pixel>> {
    features
        .lines
        .iter()
        .map(|l| {
            l.start_junction
                .into_iter()
                .chain(l.through_junctions.iter().map(|t| t.1))
                .chain(l.end_junction)
                .filter_map(|j| junctions.get(j).copied())
                .collect()
        })
        .collect()
}

/// Every fault of `lines`, blocks in row-major order, then foreign
/// junction pixels in line and path order.
fn faults(lines: &[RasterLine], own: &[Vec<Pixel>], junctions: &[Pixel]) -> Vec<Fault> {
    let all: BTreeSet<Pixel> = lines
        .iter()
        .flat_map(|l| l.pixels.iter().copied())
        .collect();
    let mut out: Vec<Fault> = all
        .iter()
        .filter(|q| {
            all.contains(&q.offset(1, 0))
                && all.contains(&q.offset(0, 1))
                && all.contains(&q.offset(1, 1))
        })
        .map(|q| Fault::Block(*q))
        .collect();
    out.sort_by_key(|f| match f {
        Fault::Block(q) => (q.y, q.x),
        _ => (i32::MAX, i32::MAX),
    });
    for (m, l) in lines.iter().enumerate() {
        let mine = own.get(m).map_or(&[][..], Vec::as_slice);
        let mut seen: BTreeSet<Pixel> = BTreeSet::new();
        for p in &l.pixels {
            if junctions.contains(p) && !mine.contains(p) {
                out.push(Fault::Foreign(m, *p));
            }
            if !seen.insert(*p) && !mine.contains(p) {
                out.push(Fault::Repeat(m, *p));
            }
        }
    }
    out
}

/// Whether `pixels` is still a line of `feature`'s structure in a frame
/// with junction pixels `junctions` (as [`crate::optimize::check_invariants`]
/// asks of one line): 8-connected (closed: around), long enough, starting,
/// ending and passing through its junctions in order.
fn line_ok(pixels: &[Pixel], feature: &crate::lines::FeatureLine, junctions: &[Pixel]) -> bool {
    let n = pixels.len();
    let jp = |j: usize| junctions.get(j).copied();
    if n < if feature.closed { 3 } else { 2 }
        || !pixels.windows(2).all(|w| w[0].is_8_neighbour(w[1]))
        || (feature.closed && !pixels[n - 1].is_8_neighbour(pixels[0]))
        || feature
            .start_junction
            .is_some_and(|j| jp(j) != Some(pixels[0]))
        || feature
            .end_junction
            .is_some_and(|j| jp(j) != Some(pixels[n - 1]))
    {
        return false;
    }
    let mut from = usize::from(!feature.closed);
    for t in &feature.through_junctions {
        let Some(q) = jp(t.1) else { return false };
        match pixels[from.min(n)..].iter().position(|r| *r == q) {
            Some(k) => from += k + 1,
            None => return false,
        }
    }
    true
}

/// Staircase "L" corner pixels of all lines together
/// ([`crate::quality::l_corners_of`], as the report counts them on a
/// frame's outline).
fn l_corners(lines: &[RasterLine]) -> usize {
    let all: BTreeSet<Pixel> = lines
        .iter()
        .flat_map(|l| l.pixels.iter().copied())
        .collect();
    crate::quality::l_corners_of(all.iter().copied(), |p| all.contains(&p))
}

/// A candidate edit: new pixels and colours of some lines, maybe a
/// junction's new pixel, and its rank (kind, then distance to the
/// polylines).
struct Edit {
    changes: Vec<(usize, Vec<Pixel>, Vec<crate::raster::Rgba>)>,
    junction: Option<(usize, Pixel)>,
    kind: u8,
    distance: f64,
}

impl Edit {
    fn line(
        line: usize,
        pixels: Vec<Pixel>,
        colours: Vec<crate::raster::Rgba>,
        kind: u8,
        distance: f64,
    ) -> Edit {
        Edit {
            changes: vec![(line, pixels, colours)],
            junction: None,
            kind,
            distance,
        }
    }
}

/// Repairs the faults of one frame's initial lines (module doc). Returns
/// the edits made. `references[m]` is line `m`'s deformed polyline and
/// `junctions` the frame's junction pixels, both in canvas coordinates.
pub fn legalize(
    lines: &mut [RasterLine],
    features: &FeatureSet,
    junctions: &mut [Pixel],
    references: &[Vec<Point>],
) -> usize {
    let own = own_junctions(features, junctions);
    let mut current = faults(lines, &own, junctions);
    if current.is_empty() {
        return 0;
    }
    collapse_folds(lines, features, junctions);
    current = faults(lines, &own, junctions);
    // The artist's own drawing moved by whole pixels is never edited (the
    // optimizer's frozen lines: rest poses and translations stay exact).
    let frozen: Vec<bool> = (lines.iter().zip(&features.lines))
        .map(|(l, f)| {
            let (src, p) = (&f.pixels, &l.pixels);
            !src.is_empty() && src.len() == p.len() && {
                let (dx, dy) = (p[0].x - src[0].x, p[0].y - src[0].y);
                src.iter().zip(p).all(|(s, q)| s.offset(dx, dy) == *q)
            }
        })
        .collect();
    let is_frozen = |m: usize| frozen.get(m).copied().unwrap_or(true);
    let mut own = own;
    let mut edits = 0;
    let mut stuck: Vec<Fault> = Vec::new();
    // Each edit lowers the number of faults and every fault is tried at
    // most once between two edits, so this ends.
    while let Some(&fault) = current.iter().find(|f| !stuck.contains(f)) {
        let mut holders: HashMap<Pixel, usize> = HashMap::new();
        for l in lines.iter() {
            for p in &l.pixels {
                *holders.entry(*p).or_default() += 1;
            }
        }
        let on_line = |q: Pixel| holders.contains_key(&q);
        // (line, path index) of the pixels an edit may take out.
        let mut spots: Vec<(usize, usize)> = Vec::new();
        match fault {
            Fault::Block(c) => {
                for (m, l) in lines.iter().enumerate() {
                    for (k, p) in l.pixels.iter().enumerate() {
                        let inside =
                            (0..=1).contains(&(p.x - c.x)) && (0..=1).contains(&(p.y - c.y));
                        if inside
                            && holders.get(p) == Some(&1)
                            && !junctions.contains(p)
                            && !is_frozen(m)
                        {
                            spots.push((m, k));
                        }
                    }
                }
            }
            Fault::Foreign(m, q) => {
                if let Some(l) = lines.get(m).filter(|_| !is_frozen(m)) {
                    spots.extend(
                        (l.pixels.iter().enumerate())
                            .filter(|(_, p)| **p == q)
                            .map(|(k, _)| (m, k)),
                    );
                }
            }
            // Only the fold cut above repairs a repeat.
            Fault::Repeat(..) => {}
        }
        let mut cands: Vec<Edit> = Vec::new();
        for &(m, k) in &spots {
            let (Some(l), Some(feature)) = (lines.get(m), features.lines.get(m)) else {
                continue;
            };
            let reference = references.get(m).map_or(&[][..], Vec::as_slice);
            let dist = |q: Pixel| {
                if reference.is_empty() {
                    0.0
                } else {
                    distance_to_polyline(q.center(), reference)
                }
            };
            let n = l.pixels.len();
            let closed = feature.closed;
            let min_len = if closed { 3 } else { 2 };
            let free_pixel = |q: Pixel| !on_line(q) && !junctions.contains(&q);
            let is_end = !closed && (k == 0 || k + 1 == n);
            if !is_end && n >= 3 {
                let prev = l.pixels[(k + n - 1) % n];
                let next = l.pixels[(k + 1) % n];
                if prev.is_8_neighbour(next) && n > min_len {
                    let mut pixels = l.pixels.clone();
                    let mut colours = l.colours.clone();
                    pixels.remove(k);
                    colours.remove(k);
                    let distance = -dist(l.pixels[k]);
                    cands.push(Edit::line(m, pixels, colours, 0, distance));
                }
                for r in prev.neighbours8() {
                    if r != l.pixels[k] && r.is_8_neighbour(next) && free_pixel(r) {
                        let mut pixels = l.pixels.clone();
                        pixels[k] = r;
                        cands.push(Edit::line(m, pixels, l.colours.clone(), 1, dist(r)));
                    }
                }
            } else if is_end && n >= 2 {
                let at_start = k == 0;
                let junction_end = if at_start {
                    feature.start_junction
                } else {
                    feature.end_junction
                };
                if junction_end.is_some() {
                    continue;
                }
                let inner = if at_start {
                    l.pixels[1]
                } else {
                    l.pixels[n - 2]
                };
                let tip = if at_start {
                    reference.first()
                } else {
                    reference.last()
                };
                for r in inner.neighbours8() {
                    if r != l.pixels[k] && free_pixel(r) {
                        let mut pixels = l.pixels.clone();
                        pixels[k] = r;
                        let d = tip.map_or(0.0, |t| r.center().distance(*t));
                        cands.push(Edit::line(m, pixels, l.colours.clone(), 2, d));
                    }
                }
                if n > min_len {
                    let mut pixels = l.pixels.clone();
                    let mut colours = l.colours.clone();
                    pixels.remove(k);
                    colours.remove(k);
                    cands.push(Edit::line(m, pixels, colours, 3, 0.0));
                }
            }
        }
        // 5. move a junction of the fault to a free neighbour that every
        // line holding it still reaches on both sides.
        let fault_pixels: Vec<Pixel> = match fault {
            Fault::Block(c) => vec![c, c.offset(1, 0), c.offset(0, 1), c.offset(1, 1)],
            Fault::Foreign(_, q) => vec![q],
            Fault::Repeat(..) => Vec::new(),
        };
        for (j, &jp) in junctions.iter().enumerate() {
            if !fault_pixels.contains(&jp) || junctions.iter().filter(|q| **q == jp).count() > 1 {
                continue;
            }
            for r in jp.neighbours8() {
                if on_line(r) || junctions.contains(&r) {
                    continue;
                }
                let mut changes = Vec::new();
                let mut ok = true;
                let mut distance = 0.0;
                for (m, l) in lines.iter().enumerate() {
                    if !own.get(m).is_some_and(|o| o.contains(&jp)) {
                        continue;
                    }
                    if is_frozen(m) {
                        ok = false;
                        break;
                    }
                    let n = l.pixels.len();
                    let closed = features.lines.get(m).is_some_and(|f| f.closed);
                    let at: Vec<usize> = (0..n).filter(|&k| l.pixels[k] == jp).collect();
                    if at.len() != 1 {
                        ok = false;
                        break;
                    }
                    let k = at[0];
                    let mut around = Vec::new();
                    if k > 0 || closed {
                        around.push(l.pixels[(k + n - 1) % n]);
                    }
                    if k + 1 < n || closed {
                        around.push(l.pixels[(k + 1) % n]);
                    }
                    if around.iter().any(|a| *a == r || !a.is_8_neighbour(r)) {
                        ok = false;
                        break;
                    }
                    let mut pixels = l.pixels.clone();
                    pixels[k] = r;
                    if let Some(reference) = references.get(m).filter(|x| !x.is_empty()) {
                        distance += distance_to_polyline(r.center(), reference);
                    }
                    changes.push((m, pixels, l.colours.clone()));
                }
                if ok && !changes.is_empty() {
                    cands.push(Edit {
                        changes,
                        junction: Some((j, r)),
                        kind: 4,
                        distance,
                    });
                }
            }
        }
        let corners_now = l_corners(lines);
        let mut best: Option<(usize, i64, i64, Edit)> = None;
        for e in cands {
            let mut trial: Vec<RasterLine> = lines.to_vec();
            let mut trial_junctions: Vec<Pixel> = junctions.to_vec();
            let mut jaggies = 0i64;
            for (m, pixels, _) in &e.changes {
                jaggies += nonmonotonic_triplets(pixels) as i64
                    - nonmonotonic_triplets(&trial[*m].pixels) as i64;
                trial[*m].pixels.clone_from(pixels);
            }
            if let Some((j, r)) = e.junction {
                trial_junctions[j] = r;
            }
            if !(e.changes.iter()).all(|(m, pixels, _)| {
                features
                    .lines
                    .get(*m)
                    .is_some_and(|f| line_ok(pixels, f, &trial_junctions))
            }) {
                continue;
            }
            let trial_own = own_junctions(features, &trial_junctions);
            let left = faults(&trial, &trial_own, &trial_junctions).len();
            if left >= current.len() {
                continue;
            }
            let corners = l_corners(&trial) as i64 - corners_now as i64;
            let better = best.as_ref().is_none_or(|(bl, bj, bc, b)| {
                (left, jaggies, corners, e.kind)
                    .cmp(&(*bl, *bj, *bc, b.kind))
                    .then(e.distance.total_cmp(&b.distance))
                    .is_lt()
            });
            if better {
                best = Some((left, jaggies, corners, e));
            }
        }
        match best {
            Some((_, _, _, e)) => {
                for (m, pixels, colours) in e.changes {
                    lines[m].pixels = pixels;
                    lines[m].colours = colours;
                }
                if let Some((j, r)) = e.junction {
                    junctions[j] = r;
                    own = own_junctions(features, junctions);
                }
                edits += 1;
                current = faults(lines, &own, junctions);
                // An edit can make a fault tried before repairable.
                stuck.clear();
            }
            None => stuck.push(fault),
        }
    }
    edits
}
