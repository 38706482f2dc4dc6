//! `E_tc`, temporal coherence between the same line in consecutive frames
//! (paper §4.1, eq. 5, Figure 9).
//!
//! Both lines are cut into spans ([`crate::lines::spans`]), and the old
//! spans are turned into the new ones, in path order, by span operators
//! whose costs count how far pixels move (Manhattan distance, in pixels):
//!
//! | operator | effect | cost |
//! |----------|--------|------|
//! | delete | an old span disappears | its length |
//! | add | a new span appears | its length |
//! | substitute | an old span becomes a new span | `‖Δstart‖₁ + ‖Δend‖₁` of its first and last pixels |
//! | merge | two consecutive old spans become one new span | the cheapest cut of the new span into two pieces, each piece substituting one old span |
//! | split | one old span becomes two consecutive new spans | the cheapest cut of the old span into two pieces, each substituted by one new span |
//!
//! Substitution by end-point displacement makes a span shifted by one pixel
//! cost 2 whatever its length (a coherent motion), while deleting it and
//! adding it back costs twice its length. Merge and split express the
//! movement of Figure 9: a staircase step `(0..2, 0), (3..5, 1)` merged into
//! the flat span `(0..5, 0)` costs 2 (the second step's two ends move up one
//! pixel).
//!
//! The paper enumerates all operator sequences exhaustively. Since operators
//! act on consecutive spans in order, the minimum is an edit distance over
//! the two span sequences, computed here by dynamic programming in
//! O(n·m·L) (`L` = span length, for the cheapest cut). Then
//!
//! `E_tc = cost_min(old, new) / (cost(old, ∅) + cost(∅, new))`
//!
//! where the denominator, deleting everything and adding everything, is the
//! total pixel count of both lines. Both lines must run in the same
//! direction (the optimizer keeps a line's terminals). Two empty lines
//! score 0.

use super::span_iter::SpanIter;
use crate::geom::Pixel;

/// A span by its geometry: first and last pixel and pixel count (a straight
/// horizontal, vertical or one-pixel run).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SpanGeom {
    pub start: Pixel,
    pub end: Pixel,
    pub len: usize,
}

impl SpanGeom {
    /// The pixel `t` steps from the start (`0 ≤ t < len`).
    pub fn pixel_at(&self, t: usize) -> Pixel {
        let dx = (self.end.x - self.start.x).signum();
        let dy = (self.end.y - self.start.y).signum();
        let t = t as i32;
        self.start.offset(dx * t, dy * t)
    }

    /// The sub-run of pixels `from..to` (`from < to ≤ len`).
    pub fn piece(&self, from: usize, to: usize) -> SpanGeom {
        SpanGeom {
            start: self.pixel_at(from),
            end: self.pixel_at(to - 1),
            len: to - from,
        }
    }
}

/// The spans of a pixel path as geometry.
pub fn span_geoms(pixels: &[Pixel]) -> Vec<SpanGeom> {
    SpanIter::new(pixels)
        .map(|s| SpanGeom {
            start: pixels[s.start],
            end: pixels[s.end()],
            len: s.len,
        })
        .collect()
}

fn manhattan(a: Pixel, b: Pixel) -> u64 {
    u64::from(a.x.abs_diff(b.x)) + u64::from(a.y.abs_diff(b.y))
}

/// Cost of deleting an old span or adding a new one: its length.
pub fn add_delete_cost(s: &SpanGeom) -> u64 {
    s.len as u64
}

/// Cost of substituting `old` by `new`: displacement of both end pixels.
pub fn substitute_cost(old: &SpanGeom, new: &SpanGeom) -> u64 {
    manhattan(old.start, new.start) + manhattan(old.end, new.end)
}

/// `min over 1 ≤ k < whole.len` of `‖p − whole[k−1]‖₁ + ‖q − whole[k]‖₁`:
/// the cheapest place to cut `whole` between its pixels `k − 1` and `k`,
/// when the end of the first piece goes to `p` and the start of the second
/// to `q`. `None` for a one-pixel span.
fn cheapest_cut(whole: &SpanGeom, p: Pixel, q: Pixel) -> Option<u64> {
    let dx = (whole.end.x - whole.start.x).signum();
    let dy = (whole.end.y - whole.start.y).signum();
    let mut before = whole.start;
    let mut best: Option<u64> = None;
    for _ in 1..whole.len {
        let after = before.offset(dx, dy);
        let c = manhattan(p, before) + manhattan(q, after);
        best = Some(best.map_or(c, |b| b.min(c)));
        before = after;
    }
    best
}

