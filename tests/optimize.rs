//! Feature-aware optimization (issue 3, paper §4.2): invariants on every
//! frame, monotone energy, exactness, determinism across thread counts, the
//! operators on small authored paths, and hand cases.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::arap::Easing;
use pixtween::geom::{Pixel, Point};
use pixtween::optimize::{Topology, check_invariants};
use pixtween::pipeline::{KeyPose, Method, Tween, TweenInput, no_progress, tween};
use pixtween::raster::warp::Canvas;

#[path = "support/tweens.rs"]
mod tweens;
use tweens::demo_turn;

fn demo() -> TweenInput {
    pixtween::demo::input(Method::Optimized)
}

fn check_all_frames(t: &Tween) {
    let topo = Topology::new(&t.features);
    let lines = t.lines.as_ref().expect("lines");
    for (n, f) in lines.frames.iter().enumerate() {
        check_invariants(f, &topo).unwrap_or_else(|e| panic!("frame {n}: {e}"));
    }
}

/// Small deterministic pseudo-random numbers for property tests.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn px(v: &[(i32, i32)]) -> Vec<Pixel> {
    v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
}

/// A random self-avoiding 8-connected walk that keeps going roughly one
/// way (so it does not fold onto itself).
fn random_path(rng: &mut Lcg, len: usize) -> Vec<Pixel> {
    let mut p = vec![Pixel::new(0, 0)];
    let dirs = [(1, 0), (1, 1), (1, -1), (0, 1)];
    while p.len() < len {
        let (dx, dy) = dirs[rng.below(4) as usize];
        let q = p[p.len() - 1].offset(dx, dy);
        if !p.contains(&q) {
            p.push(q);
        }
    }
    p
}

fn connected(p: &[Pixel]) -> bool {
    p.windows(2).all(|w| w[0].is_8_neighbour(w[1]))
}

// ------------------------------------------------------------ invariants

#[test]
fn invariants_hold_on_every_frame_of_the_demo_and_a_30_degree_turn() {
    for input in [demo(), demo_turn(Method::Optimized)] {
        let t = tween(&input, &no_progress).expect("tween");
        t.check_invariants(&input).expect("frames and palette");
        check_all_frames(&t);
        // The optimizer did something on the moving frames.
        let trace = t.optimize_trace.as_ref().expect("trace");
        assert!(trace.frames.iter().any(|f| f.line_steps > 0));
    }
}

#[test]
fn the_checker_catches_broken_thick_and_detached_lines() {
    let input = demo_turn(Method::Optimized);
    let t = tween(&input, &no_progress).expect("tween");
    let topo = Topology::new(&t.features);
    let frame = &t.lines.as_ref().unwrap().frames[3];
    check_invariants(frame, &topo).expect("valid frame");
    // Which line is long enough to break in the middle.
    let m = (0..frame.lines.len())
        .max_by_key(|&m| frame.lines[m].pixels.len())
        .unwrap();
    let mut broken = frame.clone();
    let k = broken.lines[m].pixels.len() / 2;
    broken.lines[m].pixels.remove(k);
    broken.lines[m].colours.remove(k);
    assert!(
        check_invariants(&broken, &topo)
            .unwrap_err()
            .contains("breaks")
    );
    let mut detached = frame.clone();
    let l = topo
        .lines
        .iter()
        .position(|l| l.start_junction.is_some())
        .unwrap();
    let j = topo.lines[l].start_junction.unwrap();
    detached.junctions[j] = detached.junctions[j].offset(40, 40);
    assert!(check_invariants(&detached, &topo).is_err());
    // A 2×2 block, on an authored frame.
    use pixtween::optimize::topology::LineTopology;
    use pixtween::raster::FrameLines;
    use pixtween::raster::bresenham::RasterLine;
    let one = Topology {
        lines: vec![LineTopology {
            closed: false,
            start_junction: None,
            end_junction: None,
            through_junctions: vec![],
            source_pixels: vec![],
        }],
        junction_count: 0,
    };
    let frame_of = |p: Vec<Pixel>| FrameLines {
        lines: vec![RasterLine {
            colours: vec![[0, 0, 0, 255]; p.len()],
            pixels: p,
        }],
        references: vec![vec![]],
        junctions: vec![],
    };
    check_invariants(&frame_of(px(&[(0, 0), (1, 0), (2, 1)])), &one).expect("fine");
    let e = check_invariants(&frame_of(px(&[(0, 0), (1, 0), (1, 1), (0, 1)])), &one).unwrap_err();
    assert!(e.contains("2×2"), "{e}");
    let e = check_invariants(&frame_of(px(&[(0, 0), (1, 0), (0, 0)])), &one).unwrap_err();
    assert!(e.contains("repeats"), "{e}");
}

