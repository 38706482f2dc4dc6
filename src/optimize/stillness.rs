//! The stillness step (issue 15): one-frame blinks of the optimized lines
//! taken out where that keeps every line legal.
//!
//! A *blink* at frame `n` (`0 < n < N − 1`) is a pixel whose value at `n`
//! differs from its value at `n − 1` while the values at `n − 1` and
//! `n + 1` agree (the quality report's flicker, here on the line mask: the
//! pixels of all lines of a frame together). The sequence objective of the
//! optimizer (paper eq. 6 summed over the frames, see [`super`]) barely
//! sees one: `E_tc` (eq. 5) matches spans, and a span shifted by one pixel
//! for one frame costs little, while eq. 6's other terms may prefer the
//! shifted span in that frame. So after the refinement sweeps the lines of
//! a frame can still step one pixel away for one frame and back: a
//! staircase step, the stripes of a leg.
//!
//! This step is judged by blinks, not by eq. 6. For each in-between frame
//! `n` in order (`1..N − 1`, locked frames and frozen lines left alone)
//! and each line, the candidates are *agreed stretches*: wherever the
//! line's path in frame `n` leaves the same line's path in frame `n − 1`
//! (or `n + 1`) at a shared pixel and meets it again later, the free
//! pixels in between are replaced by the neighbour's stretch (the shape of
//! [`super::frame`]'s transplants). A candidate is taken when
//!
//! - it lowers the number of blinks of the line mask at frames `n − 1`,
//!   `n` and `n + 1` (the only frames whose blinks a change of frame `n`
//!   can touch), counted over the pixels it changes;
//! - its new pixels pass the optimizer's legality rules
//!   ([`super::operators`]: one 8-connected, thin path, no new contact with
//!   other lines, no 2×2 block) against the frame's other lines;
//! - each new pixel lies within [`super::frame::TRANSPLANT_REACH`] of the
//!   frame's reference polyline of that line, so the line cannot drift
//!   from its shape towards a neighbour's;
//! - it adds no L corner to the frame's line pixels around the change and
//!   no non-monotonic span triplet (eq. 4's jaggies) to the line.
//!
//! **Holds.** Most blinks left after the agreed stretches are not a line
//! stepping aside and back but a line *passing*: a line that moves about
//! one pixel a frame covers each pixel for one frame only (counted over
//! the 23 shared sprites' turn before holds: of the line-mask blinks no
//! candidate touched, about 1 400 were pixels a line took for one frame,
//! 1 180 of them with the same line one pixel away in both neighbours,
//! and half of those on a line's fixed pixels, its free ends and tips).
//! Such a line has no shared pixel on both sides of its end, and its end
//! is fixed, so no agreed stretch reaches it. A *hold* draws the line's
//! end as the frame before drew it: from a free end (no junction) to a
//! pixel the line shares with the same line in frame `n − 1`, the stretch
//! is replaced by that frame's, end and tips included; a line without
//! junctions may take that frame's whole path. Junction pixels never
//! move, nor does an end the fill joins to a dark area of the source
//! ([`attached_ends`], [`crate::fill::attach`]: its segment to the area
//! would follow the end; holding those ends added L corners in the
//! frames, 1933 → 1937 on the turn). Every held pixel lies within
//! [`HOLD_REACH`] of this frame's reference (no neighbour exception), and
//! a hold passes the same legality, shape, blink and price rules as a
//! stretch. Only the frame before donates: working forward, a line that
//! moves a pixel a frame is then drawn on twos (held, moved two pixels,
//! held), where holding towards either neighbour gave 0, 0, 3, 3, …
//! jumps.
//!
//! The best candidate of a line (most blinks removed, then fewest pixels
//! changed, then the first found) is applied until none is left. Working
//! in frame order, a stretch copied into frame `n` agrees with frame
//! `n + 1`, so it never makes a blink at `n + 1` later frames would see
//! again. The result depends on the input only.
//!
//! Each move must also lower `Σ_n E(s_n) + W_STILL · B`, the sequence
//! objective plus a price [`W_STILL`] per blink `B` of the line mask: the
//! change of `E` is exact (the line's `E(s_n)` against frame `n − 1` and
//! the same line's `E(s_{n+1})` with the new `s_n` as its previous frame),
//! so the step is a descent on that objective
//! ([`StillnessTrace::objective_after`] is never above
//! [`StillnessTrace::objective_before`]; `Σ_n E(s_n)` alone may rise:
//! the sweeps had stopped at a local minimum of it that the stretch
//! leaves). [`super::Trace::sequence_energy`] stays the record of the
//! sweeps' descent. The first and last frames are never changed, so the
//! final shape is the optimizer's.
//!
//! The reach rule: a new pixel may be farther than
//! [`super::frame::TRANSPLANT_REACH`] from this frame's reference only if
//! it is no farther from it than from the reference of one of the two
//! neighbours (where the motion is monotone the frame's reference lies
//! between theirs; at a turning point of a motion, where both neighbours
//! agree on a place the frame's reference has left, it is rejected).
//!
//! Measured (`pixtween quality /work/shared/sprites`, 23 sprites; 30° turn
//! outline flicker / shimmer per in-between frame per 100 px, then the
//! nod; L corners and jaggies of the turn): before the step 4.15 / 2.72,
//! nod 1.30 / 1.16, 1969 L, 440 J. With the step: reach 1.0 only and no
//! price (any blink removed) 3.33 / 2.27, nod 0.83 / 0.84, 1937 L, 427 J;
//! price 0.5, reach 1.0: 3.35 / 2.27, nod 0.85 / 0.85; reach 1.5:
//! 2.75 / 2.16, nod 0.70 / 0.79; no reach limit 2.55 / 2.14, nod
//! 0.64 / 0.78 (rejected: nothing keeps a line near its shape); the rule
//! above (kept) 2.70 / 2.21, nod 0.64 / 0.79, 1927 L, 416 J. Prices
//! (`examples/blinks`, line-mask blinks removed on the turn of the 23
//! sprites, reach 1.0): 0.05 → 270, 0.2 → 339, 0.5 → 352, unpriced 356;
//! the mean cost is 0.03–0.07 of eq. 6 a blink.
//!
//! With holds (`pixtween quality --selout`; turn flicker / shimmer, L
//! corners, jaggies; then the nod): before 2.73 / 2.21, 1933 L, 413 J,
//! nod 0.65 / 0.79, 1993 L, 323 J. Holds within 1.5 px whatever the end:
//! 2.51 / 2.13, 1937 L, 414 J; attached ends kept (holds within 1.5 px)
//! 2.58 / 2.15, 1933 L, 412 J, nod 0.62 / 0.78, but on the unseen
//! variants (`/tmp/s5/variants`) turn jaggies 405 → 409; within 1.0 px
//! (kept) 2.62 / 2.18, 1933 L, 413 J, nod 0.63 / 0.79, 1993 L, 322 J; on
//! the variants turn 2.88 / 2.18 → 2.74 / 2.13, 1977 L (same), 405 → 406
//! J, nod 0.80 / 0.91 → 0.76 / 0.89. Line-mask blinks of the turn
//! (`examples/blinks`): 3213 before the step, 2495 after it without holds.
//!
//! **Group holds.** A line that runs junction to junction has no free end
//! to hold. After the lines of frame `n` are settled, each
//! junction-connected group (the lines that share a junction, directly or
//! through others of the group, [`junction_groups`]) may be drawn whole as
//! frame `n − 1` drew it, its junction pixels with it. It is taken when
//! every held pixel of every line lies within [`GROUP_REACH`] of that
//! line's reference in this frame; no end the fill joins to a dark area
//! moves; no held pixel lies on another line of the frame and none
//! touches one the group did not touch before; the frame passes
//! [`super::topology::check_invariants`]; no line of the group gets more
//! jaggies and the pixels around the change no more L corners; blinks
//! fall; and the price rule holds for the group's share of the objective
//! (the sum of its lines' shares). Measured (`pixtween quality
//! --selout`, optimized, turn L / J / flicker / shimmer): shared sprites
//! 1933 / 412 / 2.67 / 2.06 → 1933 / 412 / 2.64 / 2.06, nod unchanged
//! (1986 / 320 / 0.68 / 0.73); variants (`/tmp/s5/variants`) 1979 / 410 /
//! 2.82 / 2.05 → 1978 / 410 / 2.81 / 2.04, nod unchanged. The gain is
//! small because the reach rejects most groups: in a 30° turn over six
//! steps a point `r` px from the centre moves about `0.09 r` px a frame,
//! so a whole group away from the centre does not stay within 1 px of the
//! next frame's reference (of the group holds with a blink to remove on
//! the 23 shared sprites, all sections, 78 failed the reach, 3 the
//! legality, 2 the shape rules, 5 were taken). A reach of 1.5 px for
//! groups took 25 and left the turn at 2.64 (grow 10.29 → 10.01,
//! squash 4.10 → 4.07): kept at 1.0, the reach of the free-end holds.
//! Cost: `optimize::run` on `examples/opt_profile lined` 1 192.7 M → 1 193.6 M
//! instructions (callgrind).
//!
//! **Partial holds.** The group holds fail because a group is held whole;
//! the line between two junctions that moved a pixel can still keep its
//! place. A *splice* ([`splices`]) replaces the path's pixels strictly
//! between positions `i < j` by a stretch `a..=b` of the same line in
//! frame `n − 1`, where the donor's first pixel lies on or next to (8-
//! adjacent) `path[i]` and its last on or next to `path[j]`: the kept
//! pixels, junctions and tips included, stay where this frame put them,
//! and the held stretch joins them with a one-pixel step. Where the line
//! ends freely (no junction, not attached) the donor's end may come with
//! it, joined next to the kept part (the holds above join only at a
//! shared pixel). Joins are tried within [`SPLICE_SLACK`] positions of the
//! ends of each run of free path pixels that frame `n − 1` lacks, every
//! donor pixel lies within [`HOLD_REACH`] of this frame's reference, the
//! donor stretch is at most twice as long as the stretch it replaces plus
//! 4, and a splice passes the same legality, shape, blink and price rules
//! as a hold (rules 2 and 5 on the new pixels keep the joins thin: a new
//! pixel touching a kept pixel other than its path neighbour is
//! rejected), and one more shape rule: it adds no one-pixel extremum (a
//! spike or notch a pixel wide, [`PathExtrema`] on either axis). Blinks
//! are counted from the pixels a splice drops and draws before its path
//! is built.
//!
//! Measured (`pixtween quality --selout`, optimized; L / J / flicker /
//! shimmer): turn 1932 / 413 / 2.62 / 2.03 → 1912 / 408 / 2.27 / 1.84,
//! nod 1985 / 321 / 0.66 / 0.72 → 1972 / 317 / 0.58 / 0.69; on the
//! variants (`/tmp/s5/variants`) turn 1977 / 406 / 2.77 / 2.04 → 1942 /
//! 397 / 2.39 / 1.86, nod 2022 / 319 / 0.80 / 0.87 → 2008 / 310 / 0.62 /
//! 0.74; grow and squash L / J on the shared sprites 1539 / 360 → 1533 /
//! 362 and 1487 / 266 → 1484 / 271, on the variants 1538 / 379 → 1533 /
//! 368 and 1475 / 260 → 1474 / 257; frames failing
//! [`super::topology::check_invariants`] unchanged (turn 0 shared, 6 on
//! the variants; nod 2 and 4). Without the spike rule the turn went to 2.19 /
//! 1.78 (1907 L, 411 J; variants 2.32 / 1.82), but part of that was
//! one-pixel spikes drawn for a frame (seen on the demo's golden frame 6);
//! with no new extremum of any width 2.28 / 1.86 (1908 L, 411 J; variants
//! 2.39 / 1.86). Line-mask blinks of the turn (`examples/blinks`, 23
//! shared sprites): 2408 → 2156, nod 711 → 622. Cost: `optimize::run` on
//! `examples/opt_profile lined` 1 194.8 M → 1 317.8 M instructions
//! (callgrind; 1 457.3 M when every splice's path was built before its
//! blinks were counted).

