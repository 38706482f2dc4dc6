//! Algorithm 1 on one frame: individual line optimization, then junction
//! optimization (paper §4.2, Figures 11 and 12).

use rayon::prelude::*;

use super::metrics::extrema::{Axis, AxisExtrema, Extremum};
use super::metrics::spiky::extremum_cost;
use super::metrics::temporal::TemporalState;
use super::metrics::{LineEnergy, LineReference, TemporalRef, Weights, jaggy, line_energy};
use super::operators::{Ctx, Grid, Op, OwnIndex, RingCache, candidates, candidates_at};
use super::topology::{LineState, Topology};
use crate::geom::{Pixel, Point, distance_to_polyline};
use crate::raster::FrameLines;

/// A decrease smaller than this is no decrease (floating-point noise).
pub const MIN_DECREASE: f64 = 1e-12;
/// Margin (pixels) of the working grid around the frame's lines and
/// references: new pixels stay inside it.
pub const GRID_MARGIN: i32 = 4;
/// Junction pass: after moving a junction, its lines are re-optimized at
/// path positions within this many steps of the junction: a re-route
/// changes at most [`REROUTE_REACH`] pixels next to it, and the rest of each
/// line is already at a local minimum of the line pass.
pub const JUNCTION_WINDOW: usize = 3;
/// Line pass: how many of a greedy step's best candidates are scored first
/// in the next step (see `greedy_line`).
const SEEDS: usize = 3;
/// Line pass: a greedy step with this many candidates scores them in
/// parallel, in chunks of [`CANDIDATE_CHUNK`] (only with more than one
/// thread; the choice is the same).
const PARALLEL_CANDIDATES: usize = 96;
const CANDIDATE_CHUNK: usize = 24;
/// Line pass: from this many pixels on, a line's legality checks read an
/// index of its pixels ([`OwnIndex`]) instead of walking the path.
const INDEXED_LEGALITY: usize = 32;
/// Transplants: how far (pixels, Euclidean) a transplanted pixel may be
/// from this frame's reference polyline.
pub const TRANSPLANT_REACH: f64 = 1.0;
/// Junction pass: how many pixels next to a junction a re-route may drop.
pub const REROUTE_REACH: usize = 3;

/// Energy of one line against its fixed references.
#[derive(Clone, Copy, Debug)]
pub struct LineProblem<'a> {
    pub reference: &'a LineReference,
    pub previous: Option<&'a TemporalRef>,
    /// The same line in the next frame, in the refinement sweep (the
    /// second `E_tc` term of the sequence objective that involves this
    /// frame, see the module doc of [`super`]); `None` in the forward pass.
    pub next: Option<&'a TemporalRef>,
    pub weights: &'a Weights,
}

impl LineProblem<'_> {
    pub fn energy(&self, pixels: &[Pixel]) -> f64 {
        line_energy(pixels, self.reference, self.previous, self.weights) + self.next_term(pixels)
    }

    /// `w_tc E_tc` against the next frame (0 without one).
    pub fn next_term(&self, pixels: &[Pixel]) -> f64 {
        self.next
            .map_or(0.0, |n| self.weights.tc * n.evaluate(pixels))
    }
}

/// Scores candidates of one line: the same value as
/// [`LineProblem::energy`] (the terms are summed in the same order), with
/// coverage and the temporal term evaluated incrementally around the
/// current line (cached running sums, [`TemporalState`]), and the terms
/// computed cheapest first so that a candidate whose partial sum (all
/// terms are non-negative) is already certainly above the bound is dropped
/// without the rest (see [`LineEval::energy`]).
#[derive(Clone, Debug)]
pub struct LineEval<'a> {
    problem: LineProblem<'a>,
    temporal: Option<TemporalState>,
    /// The same for the next frame (refinement sweep).
    temporal_next: Option<TemporalState>,
    /// Step codes of the path, for `E_so`.
    steps: Vec<u8>,
    /// The current line's extrema per axis, and a candidate's with their
    /// `E_qs` costs.
    axes: [AxisExtrema; 2],
    found: Vec<(Extremum, f64)>,
    cuts: Vec<(usize, usize)>,
    /// The current line's `E_qj` triplet counts per stretch.
    stretches: jaggy::StretchCounts,
    /// The current line, its pixels' `E_sc` terms and their running sums
    /// (`prefix[k]` = the sum of the first `k`).
    current: Vec<Pixel>,
    terms: Vec<f64>,
    prefix: Vec<f64>,
}

impl<'a> LineEval<'a> {
    pub fn new(problem: LineProblem<'a>, current: &[Pixel]) -> Self {
        let mut e = LineEval {
            temporal: problem.previous.map(|p| TemporalState::new(p, current)),
            temporal_next: problem.next.map(|p| TemporalState::new(p, current)),
            problem,
            steps: Vec::new(),
            axes: [
                AxisExtrema::new(Axis::Vertical),
                AxisExtrema::new(Axis::Horizontal),
            ],
            found: Vec::new(),
            cuts: Vec::new(),
            stretches: jaggy::StretchCounts::default(),
            current: Vec::new(),
            terms: Vec::new(),
            prefix: Vec::new(),
        };
        e.keep(current);
        e
    }

    /// The current line changed.
    pub fn reset(&mut self, current: &[Pixel]) {
        if let Some(t) = &mut self.temporal {
            t.reset(current);
        }
        if let Some(t) = &mut self.temporal_next {
            t.reset(current);
        }
        self.keep(current);
    }

    /// Caches the current line's coverage terms and their running sums.
    fn keep(&mut self, current: &[Pixel]) {
        let r = self.problem.reference;
        for ax in &mut self.axes {
            ax.set(current, |e| extremum_cost(e, r.spiky.matching(e)));
        }
        self.stretches.set(current);
        let c = &self.problem.reference.coverage;
        self.current.clear();
        self.current.extend_from_slice(current);
        self.terms.clear();
        self.terms.extend(current.iter().map(|&p| c.term(p)));
        self.prefix.clear();
        self.prefix.push(0.0);
        let mut acc = 0.0;
        for t in &self.terms {
            acc += t;
            self.prefix.push(acc);
        }
    }

    /// How many pixels `pixels` shares with the current line at its start
    /// and, after those, at its end.
    fn shared(&self, pixels: &[Pixel]) -> (usize, usize) {
        let (n, m) = (self.current.len(), pixels.len());
        let a = self
            .current
            .iter()
            .zip(pixels)
            .take_while(|(x, y)| x == y)
            .count();
        let b = self
            .current
            .iter()
            .rev()
            .zip(pixels.iter().rev())
            .take(n.min(m) - a)
            .take_while(|(x, y)| x == y)
            .count();
        (a, b)
    }

