//! `cargo run --release --example opt_profile -- [--runs N] [--motions] INPUT...`:
//! the optimizer alone (`optimize::optimize_sequence` on a one-thread
//! pool) on each input, for profiling (`perf record`, `valgrind --tool=
//! callgrind`) and for checking that a speed change changed nothing.
//!
//! An INPUT is `creature` (the benchmark's demo creature tween), `lined`
//! (the same tween of the creature with inner lines,
//! `pixtween::demo::lined_creature`; with `SAVE=PNG` its sprite is written
//! there) or a sprite PNG (the quality report's 30° turn, 12 frames). With
//! `--motions` a PNG also runs the nod, the grow and the squash (7
//! frames, as `examples/line_invariants`). Per input and motion it prints
//! the median optimization time, the line evaluations and a fingerprint
//! (FNV-1a of every output pixel and junction): equal fingerprints before
//! and after a change mean the same output. A measuring tool: it panics on
//! bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Instant;

use pixtween::optimize::{Options, optimize_sequence};
use pixtween::pipeline::{Method, TweenInput, no_progress, tween};
use pixtween::quality::{nod_input, scale_input, turn_input};
use pixtween::raster::io::read_png;

fn fnv(h: &mut u64, v: i64) {
    for b in v.to_le_bytes() {
        *h ^= u64::from(b);
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

fn run(name: &str, input: &TweenInput, runs: usize, pool: &rayon::ThreadPool) {
    let t = tween(
        &TweenInput {
            method: Method::Bresenham,
            ..input.clone()
        },
        &no_progress,
    )
    .unwrap();
    let sequence = t.lines.unwrap();
    let options = Options {
        threads: None,
        keep_reach: input.deformation == pixtween::arap::Deformation::Stretch,
        weights: input.weights,
    };
    let mut times = Vec::new();
    let mut result = None;
    for _ in 0..runs.max(1) {
        let s = Instant::now();
        let r = pool
            .install(|| optimize_sequence(&sequence, &t.features, &options, &|_| true))
            .unwrap();
        times.push(s.elapsed().as_secs_f64() * 1000.0);
        result = Some(r);
    }
    times.sort_by(f64::total_cmp);
    let (out, trace) = result.unwrap();
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for f in &out.frames {
        for l in &f.lines {
            fnv(&mut h, l.pixels.len() as i64);
            for p in &l.pixels {
                fnv(&mut h, i64::from(p.x));
                fnv(&mut h, i64::from(p.y));
            }
        }
        for p in &f.junctions {
            fnv(&mut h, i64::from(p.x));
            fnv(&mut h, i64::from(p.y));
        }
    }
    let evals: usize = trace
        .frames
        .iter()
        .chain(&trace.refinement)
        .map(|f| f.line_evaluations + f.junction_evaluations)
        .sum();
    let frames = out.frames.len().max(1);
    println!(
        "{name}: {} lines, {frames} frames, {:.2} ms/frame (median of {}), {evals} evaluations, fingerprint {h:016x}",
        t.features.lines.len(),
        times[times.len() / 2] / frames as f64,
        times.len()
    );
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut runs = 1;
    if let Some(i) = args.iter().position(|a| a == "--runs") {
        runs = args[i + 1].parse().unwrap();
        args.drain(i..i + 2);
    }
    let motions = args.iter().any(|a| a == "--motions");
    args.retain(|a| a != "--motions");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for a in &args {
        if a == "creature" {
            run(
                a,
                &pixtween::demo::bench_input(Method::Optimized),
                runs,
                &pool,
            );
            continue;
        }
        if a == "lined" {
            let input = pixtween::demo::lined_bench_input(Method::Optimized);
            if let Some(path) = std::env::var_os("SAVE") {
                pixtween::raster::io::write_png_atomic(path.as_ref(), &input.source).unwrap();
            }
            run(a, &input, runs, &pool);
            continue;
        }
        let s = read_png(std::path::Path::new(a), &Default::default()).unwrap();
        let name = std::path::Path::new(a)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        run(
            &format!("{name} turn"),
            &turn_input(&s, 30f64.to_radians(), 12, Method::Optimized),
            runs,
            &pool,
        );
        if motions {
            let m = Method::Optimized;
            run(
                &format!("{name} nod"),
                &nod_input(&s, 30f64.to_radians(), 7, m),
                runs,
                &pool,
            );
            run(
                &format!("{name} grow"),
                &scale_input(&s, 1.5, 1.5, 7, m),
                runs,
                &pool,
            );
            run(
                &format!("{name} squash"),
                &scale_input(&s, 1.3, 0.7, 7, m),
                runs,
                &pool,
            );
        }
    }
}
