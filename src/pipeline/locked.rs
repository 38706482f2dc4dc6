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
//!   threshold when it had one (`auto` or a number); for a mask request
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

use crate::geom::{Pixel, Point};
use crate::lines::{FeatureLine, FeatureSet, FeatureSource};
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
    if let Some(t) = features.threshold {
        return FeatureSource::Threshold(t);
    }
    let mut colours: Vec<Rgba> = source
        .pixels()
        .iter()
        .zip(&features.feature_mask)
        .filter(|(_, f)| **f)
        .map(|(c, _)| *c)
        .collect();
    colours.sort_unstable();
    colours.dedup();
    let mask = image
        .pixels()
        .iter()
        .map(|c| {
            if is_opaque(*c) && colours.binary_search(c).is_ok() {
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
    let mut best = f64::INFINITY;
    for (a, b) in segments(r, closed) {
        let ab = b - a;
        let len2 = ab.length_squared();
        let t = if len2 > 0.0 {
            ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min(p.distance(a.lerp(b, t)));
    }
    best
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

/// `line`'s pixels oriented like the reference (module doc).
fn oriented(line: &FeatureLine, reference: &[Point], ref_closed: bool) -> Vec<Pixel> {
    let n = line.pixels.len();
    let (Some(start), Some(_)) = (reference.first(), reference.last()) else {
        return line.pixels.clone();
    };
    let mut candidates: Vec<Vec<Pixel>> = if line.closed {
        let s = (0..n)
            .min_by(|&a, &b| {
                let da = line.pixels[a].center().distance(*start);
                let db = line.pixels[b].center().distance(*start);
                da.total_cmp(&db)
            })
            .unwrap_or(0);
        let forward: Vec<Pixel> = (0..n).map(|i| line.pixels[(s + i) % n]).collect();
        let backward: Vec<Pixel> = (0..n).map(|i| line.pixels[(s + n - i) % n]).collect();
        vec![forward, backward]
    } else {
        let mut rev = line.pixels.clone();
        rev.reverse();
        vec![line.pixels.clone(), rev]
    };
    // Compare both orientations at a few fractions of their length.
    let cost = |path: &[Pixel]| -> f64 {
        let m = path.len().max(1);
        (0..=8)
            .map(|k| {
                let f = f64::from(k) / 8.0;
                let i = ((f * (m - 1) as f64).round() as usize).min(m - 1);
                point_at(reference, ref_closed, f)
                    .map_or(0.0, |q| path.get(i).map_or(0.0, |p| p.center().distance(q)))
            })
            .sum()
    };
    let mut best = 0;
    for (i, c) in candidates.iter().enumerate() {
        if cost(c) < cost(&candidates[best]) {
            best = i;
        }
    }
    candidates.swap_remove(best)
}

/// Matches each source line (`references[m]`, its reference in this frame;
/// `closed[m]` whether the source line is closed) to one line of
/// `extracted`, in line order, one to one, nearest first and within
/// [`MATCH_DISTANCE`]. Returns the matched pixel path of every source line
/// (`None`: unmatched).
pub fn match_lines(
    extracted: &FeatureSet,
    references: &[Vec<Point>],
    closed: &[bool],
) -> Vec<Option<Vec<Pixel>>> {
    let mut used = vec![false; extracted.lines.len()];
    references
        .iter()
        .enumerate()
        .map(|(m, reference)| {
            let ref_closed = closed.get(m).copied().unwrap_or(false);
            let along = samples(reference, ref_closed);
            let mut best: Option<(f64, usize)> = None;
            for (k, line) in extracted.lines.iter().enumerate() {
                if used[k] {
                    continue;
                }
                let s = score(&line.pixels, reference, ref_closed, &along);
                if s <= MATCH_DISTANCE && best.is_none_or(|(b, _)| s < b) {
                    best = Some((s, k));
                }
            }
            best.map(|(_, k)| {
                used[k] = true;
                oriented(&extracted.lines[k], reference, ref_closed)
            })
        })
        .collect()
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