use crate::geom::{Pixel, distance_to_polyline};
use crate::optimize::corners::is_l_corner;
use crate::optimize::metrics::extrema::{Axis, PathExtrema};
use crate::optimize::metrics::jaggy::nonmonotonic_triplets;
use crate::raster::{FrameLines, LineSequence};

use super::frame::{TRANSPLANT_REACH, replaceable_stretch, shared_pixels};
use super::metrics::{LineReference, TemporalRef, line_energy};
use super::operators::{Ctx, Grid};
use super::topology::{LineState, LineTopology, Topology};

/// What the stillness step did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StillnessTrace {
    /// Blinks of the line mask over all in-between frames, before and
    /// after the step.
    pub blinks_before: usize,
    pub blinks_after: usize,
    /// Agreed stretches applied.
    pub moves: usize,
    /// Candidates that would have removed blinks, rejected by the
    /// legality rules, by the reach of the reference, or for adding an L
    /// corner or a jaggy.
    pub rejected_illegal: usize,
    pub rejected_reach: usize,
    pub rejected_shape: usize,
    /// Candidates that passed those and were rejected by the price of a
    /// blink ([`W_STILL`]), and how many were scored.
    pub rejected_energy: usize,
    pub evaluations: usize,
    /// Blinks removed (as counted at each move) and the sequence objective
    /// they cost, summed over the moves.
    pub blinks_removed: usize,
    pub energy_added: f64,
    /// The sequence objective `Σ_n E(s_n)` before the step (the last entry
    /// of [`super::Trace::sequence_energy`]) and after it (it may be
    /// higher: the step descends on [`StillnessTrace::objective_after`]).
    pub energy_before: f64,
    pub energy_after: f64,
    /// Of the moves, group holds (module doc, "Group holds").
    pub group_holds: usize,
}

impl StillnessTrace {
    /// The step's objective before it: `Σ_n E(s_n) + W_STILL · blinks`.
    pub fn objective_before(&self) -> f64 {
        self.energy_before + W_STILL * self.blinks_before as f64
    }

    /// The same after the step: never above [`Self::objective_before`].
    pub fn objective_after(&self) -> f64 {
        self.energy_after + W_STILL * self.blinks_after as f64
    }
}

/// How many blinks a line mask `masks` (one occupancy grid per frame) has
/// at frame `k` at pixel `p`: 0 or 1. Frame `n`'s count at `p` is taken
/// plus `delta` (a candidate's change of frame `n`).
fn blink(masks: &[Grid], k: usize, p: Pixel, (n, delta): (usize, i32)) -> usize {
    if k == 0 || k + 1 >= masks.len() {
        return 0;
    }
    let on = |f: usize| {
        let c = i32::from(masks[f].count(p));
        if f == n { c + delta > 0 } else { c > 0 }
    };
    usize::from(on(k - 1) == on(k + 1) && on(k) != on(k - 1))
}

/// Blinks at frames `n − 1 ..= n + 1` at the pixels `at`, frame `n`'s
/// count at each taken plus `delta(p)`.
fn blinks_near(masks: &[Grid], n: usize, at: &[Pixel], delta: impl Fn(Pixel) -> i32) -> usize {
    at.iter()
        .map(|&p| {
            let d = delta(p);
            (n.saturating_sub(1)..=n + 1)
                .map(|k| blink(masks, k, p, (n, d)))
                .sum::<usize>()
        })
        .sum()
}

/// All blinks of the line masks.
pub fn line_blinks(sequence: &LineSequence) -> usize {
    let (masks, _) = masks(sequence);
    (1..masks.len().saturating_sub(1))
        .map(|k| blinks_at(sequence, &masks, k))
        .sum()
}

/// The blinks of frame `k`: each is a pixel of a line in frame `k` (one
/// that appears) or in frame `k − 1` (one that is gone).
fn blinks_at(sequence: &LineSequence, masks: &[Grid], k: usize) -> usize {
    let mut at: Vec<Pixel> = [k - 1, k]
        .iter()
        .filter_map(|&f| sequence.frames.get(f))
        .flat_map(|f| f.lines.iter().flat_map(|l| l.pixels.iter().copied()))
        .collect();
    at.sort_unstable();
    at.dedup();
    at.iter().map(|&p| blink(masks, k, p, (0, 0))).sum()
}

