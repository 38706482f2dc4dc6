//! The optimizer's structure check on every frame (issue 17, second part):
//! a turn, a nod and a squash of sprites drawn in code, with lines a pixel
//! or two apart and junctions close together (where the initial raster
//! rounds short lines onto each other), every frame of method `optimized`
//! passing [`pixtween::optimize::check_invariants`] (lines connected, at
//! their junctions, no 2×2 block of line pixels); the initial raster's
//! repair ([`pixtween::raster::legalize`]) on hand-made lines; and
//! `pixtween quality`'s count of failing frames.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::optimize::{Topology, check_invariants};
use pixtween::pipeline::{Method, Tween, TweenInput, no_progress, tween};
use pixtween::quality::{invariant_failures, nod_input, scale_input, turn_input};
use pixtween::raster::Sprite;

const K: [u8; 4] = [20, 18, 30, 255];
const O: [u8; 4] = [200, 120, 60, 255];
const Y: [u8; 4] = [230, 200, 80, 255];

/// A barrel with a belt and a buckle: two rails a fill row apart, crossed
/// by short bars, junctions two pixels apart.
fn buckle() -> Sprite {
    Sprite::from_ascii(
        &[
            "...##########...",
            "..#oooooooooo#..",
            ".#oooooooooooo#.",
            "#oooooooooooooo#",
            "################",
            "#ooo#yy#ooooooo#",
            "################",
            "#oooooooooooooo#",
            ".#oooooooooooo#.",
            "..#oooooooooo#..",
            "...##########...",
        ],
        &[('#', K), ('o', O), ('y', Y)],
    )
}

/// A window: a frame, a cross of mullions and a brace in one pane.
fn window() -> Sprite {
    Sprite::from_ascii(
        &[
            "#############",
            "#yyyyy#yyyyy#",
            "#yyyyy#y#yyy#",
            "#yyyyy#yy#yy#",
            "#yyyyy#yyy#y#",
            "#############",
            "#yyy#y#yyyyy#",
            "#yy#yy#yyyyy#",
            "#y#yyy#yyyyy#",
            "#############",
        ],
        &[('#', K), ('y', Y)],
    )
}

fn fixtures() -> Vec<(&'static str, Sprite)> {
    vec![
        ("buckle", buckle()),
        ("window", window()),
        ("demo", pixtween::demo::sprite()),
    ]
}

/// The frames of `t` whose lines fail the check, with the failure.
fn failures(t: &Tween) -> Vec<(usize, String)> {
    let topology = Topology::new(&t.features);
    let lines = t.lines.as_ref().expect("lines");
    (lines.frames.iter().enumerate())
        .filter_map(|(n, f)| check_invariants(f, &topology).err().map(|e| (n, e)))
        .collect()
}

fn motions(sprite: &Sprite) -> Vec<(String, TweenInput)> {
    let mut out = Vec::new();
    for deg in [20.0f64, 30.0, 45.0] {
        out.push((
            format!("turn {deg}°"),
            turn_input(sprite, deg.to_radians(), 7, Method::Optimized),
        ));
        out.push((
            format!("nod {deg}°"),
            nod_input(sprite, deg.to_radians(), 7, Method::Optimized),
        ));
    }
    out.push((
        "squash".into(),
        scale_input(sprite, 1.3, 0.7, 7, Method::Optimized),
    ));
    out.push((
        "grow".into(),
        scale_input(sprite, 1.5, 1.5, 7, Method::Optimized),
    ));
    out
}