// ---------------------------------------------------------------- energy

#[test]
fn energy_never_increases_and_ends_at_the_lines_energy() {
    use pixtween::optimize::metrics::{LineReference, TemporalRef, line_energy};
    let input = demo();
    let t = tween(&input, &no_progress).expect("tween");
    let trace = t.optimize_trace.as_ref().expect("trace");
    let lines = t.lines.as_ref().unwrap();
    let initial = tween(&pixtween::demo::input(Method::Bresenham), &no_progress)
        .unwrap()
        .lines
        .unwrap();
    let mut steps = 0;
    let count = lines.frames.len();
    assert_eq!(trace.frames.len(), count);
    // The first refinement sweep re-optimizes frames 1.. in order against
    // both neighbours; later sweeps only frames that still change.
    assert_eq!(trace.refinement.len(), trace.refined.len());
    assert_eq!(trace.refined[..count - 1], (1..count).collect::<Vec<_>>());
    assert!(trace.sweeps >= 1 && trace.sweeps <= pixtween::optimize::SWEEPS);
    let all = trace.frames.iter().enumerate().map(|(n, f)| (n, false, f));
    let refined = trace
        .refinement
        .iter()
        .zip(&trace.refined)
        .map(|(f, &n)| (n, true, f));
    for (n, refine, f) in all.chain(refined) {
        for w in f.energy.windows(2) {
            assert!(
                w[1] <= w[0],
                "frame {n} (refinement {refine}): E went up from {} to {}",
                w[0],
                w[1]
            );
        }
        steps += f.energy.len() - 1;
        assert!(*f.energy.last().unwrap() <= f.energy[0]);
        // The last recorded energy is E(s_n) of the frame's final lines:
        // frame 0 is final after the forward pass.
        if n != 0 || refine {
            continue;
        }
        let frame = &lines.frames[n];
        let e: f64 = frame
            .lines
            .iter()
            .enumerate()
            .map(|(m, l)| {
                let r =
                    LineReference::new(&frame.references[m], &initial.frames[n].lines[m].pixels);
                let prev = (n > 0).then(|| TemporalRef::new(&lines.frames[n - 1].lines[m].pixels));
                line_energy(&l.pixels, &r, prev.as_ref(), &input.weights)
            })
            .sum();
        let last = *f.energy.last().unwrap();
        assert!(
            (e - last).abs() < 1e-9,
            "frame {n}: trace {last}, lines {e}"
        );
    }
    assert!(steps > 20, "only {steps} steps: the demo should need work");
    // The guarantee of the sweeps: the sequence objective Σ_n E(s_n)
    // (after the forward pass, then after each sweep) never increases, and
    // its last value is that of the final lines.
    let seq = &trace.sequence_energy;
    assert_eq!(seq.len(), trace.sweeps + 1);
    for w in seq.windows(2) {
        assert!(w[1] <= w[0] + 1e-9, "sequence objective went up: {seq:?}");
    }
    // On the demo a second sweep still lowers it.
    assert!(trace.sweeps >= 2 && seq[2] < seq[1] - 1e-6, "{seq:?}");
    let total: f64 = (0..count)
        .map(|n| {
            let frame = &lines.frames[n];
            (frame.lines.iter().enumerate())
                .map(|(m, l)| {
                    let r = LineReference::new(
                        &frame.references[m],
                        &initial.frames[n].lines[m].pixels,
                    );
                    let prev =
                        (n > 0).then(|| TemporalRef::new(&lines.frames[n - 1].lines[m].pixels));
                    line_energy(&l.pixels, &r, prev.as_ref(), &input.weights)
                })
                .sum::<f64>()
        })
        .sum();
    // The stillness step after the sweeps starts from the sweeps' result
    // and descends on the objective plus the price of the lines' blinks;
    // its record is the final lines'.
    let still = &trace.stillness;
    let last = seq[seq.len() - 1];
    assert_eq!(still.energy_before.to_bits(), last.to_bits());
    assert!(
        (total - still.energy_after).abs() < 1e-9,
        "sequence objective: trace {}, lines {total}",
        still.energy_after
    );
    assert_eq!(
        still.blinks_after,
        pixtween::optimize::stillness::line_blinks(lines)
    );
    assert!(
        still.objective_after() <= still.objective_before() + 1e-9,
        "{still:?}"
    );
    if still.moves > 0 {
        assert!(still.objective_after() < still.objective_before() - 1e-9);
        assert!(still.blinks_after < still.blinks_before, "{still:?}");
    }
}

