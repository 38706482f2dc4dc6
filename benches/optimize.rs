//! Criterion bench of the feature-aware optimizer (paper §4, Algorithm 1;
//! issue 3 speed goal: under 20 ms per frame on one core for a 64×64 sprite
//! with about 15 lines).
//!
//! Input: the demo creature drawn at 64×64, a 12-frame tween from the rest
//! pose to the demo's first pose (as `pixtween bench`), rasterized once by
//! Bresenham (`LineSequence`). Measured: `optimize_sequence` alone on a
//! one-thread pool; the throughput is in frames, so criterion reports the
//! time per frame. The same for the creature with five inner lines
//! (`demo::lined_creature`: 16 lines, 8 junctions). Run with
//! `cargo bench --bench optimize`.

#![allow(clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pixtween::optimize::{Options, optimize_sequence};
use pixtween::pipeline::{Method, no_progress, tween};

fn bench_optimize(c: &mut Criterion) {
    let input = pixtween::demo::bench_input(Method::Bresenham);
    let t = tween(&input, &no_progress).expect("bresenham tween");
    let sequence = t.lines.expect("line sequence");
    let options = Options {
        threads: Some(1),
        ..Options::default()
    };
    let mut group = c.benchmark_group("optimize");
    group.sample_size(20);
    group.throughput(Throughput::Elements(sequence.frames.len() as u64));
    group.bench_function("demo_64x64_12_frames_one_thread", |b| {
        b.iter(|| optimize_sequence(&sequence, &t.features, &options, &|_| true).expect("optimize"))
    });
    // The creature with inner lines (16 lines, the "about 15").
    let lined = tween(
        &pixtween::demo::lined_bench_input(Method::Bresenham),
        &no_progress,
    )
    .expect("bresenham tween");
    let lined_sequence = lined.lines.expect("line sequence");
    group.throughput(Throughput::Elements(lined_sequence.frames.len() as u64));
    group.bench_function("lined_64x64_12_frames_one_thread", |b| {
        b.iter(|| {
            optimize_sequence(&lined_sequence, &lined.features, &options, &|_| true)
                .expect("optimize")
        })
    });
    group.finish();
}

criterion_group!(benches, bench_optimize);
criterion_main!(benches);