/// One occupancy grid per frame over the box of every frame's lines, and
/// that box.
fn masks(sequence: &LineSequence) -> (Vec<Grid>, (Pixel, Pixel)) {
    let mut min = Pixel::new(i32::MAX, i32::MAX);
    let mut max = Pixel::new(i32::MIN, i32::MIN);
    for p in sequence
        .frames
        .iter()
        .flat_map(|f| f.lines.iter().flat_map(|l| l.pixels.iter()))
    {
        min = Pixel::new(min.x.min(p.x), min.y.min(p.y));
        max = Pixel::new(max.x.max(p.x), max.y.max(p.y));
    }
    if min.x > max.x {
        min = Pixel::new(0, 0);
        max = min;
    }
    let grids = sequence
        .frames
        .iter()
        .map(|f| {
            let mut g = Grid::new(min, max);
            for l in &f.lines {
                g.apply(&l.pixels, false);
            }
            g
        })
        .collect();
    (grids, (min, max))
}

/// The stillness step over `out` (module doc). `initial` is the sequence
/// the optimizer started from (its frames' references, junction homes and
/// which lines are frozen); `locked[n]` marks frames never changed.
/// Recolouring is left to the caller: the returned flags say which lines
/// of which frame changed.
pub fn settle(
    out: &mut LineSequence,
    initial: &LineSequence,
    refs: &[Vec<LineReference>],
    (topology, attached): (&Topology, &[[bool; 2]]),
    options: &super::Options,
    locked: &[bool],
) -> (StillnessTrace, Vec<Vec<bool>>) {
    let mut trace = StillnessTrace {
        blinks_before: line_blinks(out),
        ..StillnessTrace::default()
    };
    let frames = out.frames.len().min(initial.frames.len()).min(refs.len());
    let mut changed: Vec<Vec<bool>> = out
        .frames
        .iter()
        .map(|f| vec![false; f.lines.len()])
        .collect();
    let (mut masks, _) = masks(out);
    for n in 1..frames.saturating_sub(1) {
        if locked.get(n).copied().unwrap_or(false) {
            continue;
        }
        let (before, rest) = out.frames.split_at_mut(n);
        let (current, after) = rest.split_at_mut(1);
        let (Some(prev), Some(frame), Some(next)) =
            (before.last(), current.first_mut(), after.first())
        else {
            continue;
        };
        settle_frame(
            (n, &initial.frames[n], prev, next),
            (&refs[n], &refs[n + 1]),
            frame,
            (topology, attached, options),
            (&mut masks, &mut trace),
            &mut changed[n],
        );
    }
    trace.blinks_after = trace.blinks_before - trace.blinks_removed;
    (trace, changed)
}

/// The step on frame `n` (`frame`), between its neighbours.
fn settle_frame(
    (n, initial, prev, next): (usize, &FrameLines, &FrameLines, &FrameLines),
    (refs, refs_next): (&[LineReference], &[LineReference]),
    frame: &mut FrameLines,
    (topology, attached, options): (&Topology, &[[bool; 2]], &super::Options),
    (masks, trace): (&mut [Grid], &mut StillnessTrace),
    changed: &mut [bool],
) {
    let reach = if options.keep_reach {
        super::topology::reach(&initial.references)
    } else {
        None
    };
    let mut grid = super::frame::frame_grid(initial);
    for l in &frame.lines {
        grid.apply(&l.pixels, false);
    }
    let count = frame
        .lines
        .len()
        .min(initial.lines.len())
        .min(topology.lines.len())
        .min(initial.references.len());
    for (m, line_changed) in changed.iter_mut().enumerate().take(count) {
        let topo = &topology.lines[m];
        if LineState::new(topo, &initial.lines[m].pixels, &initial.junctions).frozen {
            continue;
        }
        let mut state = LineState::new(topo, &frame.lines[m].pixels, &frame.junctions);
        if state.frozen {
            continue;
        }
        state.pin_tips(&initial.references[m], reach);
        let reference = &initial.references[m];
        let (Some(r), Some(r_next)) = (refs.get(m), refs_next.get(m)) else {
            continue;
        };
        let prev_ref = prev.lines.get(m).map(|l| TemporalRef::new(&l.pixels));
        let next_line = next.lines.get(m).map(|l| l.pixels.as_slice());
        let w = &options.weights;
        // The line's share of the sequence objective: E(s_n) against frame
        // n − 1, and E(s_{n+1}) with s_n as its previous frame.
        let share = |pixels: &[Pixel]| {
            let here = line_energy(pixels, r, prev_ref.as_ref(), w);
            here + next_line.map_or(0.0, |q| {
                line_energy(q, r_next, Some(&TemporalRef::new(pixels)), w)
            })
        };
        // A line drawn the same in both neighbours has no stretch to take.
        let same = |f: &FrameLines| f.lines.get(m).is_some_and(|l| l.pixels == state.pixels);
        if same(prev) && same(next) {
            continue;
        }
        // The current share, computed when a candidate first needs it.
        let mut energy: Option<f64> = None;
        let donors: Vec<&[Pixel]> = [prev, next]
            .iter()
            .filter_map(|f| f.lines.get(m).map(|l| l.pixels.as_slice()))
            .collect();
        for _ in 0..32 {
            let mut cands = Vec::new();
            for (d, donor) in donors.iter().enumerate() {
                let mut st = Vec::new();
                stretches(&state.pixels, &state.fixed, d, donor, &mut st);
                cands.extend(
                    st.iter()
                        .map(|st| build(&state.pixels, &state.fixed, donor, st)),
                );
            }
            let stretch_count = cands.len();
            let mut splice_from = usize::MAX;
            if let Some(donor) = prev.lines.get(m).map(|l| l.pixels.as_slice()) {
                let ends = attached.get(m).copied().unwrap_or_default();
                holds(&state, topo, ends, donor, &mut cands);
                splice_from = cands.len();
                // A splice's blinks removed, from the pixels it removes and
                // adds (no path built for those that remove none).
                let masks_now: &[Grid] = masks;
                let gain = |removed: &[Pixel], added: &[Pixel]| {
                    let (gone, new) = differences(removed, added);
                    let b0 = blinks_near(masks_now, n, &gone, |_| 0)
                        + blinks_near(masks_now, n, &new, |_| 0);
                    let b1 = blinks_near(masks_now, n, &gone, |_| -1)
                        + blinks_near(masks_now, n, &new, |_| 1);
                    b0.saturating_sub(b1)
                };
                splices(&state, (topo, ends), (donor, reference), &gain, &mut cands);
            }
            let base = sorted(&state.pixels);
            let ctx = Ctx {
                grid: &grid,
                baseline: &base,
                junctions: &state.junction_pixels,
                closed: state.closed,
                shared: None,
                leash: Some(&r.leash),
            };
            let old_jaggies = nonmonotonic_triplets(&state.pixels);
            let old_extrema = extrema(&state.pixels);
            let mut best: Option<Best> = None;
            // Paths already scored (the same stretch from both neighbours
            // is scored once).
            let mut seen: Vec<Vec<Pixel>> = Vec::new();
            for (c, (new, fixed, from, to)) in cands.into_iter().enumerate() {
                let hold = c >= stretch_count;
                let stretch = &new[from..to];
                let after = sorted(&new);
                let touched = symmetric_difference(&base, &after);
                let gain = {
                    let b0 = blinks_near(masks, n, &touched, |_| 0);
                    // A touched pixel leaves the line (-1) or joins it (+1).
                    let b1 = blinks_near(masks, n, &touched, |p| {
                        if after.binary_search(&p).is_ok() {
                            1
                        } else {
                            -1
                        }
                    });
                    b0.saturating_sub(b1)
                };
                if gain == 0 {
                    continue;
                }
                // No pixel farther from this frame's reference than from
                // the farther of the neighbours' (or than the transplants'
                // reach).
                let near = stretch.iter().all(|p| {
                    let q = p.center();
                    let d = distance_to_polyline(q, reference);
                    if hold {
                        return d <= HOLD_REACH;
                    }
                    d <= TRANSPLANT_REACH
                        || [prev, next]
                            .iter()
                            .filter_map(|f| f.references.get(m))
                            .any(|r| d <= distance_to_polyline(q, r))
                });
                if !near {
                    trace.rejected_reach += 1;
                    continue;
                }
                if seen.contains(&new) {
                    continue;
                }
                seen.push(new.clone());
                // A hold never makes the path hold a pixel twice more.
                if hold && new.len() - after.len() > state.pixels.len() - base.len() {
                    trace.rejected_illegal += 1;
                    continue;
                }
                if !(from..to).all(|k| ctx.new_pixel_ok(&new, k, new[k])) {
                    trace.rejected_illegal += 1;
                    continue;
                }
                if nonmonotonic_triplets(&new) > old_jaggies
                    || (c >= splice_from && extrema(&new) > old_extrema)
                    || l_corners_after(&grid, &base, &new, &touched)
                {
                    trace.rejected_shape += 1;
                    continue;
                }
                let e = share(&new);
                let e0 = *energy.get_or_insert_with(|| share(&state.pixels));
                let decrease = W_STILL * gain as f64 - (e - e0);
                trace.evaluations += 1;
                if decrease <= super::frame::MIN_DECREASE {
                    trace.rejected_energy += 1;
                    continue;
                }
                // Better than the best so far: a larger decrease, or as
                // large with fewer pixels changed.
                if best.as_ref().is_some_and(|b| {
                    decrease < b.decrease || (decrease == b.decrease && touched.len() >= b.touched)
                }) {
                    continue;
                }
                best = Some(Best {
                    decrease,
                    touched: touched.len(),
                    pixels: new,
                    fixed,
                    energy: e,
                    gain,
                });
            }
            let Some(Best {
                pixels: new,
                fixed,
                energy: e,
                gain,
                ..
            }) = best
            else {
                break;
            };
            trace.energy_added += e - energy.unwrap_or(e);
            trace.blinks_removed += gain;
            energy = Some(e);
            grid.apply(&state.pixels, true);
            grid.apply(&new, false);
            masks[n].apply(&state.pixels, true);
            masks[n].apply(&new, false);
            state.pixels = new;
            state.fixed = fixed;
            trace.moves += 1;
            *line_changed = true;
        }
        if *line_changed {
            frame.lines[m].pixels = state.pixels;
        }
    }
    group_holds(
        (n, initial, prev, next),
        (refs, refs_next),
        frame,
        (topology, attached, options),
        (&mut grid, masks, trace),
        changed,
    );
}

