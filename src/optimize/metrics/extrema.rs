//! Local extrema of a line along one axis (paper §4.1, Figure 7), used by
//! the spiky metric `E_qs` (eq. 3) and to split lines for the jaggy metric
//! `E_qj` (eq. 4, Figure 8a).
//!
//! *Vertical* extrema are extrema of `y` (the peaks and valleys of Figure 7),
//! *horizontal* extrema are extrema of `x` ("processed analogously"). Below,
//! for a vertical extremum, the *key* is `y` and the *cross* coordinate is
//! `x`; for a horizontal one they swap.
//!
//! **Plateaus.** A line is cut into maximal runs of consecutive points with
//! the same key (for a pixel path: a horizontal span for vertical extrema;
//! for a polyline: consecutive vertices whose key differs by at most 1e-9).
//! An interior run whose two neighbouring runs both lie on the same side is
//! an extremum: [`ExtremumKind::Max`] when both neighbours have a smaller key
//! (with y down, a vertical `Max` is a valley on screen), `Min` when both
//! are larger. The first and last runs are never extrema (they hold the
//! line's terminals), but they bound the heights.
//!
//! **Position**: the key of the plateau and the middle of its cross range.
//!
//! **Height**: the minimum key distance to the neighbouring extrema on the
//! same axis, where the line's first and last points stand in for a missing
//! neighbour.
//!
//! **Width**, "the horizontal range with 0.5 pixel height variation":
//! - pixel path: the number of pixels of the plateau (its span length),
//!   since neighbouring runs are a whole pixel away in key: a one-pixel spike
//!   has width 1, a peak drawn as a horizontal span of 4 has width 4;
//! - polyline: the cross extent of the connected piece of the polyline around
//!   the plateau whose key stays within 0.5 of the extremum's, walking out
//!   from the plateau until the deviation first exceeds 0.5 (the crossing is
//!   interpolated on the edge) or the polyline ends. A sharp 45° peak has
//!   width 1; the polyline through pixel centres of a plateau left
//!   diagonally has the same width as the plateau's pixel count.
//!
//! **Reference filtering** ([`filter_low_extrema`]): extrema lower than one
//! pixel are removed from the reference. The paper perturbs "extreme pixels
//! one step towards their neighboring pixels"; we cancel the lowest extremum
//! together with the neighbouring extremum that makes it low (a max/min pair,
//! as in persistence simplification), or alone when the low side is a
//! terminal, recompute the heights and repeat until every height is at least
//! one pixel. A small notch on a tall peak thus removes the notch, not the
//! peak.

use crate::geom::{Pixel, Point};

/// Which coordinate is extremal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Axis {
    /// Extrema of `y`.
    Vertical,
    /// Extrema of `x`.
    Horizontal,
}

impl Axis {
    pub const BOTH: [Axis; 2] = [Axis::Vertical, Axis::Horizontal];

    fn key_px(self, p: Pixel) -> i32 {
        match self {
            Axis::Vertical => p.y,
            Axis::Horizontal => p.x,
        }
    }

    fn cross_px(self, p: Pixel) -> i32 {
        match self {
            Axis::Vertical => p.x,
            Axis::Horizontal => p.y,
        }
    }

    fn key(self, p: Point) -> f64 {
        match self {
            Axis::Vertical => p.y,
            Axis::Horizontal => p.x,
        }
    }

    fn cross(self, p: Point) -> f64 {
        match self {
            Axis::Vertical => p.x,
            Axis::Horizontal => p.y,
        }
    }

    fn point(self, key: f64, cross: f64) -> Point {
        match self {
            Axis::Vertical => Point::new(cross, key),
            Axis::Horizontal => Point::new(key, cross),
        }
    }
}

/// Whether the key is larger or smaller than on both sides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ExtremumKind {
    Max,
    Min,
}

/// One local extremum (module doc for the definitions).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Extremum {
    pub axis: Axis,
    pub kind: ExtremumKind,
    /// Plateau key and middle of its cross range.
    pub position: Point,
    /// The key coordinate of the plateau (`y` for a vertical extremum).
    pub value: f64,
    pub width: f64,
    pub height: f64,
    /// First and last index (inclusive) of the plateau in the path or
    /// polyline.
    pub first: usize,
    pub last: usize,
}

#[derive(Clone, Copy, Debug)]
struct PxRun {
    key: i32,
    first: usize,
    last: usize,
    cmin: i32,
    cmax: i32,
}