    /// `E_sc` of `pixels`, bit for bit [`super::metrics::CoverageRef::evaluate`]
    /// (the same additions in the same order): the running sum of the
    /// prefix shared with the current line is taken from the cache, the
    /// terms of the shared suffix too.
    fn coverage(&self, pixels: &[Pixel], (a, b): (usize, usize)) -> f64 {
        let (n, m) = (self.current.len(), pixels.len());
        if m == 0 {
            return 0.0;
        }
        let c = &self.problem.reference.coverage;
        let mut sum = self.prefix[a];
        for &p in &pixels[a..m - b] {
            sum += c.term(p);
        }
        for t in &self.terms[n - b..] {
            sum += t;
        }
        sum / m as f64
    }

    /// The energy of `pixels`, or `None` when it is certainly not below
    /// `bound`.
    pub fn energy(&mut self, pixels: &[Pixel], bound: f64) -> Option<f64> {
        let w = self.problem.weights;
        let r = self.problem.reference;
        // Early outs on partial sums: the local terms first (coverage and
        // the extrema terms), then shape, then the temporal terms, which
        // only compute their table cells that fit in the room left. With
        // non-negative weights every term only adds, so once a partial sum
        // passes `cut` (the bound plus a margin far above the rounding of
        // these few additions, whatever their order) the total, summed in
        // the canonical order below, is certainly above `bound` too.
        let prune = w.so >= 0.0 && w.sc >= 0.0 && w.qs >= 0.0 && w.qj >= 0.0 && w.tc >= 0.0;
        let cut = bound + 1e-9 * (1.0 + bound.abs());
        let shared = self.shared(pixels);
        let sc = self.coverage(pixels, shared);
        // E_qs and E_qj share the extrema (same order and arithmetic as
        // `SpikyRef::evaluate` and `jaggy_energy`); only those near the
        // pixels not shared with the current line are found again.
        self.found.clear();
        for ax in &mut self.axes {
            ax.candidate(
                pixels,
                shared.0,
                shared.1,
                |e| extremum_cost(e, r.spiky.matching(e)),
                &mut self.found,
            );
        }
        let qs = self.found.iter().fold(0.0, |acc, (_, c)| acc + c);
        self.cuts.clear();
        self.cuts
            .extend(self.found.iter().map(|(e, _)| (e.first, e.last)));
        let qj = self.stretches.count(pixels, &mut self.cuts, shared) as f64
            / r.initial_spans.max(1) as f64;
        let local = w.sc * sc + w.qs * qs + w.qj * qj;
        if prune && local > cut {
            return None;
        }
        // The largest `E_tc` that could still bring the total under `cut`.
        let room = |spent: f64| {
            if prune && w.tc > 0.0 {
                (cut - spent) / w.tc
            } else {
                f64::INFINITY
            }
        };
        let so = r.shape.evaluate_with(pixels, &mut self.steps);
        let partial = w.so * so + w.sc * sc + w.qs * qs + w.qj * qj;
        if partial > bound + 1e-9 {
            return None;
        }
        let tc = match self.temporal.as_mut() {
            Some(t) => Some(t.evaluate_shared(pixels, shared, room(partial))?),
            None => None,
        };
        let terms = LineEnergy { so, sc, qs, qj, tc };
        let total = terms.total(w);
        // With non-negative weights `total + next ≥ total` (a rounded sum of
        // non-negative terms never drops), so the second temporal term of
        // the refinement sweep is skipped when `total` already exceeds the
        // bound (such a candidate is never taken; at equality it is
        // computed, for the tie rule of `greedy_line`).
        let Some(t) = self.temporal_next.as_mut() else {
            return Some(total);
        };
        if w.tc >= 0.0 && total > bound {
            return None;
        }
        Some(total + w.tc * t.evaluate_shared(pixels, shared, room(total))?)
    }
}