/// The lines of each junction-connected group (module doc, "Group
/// holds"): lines that share a junction, directly or through other lines
/// of the group, in line order; groups in order of their first line.
/// Lines without junctions form no group.
fn junction_groups(topology: &Topology) -> Vec<Vec<usize>> {
    let count = topology.lines.len();
    let mut group: Vec<usize> = (0..count).collect();
    let mut by_junction: Vec<Option<usize>> = vec![None; topology.junction_count];
    for (m, topo) in topology.lines.iter().enumerate() {
        for j in topo.junctions() {
            let Some(slot) = by_junction.get_mut(j) else {
                continue;
            };
            match *slot {
                None => *slot = Some(m),
                Some(first) => {
                    let (a, b) = (
                        crate::geom::union_root(&mut group, first),
                        crate::geom::union_root(&mut group, m),
                    );
                    group[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    let mut index: Vec<Option<usize>> = vec![None; count];
    for m in 0..count {
        if topology.lines[m].junctions().next().is_none() {
            continue;
        }
        let r = crate::geom::union_root(&mut group, m);
        match index[r] {
            Some(g) => out[g].push(m),
            None => {
                index[r] = Some(out.len());
                out.push(vec![m]);
            }
        }
    }
    out
}

/// Group holds on frame `n` (module doc, "Group holds"): each
/// junction-connected group of lines, with its junction pixels, drawn as
/// frame `n − 1` drew it, when that passes the reach, legality, shape,
/// blink and price rules against the frame's other lines.
fn group_holds(
    (n, initial, prev, next): (usize, &FrameLines, &FrameLines, &FrameLines),
    (refs, refs_next): (&[LineReference], &[LineReference]),
    frame: &mut FrameLines,
    (topology, attached, options): (&Topology, &[[bool; 2]], &super::Options),
    (grid, masks, trace): (&mut Grid, &mut [Grid], &mut StillnessTrace),
    changed: &mut [bool],
) {
    let count = frame
        .lines
        .len()
        .min(initial.lines.len())
        .min(prev.lines.len())
        .min(topology.lines.len())
        .min(initial.references.len())
        .min(changed.len());
    let w = &options.weights;
    for group in junction_groups(topology) {
        if group.iter().any(|&m| m >= count) {
            continue;
        }
        let junctions: Vec<usize> = {
            let mut j: Vec<usize> = group
                .iter()
                .flat_map(|&m| topology.lines[m].junctions())
                .collect();
            j.sort_unstable();
            j.dedup();
            j
        };
        if junctions
            .iter()
            .any(|&j| j >= frame.junctions.len() || j >= prev.junctions.len())
        {
            continue;
        }
        let same = group
            .iter()
            .all(|&m| frame.lines[m].pixels == prev.lines[m].pixels);
        if same {
            continue;
        }
        let frozen = group.iter().any(|&m| {
            let topo = &topology.lines[m];
            LineState::new(topo, &initial.lines[m].pixels, &initial.junctions).frozen
                || LineState::new(topo, &frame.lines[m].pixels, &frame.junctions).frozen
        });
        // An end the fill joins to a dark area stays where it is.
        let ends_kept = group.iter().all(|&m| {
            let (old, new) = (&frame.lines[m].pixels, &prev.lines[m].pixels);
            let ends = attached.get(m).copied().unwrap_or_default();
            (!ends[0] || old.first() == new.first()) && (!ends[1] || old.last() == new.last())
        });
        if frozen || !ends_kept {
            continue;
        }
        // The group's pixels before and after, each line's counted once
        // (a junction pixel once per line that holds it).
        let collect = |f: &FrameLines| {
            let mut v: Vec<Pixel> = group
                .iter()
                .flat_map(|&m| sorted(&f.lines[m].pixels))
                .collect();
            v.sort_unstable();
            v
        };
        let (old_all, new_all) = (collect(frame), collect(prev));
        let multiplicity = |v: &[Pixel], p: Pixel| {
            let lo = v.partition_point(|q| *q < p);
            let hi = v.partition_point(|q| *q <= p);
            (hi - lo) as i32
        };
        let (mut old_set, mut new_set) = (old_all.clone(), new_all.clone());
        old_set.dedup();
        new_set.dedup();
        let touched = symmetric_difference(&old_set, &new_set);
        let gain = {
            let b0 = blinks_near(masks, n, &touched, |_| 0);
            let b1 = blinks_near(masks, n, &touched, |p| {
                multiplicity(&new_all, p) - multiplicity(&old_all, p)
            });
            b0.saturating_sub(b1)
        };
        if gain == 0 {
            continue;
        }
        let near = group.iter().all(|&m| {
            let reference = &initial.references[m];
            prev.lines[m]
                .pixels
                .iter()
                .all(|p| distance_to_polyline(p.center(), reference) <= GROUP_REACH)
        });
        if !near {
            trace.rejected_reach += 1;
            continue;
        }
        // Other lines at a pixel, and next to the group: no new overlap, no
        // new contact (the frame before drew the group legally against its
        // own other lines, not against these).
        let others = |p: Pixel| i32::from(grid.count(p)) - multiplicity(&old_all, p);
        let contacts = |set: &[Pixel]| {
            let mut c: Vec<Pixel> = set
                .iter()
                .flat_map(|p| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dx| p.offset(dx, dy))))
                .filter(|q| set.binary_search(q).is_err() && others(*q) > 0)
                .collect();
            c.sort_unstable();
            c.dedup();
            c
        };
        let old_contacts = contacts(&old_set);
        let legal = new_set.iter().all(|&p| grid.contains(p) && others(p) <= 0)
            && contacts(&new_set)
                .iter()
                .all(|q| old_contacts.binary_search(q).is_ok());
        let mut candidate = frame.clone();
        for &m in &group {
            candidate.lines[m].pixels.clone_from(&prev.lines[m].pixels);
        }
        // Colours are the caller's (they follow the pixels later).
        for l in &mut candidate.lines {
            l.colours = vec![[0, 0, 0, 255]; l.pixels.len()];
        }
        for &j in &junctions {
            candidate.junctions[j] = prev.junctions[j];
        }
        if !legal || super::topology::check_invariants(&candidate, topology).is_err() {
            trace.rejected_illegal += 1;
            continue;
        }
        let jaggier = group.iter().any(|&m| {
            nonmonotonic_triplets(&prev.lines[m].pixels)
                > nonmonotonic_triplets(&frame.lines[m].pixels)
        });
        // L corners among the line pixels around the change.
        let mut around: Vec<Pixel> = touched
            .iter()
            .flat_map(|p| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dx| p.offset(dx, dy))))
            .collect();
        around.sort_unstable();
        around.dedup();
        let before = |q: Pixel| grid.count(q) > 0;
        let after = |q: Pixel| new_set.binary_search(&q).is_ok() || others(q) > 0;
        let l_count =
            |on: &dyn Fn(Pixel) -> bool| around.iter().filter(|&&p| is_l_corner(p, &on)).count();
        if jaggier || l_count(&after) > l_count(&before) {
            trace.rejected_shape += 1;
            continue;
        }
        // The group's share of the sequence objective.
        let share = |f: &FrameLines| -> Option<f64> {
            let mut e = 0.0;
            for &m in &group {
                let (r, r_next) = (refs.get(m)?, refs_next.get(m)?);
                let pixels = &f.lines[m].pixels;
                let prev_ref = TemporalRef::new(&prev.lines[m].pixels);
                e += line_energy(pixels, r, Some(&prev_ref), w);
                if let Some(q) = next.lines.get(m) {
                    e += line_energy(&q.pixels, r_next, Some(&TemporalRef::new(pixels)), w);
                }
            }
            Some(e)
        };
        let (Some(e0), Some(e)) = (share(frame), share(&candidate)) else {
            continue;
        };
        trace.evaluations += 1;
        let decrease = W_STILL * gain as f64 - (e - e0);
        if decrease <= super::frame::MIN_DECREASE {
            trace.rejected_energy += 1;
            continue;
        }
        trace.energy_added += e - e0;
        trace.blinks_removed += gain;
        trace.moves += 1;
        trace.group_holds += 1;
        for &m in &group {
            grid.apply(&frame.lines[m].pixels, true);
            masks[n].apply(&frame.lines[m].pixels, true);
            grid.apply(&prev.lines[m].pixels, false);
            masks[n].apply(&prev.lines[m].pixels, false);
            frame.lines[m].pixels.clone_from(&prev.lines[m].pixels);
            changed[m] = true;
        }
        for &j in &junctions {
            frame.junctions[j] = prev.junctions[j];
        }
    }
}

/// How far from this frame's reference a held pixel may lie (module doc,
/// "Holds").
pub const HOLD_REACH: f64 = 1.0;

/// How far from this frame's reference a pixel of a group hold may lie
/// (module doc, "Group holds").
pub const GROUP_REACH: f64 = 1.0;

/// Which ends of each line (first, last) the fill joins to a dark area of
/// the source ([`crate::fill::attach`]): a hold never moves such an end,
/// since the fill's segment to the area would follow it.
pub fn attached_ends(features: &crate::lines::FeatureSet) -> Vec<[bool; 2]> {
    let mut out = vec![[false; 2]; features.lines.len()];
    for a in crate::fill::attach::attachments(features) {
        if let Some(e) = out.get_mut(a.line) {
            e[usize::from(a.at_end)] = true;
        }
    }
    out
}

/// The best candidate so far of a line (see [`settle_frame`]).
struct Best {
    decrease: f64,
    touched: usize,
    pixels: Vec<Pixel>,
    fixed: Vec<bool>,
    energy: f64,
    gain: usize,
}

/// The price of one blink in the units of eq. 6: a stretch is taken when
/// it removes `k` blinks and raises the sequence objective by less than
/// `k · W_STILL`.
pub const W_STILL: f64 = 0.5;
/// Whether replacing the pixels of a line by `new` in `grid` (which
/// counts the line's old pixels, sorted in `base`) adds an L corner among
/// the line pixels within one pixel of `touched`.
fn l_corners_after(grid: &Grid, base: &[Pixel], new: &[Pixel], touched: &[Pixel]) -> bool {
    let mut around: Vec<Pixel> = touched
        .iter()
        .flat_map(|p| (-1..=1).flat_map(move |dy| (-1..=1).map(move |dx| p.offset(dx, dy))))
        .collect();
    around.sort_unstable();
    around.dedup();
    let before = |q: Pixel| grid.count(q) > 0;
    // A touched pixel is on after the change exactly when the new path
    // holds it (it is this line's, and no other line's: rule 3).
    let after = |q: Pixel| {
        if touched.binary_search(&q).is_ok() {
            new.contains(&q) || (grid.count(q) > u8::from(base.binary_search(&q).is_ok()))
        } else {
            grid.count(q) > 0
        }
    };
    let count =
        |on: &dyn Fn(Pixel) -> bool| around.iter().filter(|&&p| is_l_corner(p, &on)).count();
    count(&after) > count(&before)
}

fn sorted(pixels: &[Pixel]) -> Vec<Pixel> {
    let mut v = pixels.to_vec();
    v.sort_unstable();
    v.dedup();
    v
}

/// An agreed-stretch candidate: the free pixels of the path strictly
/// between positions `i0` and `j0` replaced by those of donor `donor`
/// strictly between its positions `a` and `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Stretch {
    donor: usize,
    i0: usize,
    j0: usize,
    a: usize,
    b: usize,
}

