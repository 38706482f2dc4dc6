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

/// `best.min(base + merge_cost(a1, a2, new))`, without searching the cut
/// when `base` plus the end displacements alone already reach `best` (the
/// cut costs at least 0): the same value, the dynamic programs' hot step.
fn min_with_merge(best: u64, base: u64, a1: &SpanGeom, a2: &SpanGeom, new: &SpanGeom) -> u64 {
    let outer = base + manhattan(a1.start, new.start) + manhattan(a2.end, new.end);
    if outer >= best {
        return best;
    }
    cheapest_cut(new, a1.end, a2.start).map_or(best, |c| best.min(outer + c))
}

/// `best.min(base + split_cost(old, b1, b2))`, pruned as [`min_with_merge`].
fn min_with_split(best: u64, base: u64, old: &SpanGeom, b1: &SpanGeom, b2: &SpanGeom) -> u64 {
    let outer = base + manhattan(old.start, b1.start) + manhattan(old.end, b2.end);
    if outer >= best {
        return best;
    }
    cheapest_cut(old, b1.end, b2.start).map_or(best, |c| best.min(outer + c))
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
            if i > 1 && j > 0 {
                let base = d[(i - 2) * w + j - 1];
                best = min_with_merge(best, base, &old[i - 2], &old[i - 1], &new[j - 1]);
            }
            if i > 0 && j > 1 {
                let base = d[(i - 1) * w + j - 2];
                best = min_with_split(best, base, &old[i - 1], &new[j - 2], &new[j - 1]);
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

/// `E_tc` of many candidate lines that each differ from one *current* line
/// by a local change (the optimizer's operators), computed exactly but
/// without redoing the whole dynamic programme.
///
/// For the current line it keeps the forward table `F[i][j]` (cost of
/// `old[..i]` → `cur[..j]`, as in [`min_cost`]) and the backward table
/// `S[i][j]` (cost of `old[i..]` → `cur[j..]`). A candidate's spans share a
/// prefix of `a` spans and a suffix of `b` spans with the current line; only
/// the forward columns of the differing middle are computed, and they are
/// joined to the suffix through column `c` (the first suffix column): every
/// path of the programme passes through column `c` except those that split
/// one old span into the spans `c − 1` and `c`, which the join adds. The
/// result equals [`min_cost`] exactly (integer costs).
#[derive(Clone, Debug, Default)]
pub struct TemporalState {
    old: Vec<SpanGeom>,
    old_len: u64,
    cur: Vec<SpanGeom>,
    cur_len: u64,
    /// `(n + 1) × (m + 1)`, row `i`, column `j` at `j * (n + 1) + i`
    /// (column-major: the candidate's columns are appended the same way).
    fwd: Vec<u64>,
    bwd: Vec<u64>,
    cand: Vec<SpanGeom>,
    /// The current line's pixel count and the first pixel index of each of
    /// its spans.
    cur_px: usize,
    cur_first: Vec<usize>,
    cols: Vec<u64>,
    /// The previous backward table while [`Self::reset`] builds the next.
    bwd_scratch: Vec<u64>,
}

impl TemporalState {
    /// Prepares for candidates around `current`; `previous` is the same
    /// line in the previous frame.
    pub fn new(previous: &TemporalRef, current: &[Pixel]) -> Self {
        let mut s = TemporalState {
            old: previous.old.clone(),
            old_len: total_len(&previous.old),
            ..TemporalState::default()
        };
        s.reset(current);
        s
    }

    /// The current line changed (an operator was applied). Only the
    /// columns that depend on changed spans are recomputed: forward column
    /// `j` depends on `cur[..j]` alone and backward column `j` on `cur[j..]`
    /// alone, so the columns up to the common prefix of the old and new
    /// spans (forward) and from the common suffix on (backward) are kept.
    pub fn reset(&mut self, current: &[Pixel]) {
        let (n, m) = (self.old.len(), self.cur.len());
        let h = n + 1;
        let valid = self.fwd.len() == h * (m + 1) && self.bwd.len() == h * (m + 1);
        self.cand.clear();
        self.cur_first.clear();
        for s in SpanIter::new(current) {
            self.cur_first.push(s.start);
            self.cand.push(SpanGeom {
                start: current[s.start],
                end: current[s.end()],
                len: s.len,
            });
        }
        self.cur_px = current.len();
        std::mem::swap(&mut self.cur, &mut self.cand);
        let prev = &self.cand;
        let mn = self.cur.len();
        let limit = m.min(mn);
        let (keep_f, keep_b) = if valid {
            let a = prev
                .iter()
                .zip(&self.cur)
                .take(limit)
                .take_while(|(x, y)| x == y)
                .count();
            let b = prev
                .iter()
                .rev()
                .zip(self.cur.iter().rev())
                .take(limit)
                .take_while(|(x, y)| x == y)
                .count();
            (a + 1, b + 1)
        } else {
            (0, 0)
        };
        self.cur_len = total_len(&self.cur);
        self.fwd.truncate(keep_f * h);
        self.fwd.resize(h * (mn + 1), 0);
        for j in keep_f..=mn {
            forward_column(&self.old, &self.cur, j, &mut self.fwd, j * h);
        }
        // The kept backward columns move from `m + 1 − keep_b ..` to
        // `mn + 1 − keep_b ..`.
        self.bwd_scratch.clear();
        self.bwd_scratch.resize(h * (mn + 1), 0);
        if keep_b > 0 {
            self.bwd_scratch[(mn + 1 - keep_b) * h..]
                .copy_from_slice(&self.bwd[(m + 1 - keep_b) * h..]);
        }
        std::mem::swap(&mut self.bwd, &mut self.bwd_scratch);
        let (old, cur, b) = (&self.old, &self.cur, &mut self.bwd);
        let m = mn;
        for j in (0..m + 1 - keep_b).rev() {
            for i in (0..=n).rev() {
                if i == n && j == m {
                    continue;
                }
                let at = |i: usize, j: usize| j * h + i;
                let mut best = u64::MAX;
                if i < n {
                    best = best.min(b[at(i + 1, j)] + add_delete_cost(&old[i]));
                }
                if j < m {
                    best = best.min(b[at(i, j + 1)] + add_delete_cost(&cur[j]));
                }
                if i < n && j < m {
                    best = best.min(b[at(i + 1, j + 1)] + substitute_cost(&old[i], &cur[j]));
                }
                if i + 1 < n && j < m {
                    let base = b[at(i + 2, j + 1)];
                    best = min_with_merge(best, base, &old[i], &old[i + 1], &cur[j]);
                }
                if i < n && j + 1 < m {
                    let base = b[at(i + 1, j + 2)];
                    best = min_with_split(best, base, &old[i], &cur[j], &cur[j + 1]);
                }
                b[at(i, j)] = best;
            }
        }
    }

    /// `E_tc` of the current line.
    pub fn current(&self) -> f64 {
        let norm = self.old_len + self.cur_len;
        if norm == 0 {
            return 0.0;
        }
        let h = self.old.len() + 1;
        self.fwd[self.cur.len() * h + self.old.len()] as f64 / norm as f64
    }

    /// `E_tc` of a candidate line (any path; cheapest when it differs from
    /// the current line only locally).
    pub fn evaluate(&mut self, candidate: &[Pixel]) -> f64 {
        self.evaluate_below(candidate, f64::INFINITY)
            .unwrap_or(f64::INFINITY)
    }

    /// [`Self::evaluate`] when the result is at most `max` (exactly the
    /// same value), `None` when it is certainly above `max`. Table cells
    /// whose cost already exceeds `max` times the normaliser are not
    /// computed (costs only add up along the programme, so no cheaper
    /// result passes through them): a cutoff band around the cells that
    /// matter.
    pub fn evaluate_below(&mut self, candidate: &[Pixel], max: f64) -> Option<f64> {
        self.cand.clear();
        self.cand.extend(SpanIter::new(candidate).map(|s| SpanGeom {
            start: candidate[s.start],
            end: candidate[s.end()],
            len: s.len,
        }));
        self.programme(max)
    }

    /// [`Self::evaluate_below`] of a candidate that shares its first `a`
    /// and, after those, its last `b` pixels with the current line: the
    /// spans of the shared parts are copied from the current line's (a
    /// span that starts where both lines have the same pixels before and
    /// at it is the same span), only the pixels in between are cut again.
    pub fn evaluate_shared(
        &mut self,
        candidate: &[Pixel],
        (a, b): (usize, usize),
        max: f64,
    ) -> Option<f64> {
        let (n, m) = (self.cur_px, candidate.len());
        if self.cur_first.len() != self.cur.len() || a + b > n.min(m) {
            return self.evaluate_below(candidate, max);
        }
        self.cand.clear();
        // Spans that end before pixel a − 1 are the same.
        let s0 = self
            .cur
            .iter()
            .zip(&self.cur_first)
            .take_while(|(s, f)| **f + s.len < a)
            .count();
        self.cand.extend_from_slice(&self.cur[..s0]);
        let from = self.cur_first.get(s0).copied().unwrap_or(0).min(m);
        let delta = m as isize - n as isize;
        let sync = m + 1 - b;
        let mut rest = None;
        for s in SpanIter::new(&candidate[from..]) {
            let j = from + s.start;
            if j >= sync {
                let i = j as isize - delta;
                if i >= 0 {
                    let k = self.cur_first.partition_point(|&f| f < i as usize);
                    if k < self.cur_first.len() && self.cur_first[k] == i as usize {
                        rest = Some(k);
                        break;
                    }
                }
            }
            self.cand.push(SpanGeom {
                start: candidate[j],
                end: candidate[j + s.len - 1],
                len: s.len,
            });
        }
        if let Some(k) = rest {
            self.cand.extend_from_slice(&self.cur[k..]);
        }
        self.programme(max)
    }

    /// The programme of `self.cand` against the old spans, joined to the
    /// current line's tables (see [`Self::evaluate_below`]).
    fn programme(&mut self, max: f64) -> Option<f64> {
        let cand_len = total_len(&self.cand);
        let norm = self.old_len + cand_len;
        if norm == 0 {
            return Some(0.0);
        }
        // The largest integer cost of interest, with a margin for the
        // rounding of `max × norm` (a larger limit only computes more).
        let scaled = max * norm as f64 * (1.0 + 1e-9) + 1.0;
        let cap = if scaled.is_nan() || scaled >= 1e18 {
            u64::MAX / 4
        } else {
            scaled.max(0.0) as u64
        };
        let (n, m, mc) = (self.old.len(), self.cur.len(), self.cand.len());
        let h = n + 1;
        let limit = m.min(mc);
        let a = self
            .cur
            .iter()
            .zip(&self.cand)
            .take_while(|(x, y)| x == y)
            .count();
        let b = self
            .cur
            .iter()
            .rev()
            .zip(self.cand.iter().rev())
            .take(limit - a)
            .take_while(|(x, y)| x == y)
            .count();
        let c = mc - b;
        let c_cur = m - b;
        // Forward columns a+1 ..= c of the candidate: the first a + 1
        // columns are the current line's, the rest are computed.
        // Only columns `lo ..= c` are held (`lo = a − 1`: the new columns
        // read the two before them, the join reads `c − 1 ≥ a − 1`).
        let lo = a.saturating_sub(1);
        self.cols.clear();
        self.cols.extend_from_slice(&self.fwd[lo * h..(a + 1) * h]);
        self.cols.resize((c + 1 - lo) * h, 0);
        // `band`: for the last two columns, the first and last row at most
        // `cap` (every other row is above it; computed columns hold such
        // rows as `cap + 1`).
        const NONE: (usize, usize) = (usize::MAX, 0);
        let scan = |cols: &[u64], j: usize| {
            let col = &cols[(j - lo) * h..(j - lo + 1) * h];
            match (
                col.iter().position(|&v| v <= cap),
                col.iter().rposition(|&v| v <= cap),
            ) {
                (Some(f), Some(l)) => (f, l),
                _ => NONE,
            }
        };
        let mut band = [
            if a >= 1 {
                scan(&self.cols, a - 1)
            } else {
                NONE
            },
            scan(&self.cols, a),
        ];
        for j in a + 1..=c {
            let prev = band[1];
            let prev2 = band[0];
            let r0 = prev.0.min(prev2.0.saturating_add(1));
            let r1 = prev.1.saturating_add(2).max(prev2.1 + 1).min(n);
            let b = forward_column_band(
                &self.old,
                &self.cand,
                j,
                &mut self.cols,
                (j - lo) * h,
                r0,
                r1,
                cap,
            );
            band = [prev, b];
        }
        let f = |i: usize, j: usize| self.cols[(j - lo) * h + i];
        let s = |i: usize, j: usize| self.bwd[j * h + i];
        let mut best = u64::MAX;
        for i in 0..=n {
            best = best.min(f(i, c).saturating_add(s(i, c_cur)));
        }
        if c >= 1 && c < mc {
            for i in 1..=n {
                let base = f(i - 1, c - 1) + s(i, c_cur + 1);
                best = min_with_split(
                    best,
                    base,
                    &self.old[i - 1],
                    &self.cand[c - 1],
                    &self.cand[c],
                );
            }
        }
        if best > cap {
            return None;
        }
        Some(best as f64 / norm as f64)
    }
}

/// [`forward_column`] for the rows that can be at most `limit`: rows before
/// `r0` are above it, and so are rows after `r1` once the column's own
/// chain (deleting old spans) passes it; those rows are set to
/// `limit + 1`. Values at most `limit` are exact; the others stay above
/// `limit`. Returns the first and last row at most `limit`
/// (`(usize::MAX, 0)` when none).
#[allow(clippy::too_many_arguments)]
fn forward_column_band(
    old: &[SpanGeom],
    new: &[SpanGeom],
    j: usize,
    t: &mut [u64],
    base: usize,
    r0: usize,
    r1: usize,
    limit: u64,
) -> (usize, usize) {
    let n = old.len();
    let h = n + 1;
    let over = limit + 1;
    let mut first = usize::MAX;
    let mut last = 0;
    let start = r0.min(n + 1);
    t[base..base + start].fill(over);
    let mut i = start;
    // For column j ≥ 1, the displacements of row i − 1's old span to the
    // new span `new[j − 1]` are shared by the substitute, merge and split
    // candidates of neighbouring rows: `ds_prev` is the start displacement
    // of the previous row's old span (the first old span of a merge).
    let nw = j.checked_sub(1).map(|k| new[k]);
    let nw2 = j.checked_sub(2).map(|k| new[k]);
    let mut ds_prev = match nw {
        Some(nw) if start >= 2 => manhattan(old[start - 2].start, nw.start),
        _ => 0,
    };
    while i <= n {
        let mut best;
        if i == 0 && j == 0 {
            best = 0;
        } else if let Some(nw) = nw {
            let prev = base - h;
            best = t[prev + i] + nw.len as u64;
            if i > 0 {
                let o1 = &old[i - 1];
                best = best.min(t[base + i - 1] + o1.len as u64);
                let ds = manhattan(o1.start, nw.start);
                let de = manhattan(o1.end, nw.end);
                best = best.min(t[prev + i - 1] + ds + de);
                if i > 1 {
                    // Merge old[i − 2], old[i − 1] into nw.
                    let outer = t[prev + i - 2] + ds_prev + de;
                    if outer < best
                        && let Some(c) = cheapest_cut(&nw, old[i - 2].end, o1.start)
                    {
                        best = best.min(outer + c);
                    }
                }
                if let Some(nw2) = nw2 {
                    // Split old[i − 1] into nw2, nw.
                    let outer = t[prev - h + i - 1] + manhattan(o1.start, nw2.start) + de;
                    if outer < best
                        && let Some(c) = cheapest_cut(o1, nw2.end, nw.start)
                    {
                        best = best.min(outer + c);
                    }
                }
                ds_prev = ds;
            }
        } else {
            // Column 0: only deletions.
            best = t[base + i - 1] + old[i - 1].len as u64;
        }
        if best <= limit {
            first = first.min(i);
            last = i;
            t[base + i] = best;
        } else {
            t[base + i] = over;
            if i >= r1 {
                i += 1;
                break;
            }
        }
        i += 1;
    }
    if i <= n {
        t[base + i..base + h].fill(over);
    }
    (first, last)
}

/// Column `j` of the forward table of `old` → `new` into `t[base..]`
/// (rows `0..=old.len()`); columns `j − 1` and `j − 2` must be at
/// `base − h` and `base − 2h`.
fn forward_column(old: &[SpanGeom], new: &[SpanGeom], j: usize, t: &mut [u64], base: usize) {
    forward_column_band(old, new, j, t, base, 0, old.len(), u64::MAX / 4);
}

#[cfg(test)]
mod reset_tests {
    use super::*;

    #[test]
    fn reset_after_local_changes_equals_a_fresh_state() {
        let mut next = crate::optimize::test_rng(3);
        let walk = |n: usize, next: &mut dyn FnMut(u64) -> u64| {
            crate::optimize::test_walk(Pixel::new(0, 0), n, next)
        };
        let mut shared_checked = 0;
        for _ in 0..80 {
            let n = 3 + next(14) as usize;
            let old = walk(n, &mut next);
            let prev = TemporalRef::new(&old);
            let mut cur = walk(3 + next(14) as usize, &mut next);
            let mut state = TemporalState::new(&prev, &cur);
            let mut prev_cur = cur.clone();
            for _ in 0..12 {
                // A local change: one pixel moved, removed or inserted.
                let i = next(cur.len() as u64) as usize;
                match next(3) {
                    0 => cur[i] = cur[i].offset(0, 1),
                    1 if cur.len() > 2 => {
                        cur.remove(i);
                    }
                    _ => cur.insert(i, cur[i].offset(1, 0)),
                }
                // Candidates against the state: the banded evaluation is
                // the exact value whenever it is at most the cap, and
                // refuses only when the value is above it.
                let mut cand = cur.clone();
                let k = next(cand.len() as u64) as usize;
                cand[k] = cand[k].offset(1, 1);
                let exact = temporal_energy(&old, &cand);
                assert_eq!(state.evaluate(&cand), exact);
                for max in [0.0, exact * 0.5, exact - 1e-12, exact, exact + 1e-3, 2.0] {
                    match state.evaluate_below(&cand, max) {
                        Some(v) => assert_eq!(v.to_bits(), exact.to_bits()),
                        None => assert!(exact > max, "{exact} <= {max} refused"),
                    }
                }
                assert_eq!(state.evaluate_below(&cand, exact), Some(exact));
                // A candidate sharing a prefix and a suffix with the line
                // the state describes, through the span-reusing path.
                let base = state.cur_px;
                if base == prev_cur.len() && base > 0 {
                    let a = next(base as u64 + 1) as usize;
                    let b = next((base - a) as u64 + 1) as usize;
                    let mut mixed = prev_cur[..a].to_vec();
                    let from = mixed.last().map_or(Pixel::new(0, 0), |p| p.offset(1, 0));
                    let extra = walk(1 + next(4) as usize, &mut next);
                    mixed.extend(extra.iter().map(|p| p.offset(from.x, from.y + 1)));
                    mixed.extend_from_slice(&prev_cur[base - b..]);
                    let sa = prev_cur
                        .iter()
                        .zip(&mixed)
                        .take_while(|(x, y)| x == y)
                        .count();
                    let sb = prev_cur
                        .iter()
                        .rev()
                        .zip(mixed.iter().rev())
                        .take(base.min(mixed.len()) - sa)
                        .take_while(|(x, y)| x == y)
                        .count();
                    let want = temporal_energy(&old, &mixed);
                    assert_eq!(
                        state.evaluate_shared(&mixed, (sa, sb), f64::INFINITY),
                        Some(want)
                    );
                    shared_checked += 1;
                }
                state.reset(&cur);
                prev_cur = cur.clone();
                let fresh = TemporalState::new(&prev, &cur);
                assert_eq!(state.fwd, fresh.fwd);
                assert_eq!(state.bwd, fresh.bwd);
                assert_eq!(state.current(), temporal_energy(&old, &cur));
            }
        }
        assert!(shared_checked > 500, "{shared_checked}");
    }
}