/// The greedy loop of Algorithm 1 (lines 9–12) on one line: apply the
/// legal operator with the largest decrease of the line's energy (the first
/// in [`candidates`] order on ties) until none decreases it. `eval` scores
/// candidates and must describe `state`'s pixels (it is kept up to date and
/// describes the final line on return). `window` restricts the operators to
/// positions near a pixel (junction pass). Returns the energy after every
/// applied step (the last is the final energy; empty when nothing changed).
pub fn greedy_line(
    state: &mut LineState,
    eval: &mut LineEval<'_>,
    grid: &Grid,
    baseline: &[Pixel],
    mut energy: f64,
    window: Option<(Pixel, usize)>,
    evaluations: &mut usize,
) -> Vec<f64> {
    let mut steps = Vec::new();
    if state.frozen {
        return steps;
    }
    let mut ops = Vec::new();
    let mut buf = Vec::new();
    let mut near: Vec<usize> = Vec::new();
    let mut order: Vec<usize> = Vec::new();
    let mut scored: Vec<(f64, usize)> = Vec::new();
    let mut seeds: Vec<Op> = Vec::new();
    // The other lines' occupancy, `grid` less one count per distinct
    // `baseline` pixel: the counts [`Ctx::others`] derives from `grid` and
    // `baseline`, so the legality checks below run against it with an
    // empty baseline (no search of `baseline` per lookup).
    let mut others = grid.clone();
    others.apply(baseline, true);
    // Rule 3's rings against `others`, computed once per pixel for the run
    // (not for a junction try's few windowed candidates, where making the
    // cache costs more than it saves).
    let mut rings = window.is_none().then(|| RingCache::new(&others));
    // Made on first use (short lines never need it).
    let mut own: Option<OwnIndex> = None;
    let max_steps = 8 * state.pixels.len() + 64;
    while steps.len() < max_steps {
        match window {
            None => candidates(&state.pixels, &state.fixed, state.closed, &mut ops),
            Some((centre, radius)) => {
                // The operators at the path positions within `radius` of an
                // occurrence of `centre`, in the same order as `candidates`.
                near.clear();
                let n = state.pixels.len();
                for (c, _) in state
                    .pixels
                    .iter()
                    .enumerate()
                    .filter(|(_, p)| **p == centre)
                {
                    near.extend(c.saturating_sub(radius)..(c + radius + 1).min(n));
                }
                near.sort_unstable();
                near.dedup();
                candidates_at(&state.pixels, &state.fixed, state.closed, &near, &mut ops);
            }
        }
        let ctx = Ctx {
            grid: &others,
            baseline: &[],
            junctions: &state.junction_pixels,
            closed: state.closed,
            shared: None,
            leash: None,
        };
        if let Some(r) = &mut rings {
            r.fill(&ctx, &state.pixels, &ops);
        }
        // The chosen operator is the first in `ops` order among those of
        // least energy below `energy − MIN_DECREASE`. Candidates are scored
        // in any order (the bound only drops candidates certainly above the
        // best so far), so the previous step's runners-up go first: one of
        // them is usually this step's best, and the tight bound it gives
        // lets the other candidates stop early in `LineEval::energy`.
        order.clear();
        for seed in &seeds {
            if let Some(k) = ops.iter().position(|op| op == seed)
                && !order.contains(&k)
            {
                order.push(k);
            }
        }
        let first = order.len();
        for k in 0..ops.len() {
            if !order[..first].contains(&k) {
                order.push(k);
            }
        }
        // Long lines check rules 2 and 4 in an index of their pixels;
        // short ones walk the path (cheaper than indexing it).
        let indexed = state.pixels.len() >= INDEXED_LEGALITY && {
            let index = own.get_or_insert_with(|| OwnIndex::new(&others));
            index.set_path(&state.pixels);
            index.unique()
        };
        let scorer = Scorer {
            ctx: &ctx,
            path: &state.pixels,
            ops: &ops,
            own: own.as_ref().filter(|_| indexed),
            rings: rings.as_ref(),
            energy,
        };
        scored.clear();
        let mut best;
        if rayon::current_num_threads() > 1 && order.len() >= PARALLEL_CANDIDATES {
            // The runners-up first, for a bound; then the rest in fixed
            // chunks in parallel, each from that bound (a weaker bound only
            // scores more candidates: the choice is the same).
            let (b0, n0) = scorer.score(&order[..first], None, eval, &mut buf, &mut scored);
            *evaluations += n0;
            best = b0;
            let parts: Vec<Scored> = order[first..]
                .par_chunks(CANDIDATE_CHUNK)
                .map_init(
                    || (eval.clone(), Vec::new()),
                    |(ev, buf), chunk| {
                        let mut sc = Vec::new();
                        let (b, n) = scorer.score(chunk, b0, ev, buf, &mut sc);
                        (b, n, sc)
                    },
                )
                .collect();
            for (b, n, sc) in parts {
                *evaluations += n;
                scored.extend(sc);
                if let Some((e, k)) = b
                    && best.is_none_or(|(be, bk)| e < be || (e == be && k < bk))
                {
                    best = Some((e, k));
                }
            }
        } else {
            let (b, n) = scorer.score(&order, None, eval, &mut buf, &mut scored);
            *evaluations += n;
            best = b;
        }
        let Some((e, k)) = best else { break };
        let op = ops[k];
        // The runners-up of this step, carried to the next step's
        // positions (operators next to the change are dropped: they are
        // regenerated anyway).
        scored.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (at, delta) = (op.index(), op.len_change());
        seeds.clear();
        seeds.extend(
            scored
                .iter()
                .filter(|s| s.1 != k)
                .filter_map(|s| ops[s.1].moved(at, delta))
                .take(SEEDS),
        );
        op.apply(&state.pixels, &mut buf);
        std::mem::swap(&mut state.pixels, &mut buf);
        op.apply_fixed(&mut state.fixed);
        eval.reset(&state.pixels);
        energy = e;
        steps.push(e);
    }
    steps
}

/// The best candidate of a greedy step so far: its energy and position.
type Best = Option<(f64, usize)>;

/// What a chunk of candidates gave: its best, its number of legal
/// operators, and the candidates scored in full.
type Scored = (Best, usize, Vec<(f64, usize)>);

/// Scores the candidates of one greedy step (see [`greedy_line`]).
struct Scorer<'s> {
    ctx: &'s Ctx<'s>,
    path: &'s [Pixel],
    ops: &'s [Op],
    /// The index of `path` when rules 2 and 4 read it.
    own: Option<&'s OwnIndex>,
    /// Rule 3's rings of every candidate's new pixels.
    rings: Option<&'s RingCache>,
    /// The line's energy now.
    energy: f64,
}

impl Scorer<'_> {
    /// Scores the legal operators `ops[k]`, `k` in `order`, starting from
    /// `best` (energy and position of the best so far): returns the best
    /// (least energy below `energy − MIN_DECREASE`, then least position)
    /// and the number of legal operators; every candidate scored in full is
    /// pushed to `scored`.
    fn score(
        &self,
        order: &[usize],
        mut best: Best,
        eval: &mut LineEval<'_>,
        buf: &mut Vec<Pixel>,
        scored: &mut Vec<(f64, usize)>,
    ) -> (Best, usize) {
        let mut legal = 0;
        for &k in order {
            let op = &self.ops[k];
            let rings = self.rings;
            if !self.ctx.may_be_ok_with(self.path, op, rings) {
                continue;
            }
            match self.own {
                Some(own) => {
                    if !self.ctx.op_ok_indexed_with(self.path, op, own, rings) {
                        continue;
                    }
                    op.apply(self.path, buf);
                }
                None => {
                    let new = op.apply(self.path, buf);
                    if !self.ctx.op_ok_with(buf, &new, rings) {
                        continue;
                    }
                }
            }
            legal += 1;
            let bound = best.map_or(self.energy - MIN_DECREASE, |(b, _)| b);
            let Some(e) = eval.energy(buf, bound) else {
                continue;
            };
            if e < self.energy - MIN_DECREASE
                && best.is_none_or(|(b, bk)| e < b || (e == b && k < bk))
            {
                best = Some((e, k));
            }
            scored.push((e, k));
        }
        (best, legal)
    }
}

fn sorted(pixels: &[Pixel]) -> Vec<Pixel> {
    let mut v = pixels.to_vec();
    v.sort_unstable();
    v.dedup();
    v
}

/// Whether `state`'s pixels that are not in `baseline` are all legal
/// against `grid` (which counts `baseline` for this line).
fn path_ok(state: &LineState, grid: &Grid, baseline: &[Pixel]) -> bool {
    let ctx = Ctx {
        grid,
        baseline,
        junctions: &state.junction_pixels,
        closed: state.closed,
        shared: None,
        leash: None,
    };
    state
        .pixels
        .iter()
        .enumerate()
        .filter(|(_, p)| baseline.binary_search(p).is_err())
        .all(|(k, &q)| ctx.new_pixel_ok(&state.pixels, k, q))
}

