//! Criterion bench of the feature-aware optimizer (paper §4, Algorithm 1;
//! issue 3 speed goal: under 20 ms per frame on one core for a 64×64 sprite
//! with about 15 lines).
//!
//! Input: the demo creature drawn at 64×64, a 12-frame tween from the rest
//! pose to the demo's first pose (as `pixtween bench`), rasterized once by
//! Bresenham (`LineSequence`). Measured: `optimize_sequence` alone on a
//! one-thread pool; the throughput is in frames, so criterion reports the
//! time per frame. Run with `cargo bench --bench optimize`.

#![allow(clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pixtween::geom::Point;
use pixtween::optimize::{Options, optimize_sequence};
use pixtween::pipeline::{KeyPose, Method, TweenInput, no_progress, tween};

fn demo_64() -> TweenInput {
    let mut input = pixtween::demo::input(Method::Bresenham);
    let k = 64.0 / f64::from(pixtween::demo::SIZE);
    let scale = |p: Point| Point::new((p.x * k).round(), (p.y * k).round());
    input.source = pixtween::demo::creature(64);
    input.canvas = pixtween::raster::warp::Canvas::of_source(64, 64);
    input.anchors = input.anchors.iter().map(|p| scale(*p)).collect();
    for key in &mut input.keyframes {
        key.pose = key.pose.iter().map(|p| scale(*p)).collect();
    }
    if let (Some(first), Some(mid)) = (
        input.keyframes.first().cloned(),
        input.keyframes.get(1).cloned(),
    ) {
        input.keyframes = vec![first, KeyPose { frame: 11, ..mid }];
    }
    input
}

fn bench_optimize(c: &mut Criterion) {
    let input = demo_64();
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
    group.finish();
}

criterion_group!(benches, bench_optimize);
criterion_main!(benches);