// ------------------------------------------------------------- exactness

#[test]
fn rest_pose_and_integer_translation_leave_the_lines_as_drawn() {
    let base = demo();
    let mut rest = base.clone();
    rest.keyframes = vec![
        KeyPose {
            frame: 0,
            pose: base.anchors.clone(),
            easing: Easing::Linear,
        },
        KeyPose {
            frame: 3,
            pose: base.anchors.clone(),
            easing: Easing::Linear,
        },
    ];
    let mut moved = rest.clone();
    moved.canvas = Canvas {
        width: 64,
        height: 64,
        offset_x: 6,
        offset_y: 8,
    };
    moved.keyframes[1].pose = base
        .anchors
        .iter()
        .map(|p| *p + pixtween::geom::Vector::new(3.0, -2.0))
        .collect();
    for input in [rest, moved] {
        let t = tween(&input, &no_progress).expect("tween");
        let mut b = input.clone();
        b.method = Method::Bresenham;
        let tb = tween(&b, &no_progress).expect("tween");
        let (lo, lb) = (t.lines.as_ref().unwrap(), tb.lines.as_ref().unwrap());
        for n in [0, lo.frames.len() - 1] {
            assert_eq!(lo.frames[n], lb.frames[n], "frame {n}");
            assert_eq!(t.frames[n].image, tb.frames[n].image, "frame {n}");
        }
        let trace = t.optimize_trace.unwrap();
        assert_eq!(trace.frames[0].frozen_lines, t.features.lines.len());
    }
}

// ----------------------------------------------------------- determinism

#[test]
fn one_and_four_threads_give_identical_bytes() {
    let run = |threads: usize, input: &TweenInput| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| tween(input, &no_progress).expect("tween"))
    };
    for input in [demo(), demo_turn(Method::Optimized)] {
        let a = run(1, &input);
        let b = run(4, &input);
        assert_eq!(a.frames.len(), b.frames.len());
        for (x, y) in a.frames.iter().zip(&b.frames) {
            assert_eq!(x.image.pixels(), y.image.pixels(), "frame {}", x.frame);
        }
        assert_eq!(a.lines, b.lines);
        assert_eq!(a.optimize_trace, b.optimize_trace);
    }
    // And the optimizer's own knob.
    let t = tween(&pixtween::demo::input(Method::Bresenham), &no_progress).unwrap();
    let seq = t.lines.unwrap();
    let opt = |threads| {
        let o = pixtween::optimize::Options {
            threads: Some(threads),
            ..Default::default()
        };
        pixtween::optimize::optimize_sequence(&seq, &t.features, &o, &|_| true).unwrap()
    };
    assert_eq!(opt(1), opt(4));
}

// ------------------------------------------------------------- operators