/// What happened in one frame.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FrameTrace {
    /// `E(s_n)` (eq. 6, all lines) before optimization and after every
    /// applied operator and accepted junction move, in order.
    pub energy: Vec<f64>,
    /// Operators applied in the line pass.
    pub line_steps: usize,
    /// Lines optimized against a stale snapshot whose result clashed with
    /// an earlier line and were re-run in line order.
    pub reruns: usize,
    /// Junction moves accepted.
    pub junction_moves: usize,
    /// Lines left exactly as rasterized (exact translations of the source).
    pub frozen_lines: usize,
    /// `E(s_n)` of the initial raster, before the width repair.
    pub initial_energy: f64,
    /// Width repairs: operators applied, before the line pass, to break a
    /// 2×2 block of line pixels that the initial raster already had.
    pub repairs: usize,
    /// Candidate line energies computed in the line pass and in the
    /// junction pass (a measure of the work done).
    pub line_evaluations: usize,
    /// Transplants applied (stretches of a line taken from a neighbouring
    /// frame).
    pub transplants: usize,
    pub junction_evaluations: usize,
}

/// Optimizes one frame. `previous` is the already optimized previous frame
/// (none for the first frame: no temporal term).
pub fn optimize_frame(
    frame: &FrameLines,
    refs: &[LineReference],
    topology: &Topology,
    previous: Option<&FrameLines>,
    options: &super::Options,
) -> (Vec<LineState>, Vec<Pixel>, FrameTrace) {
    refine_frame(
        frame,
        refs,
        frame,
        topology,
        (previous, None),
        None,
        options,
    )
}

/// The references of every line of `frame` (built once per frame and
/// shared by the forward pass and the refinement sweep).
pub fn references(frame: &FrameLines) -> Vec<LineReference> {
    frame
        .references
        .iter()
        .zip(&frame.lines)
        .map(|(r, l)| LineReference::new(r, &l.pixels))
        .collect()
}

/// Optimizes one frame starting from the lines and junctions of `start`
/// (the initial raster `frame` in the forward pass, the frame's optimized
/// lines in the refinement sweep), with temporal terms against `previous`
/// and `next` (module doc of [`super`]). The references, the initial span
/// counts of `E_qj` and the junctions' home pixels stay those of `frame`.
/// With `active`, only the lines it marks may move (the others are held
/// like frozen lines: a later refinement sweep re-optimizes only the lines
/// whose neighbours changed, module doc of [`super`]).
pub fn refine_frame(
    frame: &FrameLines,
    refs: &[LineReference],
    start: &FrameLines,
    topology: &Topology,
    (previous, next): (Option<&FrameLines>, Option<&FrameLines>),
    active: Option<&[bool]>,
    options: &super::Options,
) -> (Vec<LineState>, Vec<Pixel>, FrameTrace) {
    let weights = &options.weights;
    let m_count = frame
        .lines
        .len()
        .min(start.lines.len())
        .min(refs.len())
        .min(topology.lines.len());
    let reach = if options.keep_reach {
        super::topology::reach(&frame.references)
    } else {
        None
    };
    let mut states: Vec<LineState> = (0..m_count)
        .map(|m| {
            let mut state =
                LineState::new(&topology.lines[m], &start.lines[m].pixels, &start.junctions);
            if let Some(reference) = frame.references.get(m) {
                state.pin_tips(reference, reach);
            }
            if active.is_some_and(|a| !a.get(m).copied().unwrap_or(true)) {
                state.frozen = true;
            }
            state
        })
        .collect();
    let mut junctions = start.junctions.clone();
    let temporal: Vec<Option<TemporalRef>> = (0..m_count)
        .map(|m| {
            previous
                .and_then(|p| p.lines.get(m))
                .map(|l| TemporalRef::new(&l.pixels))
        })
        .collect();
    let temporal_next: Vec<Option<TemporalRef>> = (0..m_count)
        .map(|m| {
            next.and_then(|p| p.lines.get(m))
                .map(|l| TemporalRef::new(&l.pixels))
        })
        .collect();
    let problem = |m: usize| LineProblem {
        reference: &refs[m],
        previous: temporal[m].as_ref(),
        next: temporal_next[m].as_ref(),
        weights,
    };
    let mut grid = frame_grid(frame);
    for s in &states {
        grid.apply(&s.pixels, false);
    }
    let mut energies: Vec<f64> = (0..m_count)
        .map(|m| problem(m).energy(&states[m].pixels))
        .collect();
    let initial_energy = energies.iter().sum();
    let repairs = repair_width(&mut states, &mut grid, &problem);
    if repairs > 0 {
        energies = (0..m_count)
            .map(|m| problem(m).energy(&states[m].pixels))
            .collect();
    }
    let mut trace = FrameTrace {
        energy: vec![energies.iter().sum()],
        frozen_lines: states.iter().filter(|s| s.frozen).count(),
        initial_energy,
        repairs,
        ..FrameTrace::default()
    };
    let mut total = trace.energy[0];

    // Individual line optimization: every line against the same snapshot,
    // in parallel; then, in line order, keep a result if it is still legal
    // against the lines already updated, else re-run that line serially.
    let snapshot = &grid;
    // Each line's scorer is kept (it describes the line as the pass leaves
    // it) for the transplant step.
    let results: Vec<(LineState, Vec<f64>, usize, Option<LineEval>)> = (0..m_count)
        .into_par_iter()
        .map(|m| {
            let mut s = states[m].clone();
            if s.frozen {
                return (s, Vec::new(), 0, None);
            }
            let base = sorted(&s.pixels);
            let mut evals = 0;
            let mut eval = LineEval::new(problem(m), &s.pixels);
            let steps = greedy_line(
                &mut s,
                &mut eval,
                snapshot,
                &base,
                energies[m],
                None,
                &mut evals,
            );
            (s, steps, evals, Some(eval))
        })
        .collect();
    let mut scorers: Vec<Option<LineEval>> = Vec::with_capacity(m_count);
    for (m, (mut s, mut steps, evals, mut eval)) in results.into_iter().enumerate() {
        trace.line_evaluations += evals;
        if steps.is_empty() {
            scorers.push(eval);
            continue;
        }
        let base = sorted(&states[m].pixels);
        if !path_ok(&s, &grid, &base) {
            trace.reruns += 1;
            s = states[m].clone();
            let mut fresh = LineEval::new(problem(m), &s.pixels);
            steps = greedy_line(
                &mut s,
                &mut fresh,
                &grid,
                &base,
                energies[m],
                None,
                &mut trace.line_evaluations,
            );
            eval = Some(fresh);
        }
        scorers.push(eval);
        for e in &steps {
            total += e - energies[m];
            energies[m] = *e;
            trace.energy.push(total);
        }
        trace.line_steps += steps.len();
        grid.apply(&states[m].pixels, true);
        grid.apply(&s.pixels, false);
        states[m] = s;
    }

    // Transplants: stretches of a line taken from the same line in a
    // neighbouring frame, then the line pass again on that line.
    let donors: Vec<&FrameLines> = previous.into_iter().chain(next).collect();
    transplant_pass(
        frame,
        &donors,
        &mut scorers,
        &mut states,
        &mut grid,
        &mut energies,
        &mut total,
        &mut trace,
        &problem,
    );

    // Junction optimization.
    let lines_at: Vec<Vec<usize>> = (0..junctions.len()).map(|j| topology.lines_at(j)).collect();
    let movable = |j: usize, states: &[LineState]| {
        !lines_at[j].is_empty()
            && lines_at[j]
                .iter()
                .all(|&m| m < states.len() && !states[m].frozen && !states[m].closed)
    };
    let mut queue: std::collections::VecDeque<usize> = (0..junctions.len()).collect();
    let mut queued = vec![true; junctions.len()];
    let max_moves = 16 * junctions.len() + 16;
    while let Some(j) = queue.pop_front() {
        queued[j] = false;
        if trace.junction_moves >= max_moves || !movable(j, &states) {
            continue;
        }
        let from = junctions[j];
        // A junction stays within one pixel of its rasterized position (the
        // rounded deformed junction point): "perturb its location in a
        // 8-connected neighborhood".
        let home = frame.junctions[j];
        let old_sum: f64 = lines_at[j].iter().map(|&m| energies[m]).sum();
        // Scorers of the junction's lines as they are (carried from the line
        // pass, the transplants and accepted moves: a scorer's tables depend
        // only on its line, so it equals a fresh one); each try re-targets a
        // copy to its re-routed line (only the changed table columns are
        // recomputed).
        for &m in &lines_at[j] {
            if scorers[m].is_none() {
                scorers[m] = Some(LineEval::new(problem(m), &states[m].pixels));
            }
        }
        let at_scorers: Vec<&LineEval> = lines_at[j]
            .iter()
            .filter_map(|&m| scorers[m].as_ref())
            .collect();
        if at_scorers.len() != lines_at[j].len() {
            continue;
        }
        let tries: Vec<Option<JunctionMove>> = from
            .neighbours8()
            .into_par_iter()
            .map(|to| {
                if to.chebyshev(home) > 1 {
                    return None;
                }
                try_move(
                    &states,
                    &lines_at[j],
                    &at_scorers,
                    &grid,
                    from,
                    to,
                    &problem,
                )
            })
            .collect();
        let mut best: Option<JunctionMove> = None;
        for t in tries.into_iter().flatten() {
            trace.junction_evaluations += t.evaluations;
            if t.sum < old_sum - MIN_DECREASE && best.as_ref().is_none_or(|b| t.sum < b.sum) {
                best = Some(t);
            }
        }
        let Some(mv) = best else { continue };
        for (&m, (s, e, eval)) in lines_at[j].iter().zip(mv.lines) {
            grid.apply(&states[m].pixels, true);
            grid.apply(&s.pixels, false);
            total += e - energies[m];
            energies[m] = e;
            states[m] = s;
            scorers[m] = Some(eval);
        }
        trace.energy.push(total);
        trace.junction_moves += 1;
        junctions[j] = mv.to;
        for &m in &lines_at[j] {
            for k in topology.lines[m].junctions() {
                if !queued[k] {
                    queued[k] = true;
                    queue.push_back(k);
                }
            }
        }
    }
    (states, junctions, trace)
}

