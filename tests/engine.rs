//! The engine's exactness guarantees (issue 2): rest pose, integer
//! translation and quarter/half turns are reproduced exactly; palettes never
//! grow; the demo tween matches its golden images.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use pixtween::arap::{Deformer, Easing};
use pixtween::geom::{Pixel, Point, Vector};
use pixtween::lines::FeatureSource;
use pixtween::mesh::MeshParams;
use pixtween::pipeline::{KeyPose, Method, TweenInput, no_progress, tween};
use pixtween::raster::Sprite;
use pixtween::raster::warp::Canvas;

#[path = "support/tweens.rs"]
mod tweens;
use tweens::{first_difference, turned, with_keys};

/// Every method that keeps the engine's exactness guarantees. `downsample`
/// is not here: it thins every line to one pixel without staircase "L"
/// corners, so a source drawn with L corners is not reproduced at rest; its
/// own exactness tests are in `tests/peers.rs`.
const METHODS: [Method; 5] = [
    Method::Nearest,
    Method::Bresenham,
    Method::Rotsprite,
    Method::Cleanedge,
    Method::Optimized,
];

fn demo(method: Method) -> TweenInput {
    pixtween::demo::input(method)
}

/// The demo on a 64×64 canvas with the sprite at (8, 8): room for any turn
/// about its centre (24, 24).
fn demo_on_64(method: Method) -> TweenInput {
    let mut base = demo(method);
    base.canvas = Canvas {
        width: 64,
        height: 64,
        offset_x: 8,
        offset_y: 8,
    };
    base
}

fn place(source: &Sprite, canvas: &Canvas, f: impl Fn(Pixel) -> Pixel) -> Sprite {
    let mut out = Sprite::new(canvas.width, canvas.height);
    for p in source.positions() {
        let q = f(p).offset(canvas.offset_x, canvas.offset_y);
        out.set(q, source.get(p));
    }
    out
}

#[test]
fn rest_pose_is_exact_for_every_method() {
    for method in METHODS {
        let base = demo(method);
        let rest = base.anchors.clone();
        let input = with_keys(&base, &[(0, rest.clone()), (5, rest.clone()), (9, rest)]);
        let t = tween(&input, &no_progress).expect("tween");
        t.check_invariants(&input).expect("invariants");
        assert_eq!(t.frames.len(), 10);
        let expected = place(&input.source, &input.canvas, |p| p);
        for f in &t.frames {
            assert_eq!(
                first_difference(&f.image, &expected),
                None,
                "{method} frame {}",
                f.frame
            );
        }
        // And on the sprite's own canvas, the frames are the source itself.
        let mut own = input.clone();
        own.canvas = Canvas::of_source(input.source.width(), input.source.height());
        let t = tween(&own, &no_progress).expect("tween");
        for f in &t.frames {
            assert_eq!(
                first_difference(&f.image, &own.source),
                None,
                "{method} frame {}",
                f.frame
            );
        }
    }
}

#[test]
fn integer_translation_is_exact_for_every_method() {
    for method in METHODS {
        let mut base = demo(method);
        base.canvas = Canvas {
            width: 60,
            height: 60,
            offset_x: 6,
            offset_y: 6,
        };
        let d = Vector::new(4.0, -3.0);
        let moved: Vec<Point> = base.anchors.iter().map(|p| *p + d).collect();
        let input = with_keys(&base, &[(0, base.anchors.clone()), (4, moved)]);
        let t = tween(&input, &no_progress).expect("tween");
        t.check_invariants(&input).expect("invariants");
        let expected = place(&input.source, &input.canvas, |p| p.offset(4, -3));
        let last = t.frames.last().expect("frames");
        assert_eq!(first_difference(&last.image, &expected), None, "{method}");
        let first = place(&input.source, &input.canvas, |p| p);
        assert_eq!(
            first_difference(&t.frames[0].image, &first),
            None,
            "{method}"
        );
    }
}

