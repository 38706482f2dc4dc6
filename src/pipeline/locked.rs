//! Locked frames: frames the artist fixed by hand (issue 7, the refine
//! loop).
//!
//! A locked frame is written out exactly as given, whatever its colours.
//! For method `optimized` it also steers its neighbours: the paper's
//! temporal-coherence term `E_tc` (§4.1, eq. 5) of the frames next to it is
//! measured against the locked frame's feature lines instead of an
//! optimized frame's (see [`crate::optimize`], "Locked frames"). For that
//! the lines are **re-extracted from the locked pixels** ([`crate::lines`],
//! paper §3 "Preprocessing") and **matched to the source's lines**:
//!
//! * feature pixels are chosen as in the source
//!   ([`locked_feature_source`]): with the source's resolved darkness
//!   threshold when it had one (`auto` or a number), together with the
//!   colours of the lines above it that the structure pass found (issue
//!   16: a navy fold inside black-outlined art); for a mask request
//!   (no threshold), the opaque pixels whose colour is one of the colours
//!   of the source's feature pixels; for the `lines` layer of a layered
//!   request, every opaque pixel of the locked layer frame (as for that
//!   layer);
//! * source line `m` (in line order) takes the extracted line nearest to
//!   its reference in that frame (its deformed polyline, canvas
//!   coordinates) that no earlier line took ([`match_lines`]). Nearness is
//!   the larger of the two mean distances: from the extracted line's pixel
//!   centres to the reference, and from points along the reference (every
//!   half pixel) to the nearest extracted pixel centre. A line farther
//!   than [`MATCH_DISTANCE`] pixels is **unmatched**: the edit erased or
//!   reshaped it too much, it gets an empty path (no temporal pull, since
//!   `E_tc` against an empty line is constant) and `result.json` lists it;
//! * a matched path is oriented like the source line (its first pixel
//!   near the reference's start; a closed path starts at the pixel nearest
//!   the reference's start and runs the way the reference runs), because
//!   `E_tc` compares spans in path order.

use crate::geom::{Pixel, Point, distance_to_segment};
use crate::lines::extract::darkness;
use crate::lines::{FeatureSet, FeatureSource};
use crate::raster::Sprite;
use crate::raster::bresenham::RasterLine;
use crate::raster::image::{Rgba, TRANSPARENT, is_opaque};

/// Largest mean distance, in pixels, between a source line's reference and
/// the locked frame's line matched to it.
pub const MATCH_DISTANCE: f64 = 2.0;

/// A frame fixed by hand: its output frame number and its pixels (the
/// canvas size).
#[derive(Clone, Debug, PartialEq)]
pub struct LockedFrame {
    pub frame: u32,
    pub image: Sprite,
}

/// What became of one locked frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LockReport {
    pub frame: u32,
    /// The locked layer (layered tweens).
    pub layer: Option<String>,
    /// Source line indices that could not be matched in the frame
    /// (ascending; all of them when the frame does not drive coherence).
    pub unmatched_lines: Vec<usize>,
}

/// The feature-pixel rule for a locked frame of a sprite whose features
/// are `features` (extracted from `source`); see the module doc.
pub fn locked_feature_source(
    source: &Sprite,
    features: &FeatureSet,
    image: &Sprite,
) -> FeatureSource {
    let mut colours: Vec<Rgba> = source
        .pixels()
        .iter()
        .zip(&features.feature_mask)
        .filter(|(_, f)| **f)
        .map(|(c, _)| *c)
        .collect();
    colours.sort_unstable();
    colours.dedup();
    let threshold = features.threshold;
    if let Some(t) = threshold {
        // Lines of other colours that the structure pass added to
        // near-black outline art (issue 16) are above the threshold: keep
        // only those colours beside it, or the plain threshold when there
        // are none.
        colours.retain(|c| darkness(*c) > t);
        if colours.is_empty() {
            return FeatureSource::Threshold(t);
        }
    }
    let mask = image
        .pixels()
        .iter()
        .map(|c| {
            let dark = threshold.is_some_and(|t| darkness(*c) <= t);
            if is_opaque(*c) && (dark || colours.binary_search(c).is_ok()) {
                [0, 0, 0, 255]
            } else {
                TRANSPARENT
            }
        })
        .collect();
    FeatureSource::Mask(
        Sprite::from_pixels(image.width(), image.height(), mask)
            .unwrap_or_else(|| Sprite::new(image.width(), image.height())),
    )
}

