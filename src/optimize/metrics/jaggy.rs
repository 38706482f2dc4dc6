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

/// The stretches between cuts of a path, as `(from, to)` pixel ranges, in
/// path order: exactly the slices [`triplets_between_cuts`] counts in
/// (`cuts` sorted).
fn for_each_stretch(len: usize, cuts: &[(usize, usize)], mut f: impl FnMut(usize, usize)) {
    let mut from = 0;
    for &(first, last) in cuts {
        if first > from {
            f(from, first);
        }
        from = from.max(last + 1);
    }
    if from < len {
        f(from, len);
    }
}

/// The non-monotonic triplet count of each stretch of one line (the
/// optimizer's current line), so that a candidate differing from it only
/// locally counts again only the stretches it changed: a stretch of the
/// candidate inside its shared prefix (or shared suffix) with the same
/// bounds as one of the line's holds the same pixels, so the same count
/// (integers: the total is exactly [`triplets_between_cuts`]).
#[derive(Clone, Debug, Default)]
pub struct StretchCounts {
    /// `(from, to, count)` in path order.
    stretches: Vec<(usize, usize, usize)>,
    len: usize,
}

impl StretchCounts {
    /// Counts the stretches of `pixels` between its extremum plateaus.
    pub fn set(&mut self, pixels: &[Pixel]) {
        let mut cuts: Vec<(usize, usize)> = Axis::BOTH
            .iter()
            .flat_map(|&axis| PathExtrema::new(pixels, axis))
            .map(|e| (e.first, e.last))
            .collect();
        cuts.sort_unstable();
        self.stretches.clear();
        self.len = pixels.len();
        let out = &mut self.stretches;
        for_each_stretch(pixels.len(), &cuts, |from, to| {
            out.push((from, to, count_in(&pixels[from..to])));
        });
    }

    /// The stored count of the stretch `from..to` of the line, if it is one.
    fn get(&self, from: usize, to: usize) -> Option<usize> {
        let k = self.stretches.partition_point(|s| s.0 < from);
        self.stretches
            .get(k)
            .filter(|s| s.0 == from && s.1 == to)
            .map(|s| s.2)
    }

    /// [`triplets_between_cuts`] of `pixels`, which shares its first `a`
    /// and, after those, its last `b` pixels with the line of
    /// [`Self::set`] (`a + b` at most both lengths).
    pub fn count(
        &self,
        pixels: &[Pixel],
        cuts: &mut [(usize, usize)],
        (a, b): (usize, usize),
    ) -> usize {
        cuts.sort_unstable();
        let (m, n) = (pixels.len(), self.len);
        let (a, b) = if a + b <= m.min(n) { (a, b) } else { (0, 0) };
        let mut count = 0;
        for_each_stretch(m, cuts, |from, to| {
            let known = if to <= a {
                self.get(from, to)
            } else if b > 0 && from >= m - b {
                // Candidate pixel j is the line's pixel j + n − m here.
                self.get(from + n - m, to + n - m)
            } else {
                None
            };
            count += known.unwrap_or_else(|| count_in(&pixels[from..to]));
        });
        count
    }
}

/// `E_qj` of one line (eq. 4); `initial_spans` is `Span(l)`, the number of
/// spans of the initial rasterized line (see
/// [`super::LineReference::initial_spans`]).
pub fn jaggy_energy(pixels: &[Pixel], initial_spans: usize) -> f64 {
    nonmonotonic_triplets(pixels) as f64 / initial_spans.max(1) as f64
}

#[cfg(test)]
mod stretch_tests {
    use super::*;

    #[test]
    fn stretch_counts_give_the_full_count_of_candidates_sharing_a_prefix_and_suffix() {
        let mut next = crate::optimize::test_rng(11);
        let mut reused = 0;
        for _ in 0..300 {
            let n = 4 + next(40) as usize;
            let cur = crate::optimize::test_walk(Pixel::new(0, 0), n, &mut next);
            let mut cache = StretchCounts::default();
            cache.set(&cur);
            // A candidate: the line with a random middle replaced.
            let a = next(n as u64) as usize;
            let b = next((n - a) as u64 + 1) as usize;
            let mut cand = cur[..a].to_vec();
            let from = cand.last().map_or(Pixel::new(0, 0), |p| p.offset(1, 0));
            let mid = crate::optimize::test_walk(from, 1 + next(5) as usize, &mut next);
            cand.extend(mid.iter().map(|p| p.offset(0, 1)));
            cand.extend_from_slice(&cur[n - b..]);
            let sa = cur.iter().zip(&cand).take_while(|(x, y)| x == y).count();
            let sb = cur
                .iter()
                .rev()
                .zip(cand.iter().rev())
                .take(n.min(cand.len()) - sa)
                .take_while(|(x, y)| x == y)
                .count();
            let mut cuts: Vec<(usize, usize)> = Axis::BOTH
                .iter()
                .flat_map(|&axis| PathExtrema::new(&cand, axis))
                .map(|e| (e.first, e.last))
                .collect();
            let want = nonmonotonic_triplets(&cand);
            assert_eq!(cache.count(&cand, &mut cuts, (sa, sb)), want);
            // The line itself: every stretch is reused.
            let mut own: Vec<(usize, usize)> = Axis::BOTH
                .iter()
                .flat_map(|&axis| PathExtrema::new(&cur, axis))
                .map(|e| (e.first, e.last))
                .collect();
            assert_eq!(
                cache.count(&cur, &mut own, (n, 0)),
                nonmonotonic_triplets(&cur)
            );
            reused += usize::from(sa + sb > 0);
        }
        assert!(reused > 200, "{reused}");
    }
}