#[test]
fn quarter_and_half_turns_are_exact_with_nearest() {
    let base = demo_on_64(Method::Nearest);
    let c = Point::new(24.0, 24.0);
    for (quarters, angle) in [(1, std::f64::consts::FRAC_PI_2), (2, std::f64::consts::PI)] {
        let input = turned(&base, c, angle, 2);
        let t = tween(&input, &no_progress).expect("tween");
        t.check_invariants(&input).expect("invariants");
        // Turning by +90° (towards +y): (x, y) -> (c.x - (y - c.y), c.y + (x - c.x)).
        let expected = place(&input.source, &input.canvas, |p| {
            let mut q = p;
            for _ in 0..quarters {
                q = Pixel::new(24 - (q.y - 24), 24 + (q.x - 24));
            }
            q
        });
        let last = t.frames.last().expect("frames");
        assert_eq!(
            first_difference(&last.image, &expected),
            None,
            "{quarters} quarter turns"
        );
    }
}

#[test]
fn arap_reproduces_rigid_motion_on_the_demo_mesh() {
    let base = demo(Method::Nearest);
    let built =
        pixtween::mesh::build(&base.source, &base.anchors, &MeshParams::default()).expect("mesh");
    built.mesh.check_invariants().expect("mesh invariants");
    let deformer = Deformer::new(&built.mesh, &built.required_vertices).expect("deformer");
    let c = Point::new(23.0, 27.0);
    for deg in [7.0_f64, 30.0, 90.0, 133.0, 250.0] {
        let a = deg.to_radians();
        let targets: Vec<Point> = base
            .anchors
            .iter()
            .map(|p| c + (*p - c).rotate(a) + Vector::new(1.5, -2.0))
            .collect();
        let got = deformer.deform(&targets);
        for (v, g) in built.mesh.vertices.iter().zip(&got) {
            let want = c + (*v - c).rotate(a) + Vector::new(1.5, -2.0);
            assert!(want.distance(*g) < 1e-6, "{deg}°: {g:?} vs {want:?}");
        }
    }
}

#[test]
fn in_betweens_of_a_rigid_turn_are_the_turn_at_the_eased_angle() {
    // Through the whole pipeline: a 160° rigid turn over 4 frames with
    // ease-in puts frame 3 at (3/4)² · 160° = 90°, so the nearest result
    // equals the source turned a quarter.
    let base = demo_on_64(Method::Nearest);
    let c = Point::new(24.0, 24.0);
    let mut input = turned(&base, c, 160f64.to_radians(), 4);
    input.keyframes[1].easing = Easing::EaseIn;
    let t = tween(&input, &no_progress).expect("tween");
    let expected = place(&input.source, &input.canvas, |p| {
        Pixel::new(24 - (p.y - 24), 24 + (p.x - 24))
    });
    assert_eq!(first_difference(&t.frames[3].image, &expected), None);
}

#[test]
fn a_half_turn_in_one_segment_turns_the_whole_mesh_one_way() {
    // Each triangle alone could go either way round at exactly 180°; the
    // mesh must not tear: halfway, the sprite is turned a quarter (one way
    // or the other), exactly.
    let base = demo_on_64(Method::Nearest);
    let input = turned(&base, Point::new(24.0, 24.0), std::f64::consts::PI, 2);
    let t = tween(&input, &no_progress).expect("tween");
    let cw = place(&input.source, &input.canvas, |p| {
        Pixel::new(24 - (p.y - 24), 24 + (p.x - 24))
    });
    let ccw = place(&input.source, &input.canvas, |p| {
        Pixel::new(24 + (p.y - 24), 24 - (p.x - 24))
    });
    let mid = &t.frames[1].image;
    assert!(
        first_difference(mid, &cw).is_none() || first_difference(mid, &ccw).is_none(),
        "the halfway frame of a half turn is not a quarter turn"
    );
}

#[test]
fn no_output_colour_is_missing_from_the_source() {
    for method in METHODS {
        let input = demo(method);
        let t = tween(&input, &no_progress).expect("tween");
        t.check_invariants(&input).expect("palette and frames");
        // A 30° turn as well, with in-betweens.
        let mut base = demo(method);
        base.canvas = Canvas {
            width: 70,
            height: 70,
            offset_x: 11,
            offset_y: 11,
        };
        let input = turned(&base, Point::new(24.0, 26.0), 30f64.to_radians(), 6);
        let t = tween(&input, &no_progress).expect("tween");
        t.check_invariants(&input).expect("palette and frames");
        t.features.check_invariants().expect("line invariants");
        t.mesh.check_invariants().expect("mesh invariants");
    }
}

