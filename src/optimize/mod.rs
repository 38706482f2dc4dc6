//! Feature-aware optimization (paper §4, Algorithm 1): method `optimized`.
//!
//! The input is the initial animation sequence, every frame's feature lines
//! rasterized by Bresenham ([`LineSequence`]), together with each line's
//! reference, its deformed polyline before rasterization. Frames are
//! optimized in order; within a frame, in two passes (§4.2):
//!
//! 1. **Individual line optimization** (Fig. 11). With every junction pixel
//!    fixed, each line repeatedly takes the legal pixel operator (add,
//!    delete, shift, merge, split: [`operators`], Fig. 10) that decreases
//!    the objective `E(s_n)` (eq. 6) the most, until none does. Only the
//!    touched line's terms of eq. 6 change, so each candidate is scored by
//!    that line's share alone ([`metrics::line_energy`]), against the
//!    line's [`metrics::LineReference`], built once per line and frame, and
//!    the same line in the previous, already optimized frame
//!    ([`metrics::TemporalRef`]; no temporal term in the first frame).
//! 2. **Junction optimization** (Fig. 12). Each junction is tried at its 8
//!    neighbours: its lines are re-routed to the new pixel
//!    ([`frame::reroute`]) and re-optimized near it (within
//!    [`frame::JUNCTION_WINDOW`] path steps); the best position is kept if
//!    the summed energy of those lines drops, and then the junctions of
//!    those lines are visited again, until no junction moves.
//!
//! **Refinement sweeps.** Algorithm 1 is one forward sweep of a descent on
//! the sequence objective `Σ_n E(s_n)`, in which frame `n`'s lines appear in
//! `E(s_n)` and in the temporal term of `E(s_{n+1})`. The forward pass sees
//! only the first, so frame `n` may pick a local minimum that frame `n+1`
//! then leaves again: a span that steps one pixel away for one frame and
//! back (one-frame flicker of outline pixels). After the forward pass every
//! frame `n ≥ 1` is therefore optimized once more, in order, from its
//! optimized lines, with both terms of the sequence objective that involve
//! it: `E(s_n)` against the (refined) frame `n − 1`, plus `w_tc E_tc`
//! against frame `n + 1` ([`frame::refine_frame`]; same operators, rules
//! and references; recorded in [`Trace::refinement`]). Neither term can go
//! up, so the sequence objective does not either. Up to [`SWEEPS`] sweeps
//! run, forward, backward (issue 15): after the first, a frame is
//! refined again only where a line of it, or the same line in a
//! neighbouring frame, changed in the sweep before, and only those lines
//! may move (the others are held like frozen lines); the sweeps stop when
//! nothing is left to refine. Each is a descent step on the same
//! objective, so [`Trace::sequence_energy`], the objective after the
//! forward pass and after each sweep, never increases. Measured on the 23
//! shared sprites (30° turn, outline flicker / shimmer per in-between frame
//! per 100 px; jaggies Σ; the demo's optimizer work in line evaluations,
//! a deterministic measure of time): one sweep 4.34 / 2.78, 442, 29 242;
//! three forward sweeps of whole frames 4.21 / 2.69, 441, 36 911 (+26 %:
//! over the 20 ms a frame of the benchmark); three forward sweeps of the
//! changed lines only 4.21 / 2.69, 444, 32 934; those with a changed line
//! also refined again itself 4.21 / 2.69, 443, 33 733; the same alternating
//! in direction 4.17 / 2.65, 443, 34 026. On the nod those give 1.30 /
//! 1.12 (one sweep: 1.34 / 1.17). Measured again after issue 16's carried
//! details were merged, the alternating sweeps at three 4.17 / 2.71, 443
//! jaggies, and at two (kept: forward, then backward) 4.16 / 2.72, 440
//! jaggies, nod 1.30 / 1.16 either way; the benchmark on one thread read
//! 18.97 and 20.67 ms a frame with three, 18.47 and 18.92 with two (the
//! demo converges within two, so its frames are the same).
//!
//! **Stillness step** (issue 15). After the sweeps, [`stillness`] takes
//! out one-frame blinks of the lines that the objective barely sees: a
//! line's stretch in an in-between frame is replaced by the stretch its
//! two neighbours agree on, or a line's free end, or a stretch of it
//! between pixels that moved (its junctions), is held where the frame
//! before drew it, when that removes blinks of the line mask, keeps
//! the line legal and near its reference, adds no L corner or jaggy, and
//! lowers `Σ_n E(s_n) + W_STILL · blinks` ([`Trace::stillness`]).
//!
//! **Locked frames** (issue 7). [`optimize_sequence_locked`] takes, per
//! frame, optional fixed lines (a frame the artist edited by hand, its
//! lines re-extracted and matched by [`crate::pipeline::locked`]). Such a
//! frame is never optimized: its lines are copied to the output as given
//! and serve as the previous frame in the forward pass and as a neighbour
//! in the refinement sweep, so `E_tc` of the frames next to it is measured
//! against the edit. A line that could not be matched is an empty path
//! there; `E_tc` against an empty line is 1 whatever the new line is, so
//! that line simply has no temporal pull towards the locked frame.
//!
//! **Transplants.** The pixel operators move one or two pixels at a time,
//! and `E_tc` charges little for a span shifted by one pixel, so a frame
//! can settle in a layout that both neighbours reject (a staircase step
//! that moves one pixel for one frame and back: one-frame flicker), with
//! the neighbours' layout one multi-pixel move away. So after the line
//! pass of every frame (forward pass and refinement), each non-frozen line
//! also tries *transplants* ([`frame::refine_frame`]): wherever it leaves
//! the same line of a neighbouring frame (as it is, and moved by the
//! rounded mean displacement of the reference between the two frames) at
//! a shared pixel and meets it again later, the free stretch in between is
//! replaced by the neighbour's (and once from the first shared pixel to
//! the last). A candidate is taken only if its new pixels pass the
//! legality rules, lie within [`frame::TRANSPLANT_REACH`] (one pixel) of
//! this frame's reference (where the line moved more between the frames,
//! the neighbour's stretch is not this frame's shape, even when it saves
//! more in `E_tc` than it costs), and it lowers the line's share of the
//! same objective;
//! the best is applied until none is left, then the greedy line pass runs
//! again on that line ([`FrameTrace::transplants`]). Each is a descent
//! step, so `E` still never increases.
//!
//! **Which pixels may move.** Junction pixels move only in the junction
//! pass. Free line ends (a line tip without a junction) never move: the
//! rounded deformed end point is where the line ends. Nor does the pixel of
//! a *tip* of a line's reference, a vertex where the deformed polyline
//! turns by more than [`topology::TIP_TURN`] (a wing's point, an ear's
//! corner): `E_qs` reads such a point as a spike and `E_sc` as a pixel that
//! covers little, and cutting it one pixel at a time would shorten the
//! wing ([`LineState::pin_tips`]). Under `"deformation": "stretch"`
//! ([`Options::keep_reach`]) the pixels at the frame's outermost reference
//! vertices (within half a pixel of the box of all references) are fixed
//! too, so the art ends as wide and as tall as its anchors ask. Measured on
//! the 23 shared sprites (`pixtween quality`): the worst final size error of
//! a squash went from 2.7 px to 1.4 px and of a grow from 1.5 to 1.0 px,
//! while pinning the outermost pixels in rigid motions too would have cost
//! 15–24 % more outline flicker there, so rigid motions pin only tips. A line whose initial
//! raster is an exact integer translation of its source pixels is left
//! untouched (*frozen*), and junctions on a frozen line do not move: such a
//! raster is the artist's own drawing of that line, so there is nothing the
//! optimizer could correct, while the metrics, which compare pixels with a
//! simplified polyline and count the artist's deliberate bumps as spikes,
//! do not always have their minimum exactly at the artist's pixels. This
//! makes rest poses and integer translations exact, and keeps the lines of
//! parts that did not move exactly as drawn.
//!
//! **Corners of scaled frames.** Under `"deformation": "stretch"` the
//! pipeline then cuts, frame by frame, the staircase "L" corners the
//! objective left in lines that are not frozen ([`corners`], issue 17).
//!
//! **Legality.** A line stays one 8-connected, thin path, one pixel wide (no
//! 2×2 block of line pixels, counting all lines), attached to its fixed
//! pixels, and does not overlap or touch other lines in new ways: the rules
//! are in [`operators`]. Where the initial raster itself has a 2×2 block
//! (two lines rasterized side by side next to a junction), a width repair
//! runs first and breaks it with the cheapest legal operator, even at a cost
//! in energy; Algorithm 1 then never increases `E(s_n)` (recorded per step
//! in [`FrameTrace::energy`]). [`check_invariants`] checks the result.
//!
//! **Determinism and threads.** The result depends on the input only. In
//! the line pass every line is optimized in parallel against the same
//! frozen snapshot of the frame (the occupancy of all lines before the
//! pass); the results are then taken in line order, each kept if its new
//! pixels are still legal against the lines already updated, otherwise
//! that line is optimized again, serially, against the current state. In
//! the junction pass the eight positions of a junction are tried in
//! parallel and the best is chosen in a fixed order. A greedy step with
//! many candidates scores them in parallel chunks; the chosen operator is
//! the least energy, then the first in candidate order, whichever chunk
//! found it (a chunk's weaker bound only scores more). Every choice is made by
//! the same rule whatever the thread count, so 1 and N threads give
//! identical bytes. [`Options::threads`] runs on a pool of that size
//! (otherwise on the current rayon pool, sized by `RAYON_NUM_THREADS`).
//!
//! **Speed.** Each line's references are built once per frame; a
//! candidate is scored by [`frame::LineEval`]: coverage is a lookup per
//! pixel in a cached per-tile table of eq. 2 terms (and the running sum of
//! the prefix a candidate shares with the current line, and the terms of
//! the shared suffix, come from a cache of the current line), the extrema of `E_qs`
//! and `E_qj` are found again only around the pixels a candidate does not
//! share with the current line ([`metrics::extrema::AxisExtrema`] keeps
//! the current line's runs and extrema per axis), the turning function of
//! `E_so` is coded from tables for the eight pixel steps and generated
//! inside the merge with the reference's, and `E_tc` reuses the forward and
//! backward dynamic-programming tables of the current line so only the
//! spans the operator touched are recomputed
//! ([`metrics::temporal::TemporalState`]; after an applied operator only
//! the table columns past the shared span prefix / before the shared
//! suffix are rebuilt), and in every cell of those tables a merge or split
//! skips its cut search when its end-pixel displacements alone already
//! reach the cell's best; all give the same bits as the plain metrics.
//! **Early outs**: every term is non-negative, so the terms are computed
//! cheapest first (coverage and extrema, then shape, then the temporal
//! terms) and a candidate stops as soon as its partial sum is certainly
//! above the best candidate so far; the temporal programme then computes
//! only the cells that fit in the room left (a cutoff band). The greedy
//! loop scores the previous step's runners-up first, so that bound is
//! tight early. Candidates are still compared in [`operators::candidates`]
//! order on ties, so the choice is the same as scoring all of them in
//! order. Legality is one pass over the path plus lookups in a grid of the
//! other lines' pixels, built once per greedy run, after a pre-check of
//! the rules that need no copy of the path; a long line reads its own
//! pixels from an index ([`operators::OwnIndex`]) instead of walking
//! itself. Each line's scorer is carried
//! from its line pass to its transplants, and a junction's tries re-target
//! one scorer per line. Figures: `pixtween bench --sprite PNG`.
//!
//! **Speed, in instructions.** `pixtween bench` also times the creature
//! with five inner lines ([`crate::demo::lined_creature`]: 16 lines, 8
//! junctions, the "about 15 lines"). Wall-clock times on the
//! shared 2-core machine swing with the other builds (a load average of 10
//! made the creature read 105 ms a frame), so these changes were measured
//! in instructions: `valgrind --tool=callgrind` on `examples/opt_profile`
//! (one thread), `optimize::run` inclusive. Without changing a choice (the
//! output fingerprints of the creature and of the 23 shared sprites in
//! four motions, and both quality reports, are identical): the junction
//! pass starts its tries from each line's carried scorer (a scorer depends
//! only on its line, so it equals a fresh one) instead of building one
//! per junction visit; rule 3's rings are memoised for a greedy run
//! ([`operators::RingCache`]); `E_qj`'s triplet counts per stretch between
//! extrema are kept for the current line
//! ([`metrics::jaggy::StretchCounts`]); coverage finds each sub-pixel
//! row's run of the stroke instead of testing every sub-pixel; the repeat
//! checks of [`frame::reroute`] and [`operators::Grid::apply`] sort
//! instead of scanning. The creature's 12-frame benchmark tween went from
//! 1 084 M to 1 015 M instructions (−6 %), tx_nut's 30° turn from 5 049 M
//! to 3 914 M (−22 %); the lined creature takes 1 107 M (1.09 × the
//! creature). Where the lined creature's time goes now: greedy line runs
//! 65 % (candidate energies 38 %: `E_tc` 13 %, `E_so` 10 %, extrema 6 %,
//! `E_qj` 3 %; legality 12 %; `E_tc` table rebuilds after a step 8 %),
//! the references (coverage at 10×) 11 %.
//!
//! **Colours.** Each optimized line pixel takes the colour of the nearest
//! pixel (Euclidean, ties to the first in path order) of the same line's
//! initial raster, whose colours come from the source: the palette never
//! grows. Pixels a line left take the fill of their own side (the fill
//! stage, [`crate::fill::settle`]).