#[test]
fn every_operator_keeps_the_path_connected_and_the_fixed_pixels() {
    use pixtween::optimize::operators::{Op, candidates};
    let mut rng = Lcg(7);
    let mut seen = [0usize; 5];
    for _ in 0..200 {
        let n = 3 + rng.below(12) as usize;
        let path = random_path(&mut rng, n);
        let mut fixed = vec![false; n];
        fixed[0] = true;
        fixed[n - 1] = true;
        if n > 4 {
            fixed[n / 2] = true;
        }
        let mut ops = Vec::new();
        candidates(&path, &fixed, false, &mut ops);
        let mut out = Vec::new();
        for op in &ops {
            let new = op.apply(&path, &mut out);
            assert!(connected(&out), "{op:?} on {path:?} gives {out:?}");
            let mut f = fixed.clone();
            op.apply_fixed(&mut f);
            assert_eq!(f.len(), out.len());
            // Fixed pixels are kept, in order.
            let kept: Vec<Pixel> = out.iter().zip(&f).filter(|x| *x.1).map(|x| *x.0).collect();
            let want: Vec<Pixel> = path
                .iter()
                .zip(&fixed)
                .filter(|x| *x.1)
                .map(|x| *x.0)
                .collect();
            assert_eq!(kept, want, "{op:?}");
            for (k, q) in new.iter().flatten() {
                assert_eq!(out[*k], *q);
            }
            seen[match op {
                Op::Delete(_) => 0,
                Op::Shift(..) => 1,
                Op::Add(..) => 2,
                Op::Merge(..) => 3,
                Op::Split(..) => 4,
            }] += 1;
        }
    }
    assert!(
        seen.iter().all(|&c| c > 0),
        "operators never generated: {seen:?}"
    );
}

#[test]
fn operators_on_a_closed_line_keep_it_closed() {
    use pixtween::optimize::operators::candidates;
    // A diamond-ish loop.
    let path = px(&[
        (2, 0),
        (3, 0),
        (4, 1),
        (4, 2),
        (3, 3),
        (2, 3),
        (1, 2),
        (1, 1),
    ]);
    let fixed = vec![false; path.len()];
    let mut ops = Vec::new();
    candidates(&path, &fixed, true, &mut ops);
    assert!(!ops.is_empty());
    let mut out = Vec::new();
    for op in &ops {
        op.apply(&path, &mut out);
        assert!(
            connected(&out) && out[out.len() - 1].is_8_neighbour(out[0]),
            "{op:?}"
        );
    }
}

#[test]
fn delete_shift_add_merge_split_on_authored_paths() {
    use pixtween::optimize::operators::{Op, candidates};
    let fixed_ends = |n: usize| {
        let mut f = vec![false; n];
        f[0] = true;
        f[n - 1] = true;
        f
    };
    let ops_of = |p: &[Pixel]| {
        let mut ops = Vec::new();
        candidates(p, &fixed_ends(p.len()), false, &mut ops);
        ops
    };
    // An L corner can be cut: delete the corner pixel.
    let l = px(&[(0, 0), (1, 0), (1, 1), (2, 2)]);
    assert!(ops_of(&l).contains(&Op::Delete(1)));
    // A straight run has nothing to delete, and shifts go sideways only.
    let row = px(&[(0, 0), (1, 0), (2, 0)]);
    let ops = ops_of(&row);
    assert!(!ops.iter().any(|o| matches!(o, Op::Delete(_))));
    let shifts: Vec<Op> = ops
        .iter()
        .copied()
        .filter(|o| matches!(o, Op::Shift(..)))
        .collect();
    assert_eq!(
        shifts,
        vec![
            Op::Shift(1, Pixel::new(1, 1)),
            Op::Shift(1, Pixel::new(1, -1))
        ]
    );
    // A spike: its tip can move back into the row.
    let spike = px(&[(0, 0), (1, 0), (2, -1), (3, 0), (4, 0)]);
    assert!(ops_of(&spike).contains(&Op::Shift(2, Pixel::new(2, 0))));
    // Merge two pixels of a detour into one: (1, 0), (2, 1) become (1, 1).
    let detour = px(&[(0, 0), (1, 0), (2, 1), (2, 2)]);
    assert!(ops_of(&detour).contains(&Op::Merge(1, Pixel::new(1, 1))));
    // Split one diagonal pixel into two.
    let diag = px(&[(0, 0), (1, 1), (2, 2)]);
    assert!(ops_of(&diag).contains(&Op::Split(1, Pixel::new(1, 0), Pixel::new(2, 1))));
    // Fixed ends never move.
    assert!(ops_of(&row).iter().all(|o| !matches!(
        o,
        Op::Shift(0, _) | Op::Shift(2, _) | Op::Delete(0) | Op::Delete(2)
    )));
}