/// Distance from `p` to the polyline `r` (a closed one includes the
/// closing segment); `f64::INFINITY` for an empty polyline.
fn distance_to_polyline(p: Point, r: &[Point], closed: bool) -> f64 {
    segments(r, closed)
        .into_iter()
        .map(|(a, b)| distance_to_segment(p, a, b))
        .fold(f64::INFINITY, f64::min)
}

/// The segments of a polyline (a single point is one degenerate segment).
fn segments(r: &[Point], closed: bool) -> Vec<(Point, Point)> {
    let mut out: Vec<(Point, Point)> = r.windows(2).map(|w| (w[0], w[1])).collect();
    if closed
        && r.len() > 2
        && let (Some(first), Some(last)) = (r.first(), r.last())
    {
        out.push((*last, *first));
    }
    if out.is_empty()
        && let Some(p) = r.first()
    {
        out.push((*p, *p));
    }
    out
}

/// Points along the polyline, at most half a pixel apart (vertices
/// included).
fn samples(r: &[Point], closed: bool) -> Vec<Point> {
    let mut out = Vec::new();
    for (a, b) in segments(r, closed) {
        let steps = ((a.distance(b) / 0.5).ceil() as usize).max(1);
        for i in 0..steps {
            out.push(a.lerp(b, i as f64 / steps as f64));
        }
    }
    if !closed && let Some(last) = r.last() {
        out.push(*last);
    }
    out
}

/// The match score of extracted pixels against a reference (module doc).
fn score(pixels: &[Pixel], reference: &[Point], closed: bool, along: &[Point]) -> f64 {
    if pixels.is_empty() || reference.is_empty() || along.is_empty() {
        return f64::INFINITY;
    }
    let to_ref = pixels
        .iter()
        .map(|p| distance_to_polyline(p.center(), reference, closed))
        .sum::<f64>()
        / pixels.len() as f64;
    let to_line = along
        .iter()
        .map(|s| {
            pixels
                .iter()
                .map(|p| p.center().distance(*s))
                .fold(f64::INFINITY, f64::min)
        })
        .sum::<f64>()
        / along.len() as f64;
    to_ref.max(to_line)
}

/// The point at fraction `f` (0..=1) of the polyline's length.
fn point_at(r: &[Point], closed: bool, f: f64) -> Option<Point> {
    let segs = segments(r, closed);
    let total: f64 = segs.iter().map(|(a, b)| a.distance(*b)).sum();
    let mut left = f.clamp(0.0, 1.0) * total;
    for (a, b) in &segs {
        let d = a.distance(*b);
        if left <= d {
            return Some(if d > 0.0 { a.lerp(*b, left / d) } else { *a });
        }
        left -= d;
    }
    segs.last().map(|(_, b)| *b)
}

/// The part of the polyline between fractions `f0 < f1` of its length.
fn sub_polyline(r: &[Point], closed: bool, f0: f64, f1: f64) -> Vec<Point> {
    let segs = segments(r, closed);
    let total: f64 = segs.iter().map(|(a, b)| a.distance(*b)).sum();
    let (lo, hi) = (f0 * total, f1 * total);
    let mut out: Vec<Point> = point_at(r, closed, f0).into_iter().collect();
    let mut at = 0.0;
    for (a, b) in &segs {
        at += a.distance(*b);
        if at > lo && at < hi {
            out.push(*b);
        }
    }
    out.extend(point_at(r, closed, f1));
    out
}