#[test]
fn every_frame_of_a_turn_a_nod_and_a_squash_passes_the_structure_check() {
    let mut bad = Vec::new();
    for (name, sprite) in fixtures() {
        for (motion, input) in motions(&sprite) {
            let t = tween(&input, &no_progress).expect("tween");
            t.check_invariants(&input).expect("palette and frames");
            for (n, e) in failures(&t) {
                bad.push(format!("{name} {motion} frame {n}: {e}"));
            }
            assert_eq!(invariant_failures(&t), Some(failures(&t).len()));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// A "T": a bar through a junction at (2, 0) and a stem down from it.
fn tee() -> (pixtween::lines::FeatureSet, usize, usize) {
    use pixtween::lines::{FeatureSource, extract};
    let sprite = Sprite::from_ascii(
        &["#####", "..#..", "..#..", "....."],
        &[('#', [0, 0, 0, 255]), ('.', [240, 240, 240, 255])],
    );
    let features = extract(&sprite, &FeatureSource::Threshold(20)).unwrap();
    let bar = (features.lines.iter())
        .position(|l| l.pixels.iter().all(|p| p.y == 0))
        .expect("the bar is one line");
    let stem = (features.lines.iter())
        .position(|l| l.pixels.iter().all(|p| p.x == 2))
        .expect("the stem is one line");
    (features, bar, stem)
}

fn px(v: &[(i32, i32)]) -> Vec<pixtween::geom::Pixel> {
    v.iter()
        .map(|&(x, y)| pixtween::geom::Pixel::new(x, y))
        .collect()
}

/// Regression (found by `examples/line_invariants` on the shared sprites:
/// turn 8, nod 8, squash 11 frames of 161 with a 2×2 block of line pixels
/// or a foreign junction, every one already in the initial raster): a bar
/// that steps down and back up beside the stem at their junction makes a
/// 2×2 block the optimizer's width repair could not break. The raster
/// repair cuts the step (its two path neighbours touch), and leaves a
/// frame without faults as it is.
#[test]
fn regression_a_step_beside_a_junction_is_cut_from_the_initial_raster() {
    use pixtween::geom::Point;
    use pixtween::raster::bresenham::RasterLine;
    use pixtween::raster::legalize::legalize;
    let (features, bar, stem) = tee();
    assert_eq!(features.junctions.len(), 1);
    let mut junctions = vec![features.junctions[0].pixel];
    assert_eq!(junctions, px(&[(2, 0)]));
    let line = |p: Vec<pixtween::geom::Pixel>| RasterLine {
        colours: vec![[0, 0, 0, 255]; p.len()],
        pixels: p,
    };
    let mut lines = vec![line(Vec::new()); features.lines.len()];
    // The bar's path follows the source's direction.
    let mut bar_px = px(&[(0, 0), (1, 0), (1, 1), (2, 0), (3, 0), (4, 0)]);
    if features.lines[bar].pixels[0].x != 0 {
        bar_px.reverse();
    }
    let mut stem_px = px(&[(2, 0), (2, 1), (2, 2)]);
    if features.lines[stem].pixels[0].y != 0 {
        stem_px.reverse();
    }
    lines[bar] = line(bar_px.clone());
    lines[stem] = line(stem_px.clone());
    let references: Vec<Vec<Point>> = features.lines.iter().map(|l| l.polyline.clone()).collect();
    let frame =
        |lines: &[RasterLine], junctions: &[pixtween::geom::Pixel]| pixtween::raster::FrameLines {
            lines: lines.to_vec(),
            references: references.clone(),
            junctions: junctions.to_vec(),
        };
    let topology = Topology::new(&features);
    let e = check_invariants(&frame(&lines, &junctions), &topology).unwrap_err();
    assert!(e.contains("2×2 block"), "{e}");
    assert_eq!(
        legalize(&mut lines, &features, &mut junctions, &references),
        1
    );
    check_invariants(&frame(&lines, &junctions), &topology).unwrap();
    let mut straight = bar_px.clone();
    straight.retain(|p| *p != pixtween::geom::Pixel::new(1, 1));
    assert_eq!(lines[bar].pixels, straight);
    assert_eq!(lines[bar].colours.len(), straight.len());
    assert_eq!(lines[stem].pixels, stem_px);
    assert_eq!(junctions, px(&[(2, 0)]));
    // Nothing to repair: nothing changes.
    let before = lines.clone();
    assert_eq!(
        legalize(&mut lines, &features, &mut junctions, &references),
        0
    );
    assert_eq!(lines, before);
}