#[test]
fn legality_refuses_overlap_contact_blocks_and_folds() {
    use pixtween::optimize::operators::{Ctx, Grid, Op};
    let line = px(&[(0, 2), (1, 2), (2, 2), (3, 2), (4, 2)]);
    let other = px(&[(0, 0), (1, 0), (2, 0), (3, 0), (4, 0)]);
    let mut grid = Grid::new(Pixel::new(-3, -3), Pixel::new(8, 8));
    grid.apply(&line, false);
    grid.apply(&other, false);
    let mut base = line.clone();
    base.sort();
    let ctx = Ctx {
        grid: &grid,
        baseline: &base,
        junctions: &[],
        closed: false,
        shared: None,
        leash: None,
    };
    let mut out = Vec::new();
    let ok = |op: Op, out: &mut Vec<Pixel>| {
        let new = op.apply(&line, out);
        ctx.op_ok(out, &new)
    };
    // Shifting up to (2, 1) touches the other line: refused.
    assert!(!ok(Op::Shift(2, Pixel::new(2, 1)), &mut out));
    // Shifting down is fine.
    assert!(ok(Op::Shift(2, Pixel::new(2, 3)), &mut out));
    // Adding (1, 3) between (1, 2) and (2, 2) would close no block, but
    // adding (2, 3) after a shift... a direct 2×2: add (1, 3) next to an
    // existing L.
    let ell = px(&[(0, 2), (1, 2), (1, 3), (2, 4)]);
    let mut g2 = Grid::new(Pixel::new(-3, -3), Pixel::new(8, 8));
    g2.apply(&ell, false);
    let mut b2 = ell.clone();
    b2.sort();
    let ctx2 = Ctx {
        grid: &g2,
        baseline: &b2,
        junctions: &[],
        closed: false,
        shared: None,
        leash: None,
    };
    // (0, 3) is adjacent to (0, 2) and (1, 3): inserting it makes the
    // block (0..1, 2..3).
    let new = Op::Add(0, Pixel::new(0, 3)).apply(&ell, &mut out);
    assert!(connected(&out));
    assert!(!ctx2.op_ok(&out, &new), "2×2 block accepted: {out:?}");
    // A fold: a pixel touching the line four steps away.
    let hook = px(&[(0, 0), (1, 0), (2, 0), (3, 1), (2, 2), (1, 2)]);
    let mut g3 = Grid::new(Pixel::new(-3, -3), Pixel::new(8, 8));
    g3.apply(&hook, false);
    let mut b3 = hook.clone();
    b3.sort();
    let ctx3 = Ctx {
        grid: &g3,
        baseline: &b3,
        junctions: &[],
        closed: false,
        shared: None,
        leash: None,
    };
    let new = Op::Shift(4, Pixel::new(2, 1)).apply(&hook, &mut out);
    assert!(!ctx3.op_ok(&out, &new), "fold accepted: {out:?}");
    // Overlap with another line.
    let new = Op::Shift(2, Pixel::new(2, 0)).apply(&line, &mut out);
    assert!(!ctx.op_ok(&out, &new));
    // Thin lines: an added pixel is always redundant (its path neighbours
    // touch), so add is refused away from junctions...
    let new = Op::Add(1, Pixel::new(1, 3)).apply(&line, &mut out);
    assert!(connected(&out));
    assert!(!ctx.op_ok(&out, &new));
    // ...and a split that would leave a neighbour as an L corner too.
    let diag = px(&[(0, 4), (1, 5), (2, 6), (3, 7)]);
    let mut g4 = Grid::new(Pixel::new(-3, -3), Pixel::new(9, 9));
    g4.apply(&diag, false);
    let mut b4 = diag.clone();
    b4.sort();
    let ctx4 = Ctx {
        grid: &g4,
        baseline: &b4,
        junctions: &[],
        closed: false,
        shared: None,
        leash: None,
    };
    // (1, 5) -> (1, 4), (2, 5): (1, 4) touches (0, 4) and (2, 5), fine, but
    // (2, 5) touches (1, 5)? gone; it touches (2, 6) and (1, 4): thin.
    let new = Op::Split(1, Pixel::new(1, 4), Pixel::new(2, 5)).apply(&diag, &mut out);
    assert!(ctx4.op_ok(&out, &new), "{out:?}");
    // Near a junction pixel the thin rule does not apply (lines meet in
    // corners there).
    let junctions = [Pixel::new(0, 2)];
    let near = Ctx {
        junctions: &junctions,
        ..ctx
    };
    let new = Op::Add(0, Pixel::new(0, 3)).apply(&line, &mut out);
    assert!(near.op_ok(&out, &new));
}