/// Makes the lines one pixel wide where the initial raster is not (two
/// lines, or one, rasterized side by side into a 2×2 block of line pixels):
/// while a block is left, among the legal operators of the non-frozen lines
/// that take one of the block's pixels out of the block, the one giving the
/// lowest energy of its line is applied (lines in order, then [`candidates`]
/// order, on ties), even if it raises the energy — one pixel width is a
/// constraint of the result, not a term of eq. 6. A block no operator can
/// break is left. Returns the operators applied.
fn repair_width<'a>(
    states: &mut [LineState],
    grid: &mut Grid,
    problem: &impl Fn(usize) -> LineProblem<'a>,
) -> usize {
    let mut repairs = 0;
    let mut stuck: Vec<Pixel> = Vec::new();
    let mut ops = Vec::new();
    let mut buf = Vec::new();
    for _ in 0..4 * states.len() + 16 {
        // The first block in row-major order of its top-left pixel.
        let mut blocks: Vec<Pixel> = states
            .iter()
            .flat_map(|s| s.pixels.iter().copied())
            .filter(|p| {
                grid.count(p.offset(1, 0)) > 0
                    && grid.count(p.offset(0, 1)) > 0
                    && grid.count(p.offset(1, 1)) > 0
            })
            .filter(|p| !stuck.contains(p))
            .collect();
        blocks.sort_by_key(|p| (p.y, p.x));
        let Some(&corner) = blocks.first() else { break };
        let in_block =
            |p: Pixel| (0..=1).contains(&(p.x - corner.x)) && (0..=1).contains(&(p.y - corner.y));
        let mut best: Option<(f64, usize, Op)> = None;
        for (m, s) in states.iter().enumerate() {
            if s.frozen || !s.pixels.iter().any(|p| in_block(*p)) {
                continue;
            }
            let base = sorted(&s.pixels);
            let ctx = Ctx {
                grid,
                baseline: &base,
                junctions: &s.junction_pixels,
                closed: s.closed,
                shared: None,
                leash: None,
            };
            candidates(&s.pixels, &s.fixed, s.closed, &mut ops);
            let before = s.pixels.iter().filter(|p| in_block(**p)).count();
            for op in &ops {
                let new = op.apply(&s.pixels, &mut buf);
                if buf.iter().filter(|p| in_block(**p)).count() >= before || !ctx.op_ok(&buf, &new)
                {
                    continue;
                }
                let e = problem(m).energy(&buf);
                if best.is_none_or(|(b, _, _)| e < b) {
                    best = Some((e, m, *op));
                }
            }
        }
        let Some((_, m, op)) = best else {
            stuck.push(corner);
            continue;
        };
        let s = &mut states[m];
        op.apply(&s.pixels, &mut buf);
        grid.apply(&s.pixels, true);
        grid.apply(&buf, false);
        std::mem::swap(&mut s.pixels, &mut buf);
        op.apply_fixed(&mut s.fixed);
        repairs += 1;
    }
    repairs
}