#[derive(Clone, Debug)]
struct PxRuns<'a> {
    path: &'a [Pixel],
    axis: Axis,
    i: usize,
}

impl Iterator for PxRuns<'_> {
    type Item = PxRun;

    fn next(&mut self) -> Option<PxRun> {
        let p = *self.path.get(self.i)?;
        let key = self.axis.key_px(p);
        let c = self.axis.cross_px(p);
        let mut run = PxRun {
            key,
            first: self.i,
            last: self.i,
            cmin: c,
            cmax: c,
        };
        self.i += 1;
        while let Some(&q) = self.path.get(self.i) {
            if self.axis.key_px(q) != key {
                break;
            }
            let c = self.axis.cross_px(q);
            run.cmin = run.cmin.min(c);
            run.cmax = run.cmax.max(c);
            run.last = self.i;
            self.i += 1;
        }
        Some(run)
    }
}

fn kind_of<T: PartialOrd>(prev: T, cur: T, next: T) -> Option<ExtremumKind> {
    if prev < cur && next < cur {
        Some(ExtremumKind::Max)
    } else if prev > cur && next > cur {
        Some(ExtremumKind::Min)
    } else {
        None
    }
}

/// The extrema of a pixel path along one axis, in path order, with heights.
/// Allocation-free (heights are resolved with one extremum of lookahead).
#[derive(Clone, Debug)]
pub struct PathExtrema<'a> {
    runs: PxRuns<'a>,
    a: Option<PxRun>,
    b: Option<PxRun>,
    pending: Option<Extremum>,
    prev_key: f64,
    end_key: f64,
    done: bool,
}

impl<'a> PathExtrema<'a> {
    pub fn new(path: &'a [Pixel], axis: Axis) -> Self {
        let start_key = path.first().map_or(0.0, |&p| f64::from(axis.key_px(p)));
        let end_key = path.last().map_or(0.0, |&p| f64::from(axis.key_px(p)));
        PathExtrema {
            runs: PxRuns { path, axis, i: 0 },
            a: None,
            b: None,
            pending: None,
            prev_key: start_key,
            end_key,
            done: false,
        }
    }
}

impl Iterator for PathExtrema<'_> {
    type Item = Extremum;

    fn next(&mut self) -> Option<Extremum> {
        loop {
            if self.done {
                let mut p = self.pending.take()?;
                p.height = (p.value - self.prev_key)
                    .abs()
                    .min((p.value - self.end_key).abs());
                return Some(p);
            }
            let Some(n) = self.runs.next() else {
                self.done = true;
                continue;
            };
            let found = match (self.a, self.b) {
                (Some(a), Some(b)) => kind_of(a.key, b.key, n.key).map(|kind| {
                    let axis = self.runs.axis;
                    let value = f64::from(b.key);
                    let mid = 0.5 * f64::from(b.cmin + b.cmax);
                    Extremum {
                        axis,
                        kind,
                        position: axis.point(value, mid),
                        value,
                        width: f64::from(b.cmax - b.cmin + 1),
                        height: 0.0,
                        first: b.first,
                        last: b.last,
                    }
                }),
                _ => None,
            };
            self.a = self.b;
            self.b = Some(n);
            if let Some(x) = found
                && let Some(mut p) = self.pending.replace(x)
            {
                p.height = (p.value - self.prev_key)
                    .abs()
                    .min((p.value - x.value).abs());
                self.prev_key = p.value;
                return Some(p);
            }
        }
    }
}

/// The extrema of one axis of a line as it is now, kept so that the extrema
/// of a candidate sharing a prefix and a suffix of pixels with it are found
/// by scanning only the pixels in between: the runs (plateaus) of the
/// shared parts are the same, so are the extrema whose three runs all lie
/// in them (in the suffix, shifted). Heights are not kept (0): the
/// optimizer's terms read kind, position, width and the plateau's indices.
#[derive(Clone, Debug)]
pub struct AxisExtrema {
    axis: Axis,
    runs: Vec<PxRun>,
    /// `(run index, extremum, cost)` in path order.
    extrema: Vec<(usize, Extremum, f64)>,
    /// Scratch: the candidate's runs between the shared parts.
    mid: Vec<PxRun>,
}

impl AxisExtrema {
    pub fn new(axis: Axis) -> Self {
        AxisExtrema {
            axis,
            runs: Vec::new(),
            extrema: Vec::new(),
            mid: Vec::new(),
        }
    }

