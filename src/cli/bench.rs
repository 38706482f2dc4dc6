//! `pixtween bench`: the speed goals, measured (never asserted in tests).
//!
//! Times preprocessing (extract + vectorize + mesh) and whole tweens of the
//! demo creature drawn at 64×64 with every method (on all cores), then the
//! `optimized` tween on one thread, and prints the median of several runs.
//! `--sprite PNG` (repeatable) adds real sprites: the `optimized` tween of
//! the quality report's 30° turn (12 frames, automatic anchors) of each, on
//! one thread and on all cores; `--sprites-only` skips the demo creature.
//! After the creature (11 lines), the same `optimized` tween on one thread
//! of the creature with five inner lines ([`crate::demo::lined_creature`]),
//! the "64×64 sprite with about 15 lines".

use std::time::Instant;

use crate::error::Result;
use crate::lines::FeatureSource;
use crate::mesh::MeshParams;
use crate::pipeline::{Method, no_progress, tween};

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Runs per measurement (the median is reported).
    #[arg(long, default_value_t = 21)]
    pub runs: usize,
    /// Also time the `optimized` 30° turn of these sprites (one thread and
    /// all cores).
    #[arg(long = "sprite", value_name = "PNG")]
    pub sprites: Vec<std::path::PathBuf>,
    /// Time only the `--sprite` sprites (skip the demo creature).
    #[arg(long, requires = "sprites")]
    pub sprites_only: bool,
}

fn median_ms(runs: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut times = Vec::with_capacity(runs);
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        f()?;
        times.push(t.elapsed().as_secs_f64() * 1000.0);
    }
    times.sort_by(f64::total_cmp);
    Ok(times[times.len() / 2])
}

pub fn run(args: &BenchArgs) -> Result<i32> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| crate::error::Error::Internal(format!("thread pool: {e}")))?;
    if !args.sprites_only {
        demo(args, &pool)?;
        lined(args, &pool)?;
    }
    for path in &args.sprites {
        sprite(args, &pool, path)?;
    }
    Ok(0)
}

/// The demo creature: preprocessing, every method on all cores, then
/// `optimized` on one thread.
fn demo(args: &BenchArgs, pool: &rayon::ThreadPool) -> Result<()> {
    let sprite = crate::demo::creature(64);
    let features = crate::lines::extract(&sprite, &FeatureSource::Auto)?;
    outln!(
        "sprite: demo creature 64x64, {} opaque px, {} lines, {} junctions",
        sprite.opaque_count(),
        features.lines.len(),
        features.junctions.len()
    );
    let pre = median_ms(args.runs, || {
        let f = crate::lines::extract(&sprite, &FeatureSource::Auto)?;
        let m = crate::mesh::build(&sprite, &[], &MeshParams::default())?;
        for l in &f.lines {
            let _ = m.mesh.embed(&l.polyline);
        }
        Ok(())
    })?;
    outln!(
        "preprocess (extract + vectorize + mesh + embed): {pre:.2} ms (median of {})",
        args.runs
    );
    // 12 frames: rest at 0, pose at 11.
    let mut input = crate::demo::bench_input(Method::Bresenham);
    for method in crate::pipeline::IMPLEMENTED_METHODS {
        input.method = method;
        let mut frames = 0;
        let t = median_ms(args.runs, || {
            frames = tween(&input, &no_progress)?.frames.len();
            Ok(())
        })?;
        outln!(
            "tween {method}, {frames} frames 64x64, total: {t:.2} ms ({:.2} ms/frame)",
            t / frames.max(1) as f64
        );
    }
    // The optimizer on one core: the whole tween and the optimization
    // alone, per frame (the first frame is the rest pose, left as drawn).
    input.method = Method::Optimized;
    let (t, opt, frames) = one_thread(args.runs, pool, &input)?;
    let per = |x: f64| x / frames.max(1) as f64;
    outln!(
        "tween optimized on 1 thread, {frames} frames 64x64, total: {t:.2} ms ({:.2} ms/frame); optimization alone {opt:.2} ms ({:.2} ms/frame)",
        per(t),
        per(opt)
    );
    Ok(())
}

/// The creature with inner lines (about 15 lines, the size of
/// sprite): the same tween, `optimized` on one thread.
fn lined(args: &BenchArgs, pool: &rayon::ThreadPool) -> Result<()> {
    let input = crate::demo::lined_bench_input(Method::Optimized);
    let features = crate::lines::extract(&input.source, &FeatureSource::Auto)?;
    outln!(
        "sprite: lined creature 64x64 (the creature with 5 inner lines), {} opaque px, {} lines, {} junctions, {} feature px",
        input.source.opaque_count(),
        features.lines.len(),
        features.junctions.len(),
        features.lines.iter().map(|l| l.pixels.len()).sum::<usize>()
    );
    let (t, opt, frames) = one_thread(args.runs, pool, &input)?;
    let per = |x: f64| x / frames.max(1) as f64;
    outln!(
        "tween optimized of the lined creature on 1 thread, {frames} frames 64x64, total: {t:.2} ms ({:.2} ms/frame); optimization alone {opt:.2} ms ({:.2} ms/frame)",
        per(t),
        per(opt)
    );
    Ok(())
}

/// A real sprite's `optimized` 30° turn: on one thread, and on all cores.
fn sprite(args: &BenchArgs, pool: &rayon::ThreadPool, path: &std::path::Path) -> Result<()> {
    let sprite = crate::raster::io::read_png(path, &crate::protocol::Limits::default())?;
    let features = crate::lines::extract(&sprite, &FeatureSource::Auto)?;
    let input = crate::quality::turn_input(&sprite, 30f64.to_radians(), 12, Method::Optimized);
    let (t, opt, frames) = one_thread(args.runs, pool, &input)?;
    let all = median_ms(args.runs, || tween(&input, &no_progress).map(|_| ()))?;
    let per = |x: f64| x / frames.max(1) as f64;
    outln!(
        "{}: {}x{}, {} lines, {} feature px; optimized 30° turn, {frames} frames: 1 thread {t:.2} ms ({:.2} ms/frame; optimization alone {opt:.2} ms, {:.2} ms/frame); all cores {all:.2} ms",
        path.display(),
        sprite.width(),
        sprite.height(),
        features.lines.len(),
        features.lines.iter().map(|l| l.pixels.len()).sum::<usize>(),
        per(t),
        per(opt)
    );
    Ok(())
}

/// Median total and optimization time of `input` on `pool`, and its frames.
fn one_thread(
    runs: usize,
    pool: &rayon::ThreadPool,
    input: &crate::pipeline::TweenInput,
) -> Result<(f64, f64, usize)> {
    let mut frames = 0;
    let mut optimize = Vec::new();
    let t = median_ms(runs, || {
        let tw = pool.install(|| tween(input, &no_progress))?;
        frames = tw.frames.len();
        optimize.push(tw.timings.optimize);
        Ok(())
    })?;
    optimize.sort_by(f64::total_cmp);
    Ok((
        t,
        optimize.get(optimize.len() / 2).copied().unwrap_or(0.0),
        frames,
    ))
}