pub mod corners;
pub mod frame;
pub mod leash;
pub mod metrics;
pub mod operators;
pub mod stillness;
pub mod topology;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::geom::Pixel;
use crate::lines::FeatureSet;
use crate::raster::Rgba;
use crate::raster::bresenham::RasterLine;
use crate::raster::{FrameLines, LineSequence};

pub use frame::FrameTrace;
pub use metrics::Weights;
pub use topology::{LineState, Topology, check_invariants};

/// How to run the optimizer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Options {
    pub weights: Weights,
    /// Threads of a private pool; `None` uses the current rayon pool.
    pub threads: Option<usize>,
    /// Also fix, in every frame, the line pixels at the outermost vertices
    /// of the frame's references (module doc, "Which pixels may move"): the
    /// pipeline sets it for `"deformation": "stretch"`, where the size of
    /// the art is what the anchors ask for.
    pub keep_reach: bool,
}

/// What each frame's optimization did, in frame order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub frames: Vec<FrameTrace>,
    /// The refinement sweeps, each frames 1, 2, … in order, one after the
    /// other.
    pub refinement: Vec<FrameTrace>,
    /// The frame of each entry of [`Trace::refinement`].
    pub refined: Vec<usize>,
    /// How many refinement sweeps ran.
    pub sweeps: usize,
    /// The sequence objective ([`sequence_energy`]) after the forward pass
    /// and after each refinement sweep: never increasing.
    pub sequence_energy: Vec<f64>,
    /// The stillness step after the sweeps ([`stillness`]).
    pub stillness: Box<stillness::StillnessTrace>,
}