#[test]
fn bresenham_lines_stay_connected_on_a_turn() {
    // The paper's initial sequence never breaks a line: every rasterized
    // feature line is one 8-connected path.
    let mut base = demo(Method::Bresenham);
    base.canvas = Canvas {
        width: 70,
        height: 70,
        offset_x: 11,
        offset_y: 11,
    };
    let input = turned(&base, Point::new(24.0, 26.0), 30f64.to_radians(), 6);
    let t = tween(&input, &no_progress).expect("tween");
    let outline = pixtween::demo::OUTLINE;
    for f in &t.frames {
        let src = pixtween::quality::dark_components(&input.source, |c| c == outline);
        let got = pixtween::quality::dark_components(&f.image, |c| c == outline);
        assert!(
            got <= src,
            "frame {}: {got} outline components, source has {src}",
            f.frame
        );
    }
}

fn golden_dir(method: Method) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/golden/demo")
        .join(method.as_str())
}

#[test]
fn demo_tween_matches_golden_images() {
    let update = std::env::var_os("UPDATE_GOLDENS").is_some();
    for method in METHODS {
        let input = demo(method);
        let t = tween(&input, &no_progress).expect("tween");
        let dir = golden_dir(method);
        if update {
            std::fs::create_dir_all(&dir).expect("mkdir");
        }
        for f in &t.frames {
            let path = dir.join(format!("frame_{:04}.png", f.frame));
            if update {
                pixtween::raster::io::write_png_atomic(&path, &f.image).expect("write golden");
                continue;
            }
            let golden = pixtween::raster::io::read_png(&path, &Default::default())
                .unwrap_or_else(|e| panic!("{e} (regenerate with UPDATE_GOLDENS=1)"));
            assert_eq!(
                first_difference(&f.image, &golden),
                None,
                "{method} frame {} differs from {} (regenerate with UPDATE_GOLDENS=1 if intended)",
                f.frame,
                path.display()
            );
        }
    }
}

#[test]
fn feature_source_threshold_and_mask_drive_extraction() {
    let input = demo(Method::Bresenham);
    let auto = pixtween::lines::extract(&input.source, &FeatureSource::Auto).expect("auto");
    assert_eq!(auto.threshold, Some(30), "the demo outline is #1b141e");
    let explicit =
        pixtween::lines::extract(&input.source, &FeatureSource::Threshold(30)).expect("t");
    assert_eq!(explicit.lines, auto.lines);
}

/// Outlines that run into 2×2 dark blocks stay attached to them at every
/// angle (the block is moved by the fill, the line by the rasterizer).
#[test]
fn outlines_running_into_dark_blocks_stay_attached() {
    let k = [20, 12, 28, 255];
    let sprite = Sprite::from_ascii(
        &[
            "..............",
            "...#######....",
            "..#ooooooo#...",
            "..#ooooooo#...",
            "..##oooooo##..",
            "..##oooooo##..",
            ".#oo#oooo#oo#.",
            ".#oo#oooo#oo#.",
            "..###oooo###..",
            "....#oooo#....",
            "....######....",
            "..............",
        ],
        &[('#', k), ('o', [180, 120, 200, 255])],
    );
    let dark = |c: [u8; 4]| c == k;
    let source_parts = pixtween::quality::dark_components(&sprite, dark);
    assert_eq!(source_parts, 1);
    for method in [Method::Bresenham, Method::Optimized, Method::Downsample] {
        let anchors = vec![
            Point::new(6.0, 2.0),
            Point::new(6.0, 8.0),
            Point::new(3.0, 5.0),
        ];
        for deg in 1..=40 {
            let c = Point::new(6.5, 5.0);
            let pose: Vec<Point> = anchors
                .iter()
                .map(|p| c + (*p - c).rotate(f64::from(deg).to_radians()))
                .collect();
            let input = TweenInput {
                source: sprite.clone(),
                anchors: anchors.clone(),
                keyframes: vec![
                    KeyPose {
                        frame: 0,
                        pose: anchors.clone(),
                        easing: Easing::Linear,
                    },
                    KeyPose {
                        frame: 1,
                        pose,
                        easing: Easing::Linear,
                    },
                ],
                method,
                features: FeatureSource::Auto,
                canvas: Canvas {
                    width: 20,
                    height: 17,
                    offset_x: 3,
                    offset_y: 3,
                },
                weights: Default::default(),
                deformation: Default::default(),
            };
            let t = tween(&input, &no_progress).expect("tween");
            let parts = pixtween::quality::dark_components(&t.frames[1].image, dark);
            assert_eq!(
                parts, 1,
                "{method} at {deg}°: the outline broke into {parts} pieces"
            );
        }
    }
}