/// Agreed-stretch candidates of `path` from `donor` (the same line in a
/// neighbouring frame, number `d`): for each pair of path pixels
/// `i0 < j0` that the donor also holds, at donor positions `a < b`, with
/// at most [`MAX_SKIP`] shared pixels between them, the free pixels
/// strictly between `i0` and `j0` replaced by the donor's between `a` and
/// `b` (the donor's stretch no more than twice as long, plus 4, and not
/// the same as the path's).
fn stretches(path: &[Pixel], fixed: &[bool], d: usize, donor: &[Pixel], out: &mut Vec<Stretch>) {
    let hits = shared_pixels(path, donor);
    for (h, &(i0, a)) in hits.iter().enumerate() {
        for &(j0, b) in hits.iter().skip(h + 1).take(MAX_SKIP + 1) {
            if !replaceable_stretch(path, fixed, donor, (i0, a), (j0, b)) {
                continue;
            }
            out.push(Stretch {
                donor: d,
                i0,
                j0,
                a,
                b,
            });
        }
    }
}

/// The pixels a candidate changes: those of the path's pixels `before`
/// not in the new path's `after`, and those of `after` not in `before`
/// (both sorted, without repeats), sorted.
fn symmetric_difference(before: &[Pixel], after: &[Pixel]) -> Vec<Pixel> {
    let mut out: Vec<Pixel> = before
        .iter()
        .filter(|p| after.binary_search(p).is_err())
        .chain(after.iter().filter(|p| before.binary_search(p).is_err()))
        .copied()
        .collect();
    out.sort_unstable();
    out
}

/// Hold candidates of a line (module doc, "Holds"): where the line ends
/// freely, its stretch from that end to a pixel it shares with `donor`
/// (the same line in the frame before), and all of a line without
/// junctions, replaced by the donor's, ends and tips included (junction
/// pixels never move). Each is `(new path, new fixed flags, new pixels'
/// range)`, as [`build`] gives.
fn holds(
    state: &LineState,
    topo: &LineTopology,
    attached: [bool; 2],
    donor: &[Pixel],
    out: &mut Vec<(Vec<Pixel>, Vec<bool>, usize, usize)>,
) {
    let path = &state.pixels;
    let (n, d) = (path.len(), donor.len());
    if n < 2 || d < 2 || path == donor {
        return;
    }
    let junction = |p: &Pixel| state.junction_pixels.contains(p);
    if state.junction_pixels.is_empty() && d <= 2 * n + 4 && attached == [false; 2] {
        let mut fixed = vec![false; d];
        if !state.closed {
            fixed[0] = true;
            fixed[d - 1] = true;
        }
        out.push((donor.to_vec(), fixed, 0, d));
    }
    if state.closed {
        return;
    }
    let hits = shared_pixels(path, donor);
    if topo.start_junction.is_none() && !attached[0] {
        // The prefix up to the first junction pixel may go.
        let limit = path.iter().position(junction).unwrap_or(n);
        for &(i0, a) in hits.iter().filter(|h| h.0 < limit && h.0 > 0 && h.1 > 0) {
            if a > 2 * i0 + 4 || path[..i0] == donor[..a] {
                continue;
            }
            let mut new = donor[..a].to_vec();
            new.extend_from_slice(&path[i0..]);
            let mut f = vec![false; a];
            f[0] = true;
            f.extend_from_slice(&state.fixed[i0..]);
            out.push((new, f, 0, a));
        }
    }
    if topo.end_junction.is_none() && !attached[1] {
        let limit = path.iter().rposition(junction).map_or(0, |k| k + 1);
        for &(j0, b) in hits
            .iter()
            .filter(|h| h.0 >= limit && h.0 + 1 < n && h.1 + 1 < d)
        {
            let (tail, dtail) = (n - 1 - j0, d - 1 - b);
            if dtail > 2 * tail + 4 || path[j0 + 1..] == donor[b + 1..] {
                continue;
            }
            let mut new = path[..=j0].to_vec();
            let from = new.len();
            new.extend_from_slice(&donor[b + 1..]);
            let mut f = state.fixed[..=j0].to_vec();
            f.extend(std::iter::repeat_n(false, dtail));
            if let Some(last) = f.last_mut() {
                *last = true;
            }
            out.push((new, f, from, from + dtail));
        }
    }
}