/// Runs Algorithm 1 over a whole sequence. `features` is the source's
/// feature set the sequence was rasterized from (same line order).
/// `progress(done)` is called before each frame; returning `false` stops
/// with [`Error::Cancelled`].
pub fn optimize_sequence(
    sequence: &LineSequence,
    features: &FeatureSet,
    options: &Options,
    progress: &(dyn Fn(usize) -> bool + Sync),
) -> Result<(LineSequence, Trace)> {
    optimize_sequence_locked(sequence, features, options, &[], progress)
}

/// [`optimize_sequence`] with some frames fixed: `locked[n]` (when present
/// and `Some`) is frame `n`'s output as is, never optimized, and the
/// neighbour the frames next to it are measured against (module doc,
/// "Locked frames"). Its trace entries are empty.
pub fn optimize_sequence_locked(
    sequence: &LineSequence,
    features: &FeatureSet,
    options: &Options,
    locked: &[Option<FrameLines>],
    progress: &(dyn Fn(usize) -> bool + Sync),
) -> Result<(LineSequence, Trace)> {
    match options.threads {
        Some(n) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n.max(1))
                .build()
                .map_err(|e| Error::Internal(format!("thread pool: {e}")))?;
            pool.install(|| run(sequence, features, options, locked, progress))
        }
        None => run(sequence, features, options, locked, progress),
    }
}