// ------------------------------------------------------------ hand cases

/// The feature set of one open line between two free ends, drawn as
/// `source` (the optimizer only asks whether a frame's raster is a
/// translation of it) with the polyline `reference`.
fn one_line_features(source: &[Pixel], reference: &[Point]) -> pixtween::lines::FeatureSet {
    use pixtween::lines::{FeatureLine, FeatureSet};
    FeatureSet {
        width: 32,
        height: 32,
        threshold: Some(30),
        feature_mask: vec![false; 32 * 32],
        dark_areas: vec![false; 32 * 32],
        junctions: vec![],
        lines: vec![FeatureLine {
            pixels: source.to_vec(),
            closed: false,
            start_junction: None,
            end_junction: None,
            through_junctions: vec![],
            polyline: reference.to_vec(),
        }],
    }
}

/// One frame of that line: its raster `pixels` and its reference.
fn one_line_frame(pixels: &[Pixel], reference: &[Point]) -> pixtween::raster::FrameLines {
    use pixtween::raster::bresenham::RasterLine;
    pixtween::raster::FrameLines {
        lines: vec![RasterLine {
            pixels: pixels.to_vec(),
            colours: vec![[0, 0, 0, 255]; pixels.len()],
        }],
        references: vec![reference.to_vec()],
        junctions: vec![],
    }
}

/// Runs the optimizer on one open line between two free ends: `source` is
/// the line as drawn (only used to decide whether it is a translation),
/// `initial` its rasterization, `reference` its polyline.
fn optimize_one(
    source: &[Pixel],
    initial: &[Pixel],
    reference: &[Point],
) -> (Vec<Pixel>, pixtween::optimize::Trace) {
    let features = one_line_features(source, reference);
    let seq = pixtween::raster::LineSequence {
        frames: vec![one_line_frame(initial, reference)],
    };
    let (out, trace) =
        pixtween::optimize::optimize_sequence(&seq, &features, &Default::default(), &|_| true)
            .unwrap();
    (out.frames[0].lines[0].pixels.clone(), trace)
}

#[test]
fn optimization_removes_a_one_pixel_spike() {
    let reference = vec![Point::new(2.0, 5.0), Point::new(12.0, 5.0)];
    let straight: Vec<Pixel> = (2..=12).map(|x| Pixel::new(x, 5)).collect();
    let mut spiky = straight.clone();
    spiky[5] = Pixel::new(7, 4);
    let source: Vec<Pixel> = (0..=12).map(|x| Pixel::new(x, 0)).collect();
    let (got, trace) = optimize_one(&source, &spiky, &reference);
    assert_eq!(got, straight);
    assert!(trace.frames[0].line_steps >= 1);
}

#[test]
fn optimization_removes_a_non_monotonic_jag() {
    use pixtween::optimize::metrics::jaggy::nonmonotonic_triplets;
    // Slope 1/3: spans 3, 3, 3, 3 ideally. Drawn as 3, 1, 5, 3 — the
    // middle is a jag (1 < 3, 1 < 5).
    let reference = vec![Point::new(0.0, 0.0), Point::new(11.0, 3.0)];
    let mut jag = Vec::new();
    let spans = [3, 1, 5, 3];
    let (mut x, mut y) = (0, 0);
    for s in spans {
        for _ in 0..s {
            jag.push(Pixel::new(x, y));
            x += 1;
        }
        y += 1;
    }
    y -= 1;
    let _ = y;
    assert!(connected(&jag));
    assert!(nonmonotonic_triplets(&jag) > 0);
    let source: Vec<Pixel> = (0..=20).map(|x| Pixel::new(x, 0)).collect();
    let (got, _) = optimize_one(&source, &jag, &reference);
    assert!(connected(&got));
    assert_eq!(got[0], jag[0]);
    assert_eq!(got[got.len() - 1], jag[jag.len() - 1]);
    assert_eq!(nonmonotonic_triplets(&got), 0, "{got:?}");
}

