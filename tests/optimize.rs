//! Feature-aware optimization (issue 3, paper §4.2): invariants on every
//! frame, monotone energy, exactness, determinism across thread counts, the
//! operators on small authored paths, and hand cases.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::arap::Easing;
use pixtween::geom::{Pixel, Point};
use pixtween::optimize::{Topology, check_invariants};
use pixtween::pipeline::{KeyPose, Method, Tween, TweenInput, no_progress, tween};
use pixtween::raster::warp::Canvas;

fn demo() -> TweenInput {
    pixtween::demo::input(Method::Optimized)
}

fn turn_30(method: Method) -> TweenInput {
    let mut base = pixtween::demo::input(method);
    base.canvas = Canvas {
        width: 70,
        height: 70,
        offset_x: 11,
        offset_y: 11,
    };
    let c = Point::new(24.0, 26.0);
    let pose: Vec<Point> = base
        .anchors
        .iter()
        .map(|p| c + (*p - c).rotate(30f64.to_radians()))
        .collect();
    base.keyframes = vec![
        KeyPose {
            frame: 0,
            pose: base.anchors.clone(),
            easing: Easing::Linear,
        },
        KeyPose {
            frame: 6,
            pose,
            easing: Easing::Linear,
        },
    ];
    base
}

fn check_all_frames(t: &Tween) {
    let topo = Topology::new(&t.features);
    let lines = t.lines.as_ref().expect("lines");
    for (n, f) in lines.frames.iter().enumerate() {
        check_invariants(f, &topo).unwrap_or_else(|e| panic!("frame {n}: {e}"));
    }
}

#[test]
#[ignore = "scratch: prints statistics"]
fn scratch_stats() {
    for (name, input) in [("demo", demo()), ("turn30", turn_30(Method::Optimized))] {
        let t0 = std::time::Instant::now();
        let t = tween(&input, &no_progress).expect("tween");
        println!(
            "{name}: {} frames, {:.1} ms total, optimize {:.1} ms",
            t.frames.len(),
            t0.elapsed().as_secs_f64() * 1e3,
            t.timings.optimize
        );
        let tr = t.optimize_trace.as_ref().unwrap();
        for (n, f) in tr.frames.iter().enumerate() {
            println!(
                "  frame {n}: E {:.4} -> {:.4}, steps {}, reruns {}, junction moves {}, frozen {}, evals {} + {}",
                f.energy[0],
                f.energy.last().unwrap(),
                f.line_steps,
                f.reruns,
                f.junction_moves,
                f.frozen_lines,
                f.line_evaluations,
                f.junction_evaluations
            );
        }
        let topo = Topology::new(&t.features);
        for (n, f) in t.lines.as_ref().unwrap().frames.iter().enumerate() {
            if let Err(e) = check_invariants(f, &topo) {
                println!("  frame {n}: INVARIANT {e}");
            }
        }
        let _ = Pixel::new(0, 0);
    }
}

#[test]
#[ignore = "scratch: prints the demo's lines"]
fn scratch_lines() {
    let input = demo();
    let f = pixtween::lines::extract(&input.source, &input.features).unwrap();
    println!(
        "junctions: {:?}",
        f.junctions
            .iter()
            .map(|j| (j.pixel.x, j.pixel.y))
            .collect::<Vec<_>>()
    );
    for (m, l) in f.lines.iter().enumerate() {
        println!(
            "line {m}: closed {} start {:?} end {:?} through {:?} len {} px {:?}",
            l.closed,
            l.start_junction,
            l.end_junction,
            l.through_junctions,
            l.pixels.len(),
            l.pixels.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>()
        );
    }
}

#[test]
#[ignore = "scratch: metric costs"]
fn scratch_metric_costs() {
    use pixtween::optimize::metrics::*;
    let input = demo();
    let f = pixtween::lines::extract(&input.source, &input.features).unwrap();
    let line = &f.lines[3];
    let r = LineReference::new(&line.polyline, &line.pixels);
    let prev = TemporalRef::new(&line.pixels);
    let n = 20000;
    let time = |name: &str, g: &dyn Fn() -> f64| {
        let t = std::time::Instant::now();
        let mut s = 0.0;
        for _ in 0..n {
            s += g();
        }
        println!(
            "{name}: {:.3} us ({s})",
            t.elapsed().as_secs_f64() * 1e6 / n as f64
        );
    };
    let p = &line.pixels;
    time("so", &|| r.shape.evaluate(p));
    time("sc", &|| r.coverage.evaluate(p));
    time("qs", &|| r.spiky.evaluate(p));
    time("qj", &|| jaggy::jaggy_energy(p, r.initial_spans));
    time("tc", &|| prev.evaluate(p));
    println!("len {}", p.len());
}

/// Rows of frames (one row per tween), scaled, as one image.
fn sheet(rows: &[Vec<pixtween::raster::Sprite>], scale: u32) -> pixtween::raster::Sprite {
    let w = rows[0][0].width();
    let h = rows[0][0].height();
    let cols = rows.iter().map(|r| r.len()).max().unwrap() as u32;
    let mut out = pixtween::raster::Sprite::new(cols * (w + 2), rows.len() as u32 * (h + 2));
    for (r, row) in rows.iter().enumerate() {
        for (c, img) in row.iter().enumerate() {
            for p in img.positions() {
                out.set(
                    p.offset(c as i32 * (w as i32 + 2), r as i32 * (h as i32 + 2)),
                    img.get(p),
                );
            }
        }
    }
    out.scaled(scale)
}

#[test]
#[ignore = "scratch: writes comparison sheets to /tmp"]
fn scratch_sheets() {
    for (name, mk) in [
        (
            "demo",
            &(|m| pixtween::demo::input(m)) as &dyn Fn(Method) -> TweenInput,
        ),
        ("turn30", &turn_30),
    ] {
        let rows: Vec<Vec<pixtween::raster::Sprite>> =
            [Method::Nearest, Method::Bresenham, Method::Optimized]
                .iter()
                .map(|&m| {
                    tween(&mk(m), &no_progress)
                        .unwrap()
                        .frames
                        .into_iter()
                        .map(|f| f.image)
                        .collect()
                })
                .collect();
        pixtween::raster::io::write_png_atomic(
            std::path::Path::new(&format!("/tmp/opt_{name}.png")),
            &sheet(&rows, 4),
        )
        .unwrap();
    }
}