fn run(
    sequence: &LineSequence,
    features: &FeatureSet,
    options: &Options,
    locked: &[Option<FrameLines>],
    progress: &(dyn Fn(usize) -> bool + Sync),
) -> Result<(LineSequence, Trace)> {
    let fixed = |n: usize| locked.get(n).and_then(Option::as_ref);
    let topology = Topology::new(features);
    let mut out = LineSequence {
        frames: Vec::with_capacity(sequence.frames.len()),
    };
    let mut trace = Trace::default();
    let refs: Vec<Vec<metrics::LineReference>> =
        sequence.frames.par_iter().map(frame::references).collect();
    for (n, frame) in sequence.frames.iter().enumerate() {
        if !progress(n) {
            return Err(Error::Cancelled);
        }
        if frame.lines.len() != topology.lines.len() || frame.references.len() != frame.lines.len()
        {
            return Err(Error::Internal(format!(
                "frame {n} has {} lines and {} references for {} feature lines",
                frame.lines.len(),
                frame.references.len(),
                topology.lines.len()
            )));
        }
        if let Some(lines) = fixed(n) {
            out.frames.push(lines.clone());
            trace.frames.push(FrameTrace::default());
            continue;
        }
        let (states, junctions, t) =
            frame::optimize_frame(frame, &refs[n], &topology, out.frames.last(), options);
        let lines = states
            .into_iter()
            .zip(&frame.lines)
            .map(|(s, initial)| recolour(s.pixels, initial))
            .collect();
        out.frames.push(FrameLines {
            lines,
            references: frame.references.clone(),
            junctions,
        });
        trace.frames.push(t);
    }
    // Refinement sweeps: each later frame again, against both neighbours,
    // until a sweep changes nothing or `SWEEPS` have run.
    trace
        .sequence_energy
        .push(sequence_energy(&out, &refs, &options.weights));
    let lines_count = topology.lines.len();
    let mut dirty = vec![vec![true; lines_count]; out.frames.len()];
    for _ in 0..SWEEPS {
        refinement_sweep(
            (sequence, &refs, &topology, options, locked),
            &mut dirty,
            &mut out,
            &mut trace,
        );
        trace.sweeps += 1;
        trace
            .sequence_energy
            .push(sequence_energy(&out, &refs, &options.weights));
        if !dirty.iter().skip(1).flatten().any(|d| *d) {
            break;
        }
    }
    // The stillness step: one-frame blinks of the lines taken out where the
    // lines stay legal (a descent on the objective plus a price per blink,
    // see its doc).
    let is_locked: Vec<bool> = (0..out.frames.len()).map(|n| fixed(n).is_some()).collect();
    let attached = stillness::attached_ends(features);
    let (still, changed) = stillness::settle(
        &mut out,
        sequence,
        &refs,
        (&topology, &attached),
        options,
        &is_locked,
    );
    trace.stillness = Box::new(still);
    trace.stillness.energy_before = trace.sequence_energy.last().copied().unwrap_or(0.0);
    for (n, lines) in changed.iter().enumerate() {
        for (m, c) in lines.iter().enumerate() {
            if *c {
                let pixels = std::mem::take(&mut out.frames[n].lines[m].pixels);
                out.frames[n].lines[m] = recolour(pixels, &sequence.frames[n].lines[m]);
            }
        }
    }
    // The objective after the step: before it plus each move's change
    // (tests/optimize.rs checks it against the final lines).
    trace.stillness.energy_after = trace.stillness.energy_before + trace.stillness.energy_added;
    Ok((out, trace))
}