/// The working grid of a frame: the lines' pixels and references, with a
/// margin.
pub(super) fn frame_grid(frame: &FrameLines) -> Grid {
    let mut min = Pixel::new(i32::MAX, i32::MAX);
    let mut max = Pixel::new(i32::MIN, i32::MIN);
    let mut grow = |p: Pixel| {
        min = Pixel::new(min.x.min(p.x), min.y.min(p.y));
        max = Pixel::new(max.x.max(p.x), max.y.max(p.y));
    };
    for l in &frame.lines {
        l.pixels.iter().for_each(|p| grow(*p));
    }
    for r in &frame.references {
        r.iter()
            .filter(|p| p.is_finite())
            .for_each(|p| grow(p.to_pixel()));
    }
    frame.junctions.iter().for_each(|p| grow(*p));
    if min.x > max.x {
        return Grid::new(Pixel::new(0, 0), Pixel::new(0, 0));
    }
    Grid::new(
        min.offset(-GRID_MARGIN, -GRID_MARGIN),
        max.offset(GRID_MARGIN, GRID_MARGIN),
    )
}

/// A junction move: the new pixel, the new state, energy and scorer of each
/// line at the junction (in `lines_at` order), and their energy sum.
#[derive(Clone, Debug)]
struct JunctionMove<'a> {
    to: Pixel,
    /// Each line's scorer describes its new state.
    lines: Vec<(LineState, f64, LineEval<'a>)>,
    sum: f64,
    evaluations: usize,
}

/// Moves the junction at `from` to `to`: re-routes each of its lines,
/// checks the new pixels, re-optimizes the lines near the junction.
fn try_move<'a>(
    states: &[LineState],
    lines: &[usize],
    scorers: &[&LineEval<'a>],
    grid: &Grid,
    from: Pixel,
    to: Pixel,
    problem: &(impl Fn(usize) -> LineProblem<'a> + Sync),
) -> Option<JunctionMove<'a>> {
    let mut tmp = grid.clone();
    for &m in lines {
        tmp.apply(&states[m].pixels, true);
    }
    // The new junction pixel is free of the other lines and does not touch
    // them.
    if !tmp.contains(to) || tmp.count(to) > 0 || to.neighbours8().iter().any(|r| tmp.count(*r) > 0)
    {
        return None;
    }
    let mut rerouted: Vec<LineState> = Vec::with_capacity(lines.len());
    for &m in lines {
        rerouted.push(reroute(&states[m], from, to)?);
    }
    for s in &rerouted {
        tmp.apply(&s.pixels, false);
    }
    for (&m, s) in lines.iter().zip(&rerouted) {
        let old = sorted(&states[m].pixels);
        let base = sorted(&s.pixels);
        let ctx = Ctx {
            grid: &tmp,
            baseline: &base,
            junctions: &s.junction_pixels,
            closed: s.closed,
            shared: Some(to),
            leash: None,
        };
        // New pixels, and the vacated junction pixel if a re-route kept it.
        let ok = s
            .pixels
            .iter()
            .enumerate()
            .filter(|(_, p)| **p == from || old.binary_search(p).is_err())
            .all(|(k, &q)| ctx.new_pixel_ok(&s.pixels, k, q));
        if !ok {
            return None;
        }
    }
    let mut out = Vec::with_capacity(lines.len());
    let mut sum = 0.0;
    let mut evaluations = 0;
    for ((&m, mut s), scorer) in lines.iter().zip(rerouted).zip(scorers) {
        let base = sorted(&s.pixels);
        let mut eval = (*scorer).clone();
        eval.reset(&s.pixels);
        // The same bits as `problem(m).energy` (see `LineEval`).
        let e0 = eval
            .energy(&s.pixels, f64::INFINITY)
            .unwrap_or_else(|| problem(m).energy(&s.pixels));
        let before = s.pixels.clone();
        let steps = greedy_line(
            &mut s,
            &mut eval,
            &tmp,
            &base,
            e0,
            Some((to, JUNCTION_WINDOW)),
            &mut evaluations,
        );
        let e = steps.last().copied().unwrap_or(e0);
        tmp.apply(&before, true);
        tmp.apply(&s.pixels, false);
        sum += e;
        out.push((s, e, eval));
    }
    Some(JunctionMove {
        to,
        lines: out,
        sum,
        evaluations,
    })
}

/// Re-routes a line whose junction moves from `from` to `to` (an
/// 8-neighbour): on each side of each occurrence of the junction, the path
/// is joined to `to` by dropping up to [`REROUTE_REACH`] free pixels next to
/// the junction (the most that still leaves a pixel 8-adjacent to, or equal
/// to, `to`), or else by one bridging pixel. `None` when neither works.
pub fn reroute(state: &LineState, from: Pixel, to: Pixel) -> Option<LineState> {
    let mut pixels = state.pixels.clone();
    let mut fixed = state.fixed.clone();
    let occurrences: Vec<usize> = (0..pixels.len())
        .filter(|&i| fixed[i] && pixels[i] == from)
        .collect();
    if occurrences.is_empty() {
        return None;
    }
    for &t in occurrences.iter().rev() {
        // Right side first, so the left side's indices stay valid.
        if t + 1 < pixels.len() {
            let chain: Vec<(Pixel, bool)> = (t + 1..pixels.len())
                .map(|i| (pixels[i], fixed[i]))
                .collect();
            let side = reroute_side(to, &chain)?;
            pixels.truncate(t + 1);
            fixed.truncate(t + 1);
            for (p, f) in side {
                pixels.push(p);
                fixed.push(f);
            }
        }
        if t > 0 {
            let chain: Vec<(Pixel, bool)> = (0..t).rev().map(|i| (pixels[i], fixed[i])).collect();
            let side = reroute_side(to, &chain)?;
            let mut new_pixels: Vec<Pixel> = side.iter().rev().map(|s| s.0).collect();
            let mut new_fixed: Vec<bool> = side.iter().rev().map(|s| s.1).collect();
            new_pixels.extend_from_slice(&pixels[t..]);
            new_fixed.extend_from_slice(&fixed[t..]);
            pixels = new_pixels;
            fixed = new_fixed;
        }
    }
    for (p, f) in pixels.iter_mut().zip(&fixed) {
        if *f && *p == from {
            *p = to;
        }
    }
    // A pixel may repeat only where the junction is (a loop back to it),
    // and `to` appears only there.
    if pixels.len() < 2 {
        return None;
    }
    // (The rule below, `p == to || p in pixels[..i]` refused unless at the
    // junction, checked over the pixels sorted with their positions: in
    // each group of equal pixels every occurrence after the first must be
    // at the junction, and `to` anywhere too.)
    let mut order: Vec<(Pixel, usize)> = pixels.iter().copied().zip(0..).collect();
    order.sort_unstable();
    for (k, &(p, i)) in order.iter().enumerate() {
        let at_junction = fixed[i] && p == to;
        let repeat = k > 0 && order[k - 1].0 == p;
        if (p == to || repeat) && !at_junction {
            return None;
        }
    }
    let junction_pixels = state
        .junction_pixels
        .iter()
        .map(|&p| if p == from { to } else { p })
        .collect();
    Some(LineState {
        pixels,
        fixed,
        closed: state.closed,
        junction_pixels,
        frozen: state.frozen,
    })
}

