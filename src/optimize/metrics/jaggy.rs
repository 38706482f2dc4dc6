//! `E_qj`, the jaggy artifact metric (paper §4.1, eq. 4, Figure 8).
//!
//! Jaggies are slopes that do not change monotonically. The line is split at
//! its extrema (vertical and horizontal, [`super::extrema`]): the pixels of
//! every extremum plateau are removed and each remaining stretch of pixels is
//! a sub-polyline (Fig. 8a). Between two extrema a path is monotone in both
//! `x` and `y`, a staircase. Each stretch is cut into spans
//! ([`crate::lines::spans`] rules, Fig. 8b) and every three consecutive spans
//! form a triplet (Fig. 8c).
//!
//! A triplet is *non-monotonic* when the slope of its middle span is a
//! strict local extremum: `a < b > c` or `a > b < c`; equal neighbours
//! (`3, 3, 1`) are monotone. Slopes are compared through the signed
//! steepness key `−(len − 1)` for a horizontal span, `0` for a single pixel
//! and `len − 1` for a vertical span, which orders spans by `|dy/dx|`
//! (`1/len`, 1, `len`). Within a run of horizontal spans this is exactly the
//! comparison of span lengths (`2, 1, 2` and `3, 3, 1, 3, 3` both hold one
//! non-monotonic triplet); across a bend from horizontal to vertical spans
//! it keeps a smooth arc (`H4, H3, H2, single, V2, V3`) monotone.
//!
//! `E_qj = Nonmono(l) / Span(l_initial)` where the denominator is the span
//! count of the initial rasterized line (at least 1).

use super::extrema::{Axis, PathExtrema};
use super::span_iter::SpanIter;
use crate::geom::Pixel;
use crate::lines::spans::{Span, SpanDir};

/// Slope key of a span (module doc).
pub fn steepness(s: &Span) -> i64 {
    let l = s.len as i64 - 1;
    match s.dir {
        SpanDir::Horizontal => -l,
        SpanDir::Single => 0,
        SpanDir::Vertical => l,
    }
}

/// Non-monotonic triplets among the spans of one stretch of pixels.
fn count_in(stretch: &[Pixel]) -> usize {
    let mut count = 0;
    let (mut a, mut b): (Option<i64>, Option<i64>) = (None, None);
    for s in SpanIter::new(stretch) {
        let c = steepness(&s);
        if let (Some(a), Some(b)) = (a, b)
            && ((a < b && b > c) || (a > b && b < c))
        {
            count += 1;
        }
        a = b;
        b = Some(c);
    }
    count
}

/// `Nonmono(l)`: the non-monotonic span triplets of the line, counted per
/// sub-polyline between extrema.
pub fn nonmonotonic_triplets(pixels: &[Pixel]) -> usize {
    // Extremum plateaus of both axes as index ranges, sorted; a small
    // buffer (lines have few extrema).
    let mut cuts: Vec<(usize, usize)> = Axis::BOTH
        .iter()
        .flat_map(|&axis| PathExtrema::new(pixels, axis))
        .map(|e| (e.first, e.last))
        .collect();
    triplets_between_cuts(pixels, &mut cuts)
}

/// [`nonmonotonic_triplets`] given the extremum plateaus `cuts` as
/// `(first, last)` index ranges in any order (sorted here), for a caller
/// that already has the extrema.
pub fn triplets_between_cuts(pixels: &[Pixel], cuts: &mut [(usize, usize)]) -> usize {
    cuts.sort_unstable();
    let mut count = 0;
    let mut from = 0;
    for &(first, last) in cuts.iter() {
        if first > from {
            count += count_in(&pixels[from..first]);
        }
        from = from.max(last + 1);
    }
    if from < pixels.len() {
        count += count_in(&pixels[from..]);
    }
    count
}

/// `E_qj` of one line (eq. 4); `initial_spans` is `Span(l)`, the number of
/// spans of the initial rasterized line (see
/// [`super::LineReference::initial_spans`]).
pub fn jaggy_energy(pixels: &[Pixel], initial_spans: usize) -> f64 {
    nonmonotonic_triplets(pixels) as f64 / initial_spans.max(1) as f64
}