// -------------------------------------------- fast metrics equal the slow

#[test]
fn incremental_temporal_equals_the_full_programme() {
    use pixtween::optimize::metrics::TemporalRef;
    use pixtween::optimize::metrics::temporal::{TemporalState, temporal_energy};
    use pixtween::optimize::operators::candidates;
    let mut rng = Lcg(11);
    let mut checked = 0;
    for _ in 0..60 {
        let n = 3 + rng.below(14) as usize;
        let old = random_path(&mut rng, n);
        let m = 3 + rng.below(14) as usize;
        let cur = random_path(&mut rng, m);
        let prev = TemporalRef::new(&old);
        let mut state = TemporalState::new(&prev, &cur);
        assert_eq!(state.current(), temporal_energy(&old, &cur));
        let mut fixed = vec![false; cur.len()];
        fixed[0] = true;
        *fixed.last_mut().unwrap() = true;
        let mut ops = Vec::new();
        candidates(&cur, &fixed, false, &mut ops);
        let mut out = Vec::new();
        for op in &ops {
            op.apply(&cur, &mut out);
            assert_eq!(state.evaluate(&out), temporal_energy(&old, &out), "{op:?}");
            checked += 1;
        }
        // Unrelated candidates too.
        let other = random_path(&mut rng, 5);
        assert_eq!(state.evaluate(&other), temporal_energy(&old, &other));
    }
    assert!(checked > 500);
}

#[test]
fn fast_shape_metric_is_bit_identical() {
    use pixtween::optimize::metrics::ShapeRef;
    let mut rng = Lcg(5);
    let mut scratch = Vec::new();
    for case in 0..600 {
        let m = 2 + rng.below(if case % 2 == 0 { 20 } else { 70 }) as usize;
        let p = random_path(&mut rng, m);
        let k = [1, 2, 4, 9, 30][case % 5];
        let r: Vec<Point> = (0..k)
            .map(|_| Point::new(rng.below(100) as f64 / 7.0, rng.below(100) as f64 / 9.0))
            .collect();
        let s = ShapeRef::new(&r);
        assert_eq!(
            s.evaluate_with(&p, &mut scratch).to_bits(),
            s.evaluate(&p).to_bits()
        );
    }
}

// ------------------------------------------------------------------ fill

/// The knight's visor (docs/compare-knight-nod.png, frames 2-4): a dark
/// area one pixel inside an outline that the optimizer moves outwards by
/// one pixel. The gap pixel between them was on no line before or after, so
/// it keeps its own (interior) sample, the vacated pixel takes the interior
/// colour from its own side, and the dark area neither grows nor merges
/// with the outline.
#[test]
fn a_moved_outline_does_not_eat_the_dark_area_beside_it() {
    use pixtween::fill::settle_vacated;
    use pixtween::raster::Sprite;
    use pixtween::raster::bresenham::RasterLine;
    const K: [u8; 4] = [2, 2, 2, 255];
    const G: [u8; 4] = [127, 162, 173, 255];
    let palette = [('K', K), ('g', G), ('v', K)];
    // The frame as settle_vacated gets it: the fill with the optimized
    // lines drawn. Column 2 is the initial left outline, column 1 the
    // optimized one; the visor `v` (a dark area, not a line) is columns
    // 4-6. The fill under the initial outline sampled the visor (an
    // ambiguous sample on the deformed outline itself).
    let rows = [
        "..KKKKKK.",
        ".KvgvvvgK",
        ".KvgvvvgK",
        ".KvgvvvgK",
        ".KvgvvvgK",
        "..KKKKKK.",
    ];
    let mut image = Sprite::from_ascii(&rows, &palette);
    let line = |xs: &[(i32, i32)]| RasterLine {
        pixels: xs.iter().map(|&(x, y)| Pixel::new(x, y)).collect(),
        colours: vec![K; xs.len()],
    };
    let top: Vec<(i32, i32)> = (2..8).map(|x| (x, 0)).collect();
    let bottom: Vec<(i32, i32)> = (2..8).map(|x| (x, 5)).collect();
    let right: Vec<(i32, i32)> = (1..5).map(|y| (8, y)).collect();
    let left_before: Vec<(i32, i32)> = (1..5).map(|y| (2, y)).collect();
    let left_after: Vec<(i32, i32)> = (1..5).map(|y| (1, y)).collect();
    let initial = [line(&top), line(&bottom), line(&right), line(&left_before)];
    let optimized = [line(&top), line(&bottom), line(&right), line(&left_after)];
    settle_vacated(&mut image, &initial, &optimized);
    for y in 1..5 {
        let p = |x| image.get(Pixel::new(x, y));
        assert_eq!(p(3), G, "row {y}: the gap pixel keeps its interior sample");
        assert_eq!(p(2), G, "row {y}: the vacated pixel takes the gap's colour");
        assert_eq!(p(4), K, "row {y}: the visor stays");
        assert_eq!(p(0), [0; 4], "row {y}: outside stays transparent");
    }
}