/// One side of a junction: `chain` is the path leaving the junction
/// (pixel, fixed), not including it. Returns the new side.
fn reroute_side(to: Pixel, chain: &[(Pixel, bool)]) -> Option<Vec<(Pixel, bool)>> {
    let reach = REROUTE_REACH.min(chain.len());
    for k in (0..reach).rev() {
        if chain[..k].iter().any(|c| c.1) {
            continue;
        }
        let (p, f) = chain[k];
        if p == to {
            if !f && k + 1 < chain.len() {
                return Some(chain[k + 1..].to_vec());
            }
        } else if p.is_8_neighbour(to) {
            return Some(chain[k..].to_vec());
        }
    }
    let first = chain.first()?.0;
    let bridge = to
        .neighbours8()
        .into_iter()
        .find(|b| b.is_8_neighbour(first) && *b != first)?;
    let mut out = vec![(bridge, false)];
    out.extend_from_slice(chain);
    Some(out)
}

/// The transplant step of [`refine_frame`] (module doc of [`super`]): for
/// each non-frozen line, in line order, the best legal candidate of
/// [`transplants`] from the same line in each donor frame (as it is, and
/// shifted by [`reference_shift`]) is applied while it lowers the line's
/// energy; a line that changed then runs the greedy line pass again.
#[allow(clippy::too_many_arguments)]
fn transplant_pass<'a>(
    frame: &FrameLines,
    sources: &[&FrameLines],
    scorers: &mut [Option<LineEval<'a>>],
    states: &mut [LineState],
    grid: &mut Grid,
    energies: &mut [f64],
    total: &mut f64,
    trace: &mut FrameTrace,
    problem: &impl Fn(usize) -> LineProblem<'a>,
) {
    for m in 0..states.len() {
        if states[m].frozen {
            continue;
        }
        let mut donors: Vec<Vec<Pixel>> = Vec::new();
        for f in sources {
            let Some(l) = f.lines.get(m) else { continue };
            for d in [
                (0, 0),
                reference_shift(&f.references[m], &frame.references[m]),
            ] {
                let q: Vec<Pixel> = l.pixels.iter().map(|p| p.offset(d.0, d.1)).collect();
                if !donors.contains(&q) {
                    donors.push(q);
                }
            }
        }
        let mut changed = false;
        // Scores candidates around the line as it is (same bits as
        // `problem(m).energy`; candidates certainly above the best so far
        // are dropped early, which never changes the choice).
        let mut eval = match scorers.get_mut(m).and_then(Option::take) {
            Some(e) => e,
            None => LineEval::new(problem(m), &states[m].pixels),
        };
        for _ in 0..16 {
            let base = sorted(&states[m].pixels);
            let ctx = Ctx {
                grid,
                baseline: &base,
                junctions: &states[m].junction_pixels,
                closed: states[m].closed,
                shared: None,
                leash: None,
            };
            let mut best: Option<(f64, Vec<Pixel>, Vec<bool>)> = None;
            let mut cands = Vec::new();
            for q in &donors {
                transplants(&states[m].pixels, &states[m].fixed, q, &mut cands);
            }
            let reference = &frame.references[m];
            for (new, fixed, from, to) in cands {
                // The donor's pixels must also be a plausible drawing of
                // this frame's line: each within `TRANSPLANT_REACH` of its
                // reference (a neighbour's stretch where the line moved
                // more is not this frame's shape, whatever it saves in
                // E_tc).
                if !(from..to)
                    .all(|k| distance_to_polyline(new[k].center(), reference) <= TRANSPLANT_REACH)
                    || !(from..to).all(|k| ctx.new_pixel_ok(&new, k, new[k]))
                {
                    continue;
                }
                trace.line_evaluations += 1;
                let bound = best.as_ref().map_or(energies[m] - MIN_DECREASE, |b| b.0);
                let Some(e) = eval.energy(&new, bound) else {
                    continue;
                };
                if e < energies[m] - MIN_DECREASE && best.as_ref().is_none_or(|b| e < b.0) {
                    best = Some((e, new, fixed));
                }
            }
            let Some((e, new, fixed)) = best else { break };
            eval.reset(&new);
            grid.apply(&states[m].pixels, true);
            grid.apply(&new, false);
            states[m].pixels = new;
            states[m].fixed = fixed;
            *total += e - energies[m];
            energies[m] = e;
            trace.energy.push(*total);
            trace.transplants += 1;
            changed = true;
        }
        if changed {
            let base = sorted(&states[m].pixels);
            let mut s = states[m].clone();
            let steps = greedy_line(
                &mut s,
                &mut eval,
                grid,
                &base,
                energies[m],
                None,
                &mut trace.line_evaluations,
            );
            for e in &steps {
                *total += e - energies[m];
                energies[m] = *e;
                trace.energy.push(*total);
            }
            trace.line_steps += steps.len();
            grid.apply(&states[m].pixels, true);
            grid.apply(&s.pixels, false);
            states[m] = s;
        }
        // The scorer describes the line as it is now: the junction pass
        // starts from it.
        if let Some(slot) = scorers.get_mut(m) {
            *slot = Some(eval);
        }
    }
}

/// The whole-pixel shift that best carries a line's reference in another
/// frame onto its reference in this one: the rounded mean displacement of
/// the polyline points.
fn reference_shift(from: &[Point], to: &[Point]) -> (i32, i32) {
    let n = from.len().min(to.len());
    if n == 0 {
        return (0, 0);
    }
    let (mut dx, mut dy) = (0.0, 0.0);
    for (a, b) in from.iter().zip(to) {
        dx += b.x - a.x;
        dy += b.y - a.y;
    }
    let k = n as f64;
    let r = |v: f64| {
        let v = (v / k).round();
        if v.is_finite() {
            v.clamp(-64.0, 64.0) as i32
        } else {
            0
        }
    };
    (r(dx), r(dy))
}

