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

use crate::geom::{Pixel, distance_to_polyline};
use crate::optimize::corners::is_l_corner;
use crate::optimize::metrics::jaggy::nonmonotonic_triplets;
use crate::raster::{FrameLines, LineSequence};

use super::frame::{TRANSPLANT_REACH, replaceable_stretch, shared_pixels};
use super::metrics::{LineReference, TemporalRef, line_energy};
use super::operators::{Ctx, Grid};
use super::topology::{LineState, Topology};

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
    topology: &Topology,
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
            (topology, options),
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
    (topology, options): (&Topology, &super::Options),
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
                stretches(&state.pixels, &state.fixed, d, donor, &mut cands);
            }
            let base = sorted(&state.pixels);
            let ctx = Ctx {
                grid: &grid,
                baseline: &base,
                junctions: &state.junction_pixels,
                closed: state.closed,
                shared: None,
            };
            let old_jaggies = nonmonotonic_triplets(&state.pixels);
            let mut best: Option<Best> = None;
            // Paths already scored (the same stretch from both neighbours
            // is scored once).
            let mut seen: Vec<Vec<Pixel>> = Vec::new();
            for st in cands {
                let donor = donors[st.donor];
                let stretch = &donor[st.a + 1..st.b];
                let touched = touched_by(&state.pixels, &base, &st, stretch);
                let gain = {
                    let b0 = blinks_near(masks, n, &touched, |_| 0);
                    // A touched pixel leaves the line (-1) or joins it (+1).
                    let b1 = blinks_near(masks, n, &touched, |p| {
                        if stretch.contains(&p) { 1 } else { -1 }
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
                let (new, fixed, from, to) = build(&state.pixels, &state.fixed, donor, &st);
                if seen.contains(&new) {
                    continue;
                }
                seen.push(new.clone());
                if !(from..to).all(|k| ctx.new_pixel_ok(&new, k, new[k])) {
                    trace.rejected_illegal += 1;
                    continue;
                }
                if nonmonotonic_triplets(&new) > old_jaggies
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

/// The pixels a stretch changes: those it drops (free pixels of the path,
/// held once, not in the new stretch) and those it adds (not on the path).
/// `base` is the path's pixels, sorted.
fn touched_by(path: &[Pixel], base: &[Pixel], st: &Stretch, stretch: &[Pixel]) -> Vec<Pixel> {
    let mut out: Vec<Pixel> = path[st.i0 + 1..st.j0]
        .iter()
        .filter(|p| !stretch.contains(p) && path.iter().filter(|q| q == p).count() == 1)
        .chain(stretch.iter().filter(|p| base.binary_search(p).is_err()))
        .copied()
        .collect();
    out.sort_unstable();
    out.dedup();
    out
}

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
            &topology,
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
            &topology,
            &super::super::Options::default(),
            &[false, true, false],
        );
        assert_eq!((t.moves, locked), (0, sequence));
    }
}