/// Regression (demo frame 11, right ear drawn a pixel too wide): a
/// transplant took a stretch of the previous frame's outline where the
/// line had moved by more than a pixel, which lowered `E_tc` more than it
/// cost in shape. A transplanted pixel must lie within
/// `TRANSPLANT_REACH` (1 px) of this frame's reference.
#[test]
fn regression_a_transplant_stays_within_a_pixel_of_the_reference() {
    use pixtween::optimize::frame::TRANSPLANT_REACH;
    use pixtween::optimize::{Options, Weights};
    use pixtween::raster::LineSequence;
    let straight: Vec<Pixel> = (2..=14).map(|x| Pixel::new(x, 5)).collect();
    let line_ref = vec![Point::new(2.0, 5.0), Point::new(14.0, 5.0)];
    // Frame 0 bumps up by `h` pixels over x = 7..=9.
    let run = |h: i32| {
        let mut bump: Vec<Pixel> = (2..=6).map(|x| Pixel::new(x, 5)).collect();
        for k in 1..h {
            bump.push(Pixel::new(6, 5 - k));
        }
        bump.extend((7..=9).map(|x| Pixel::new(x, 5 - h)));
        for k in (1..h).rev() {
            bump.push(Pixel::new(10, 5 - k));
        }
        bump.extend((10..=14).map(|x| Pixel::new(x, 5)));
        let bump_ref = vec![
            Point::new(2.0, 5.0),
            Point::new(6.0, 5.0),
            Point::new(7.0, f64::from(5 - h)),
            Point::new(9.0, f64::from(5 - h)),
            Point::new(10.0, 5.0),
            Point::new(14.0, 5.0),
        ];
        let seq = LineSequence {
            frames: vec![
                one_line_frame(&bump, &bump_ref),
                one_line_frame(&straight, &line_ref),
            ],
        };
        // Not a translation of either frame's raster (those are left as
        // drawn).
        let source: Vec<Pixel> = (0..=12).map(|x| Pixel::new(x, 20 + x / 7)).collect();
        let features = one_line_features(&source, &line_ref);
        // A temporal weight so high that copying frame 0 pays off.
        let options = Options {
            weights: Weights {
                tc: 60.0,
                ..Weights::default()
            },
            ..Options::default()
        };
        let (out, trace) =
            pixtween::optimize::optimize_sequence(&seq, &features, &options, &|_| true).unwrap();
        (
            out.frames[1].lines[0].pixels.clone(),
            trace.frames[1].transplants,
        )
    };
    // One pixel away: within reach, the stretch is taken.
    let (near, taken) = run(1);
    assert!(taken > 0, "{near:?}");
    // Two pixels away: out of reach, refused; frame 1 keeps to its line.
    let (far, taken) = run(2);
    assert_eq!(taken, 0, "{far:?}");
    for p in &far {
        let d = pixtween::geom::distance_to_polyline(p.center(), &line_ref);
        assert!(d <= TRANSPLANT_REACH, "{p:?} is {d} px from the line");
    }
}