    fn key(&self, p: Pixel) -> i32 {
        self.axis.key_px(p)
    }

    fn cross(&self, p: Pixel) -> i32 {
        self.axis.cross_px(p)
    }

    /// The runs of `path` from index `from` on, pushed to `out`, stopping
    /// before a run that starts at or after `sync` where `at_boundary`
    /// says the current line's runs start again; returns that start.
    fn scan(
        &self,
        path: &[Pixel],
        from: usize,
        sync: usize,
        at_boundary: impl Fn(usize) -> bool,
        out: &mut Vec<PxRun>,
    ) -> Option<usize> {
        let n = path.len();
        let mut i = from;
        while i < n {
            if i >= sync && at_boundary(i) {
                return Some(i);
            }
            let k = self.key(path[i]);
            let c = self.cross(path[i]);
            let mut run = PxRun {
                key: k,
                first: i,
                last: i,
                cmin: c,
                cmax: c,
            };
            i += 1;
            while i < n && self.key(path[i]) == k {
                let c = self.cross(path[i]);
                run.cmin = run.cmin.min(c);
                run.cmax = run.cmax.max(c);
                run.last = i;
                i += 1;
            }
            out.push(run);
        }
        None
    }

    fn extremum_at(&self, a: &PxRun, b: &PxRun, n: &PxRun) -> Option<Extremum> {
        kind_of(a.key, b.key, n.key).map(|kind| {
            let value = f64::from(b.key);
            let mid = 0.5 * f64::from(b.cmin + b.cmax);
            Extremum {
                axis: self.axis,
                kind,
                position: self.axis.point(value, mid),
                value,
                width: f64::from(b.cmax - b.cmin + 1),
                height: 0.0,
                first: b.first,
                last: b.last,
            }
        })
    }

    /// Indexes `path` as the current line; `cost` prices an extremum.
    pub fn set(&mut self, path: &[Pixel], cost: impl Fn(&Extremum) -> f64) {
        let mut runs = std::mem::take(&mut self.runs);
        runs.clear();
        self.scan(path, 0, usize::MAX, |_| false, &mut runs);
        self.extrema.clear();
        for t in 1..runs.len().saturating_sub(1) {
            if let Some(e) = self.extremum_at(&runs[t - 1], &runs[t], &runs[t + 1]) {
                let c = cost(&e);
                self.extrema.push((t, e, c));
            }
        }
        self.runs = runs;
    }

    /// Pushes the extrema of `cand` with their costs, in path order (the
    /// same extrema as [`PathExtrema`] gives, heights aside). `cand` shares
    /// its first `a` and last `b` pixels with the indexed line
    /// (`a + b ≤` both lengths).
    pub fn candidate(
        &mut self,
        cand: &[Pixel],
        a: usize,
        b: usize,
        cost: impl Fn(&Extremum) -> f64,
        out: &mut Vec<(Extremum, f64)>,
    ) {
        let runs = &self.runs;
        let n = runs.last().map_or(0, |r| r.last + 1);
        let m = cand.len();
        if m == 0 {
            return;
        }
        // Runs [0, r0) are the same: they end before pixel a − 1.
        let r0 = if a == 0 {
            0
        } else {
            runs.partition_point(|r| r.last + 1 < a)
        };
        let from = runs.get(r0).map_or(0, |r| r.first).min(m);
        let delta = m as isize - n as isize;
        // A candidate run starting at j (≥ m − b + 1: it and the pixel
        // before are shared) where a current run starts at j − delta: from
        // there on the runs are the current line's, shifted.
        let sync = (m - b + 1).max(from);
        let starts_at = |j: usize| {
            let i = j as isize - delta;
            i >= 0 && {
                let i = i as usize;
                let k = runs.partition_point(|r| r.first < i);
                k < runs.len() && runs[k].first == i
            }
        };
        let mut mid = std::mem::take(&mut self.mid);
        mid.clear();
        let r1 = match self.scan(cand, from, sync, starts_at, &mut mid) {
            Some(j) => runs.partition_point(|r| (r.first as isize) < j as isize - delta),
            None => runs.len(),
        };
        let shift = |r: &PxRun| PxRun {
            first: (r.first as isize + delta) as usize,
            last: (r.last as isize + delta) as usize,
            ..*r
        };
        // Candidate run t: prefix, middle, then shifted suffix.
        let len = r0 + mid.len() + (runs.len() - r1);
        let run = |t: usize| -> PxRun {
            if t < r0 {
                runs[t]
            } else if t < r0 + mid.len() {
                mid[t - r0]
            } else {
                shift(&runs[t - r0 - mid.len() + r1])
            }
        };
        // Extrema at runs 1..=r0−2 are the current ones; at runs whose
        // triple touches the middle they are found again; past that they
        // are the current ones at run t − (r0 + mid − r1), shifted.
        let lo = r0.saturating_sub(1).max(1);
        let hi = (r0 + mid.len()).min(len.saturating_sub(2));
        for (t, e, c) in &self.extrema {
            if *t >= lo {
                break;
            }
            out.push((*e, *c));
        }
        for t in lo..=hi {
            if t + 1 >= len {
                break;
            }
            if let Some(e) = self.extremum_at(&run(t - 1), &run(t), &run(t + 1)) {
                let c = cost(&e);
                out.push((e, c));
            }
        }
        let back = r0 + mid.len();
        for (t, e, c) in &self.extrema {
            // Current run t is candidate run t − r1 + back.
            if *t < r1 || *t + back - r1 <= hi {
                continue;
            }
            let mut e = *e;
            e.first = (e.first as isize + delta) as usize;
            e.last = (e.last as isize + delta) as usize;
            out.push((e, *c));
        }
        self.mid = mid;
    }
}