/// Regression found by `pixtween quality` on gk_lilwiz (CC0, in
/// `../shared/sprites/`) at 5°: its outline runs into two 2×2 dark blocks
/// and broke away from them with `bresenham`. Reads the sprite where
/// `../shared` exists (as on CI) and says so when it does not.
#[test]
fn regression_lilwiz_outline_stays_attached_to_its_dark_blocks() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/sprites/gk_lilwiz.png");
    if !path.exists() {
        eprintln!("skipped: {} is absent", path.display());
        return;
    }
    let sprite = pixtween::raster::io::read_png(&path, &Default::default()).expect("png");
    let dark = |c: [u8; 4]| c[3] != 0 && c[0].max(c[1]).max(c[2]) <= 30;
    let before = pixtween::quality::dark_components(&sprite, dark);
    let anchors = vec![
        Point::new(11.0, 16.0),
        Point::new(9.0, 2.0),
        Point::new(10.0, 27.0),
    ];
    let c = Point::new(11.5, 14.5);
    let pose: Vec<Point> = anchors
        .iter()
        .map(|p| c + (*p - c).rotate(5f64.to_radians()))
        .collect();
    for method in [Method::Bresenham, Method::Optimized] {
        let input = TweenInput {
            source: sprite.clone(),
            anchors: anchors.clone(),
            keyframes: vec![
                KeyPose {
                    frame: 0,
                    pose: anchors.clone(),
                    easing: Easing::Linear,
                },
                KeyPose {
                    frame: 1,
                    pose: pose.clone(),
                    easing: Easing::Linear,
                },
            ],
            method,
            features: FeatureSource::Auto,
            canvas: Canvas {
                width: 36,
                height: 42,
                offset_x: 6,
                offset_y: 6,
            },
            weights: Default::default(),
            deformation: Default::default(),
        };
        let t = tween(&input, &no_progress).expect("tween");
        let after = pixtween::quality::dark_components(&t.frames[1].image, dark);
        assert!(
            after <= before,
            "{method}: {after} outline pieces, the source has {before}"
        );
    }
}

/// A tween whose first keyframe is frame 3 is the same motion as one
/// starting at frame 0, numbered from 3: same images, frames 3..=7.
#[test]
fn a_tween_may_start_at_a_later_frame() {
    let base = demo(Method::Optimized);
    let moved: Vec<Point> = base
        .anchors
        .iter()
        .map(|p| *p + Vector::new(0.0, -2.0))
        .collect();
    let from0 = with_keys(&base, &[(0, base.anchors.clone()), (4, moved.clone())]);
    let from3 = with_keys(&base, &[(3, base.anchors.clone()), (7, moved)]);
    let a = tween(&from0, &no_progress).expect("tween from 0");
    let b = tween(&from3, &no_progress).expect("tween from 3");
    let numbers: Vec<u32> = b.frames.iter().map(|f| f.frame).collect();
    assert_eq!(numbers, vec![3, 4, 5, 6, 7]);
    assert_eq!(a.frames.len(), b.frames.len());
    for (fa, fb) in a.frames.iter().zip(&b.frames) {
        assert_eq!(
            first_difference(&fa.image, &fb.image),
            None,
            "frame {} vs {}",
            fa.frame,
            fb.frame
        );
    }
}