/// Partial-hold candidates of a line (module doc, "Partial holds"): a
/// stretch of `donor` (the same line in the frame before) spliced into the
/// path where its ends lie next to (or on) pixels the path keeps, so a line
/// that moved a pixel away keeps its place between pixels that did move
/// (its junctions, or a stretch that had to follow the reference). Only
/// donor stretches within [`HOLD_REACH`] of `reference` (this frame's) are
/// offered, and only joins near the ends of the runs of free path pixels
/// the donor lacks ([`SPLICE_SLACK`]). A free end that the fill does not
/// join to a dark area may take the donor's end with it. Each is `(new
/// path, new fixed flags, new pixels' range)`, as [`build`] gives.
///
/// `gain(removed, added)` is the blinks a splice removes, from the path
/// pixels it drops and the donor pixels it draws: only splices that remove
/// some are built.
fn splices(
    state: &LineState,
    (topo, attached): (&LineTopology, [bool; 2]),
    (donor, reference): (&[Pixel], &[crate::geom::Point]),
    gain: &dyn Fn(&[Pixel], &[Pixel]) -> usize,
    out: &mut Vec<(Vec<Pixel>, Vec<bool>, usize, usize)>,
) {
    let path = &state.pixels;
    let (n, d) = (path.len(), donor.len());
    if n < 2 || d < 2 || path == donor {
        return;
    }
    let in_donor = {
        let sorted_donor = sorted(donor);
        move |p: &Pixel| sorted_donor.binary_search(p).is_ok()
    };
    // Donor pixels within reach, as a prefix count: a stretch a..=b is in
    // reach when no pixel of it is out.
    let mut out_before = vec![0usize; d + 1];
    for (k, q) in donor.iter().enumerate() {
        let far = distance_to_polyline(q.center(), reference) > HOLD_REACH;
        out_before[k + 1] = out_before[k] + usize::from(far);
    }
    let in_reach = |a: usize, b: usize| out_before[b + 1] == out_before[a];
    let mut fixed_before = vec![0usize; n + 1];
    for k in 0..n {
        fixed_before[k + 1] = fixed_before[k] + usize::from(state.fixed[k]);
    }
    // The runs of free path pixels the donor lacks; joins are tried within
    // SPLICE_SLACK of their ends.
    let mut starts: Vec<usize> = Vec::new();
    let mut ends: Vec<usize> = Vec::new();
    let mut k = 0;
    while k < n {
        if state.fixed[k] || in_donor(&path[k]) {
            k += 1;
            continue;
        }
        let s = k;
        while k < n && !state.fixed[k] && !in_donor(&path[k]) {
            k += 1;
        }
        let e = k - 1;
        starts.extend(s.saturating_sub(SPLICE_SLACK + 1)..=(s + SPLICE_SLACK - 1).min(e));
        ends.extend(e.saturating_sub(SPLICE_SLACK - 1).max(s)..=(e + SPLICE_SLACK + 1).min(n - 1));
    }
    if starts.is_empty() {
        return;
    }
    starts.sort_unstable();
    starts.dedup();
    ends.sort_unstable();
    ends.dedup();
    let joins = |i: usize| -> Vec<usize> {
        (0..d)
            .filter(|&a| donor[a].chebyshev(path[i]) <= 1)
            .collect()
    };
    let start_joins: Vec<(usize, Vec<usize>)> = starts.iter().map(|&i| (i, joins(i))).collect();
    let end_joins: Vec<(usize, Vec<usize>)> = ends.iter().map(|&j| (j, joins(j))).collect();
    // Donor positions a..=b between joins at path pixels i and j, the join
    // pixels themselves left out where the path already holds them.
    let inner = |i: usize, a: usize, j: usize, b: usize| -> Option<(usize, usize)> {
        let a1 = a + usize::from(donor[a] == path[i]);
        let b1 = if donor[b] == path[j] {
            b.checked_sub(1)?
        } else {
            b
        };
        (a1 <= b1).then_some((a1, b1))
    };
    for (i, sa) in &start_joins {
        for (j, sb) in &end_joins {
            let (i, j) = (*i, *j);
            if j <= i || fixed_before[j] > fixed_before[i + 1] {
                continue;
            }
            for &a in sa {
                for &b in sb.iter().filter(|&&b| b >= a) {
                    if donor[a] == path[i] && donor[b] == path[j] {
                        // An agreed stretch: [`stretches`] offers it.
                        continue;
                    }
                    let Some((a1, b1)) = inner(i, a, j, b) else {
                        continue;
                    };
                    let len = b1 - a1 + 1;
                    if len > 2 * (j - i - 1) + 4
                        || !in_reach(a1, b1)
                        || gain(&path[i + 1..j], &donor[a1..=b1]) == 0
                    {
                        continue;
                    }
                    let mut new = path[..=i].to_vec();
                    new.extend_from_slice(&donor[a1..=b1]);
                    new.extend_from_slice(&path[j..]);
                    let mut f = state.fixed[..=i].to_vec();
                    f.extend(std::iter::repeat_n(false, len));
                    f.extend_from_slice(&state.fixed[j..]);
                    out.push((new, f, i + 1, i + 1 + len));
                }
            }
        }
    }
    if state.closed {
        return;
    }
    let junction = |p: &Pixel| state.junction_pixels.contains(p);
    // A free end: the donor's end and the stretch up to a join.
    if topo.start_junction.is_none() && !attached[0] {
        let limit = path.iter().position(junction).unwrap_or(n);
        for (j, sb) in end_joins.iter().filter(|(j, _)| *j > 0 && *j < limit) {
            let j = *j;
            for &b in sb {
                let b1 = if donor[b] == path[j] {
                    b.checked_sub(1)
                } else {
                    Some(b)
                };
                let Some(b1) = b1 else { continue };
                if donor[b] == path[j]
                    || b1 + 1 > 2 * j + 4
                    || !in_reach(0, b1)
                    || gain(&path[..j], &donor[..=b1]) == 0
                {
                    // A shared join is a hold ([`holds`]).
                    continue;
                }
                let mut new = donor[..=b1].to_vec();
                new.extend_from_slice(&path[j..]);
                let mut f = vec![false; b1 + 1];
                f[0] = true;
                f.extend_from_slice(&state.fixed[j..]);
                out.push((new, f, 0, b1 + 1));
            }
        }
    }
    if topo.end_junction.is_none() && !attached[1] {
        let limit = path.iter().rposition(junction).map_or(0, |k| k + 1);
        for (i, sa) in start_joins
            .iter()
            .filter(|(i, _)| *i >= limit && *i + 1 < n)
        {
            let i = *i;
            for &a in sa {
                if donor[a] == path[i]
                    || d - a > 2 * (n - 1 - i) + 4
                    || !in_reach(a, d - 1)
                    || gain(&path[i + 1..], &donor[a..]) == 0
                {
                    continue;
                }
                let mut new = path[..=i].to_vec();
                let from = new.len();
                new.extend_from_slice(&donor[a..]);
                let mut f = state.fixed[..=i].to_vec();
                f.extend(std::iter::repeat_n(false, d - a));
                if let Some(last) = f.last_mut() {
                    *last = true;
                }
                out.push((new, f, from, from + d - a));
            }
        }
    }
}

/// The one-pixel extrema of a path on both axes, spikes and notches a
/// pixel wide (a splice adds none: its joins must not make one).
fn extrema(path: &[Pixel]) -> usize {
    Axis::BOTH
        .iter()
        .map(|&axis| {
            PathExtrema::new(path, axis)
                .filter(|e| e.first == e.last)
                .count()
        })
        .sum()
}

/// The pixels of `removed` not in `added`, and those of `added` not in
/// `removed`, each sorted without repeats.
fn differences(removed: &[Pixel], added: &[Pixel]) -> (Vec<Pixel>, Vec<Pixel>) {
    let (r, a) = (sorted(removed), sorted(added));
    let gone = r
        .iter()
        .filter(|p| a.binary_search(p).is_err())
        .copied()
        .collect();
    let new = a
        .iter()
        .filter(|p| r.binary_search(p).is_err())
        .copied()
        .collect();
    (gone, new)
}