/// The extrema of a pixel path along one axis (not filtered).
pub fn path_extrema(path: &[Pixel], axis: Axis) -> Vec<Extremum> {
    PathExtrema::new(path, axis).collect()
}

const KEY_EPS: f64 = 1e-9;
const HALF: f64 = 0.5;

/// Cross extent of the polyline piece around `first..=last` within 0.5 of
/// `value` in key (module doc).
fn polyline_width(points: &[Point], axis: Axis, first: usize, last: usize, value: f64) -> f64 {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for &p in &points[first..=last] {
        lo = lo.min(axis.cross(p));
        hi = hi.max(axis.cross(p));
    }
    let mut walk = |indices: &mut dyn Iterator<Item = (usize, usize)>| {
        for (from, to) in indices {
            let (q, p) = (points[from], points[to]);
            let dev_p = (axis.key(p) - value).abs();
            if dev_p <= HALF {
                lo = lo.min(axis.cross(p));
                hi = hi.max(axis.cross(p));
            } else {
                let dev_q = (axis.key(q) - value).abs();
                let t = ((HALF - dev_q) / (dev_p - dev_q)).clamp(0.0, 1.0);
                let c = axis.cross(q) + t * (axis.cross(p) - axis.cross(q));
                lo = lo.min(c);
                hi = hi.max(c);
                break;
            }
        }
    };
    walk(&mut (1..=first).rev().map(|k| (k, k - 1)));
    walk(&mut (last + 1..points.len()).map(|k| (k - 1, k)));
    hi - lo
}

/// Sets each extremum's height from its neighbours (terminal keys `start`
/// and `end` stand in at the ends).
fn set_heights(ex: &mut [Extremum], start: f64, end: f64) {
    for j in 0..ex.len() {
        let prev = if j > 0 { ex[j - 1].value } else { start };
        let next = if j + 1 < ex.len() {
            ex[j + 1].value
        } else {
            end
        };
        let v = ex[j].value;
        ex[j].height = (v - prev).abs().min((v - next).abs());
    }
}

/// The extrema of a polyline along one axis, with heights (not filtered).
pub fn polyline_extrema(points: &[Point], axis: Axis) -> Vec<Extremum> {
    // Runs of (almost) equal key: (key, first, last, cross min, cross max).
    let mut runs: Vec<(f64, usize, usize, f64, f64)> = Vec::new();
    for (i, &p) in points.iter().enumerate() {
        let (k, c) = (axis.key(p), axis.cross(p));
        match runs.last_mut() {
            Some(r) if (k - r.0).abs() <= KEY_EPS => {
                r.2 = i;
                r.3 = r.3.min(c);
                r.4 = r.4.max(c);
            }
            _ => runs.push((k, i, i, c, c)),
        }
    }
    let mut out = Vec::new();
    for w in runs.windows(3) {
        let (a, b, n) = (w[0], w[1], w[2]);
        if let Some(kind) = kind_of(a.0, b.0, n.0) {
            out.push(Extremum {
                axis,
                kind,
                position: axis.point(b.0, 0.5 * (b.3 + b.4)),
                value: b.0,
                width: polyline_width(points, axis, b.1, b.2, b.0),
                height: 0.0,
                first: b.1,
                last: b.2,
            });
        }
    }
    if let (Some(&s), Some(&e)) = (points.first(), points.last()) {
        set_heights(&mut out, axis.key(s), axis.key(e));
    }
    out
}