/// How many refinement sweeps at most (module doc, "Refinement sweeps").
pub const SWEEPS: usize = 2;

/// The sequence objective `Σ_n E(s_n)` (eq. 6 of every frame, `E_tc`
/// against the frame before; none in frame 0) of `out`.
pub fn sequence_energy(
    out: &LineSequence,
    refs: &[Vec<metrics::LineReference>],
    weights: &Weights,
) -> f64 {
    let mut e = 0.0;
    for (n, (f, r)) in out.frames.iter().zip(refs).enumerate() {
        for (m, (l, rm)) in f.lines.iter().zip(r).enumerate() {
            let prev = n
                .checked_sub(1)
                .and_then(|p| out.frames.get(p))
                .and_then(|p| p.lines.get(m))
                .map(|p| metrics::TemporalRef::new(&p.pixels));
            e += metrics::line_energy(&l.pixels, rm, prev.as_ref(), weights);
        }
    }
    e
}

/// One refinement sweep: frames 1, 2, … in order (the second sweep in
/// the reverse order), each against both neighbours as they are then, and
/// in each frame only the lines `dirty` marks (module doc).
type SweepInput<'a> = (
    &'a LineSequence,
    &'a [Vec<metrics::LineReference>],
    &'a Topology,
    &'a Options,
    &'a [Option<FrameLines>],
);