/// Extra cost of stepping onto a pixel an earlier line already took (its
/// interior), so two source lines do not trace the same pixels.
const TAKEN_COST: f64 = 4.0;
/// Weight of a pixel's distance to the reference in the path cost.
const DISTANCE_COST: f64 = 2.0;

/// The feature pixels of a locked frame as a grid.
struct Grid<'a> {
    mask: &'a [bool],
    width: i32,
    height: i32,
}

impl Grid<'_> {
    fn index(&self, p: Pixel) -> Option<usize> {
        (p.x >= 0 && p.y >= 0 && p.x < self.width && p.y < self.height)
            .then(|| (p.y * self.width + p.x) as usize)
    }

    /// The feature pixel nearest to `q`, within [`MATCH_DISTANCE`].
    fn nearest(&self, q: Point) -> Option<Pixel> {
        let c = q.to_pixel();
        let reach = MATCH_DISTANCE.ceil() as i32 + 1;
        let mut best: Option<(f64, Pixel)> = None;
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let p = c.offset(dx, dy);
                if self.index(p).is_some_and(|i| self.mask[i]) {
                    let d = p.center().distance(q);
                    if d <= MATCH_DISTANCE && best.is_none_or(|(b, _)| d < b) {
                        best = Some((d, p));
                    }
                }
            }
        }
        best.map(|(_, p)| p)
    }

    /// The cheapest 8-connected path of feature pixels from `from` to `to`
    /// (Dijkstra; a step costs its length, plus [`DISTANCE_COST`] times the
    /// pixel's distance to `guide`, plus [`TAKEN_COST`] on a taken pixel).
    fn path(&self, from: Pixel, to: Pixel, guide: &[Point], taken: &[bool]) -> Option<Vec<Pixel>> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let n = self.mask.len();
        let start = self.index(from)?;
        let goal = self.index(to)?;
        let mut dist = vec![f64::INFINITY; n];
        let mut prev: Vec<Option<usize>> = vec![None; n];
        let mut penalty: Vec<Option<f64>> = vec![None; n];
        dist[start] = 0.0;
        // Costs are non-negative floats, ordered by their bits; ties go to
        // the smaller index, so the path is deterministic.
        let mut heap = BinaryHeap::new();
        heap.push(Reverse((0u64, start)));
        while let Some(Reverse((bits, i))) = heap.pop() {
            let d = f64::from_bits(bits);
            if d > dist[i] {
                continue;
            }
            if i == goal {
                break;
            }
            let p = Pixel::new(i as i32 % self.width, i as i32 / self.width);
            for q in p.neighbours8() {
                let Some(j) = self.index(q).filter(|&j| self.mask[j]) else {
                    continue;
                };
                let pen = *penalty[j].get_or_insert_with(|| {
                    DISTANCE_COST * distance_to_polyline(q.center(), guide, false)
                        + if taken[j] { TAKEN_COST } else { 0.0 }
                });
                let step = if q.x != p.x && q.y != p.y {
                    std::f64::consts::SQRT_2
                } else {
                    1.0
                };
                let nd = d + step + pen;
                if nd < dist[j] {
                    dist[j] = nd;
                    prev[j] = Some(i);
                    heap.push(Reverse((nd.to_bits(), j)));
                }
            }
        }
        if start != goal {
            prev[goal]?;
        }
        let mut out = Vec::new();
        let mut i = goal;
        loop {
            out.push(Pixel::new(i as i32 % self.width, i as i32 / self.width));
            if i == start || out.len() > n {
                break;
            }
            i = prev[i]?;
        }
        out.reverse();
        Some(out)
    }
}