/// Removes extrema lower than `min_height` by cancelling pairs (module
/// doc); `start` and `end` are the keys of the line's terminals.
pub fn filter_low_extrema(
    mut ex: Vec<Extremum>,
    start: f64,
    end: f64,
    min_height: f64,
) -> Vec<Extremum> {
    loop {
        set_heights(&mut ex, start, end);
        let mut low: Option<usize> = None;
        for (j, e) in ex.iter().enumerate() {
            if e.height < min_height && low.is_none_or(|l| e.height < ex[l].height) {
                low = Some(j);
            }
        }
        let Some(j) = low else {
            return ex;
        };
        let v = ex[j].value;
        let h = ex[j].height;
        if j > 0 && (v - ex[j - 1].value).abs() == h {
            ex.drain(j - 1..=j);
        } else if j + 1 < ex.len() && (v - ex[j + 1].value).abs() == h {
            ex.drain(j..=j + 1);
        } else {
            ex.remove(j);
        }
    }
}

/// The extrema of a reference polyline along one axis, extrema lower than
/// one pixel removed.
pub fn reference_extrema(points: &[Point], axis: Axis) -> Vec<Extremum> {
    let ex = polyline_extrema(points, axis);
    match (points.first(), points.last()) {
        (Some(&s), Some(&e)) => filter_low_extrema(ex, axis.key(s), axis.key(e), 1.0),
        _ => ex,
    }
}

#[cfg(test)]
mod incremental_tests {
    use super::*;

    #[test]
    fn candidate_extrema_from_the_shared_parts_equal_a_fresh_pass() {
        let mut next = crate::optimize::test_rng(29);
        let dirs = [(1, 0), (1, 1), (0, 1), (-1, 1), (1, -1), (0, -1), (-1, 0)];
        let walk = |from: Pixel, n: usize, next: &mut dyn FnMut(u64) -> u64| {
            let mut path = Vec::with_capacity(n);
            let mut p = from;
            for _ in 0..n {
                path.push(p);
                let d = dirs[next(7) as usize];
                p = p.offset(d.0, d.1);
            }
            path
        };
        // Any function of the fields the optimizer reads.
        let cost = |e: &Extremum| e.width * 0.37 + e.position.x * 0.01 - e.position.y * 0.003;
        let mut compared = 0;
        for case in 0..600 {
            let cur = walk(Pixel::new(0, 0), 1 + next(40) as usize, &mut next);
            // A candidate: a prefix and a suffix of `cur`, a new middle.
            let a = next(cur.len() as u64 + 1) as usize;
            let b = next((cur.len() - a) as u64 + 1) as usize;
            let mut cand: Vec<Pixel> = cur[..a].to_vec();
            let start = cand.last().map_or(Pixel::new(0, 0), |p| p.offset(0, 1));
            cand.extend(walk(start, next(4) as usize, &mut next));
            cand.extend_from_slice(&cur[cur.len() - b..]);
            if case % 10 == 0 {
                cand = cur.clone();
            }
            // The shared parts as the scorer measures them.
            let sa = cur.iter().zip(&cand).take_while(|(x, y)| x == y).count();
            let sb = cur
                .iter()
                .rev()
                .zip(cand.iter().rev())
                .take(cur.len().min(cand.len()) - sa)
                .take_while(|(x, y)| x == y)
                .count();
            for axis in Axis::BOTH {
                let mut ax = AxisExtrema::new(axis);
                ax.set(&cur, cost);
                let mut got = Vec::new();
                ax.candidate(&cand, sa, sb, cost, &mut got);
                let want: Vec<Extremum> = PathExtrema::new(&cand, axis)
                    .map(|mut e| {
                        e.height = 0.0;
                        e
                    })
                    .collect();
                assert_eq!(got.len(), want.len(), "{cur:?} -> {cand:?} ({sa}, {sb})");
                for ((g, c), w) in got.iter().zip(&want) {
                    assert_eq!(format!("{g:?}"), format!("{w:?}"), "{cur:?} -> {cand:?}");
                    assert_eq!(c.to_bits(), cost(w).to_bits());
                }
                compared += got.len();
            }
        }
        assert!(compared > 1000, "{compared}");
    }
}