/// Cost of merging the consecutive old spans `a1`, `a2` into `new`: the
/// cheapest cut of `new` into two pieces, `a1` substituting the first and
/// `a2` the second. `None` when `new` is a single pixel.
pub fn merge_cost(a1: &SpanGeom, a2: &SpanGeom, new: &SpanGeom) -> Option<u64> {
    let outer = manhattan(a1.start, new.start) + manhattan(a2.end, new.end);
    cheapest_cut(new, a1.end, a2.start).map(|c| outer + c)
}

/// Cost of splitting the old span `old` into the consecutive new spans
/// `b1`, `b2`: the cheapest cut of `old` into two pieces substituted by `b1`
/// and `b2`. `None` when `old` is a single pixel.
pub fn split_cost(old: &SpanGeom, b1: &SpanGeom, b2: &SpanGeom) -> Option<u64> {
    let outer = manhattan(old.start, b1.start) + manhattan(old.end, b2.end);
    cheapest_cut(old, b1.end, b2.start).map(|c| outer + c)
}

/// The minimal total operator cost turning `old` into `new` (dynamic
/// programming over prefixes: `D[i][j]` = cost of `old[..i]` → `new[..j]`).
pub fn min_cost(old: &[SpanGeom], new: &[SpanGeom]) -> u64 {
    let (n, m) = (old.len(), new.len());
    let w = m + 1;
    let mut d = vec![0u64; (n + 1) * w];
    for i in 0..=n {
        for j in 0..=m {
            if i == 0 && j == 0 {
                continue;
            }
            let mut best = u64::MAX;
            if i > 0 {
                best = best.min(d[(i - 1) * w + j] + add_delete_cost(&old[i - 1]));
            }
            if j > 0 {
                best = best.min(d[i * w + j - 1] + add_delete_cost(&new[j - 1]));
            }
            if i > 0 && j > 0 {
                best = best.min(d[(i - 1) * w + j - 1] + substitute_cost(&old[i - 1], &new[j - 1]));
            }
            if i > 1
                && j > 0
                && let Some(c) = merge_cost(&old[i - 2], &old[i - 1], &new[j - 1])
            {
                best = best.min(d[(i - 2) * w + j - 1] + c);
            }
            if i > 0
                && j > 1
                && let Some(c) = split_cost(&old[i - 1], &new[j - 2], &new[j - 1])
            {
                best = best.min(d[(i - 1) * w + j - 2] + c);
            }
            d[i * w + j] = best;
        }
    }
    d[n * w + m]
}

fn total_len(spans: &[SpanGeom]) -> u64 {
    spans.iter().map(add_delete_cost).sum()
}

/// `E_tc` from span sequences: `min_cost / (|old| + |new|)`.
pub fn temporal_from_spans(old: &[SpanGeom], new: &[SpanGeom]) -> f64 {
    let norm = total_len(old) + total_len(new);
    if norm == 0 {
        return 0.0;
    }
    min_cost(old, new) as f64 / norm as f64
}

/// The previous frame's line, cut into spans once, for evaluating many
/// candidate lines of the current frame.
#[derive(Clone, Debug, Default)]
pub struct TemporalRef {
    old: Vec<SpanGeom>,
}

impl TemporalRef {
    pub fn new(previous: &[Pixel]) -> Self {
        TemporalRef {
            old: span_geoms(previous),
        }
    }

    pub fn spans(&self) -> &[SpanGeom] {
        &self.old
    }

    /// `E_tc` of the current line `pixels` against the previous one (eq. 5).
    pub fn evaluate(&self, pixels: &[Pixel]) -> f64 {
        temporal_from_spans(&self.old, &span_geoms(pixels))
    }
}

/// `E_tc` between the same line in the previous frame and this one.
pub fn temporal_energy(previous: &[Pixel], current: &[Pixel]) -> f64 {
    TemporalRef::new(previous).evaluate(current)
}