/// The pixels `path` shares with `donor`: `(index in path, index in
/// donor)` in path order (a donor pixel held twice counts at its first
/// index). The anchors of transplants and of the stillness step's agreed
/// stretches ([`super::stillness`]).
pub(super) fn shared_pixels(path: &[Pixel], donor: &[Pixel]) -> Vec<(usize, usize)> {
    let mut index: Vec<(Pixel, usize)> = donor.iter().enumerate().map(|(i, p)| (*p, i)).collect();
    index.sort();
    index.dedup_by_key(|e| e.0);
    path.iter()
        .enumerate()
        .filter_map(|(i, p)| {
            index
                .binary_search_by_key(p, |e| e.0)
                .ok()
                .map(|k| (i, index[k].1))
        })
        .collect()
}

/// Whether the path's stretch strictly between shared pixels `(i0, a)` and
/// `(j0, b)` (path index, donor index) may be replaced by the donor's: the
/// donor runs forward between them, no more than twice as long plus 4,
/// the path's stretch holds no fixed pixel, and the two stretches differ.
pub(super) fn replaceable_stretch(
    path: &[Pixel],
    fixed: &[bool],
    donor: &[Pixel],
    (i0, a): (usize, usize),
    (j0, b): (usize, usize),
) -> bool {
    !(b <= a
        || (j0 == i0 + 1 && b == a + 1)
        || b - a > 2 * (j0 - i0) + 4
        || fixed[i0 + 1..j0].iter().any(|f| *f)
        || path[i0 + 1..j0] == donor[a + 1..b])
}

/// Transplant candidates of `path` from a donor path `donor` (the same
/// line in a neighbouring frame, possibly shifted): wherever the path
/// leaves the donor at a shared pixel and meets it again at a later donor
/// pixel, the stretch in between (free pixels only) replaced by the
/// donor's; and once from the first shared pixel to the last. Each is
/// `(new path, new fixed flags, new pixels' range in the new path)`.
fn transplants(
    path: &[Pixel],
    fixed: &[bool],
    donor: &[Pixel],
    out: &mut Vec<(Vec<Pixel>, Vec<bool>, usize, usize)>,
) {
    let hits = shared_pixels(path, donor);
    let mut push = |(i0, a): (usize, usize), (j0, b): (usize, usize)| {
        if !replaceable_stretch(path, fixed, donor, (i0, a), (j0, b)) {
            return;
        }
        let mut new = path[..=i0].to_vec();
        new.extend_from_slice(&donor[a + 1..b]);
        let to = new.len();
        new.extend_from_slice(&path[j0..]);
        let mut f = fixed[..=i0].to_vec();
        f.extend(std::iter::repeat_n(false, b - a - 1));
        f.extend_from_slice(&fixed[j0..]);
        out.push((new, f, i0 + 1, to));
    };
    for w in hits.windows(2) {
        push(w[0], w[1]);
    }
    if hits.len() > 2 {
        push(hits[0], hits[hits.len() - 1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px(v: &[(i32, i32)]) -> Vec<Pixel> {
        v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
    }

    #[test]
    fn the_scorer_gives_the_plain_energy_bit_for_bit_and_drops_only_what_is_above_the_bound() {
        let mut next = crate::optimize::test_rng(21);
        let walk = |n: usize, next: &mut dyn FnMut(u64) -> u64| {
            crate::optimize::test_walk(Pixel::new(5, 5), n, next)
        };
        let (mut checked, mut dropped) = (0, 0);
        for case in 0..60 {
            let cur0 = walk(4 + next(40) as usize, &mut next);
            let reference: Vec<Point> = cur0
                .iter()
                .step_by(3)
                .map(|p| Point::new(f64::from(p.x) + 0.3, f64::from(p.y) - 0.4))
                .collect();
            let lref = LineReference::new(&reference, &cur0);
            let prev = TemporalRef::new(&walk(cur0.len(), &mut next));
            let nxt = TemporalRef::new(&walk(cur0.len(), &mut next));
            let weights = Weights::default();
            let problem = LineProblem {
                reference: &lref,
                previous: (case % 3 != 0).then_some(&prev),
                next: (case % 2 == 0).then_some(&nxt),
                weights: &weights,
            };
            let mut cur = cur0.clone();
            let mut eval = LineEval::new(problem, &cur);
            let fixed = vec![false; 1024];
            for _ in 0..8 {
                let mut ops = Vec::new();
                candidates(&cur, &fixed[..cur.len()], false, &mut ops);
                let mut buf = Vec::new();
                for op in &ops {
                    op.apply(&cur, &mut buf);
                    let exact = problem.energy(&buf);
                    let got = eval.energy(&buf, f64::INFINITY);
                    assert_eq!(got.map(f64::to_bits), Some(exact.to_bits()));
                    let bound = exact + (next(7) as f64 - 3.0) * 0.05;
                    match eval.energy(&buf, bound) {
                        Some(v) => assert_eq!(v.to_bits(), exact.to_bits()),
                        None => {
                            assert!(exact > bound, "{exact} <= {bound} dropped");
                            dropped += 1;
                        }
                    }
                    checked += 1;
                }
                // Move on to a random candidate, as a greedy step would.
                if ops.is_empty() {
                    break;
                }
                ops[next(ops.len() as u64) as usize].apply(&cur, &mut buf);
                cur = buf;
                eval.reset(&cur);
            }
        }
        assert!(checked > 2000 && dropped > 200, "{checked} {dropped}");
    }

    #[test]
    fn a_detour_is_replaced_by_the_donor_stretch() {
        // The path steps down one pixel early; the donor steps later.
        let path = px(&[(0, 0), (1, 0), (2, 1), (3, 1), (4, 1), (5, 1)]);
        let donor = px(&[(0, 0), (1, 0), (2, 0), (3, 0), (4, 1), (5, 1)]);
        let fixed = [true, false, false, false, false, true];
        let mut out = Vec::new();
        transplants(&path, &fixed, &donor, &mut out);
        // Once between consecutive shared pixels, once first to last.
        assert_eq!(
            out,
            vec![
                (donor.clone(), fixed.to_vec(), 2, 4),
                (donor.clone(), fixed.to_vec(), 1, 5)
            ]
        );
        // A fixed pixel inside the stretch stops it.
        let mut pinned = fixed;
        pinned[2] = true;
        out.clear();
        transplants(&path, &pinned, &donor, &mut out);
        assert!(out.is_empty());
        // The same path is no candidate.
        transplants(&donor, &fixed, &donor, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn the_reference_shift_is_the_rounded_mean_displacement() {
        let a = [Point::new(0.0, 0.0), Point::new(4.0, 0.0)];
        let b = [Point::new(1.4, -0.6), Point::new(5.8, -1.0)];
        assert_eq!(reference_shift(&a, &b), (2, -1));
        assert_eq!(reference_shift(&a, &a), (0, 0));
    }
}