/// Traces each source line (`references[m]`, its reference in this frame;
/// `closed[m]` whether it is closed) through the locked frame's feature
/// pixels `mask` (`width × height`, row-major), in line order (module doc).
/// Returns each line's pixel path, oriented like the source line, or
/// `None` when it cannot be found within [`MATCH_DISTANCE`].
pub fn match_lines(
    mask: &[bool],
    width: u32,
    height: u32,
    references: &[Vec<Point>],
    closed: &[bool],
) -> Vec<Option<Vec<Pixel>>> {
    let grid = Grid {
        mask,
        width: width as i32,
        height: height as i32,
    };
    let mut taken = vec![false; mask.len()];
    references
        .iter()
        .enumerate()
        .map(|(m, reference)| {
            let ref_closed = closed.get(m).copied().unwrap_or(false);
            let path = trace(&grid, reference, ref_closed, &taken)?;
            let along = samples(reference, ref_closed);
            if score(&path, reference, ref_closed, &along) > MATCH_DISTANCE {
                return None;
            }
            let ends = if ref_closed { 0 } else { 1 };
            for p in path
                .iter()
                .skip(ends)
                .take(path.len().saturating_sub(2 * ends))
            {
                if let Some(i) = grid.index(*p) {
                    taken[i] = true;
                }
            }
            Some(path)
        })
        .collect()
}

/// Arc length, in pixels, between the waypoints of [`trace`].
const WAYPOINT_STEP: f64 = 3.0;

/// One line's path: the feature pixels nearest to waypoints every
/// [`WAYPOINT_STEP`] pixels along the reference (start and end included;
/// all must exist), joined in order by cheapest paths each guided by its
/// piece of the reference, spurs cut out. A closed line comes back to its
/// first pixel, which is not repeated.
fn trace(grid: &Grid<'_>, reference: &[Point], closed: bool, taken: &[bool]) -> Option<Vec<Pixel>> {
    let length: f64 = segments(reference, closed)
        .iter()
        .map(|(a, b)| a.distance(*b))
        .sum();
    let pieces = ((length / WAYPOINT_STEP).ceil() as usize).max(2);
    let fraction = |i: usize| i as f64 / pieces as f64;
    let waypoints = (0..=pieces)
        .map(|i| grid.nearest(point_at(reference, closed, fraction(i))?))
        .collect::<Option<Vec<Pixel>>>()?;
    let mut path: Vec<Pixel> = vec![waypoints[0]];
    for i in 0..pieces {
        let (a, b) = (waypoints[i], waypoints[i + 1]);
        if a == b {
            continue;
        }
        let guide = sub_polyline(reference, closed, fraction(i), fraction(i + 1));
        let piece = grid.path(a, b, &guide, taken)?;
        path.extend(piece.into_iter().skip(1));
    }
    if closed && path.len() > 1 && path.first() == path.last() {
        path.pop();
    }
    // Waypoints snapped a little back and forth give `a, b, a`: drop
    // the spur. (A real line may pass through its own junction pixel
    // twice, so other repeats stay.)
    let mut simple: Vec<Pixel> = Vec::with_capacity(path.len());
    for p in path {
        if simple.len() >= 2 && simple[simple.len() - 2] == p {
            simple.pop();
        } else if simple.last() != Some(&p) {
            simple.push(p);
        }
    }
    (simple.len() >= 2).then_some(simple)
}

/// The raster lines of a locked frame for the optimizer: each matched path
/// with the frame's own colours, an empty line for each unmatched one.
/// Also returns the unmatched line indices.
pub fn locked_lines(
    image: &Sprite,
    matched: Vec<Option<Vec<Pixel>>>,
) -> (Vec<RasterLine>, Vec<usize>) {
    let mut unmatched = Vec::new();
    let lines = matched
        .into_iter()
        .enumerate()
        .map(|(m, path)| match path {
            Some(pixels) => {
                let colours = pixels.iter().map(|p| image.get(*p)).collect();
                RasterLine { pixels, colours }
            }
            None => {
                unmatched.push(m);
                RasterLine {
                    pixels: Vec::new(),
                    colours: Vec::new(),
                }
            }
        })
        .collect();
    (lines, unmatched)
}