fn refinement_sweep(
    (sequence, refs, topology, options, locked): SweepInput<'_>,
    dirty: &mut [Vec<bool>],
    out: &mut LineSequence,
    trace: &mut Trace,
) {
    let fixed = |n: usize| locked.get(n).and_then(Option::as_ref);
    let count = refs.len().min(out.frames.len());
    let back = trace.sweeps % 2 == 1;
    let order: Vec<usize> = if back {
        (1..count).rev().collect()
    } else {
        (1..count).collect()
    };
    for n in order {
        let refs = &refs[n];
        if !dirty[n].iter().any(|d| *d) {
            continue;
        }
        let active = std::mem::replace(&mut dirty[n], vec![false; topology.lines.len()]);
        if fixed(n).is_some() {
            continue;
        }
        let frame = &sequence.frames[n];
        let (states, junctions, t) = frame::refine_frame(
            frame,
            refs,
            &out.frames[n],
            topology,
            (out.frames.get(n - 1), out.frames.get(n + 1)),
            Some(active.as_slice()),
            options,
        );
        let lines = states
            .into_iter()
            .zip(&frame.lines)
            .map(|(s, initial)| recolour(s.pixels, initial))
            .collect();
        let refined = FrameLines {
            lines,
            references: frame.references.clone(),
            junctions,
        };
        for (m, (new, old)) in refined.lines.iter().zip(&out.frames[n].lines).enumerate() {
            if new.pixels != old.pixels {
                if n > 1 {
                    dirty[n - 1][m] = true;
                }
                if let Some(d) = dirty.get_mut(n + 1) {
                    d[m] = true;
                }
                dirty[n][m] = true;
            }
        }
        out.frames[n] = refined;
        trace.refinement.push(t);
        trace.refined.push(n);
    }
}

/// The unit tests' deterministic generator (a 64-bit LCG): `next(k)` is a
/// number in `0..k`.
#[cfg(test)]
pub(crate) fn test_rng(seed: u64) -> impl FnMut(u64) -> u64 {
    let mut s = seed;
    move |k| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 33) % k
    }
}

/// The unit tests' random line: `n` pixels from `from`, each a step right,
/// down-right, down or up-right (so it never doubles back).
#[cfg(test)]
pub(crate) fn test_walk(from: Pixel, n: usize, next: &mut dyn FnMut(u64) -> u64) -> Vec<Pixel> {
    let mut p = vec![from];
    for _ in 1..n {
        let l = p[p.len() - 1];
        let d = [(1, 0), (1, 1), (0, 1), (1, -1)][next(4) as usize];
        p.push(l.offset(d.0, d.1));
    }
    p
}

/// Colours of an optimized line: each pixel takes the colour of the
/// nearest pixel of the initial raster (ties to the first in path order).
pub fn recolour(pixels: Vec<Pixel>, initial: &RasterLine) -> RasterLine {
    let colours: Vec<Rgba> = pixels
        .iter()
        .map(|p| {
            let mut best: Option<(i64, Rgba)> = None;
            for (q, c) in initial.pixels.iter().zip(&initial.colours) {
                let (dx, dy) = (i64::from(p.x - q.x), i64::from(p.y - q.y));
                let d = dx * dx + dy * dy;
                if best.is_none_or(|(b, _)| d < b) {
                    best = Some((d, *c));
                }
            }
            best.map_or(crate::raster::TRANSPARENT, |b| b.1)
        })
        .collect();
    RasterLine { pixels, colours }
}