/// How far (path positions) from the ends of a run of changed pixels a
/// partial hold's joins are tried ([`splices`]).
pub const SPLICE_SLACK: usize = 2;

/// The path with the stretch applied, its fixed flags, and the new
/// pixels' range in it.
fn build(
    path: &[Pixel],
    fixed: &[bool],
    donor: &[Pixel],
    st: &Stretch,
) -> (Vec<Pixel>, Vec<bool>, usize, usize) {
    let mut new = path[..=st.i0].to_vec();
    new.extend_from_slice(&donor[st.a + 1..st.b]);
    let to = new.len();
    new.extend_from_slice(&path[st.j0..]);
    let mut f = fixed[..=st.i0].to_vec();
    f.extend(std::iter::repeat_n(false, st.b - st.a - 1));
    f.extend_from_slice(&fixed[st.j0..]);
    (new, f, st.i0 + 1, to)
}

/// How many shared pixels an agreed stretch may skip over.
pub const MAX_SKIP: usize = 3;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Point;
    use crate::optimize::topology::LineTopology;
    use crate::raster::bresenham::RasterLine;

    fn frame(pixels: &[(i32, i32)]) -> FrameLines {
        let pixels: Vec<Pixel> = pixels.iter().map(|&(x, y)| Pixel::new(x, y)).collect();
        FrameLines {
            lines: vec![RasterLine {
                colours: vec![[0, 0, 0, 255]; pixels.len()],
                pixels,
            }],
            references: vec![vec![Point::new(0.0, 0.0), Point::new(8.0, 0.0)]],
            junctions: vec![],
        }
    }

    fn free_line() -> Topology {
        Topology {
            lines: vec![LineTopology {
                closed: false,
                start_junction: None,
                end_junction: None,
                through_junctions: vec![],
                source_pixels: vec![],
            }],
            junction_count: 0,
        }
    }

    /// [`settle`] on a copy of `sequence` (no frame locked, default
    /// options), the references taken from the sequence itself.
    fn settled(
        sequence: &LineSequence,
        topology: &Topology,
        attached: &[[bool; 2]],
    ) -> (LineSequence, StillnessTrace, Vec<Vec<bool>>) {
        let refs: Vec<Vec<LineReference>> = sequence
            .frames
            .iter()
            .map(super::super::frame::references)
            .collect();
        let mut out = sequence.clone();
        let (trace, changed) = settle(
            &mut out,
            sequence,
            &refs,
            (topology, attached),
            &super::super::Options::default(),
            &[],
        );
        (out, trace, changed)
    }

    #[test]
    fn a_free_end_that_steps_aside_for_one_frame_is_held() {
        let straight: Vec<(i32, i32)> = (0..9).map(|x| (x, 0)).collect();
        // The last two pixels, the free end among them, step down for one
        // frame: no agreed stretch can take that out (the end is fixed).
        let mut bent = straight.clone();
        bent[7] = (7, 1);
        bent[8] = (8, 1);
        let sequence = LineSequence {
            frames: vec![frame(&straight), frame(&bent), frame(&straight)],
        };
        let topology = free_line();
        assert_eq!(line_blinks(&sequence), 4);
        let (out, trace, changed) = settled(&sequence, &topology, &[]);
        assert_eq!(out.frames[1], sequence.frames[0], "{trace:?}");
        assert_eq!(changed[1], vec![true]);
        assert_eq!((trace.blinks_before, trace.blinks_after), (4, 0));
        assert!(trace.objective_after() < trace.objective_before());
        // An end the fill joins to a dark area is never held: it stays
        // where it is, and the pixel before it is held (a partial hold).
        let (kept, t, _) = settled(&sequence, &topology, &[[false, true]]);
        let mut end_kept = straight.clone();
        end_kept[8] = (8, 1);
        assert_eq!(kept.frames[1], frame(&end_kept), "{t:?}");
        assert_eq!((t.blinks_before, t.blinks_after), (4, 2));
    }

    #[test]
    fn a_hold_stays_within_its_reach() {
        // The frame before lies two pixels off this frame's reference: no
        // hold, whatever the blinks.
        let line = |y: i32| -> Vec<(i32, i32)> { (0..9).map(|x| (x, y)).collect() };
        let mut frames = vec![frame(&line(0)), frame(&line(2)), frame(&line(4))];
        for (f, y) in frames.iter_mut().zip([0.0, 2.0, 4.0]) {
            f.references = vec![vec![Point::new(0.0, y), Point::new(8.0, y)]];
        }
        let sequence = LineSequence { frames };
        let (out, t, _) = settled(&sequence, &free_line(), &[]);
        assert_eq!((t.moves, out), (0, sequence));
        assert_eq!(t.blinks_before, 9);
        assert!(t.rejected_reach > 0 && t.evaluations == 0, "{t:?}");
    }

    #[test]
    fn an_agreed_stretch_far_from_this_frames_reference_is_refused() {
        // Regression (a real sprite's knob, 12-frame turn): neighbours that
        // already lag 3 px behind their references agree on a stretch 2.8 px
        // from this frame's reference. The stretch is nearer this frame's
        // reference than theirs, which the neighbour rule allows, but it is
        // off this frame's leash (`super::super::leash`): refused, so a lag
        // cannot pass on from frame to frame.
        let straight: Vec<(i32, i32)> = (0..13).map(|x| (x, 0)).collect();
        let bump: Vec<(i32, i32)> = vec![
            (0, 0),
            (1, 0),
            (2, 0),
            (3, 1),
            (4, 2),
            (5, 3),
            (6, 3),
            (7, 3),
            (8, 2),
            (9, 1),
            (10, 0),
            (11, 0),
            (12, 0),
        ];
        let bump_ref = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 0.0),
            Point::new(5.0, 3.0),
            Point::new(7.0, 3.0),
            Point::new(10.0, 0.0),
            Point::new(12.0, 0.0),
        ];
        let lagging = vec![Point::new(0.0, -3.0), Point::new(12.0, -3.0)];
        let mut frames = vec![frame(&straight), frame(&bump), frame(&straight)];
        frames[0].references = vec![lagging.clone()];
        frames[1].references = vec![bump_ref];
        frames[2].references = vec![lagging];
        let sequence = LineSequence { frames };
        let (out, t, _) = settled(&sequence, &free_line(), &[]);
        assert_eq!(out.frames[1], sequence.frames[1], "{t:?}");
    }

    #[test]
    fn a_one_frame_step_is_taken_out_and_the_ends_stay() {
        let straight: Vec<(i32, i32)> = (0..9).map(|x| (x, 0)).collect();
        let step = [
            (0, 0),
            (1, 0),
            (2, 0),
            (3, 1),
            (4, 1),
            (5, 0),
            (6, 0),
            (7, 0),
            (8, 0),
        ];
        let sequence = LineSequence {
            frames: vec![frame(&straight), frame(&step), frame(&straight)],
        };
        let topology = Topology {
            lines: vec![LineTopology {
                closed: false,
                start_junction: None,
                end_junction: None,
                through_junctions: vec![],
                source_pixels: vec![],
            }],
            junction_count: 0,
        };
        let refs: Vec<Vec<LineReference>> = sequence
            .frames
            .iter()
            .map(super::super::frame::references)
            .collect();
        let mut out = sequence.clone();
        // Two pixels appear and two are gone in frame 1.
        assert_eq!(line_blinks(&out), 4);
        let (trace, changed) = settle(
            &mut out,
            &sequence,
            &refs,
            (&topology, &[]),
            &super::super::Options::default(),
            &[],
        );
        assert_eq!(
            out.frames[1].lines[0].pixels,
            sequence.frames[0].lines[0].pixels
        );
        assert_eq!(changed, vec![vec![false], vec![true], vec![false]]);
        assert_eq!((trace.blinks_before, trace.blinks_after), (4, 0));
        assert_eq!(line_blinks(&out), 0);
        // The move was paid for: its change of eq. 6 is below the price of
        // the blinks it removed.
        assert!(trace.energy_added < W_STILL * 4.0, "{trace:?}");
        assert_eq!(trace.blinks_removed, 4);
        // The first and last frames are never touched; a locked middle
        // frame is not either.
        assert_eq!(out.frames[0], sequence.frames[0]);
        let mut locked = sequence.clone();
        let (t, _) = settle(
            &mut locked,
            &sequence,
            &refs,
            (&topology, &[]),
            &super::super::Options::default(),
            &[false, true, false],
        );
        assert_eq!((t.moves, locked), (0, sequence));
    }

    #[test]
    fn a_junction_connected_group_that_steps_aside_for_one_frame_is_held() {
        // Two lines meeting at a junction at (4, 0); in frame 1 both, with
        // their junction, step one pixel down: no line has a shared pixel
        // with frame 0, and the junction pixel never moves in a line's own
        // hold, so only a hold of the whole group takes that out.
        let group_frame = |y: i32, r: f64| FrameLines {
            lines: [(0..=4), (4..=8)]
                .into_iter()
                .map(|xs| {
                    let pixels: Vec<Pixel> = xs.map(|x| Pixel::new(x, y)).collect();
                    RasterLine {
                        colours: vec![[0, 0, 0, 255]; pixels.len()],
                        pixels,
                    }
                })
                .collect(),
            references: vec![
                vec![Point::new(0.0, r), Point::new(4.0, r)],
                vec![Point::new(4.0, r), Point::new(8.0, r)],
            ],
            junctions: vec![Pixel::new(4, y)],
        };
        let line = |start, end| LineTopology {
            closed: false,
            start_junction: start,
            end_junction: end,
            through_junctions: vec![],
            source_pixels: vec![],
        };
        let topology = Topology {
            lines: vec![line(None, Some(0)), line(Some(0), None)],
            junction_count: 1,
        };
        assert_eq!(junction_groups(&topology), vec![vec![0, 1]]);
        let run = |r1: f64| {
            let sequence = LineSequence {
                frames: vec![group_frame(0, 0.0), group_frame(1, r1), group_frame(0, 0.0)],
            };
            for f in &sequence.frames {
                assert_eq!(
                    crate::optimize::topology::check_invariants(f, &topology),
                    Ok(())
                );
            }
            let (out, trace, changed) = settled(&sequence, &topology, &[]);
            (sequence, out, trace, changed)
        };
        let (sequence, out, trace, changed) = run(0.5);
        assert_eq!(trace.blinks_before, 18);
        assert_eq!(out.frames[1].junctions, vec![Pixel::new(4, 0)], "{trace:?}");
        for m in 0..2 {
            assert_eq!(
                out.frames[1].lines[m].pixels,
                sequence.frames[0].lines[m].pixels
            );
        }
        assert_eq!(changed[1], vec![true, true]);
        assert_eq!((trace.group_holds, trace.blinks_after), (1, 0));
        assert!(trace.objective_after() < trace.objective_before());
        // With this frame's reference half a pixel below the stepped
        // pixels, frame 0's lie 1.5 px off it, beyond GROUP_REACH.
        let (sequence, out, trace, _) = run(1.5);
        assert_eq!(trace.group_holds, 0);
        assert_eq!(out, sequence);
        // An end the fill joins to a dark area keeps the group where it is.
        let sequence = LineSequence {
            frames: vec![
                group_frame(0, 0.0),
                group_frame(1, 0.5),
                group_frame(0, 0.0),
            ],
        };
        let (kept, t, _) = settled(&sequence, &topology, &[[true, false], [false, false]]);
        assert_eq!(t.group_holds, 0);
        assert_eq!(kept.frames[1].junctions, sequence.frames[1].junctions);
        assert_eq!(kept.frames[1].lines[0].pixels[0], Pixel::new(0, 1));
    }

    #[test]
    fn a_line_between_junctions_keeps_its_place_when_a_junction_moves() {
        // One line from junction 0 to junction 1. In frame 1 junction 0
        // steps one pixel down and the line with it, all but its other
        // junction: no pixel but (8, 0) is shared with frame 0, so no agreed
        // stretch; no free end, so no hold; and the group hold would move
        // junction 0 back to (0, 0), 1.34 px off this frame's reference
        // (beyond GROUP_REACH). A partial hold keeps junction 0 where it is
        // and joins frame 0's stretch to it diagonally.
        let row = |y: i32| -> Vec<Pixel> { (0..9).map(|x| Pixel::new(x, y)).collect() };
        let lines = |pixels: Vec<Pixel>| {
            vec![RasterLine {
                colours: vec![[0, 0, 0, 255]; pixels.len()],
                pixels,
            }]
        };
        let straight = FrameLines {
            lines: lines(row(0)),
            references: vec![vec![Point::new(0.0, 0.0), Point::new(8.0, 0.0)]],
            junctions: vec![Pixel::new(0, 0), Pixel::new(8, 0)],
        };
        let mut moved = row(1);
        moved[8] = Pixel::new(8, 0);
        let middle = FrameLines {
            lines: lines(moved),
            references: vec![vec![
                Point::new(0.0, 1.5),
                Point::new(2.0, 0.5),
                Point::new(8.0, 0.5),
            ]],
            junctions: vec![Pixel::new(0, 1), Pixel::new(8, 0)],
        };
        let topology = Topology {
            lines: vec![LineTopology {
                closed: false,
                start_junction: Some(0),
                end_junction: Some(1),
                through_junctions: vec![],
                source_pixels: vec![],
            }],
            junction_count: 2,
        };
        let sequence = LineSequence {
            frames: vec![straight.clone(), middle, straight],
        };
        for f in &sequence.frames {
            assert_eq!(
                crate::optimize::topology::check_invariants(f, &topology),
                Ok(())
            );
        }
        assert_eq!(line_blinks(&sequence), 16);
        let (out, trace, changed) = settled(&sequence, &topology, &[]);
        let mut held = row(0);
        held[0] = Pixel::new(0, 1);
        assert_eq!(out.frames[1].lines[0].pixels, held, "{trace:?}");
        assert_eq!(out.frames[1].junctions, sequence.frames[1].junctions);
        assert_eq!(changed[1], vec![true]);
        assert_eq!(trace.group_holds, 0);
        // Only the junction's own two pixels still blink.
        assert_eq!((trace.blinks_before, trace.blinks_after), (16, 2));
        assert_eq!(line_blinks(&out), 2);
        assert!(trace.objective_after() < trace.objective_before());
        assert_eq!(
            crate::optimize::topology::check_invariants(&out.frames[1], &topology),
            Ok(())
        );
        // With this frame's reference a pixel lower, frame 0's stretch lies
        // beyond HOLD_REACH: nothing moves.
        let mut far = sequence.clone();
        for p in &mut far.frames[1].references[0] {
            p.y += 1.0;
        }
        let (kept, t, _) = settled(&far, &topology, &[]);
        assert_eq!((t.moves, kept), (0, far));
    }

    #[test]
    fn a_partial_hold_never_makes_a_one_pixel_spike() {
        // A three-pixel line between two junctions that step down for one
        // frame: holding its middle pixel where frame 0 drew it would
        // remove two blinks but leave a spike (0, 1), (1, 0), (2, 1).
        let lines = |y: i32| {
            let pixels: Vec<Pixel> = (0..3).map(|x| Pixel::new(x, y)).collect();
            vec![RasterLine {
                colours: vec![[0, 0, 0, 255]; pixels.len()],
                pixels,
            }]
        };
        let at = |y: i32, reference: Vec<Point>| FrameLines {
            lines: lines(y),
            references: vec![reference],
            junctions: vec![Pixel::new(0, y), Pixel::new(2, y)],
        };
        let flat = vec![Point::new(0.0, 0.0), Point::new(2.0, 0.0)];
        // Frame 0's junctions lie 1.06 px off this reference (no group
        // hold), its middle pixel 0.5 px.
        let peak = vec![
            Point::new(0.0, 1.5),
            Point::new(1.0, 0.5),
            Point::new(2.0, 1.5),
        ];
        let topology = Topology {
            lines: vec![LineTopology {
                closed: false,
                start_junction: Some(0),
                end_junction: Some(1),
                through_junctions: vec![],
                source_pixels: vec![],
            }],
            junction_count: 2,
        };
        let sequence = LineSequence {
            frames: vec![at(0, flat.clone()), at(1, peak), at(0, flat)],
        };
        assert_eq!(line_blinks(&sequence), 6);
        let (out, t, _) = settled(&sequence, &topology, &[]);
        assert_eq!((t.moves, out), (0, sequence), "{t:?}");
        assert_eq!(t.rejected_shape, 3);
    }
}
