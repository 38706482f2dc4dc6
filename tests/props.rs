//! Property tests (issue 6, part 3), on `proptest` since issue 18: a
//! failing case is shrunk to a minimal one before it is reported.
//!
//! * Small sprites drawn from a few outlined or plain rectangles and
//!   ellipses plus single-pixel edits ([`tween_case`]), with random anchors,
//!   keyframes (rotation, translation, jitter, easing), feature rule and
//!   canvas, go through feature extraction, mesh building, ARAP deformation
//!   and interpolation and every method of [`IMPLEMENTED_METHODS`]: nothing
//!   panics, the [`FeatureSet`], [`Mesh`] and [`Tween`] invariant checkers
//!   hold (so the palette stays within the source's and the frame count is
//!   right), and a valid tween never ends in an `internal` error. Shrinking
//!   removes shapes, edits and keyframes and moves sizes and motions
//!   towards zero.
//! * Arbitrary strings, and the valid request and sheet truncated and
//!   edited, go into [`parse_request_str`] and the Aseprite sheet parser;
//!   arbitrary bytes and edited PNGs into [`read_png`]: an error or a
//!   value, never a panic; a request that parses survives its canonical
//!   JSON unchanged.
//!
//! The runs are deterministic: a fixed proptest seed and no failure files
//! (`PROPTEST_RNG_SEED` and `PROPTEST_CASES` override both for a longer
//! search). The hand-rolled seeded sweeps that came before (a few seconds
//! in all) stay as named regression tests (`seeded_*`), beside the cases
//! found by these tests and by `tests/fuzz.rs` (`regression_*`). Every call
//! runs under `catch_unwind`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/checks.rs"]
mod checks;
#[path = "support/generate.rs"]
mod generate;

use std::path::Path;

use checks::{
    TempDir, check_png_bytes, check_request_text, check_sheet_text, check_tween_case,
    check_tween_input, seed_pngs,
};
use generate::{KINDS, Kind, Rng};
use pixtween::arap::Easing;
use pixtween::error::ErrorKind;
use pixtween::geom::{Pixel, Point};
use pixtween::lines::FeatureSource;
use pixtween::pipeline::{IMPLEMENTED_METHODS, KeyPose, Method, TweenInput, no_progress, tween};
use pixtween::protocol::{Limits, aseprite, parse_request_str};
use pixtween::raster::Sprite;
use pixtween::raster::io::read_png;
use pixtween::raster::warp::Canvas;
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::RngSeed;

/// `cases` cases from a fixed seed, no failure files; `PROPTEST_CASES` and
/// `PROPTEST_RNG_SEED` win when set.
fn config(cases: u32) -> ProptestConfig {
    let env = ProptestConfig::default();
    ProptestConfig {
        cases: if std::env::var_os("PROPTEST_CASES").is_some() {
            env.cases
        } else {
            cases
        },
        rng_seed: if std::env::var_os("PROPTEST_RNG_SEED").is_some() {
            env.rng_seed
        } else {
            RngSeed::Fixed(18)
        },
        failure_persistence: None,
        ..env
    }
}

// ------------------------------------------------------------- tweens

/// A rectangle or ellipse painted on the sprite.
#[derive(Clone, Debug)]
struct Shape {
    x: u32,
    y: u32,
    w: u32,
    h: u32,
    fill: usize,
    outlined: bool,
    round: bool,
}

fn shape(side: u32) -> impl Strategy<Value = Shape> {
    (
        0..side,
        0..side,
        1..=side,
        1..=side,
        0..generate::FILLS.len(),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(x, y, w, h, fill, outlined, round)| Shape {
            x,
            y,
            w,
            h,
            fill,
            outlined,
            round,
        })
}

fn inside(s: &Shape, x: i64, y: i64) -> bool {
    let (x0, y0, w, h) = (s.x as i64, s.y as i64, s.w as i64, s.h as i64);
    if x < x0 || y < y0 || x >= x0 + w || y >= y0 + h {
        return false;
    }
    if !s.round {
        return true;
    }
    // Ellipse through the pixel centres of the box.
    let (cx, cy) = (
        x0 as f64 + (w - 1) as f64 / 2.0,
        y0 as f64 + (h - 1) as f64 / 2.0,
    );
    let (rx, ry) = (w as f64 / 2.0, h as f64 / 2.0);
    let (dx, dy) = ((x as f64 - cx) / rx, (y as f64 - cy) / ry);
    dx * dx + dy * dy <= 1.0
}

/// The shapes painted in order (an outlined shape's border pixels dark),
/// then the edits: colour 0 transparent, 1 dark, 2.. a fill.
fn paint(w: u32, h: u32, shapes: &[Shape], edits: &[(Index, u8)]) -> Sprite {
    let mut sprite = Sprite::new(w, h);
    for s in shapes {
        for p in sprite.positions().collect::<Vec<_>>() {
            let (x, y) = (p.x as i64, p.y as i64);
            if !inside(s, x, y) {
                continue;
            }
            let border = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|(dx, dy)| !inside(s, x + dx, y + dy));
            let colour = if s.outlined && border {
                generate::DARK
            } else {
                generate::FILLS[s.fill]
            };
            sprite.set(p, colour);
        }
    }
    let positions: Vec<Pixel> = sprite.positions().collect();
    for (at, colour) in edits {
        let c = match *colour as usize {
            0 => [0, 0, 0, 0],
            1 => generate::DARK,
            k => generate::FILLS[(k - 2) % generate::FILLS.len()],
        };
        sprite.set(*at.get(&positions), c);
    }
    sprite
}

/// One keyframe after the previous: `gap` frames later, the previous pose
/// turned by `angle` about its centroid, moved by `(dx, dy)`, each anchor
/// nudged by its `jitter`.
#[derive(Clone, Debug)]
struct Key {
    gap: u32,
    angle: f64,
    dx: i32,
    dy: i32,
    jitter: Vec<(i8, i8)>,
    easing: usize,
}

fn key() -> impl Strategy<Value = Key> {
    (
        1..=5u32,
        -3.2..3.2f64,
        -20..=20i32,
        -20..=20i32,
        proptest::collection::vec((-2..=2i8, -2..=2i8), 3),
        0..Easing::ALL.len(),
    )
        .prop_map(|(gap, angle, dx, dy, jitter, easing)| Key {
            gap,
            angle,
            dx,
            dy,
            jitter,
            easing,
        })
}

fn pose_after(prev: &[Point], k: &Key) -> Vec<Point> {
    let n = prev.len() as f64;
    let cx = prev.iter().map(|p| p.x).sum::<f64>() / n;
    let cy = prev.iter().map(|p| p.y).sum::<f64>() / n;
    let (s, c) = k.angle.sin_cos();
    prev.iter()
        .enumerate()
        .map(|(i, p)| {
            let (x, y) = (p.x - cx, p.y - cy);
            let (jx, jy) = k.jitter.get(i).copied().unwrap_or((0, 0));
            Point::new(
                cx + c * x - s * y + f64::from(k.dx) + f64::from(jx),
                cy + s * x + c * y + f64::from(k.dy) + f64::from(jy),
            )
        })
        .collect()
}

/// The feature rule: automatic, a threshold, or a mask of the listed
/// pixels.
#[derive(Clone, Debug)]
enum Rule {
    Auto,
    Threshold(u8),
    Mask(Vec<Index>),
}

fn rule() -> impl Strategy<Value = Rule> {
    prop_oneof![
        2 => Just(Rule::Auto),
        1 => any::<u8>().prop_map(Rule::Threshold),
        1 => proptest::collection::vec(any::<Index>(), 0..40).prop_map(Rule::Mask),
    ]
}

/// A whole tween case; `None` for a sprite with nothing opaque (the
/// loader refuses it before the engine).
fn tween_case() -> impl Strategy<Value = Option<TweenInput>> {
    (1..=14u32, 1..=14u32)
        .prop_flat_map(|(w, h)| {
            (
                Just((w, h)),
                proptest::collection::vec(shape(w.max(h)), 0..=3),
                proptest::collection::vec((any::<Index>(), 0..7u8), 0..=6),
                proptest::collection::vec(any::<Index>(), 1..=3),
                proptest::collection::vec(key(), 0..=2),
                rule(),
                (0..=5u32, 0..=5i32, 0..=5i32),
            )
        })
        .prop_map(|((w, h), shapes, edits, anchors, keys, rule, canvas)| {
            let source = paint(w, h, &shapes, &edits);
            build_input(source, &anchors, &keys, &rule, canvas)
        })
}

fn build_input(
    source: Sprite,
    anchor_picks: &[Index],
    keys: &[Key],
    rule: &Rule,
    (pad, ox, oy): (u32, i32, i32),
) -> Option<TweenInput> {
    let opaque: Vec<Pixel> = source
        .positions()
        .filter(|&p| source.is_opaque_at(p))
        .collect();
    if opaque.is_empty() {
        return None;
    }
    let mut anchors: Vec<Point> = Vec::new();
    for i in anchor_picks {
        let p = i.get(&opaque).center();
        if !anchors.contains(&p) {
            anchors.push(p);
        }
    }
    let mut keyframes = vec![KeyPose {
        frame: 0,
        pose: anchors.clone(),
        easing: Easing::Linear,
    }];
    for k in keys {
        let prev = keyframes[keyframes.len() - 1].clone();
        keyframes.push(KeyPose {
            frame: prev.frame + k.gap,
            pose: pose_after(&prev.pose, k),
            easing: Easing::ALL[k.easing],
        });
    }
    let positions: Vec<Pixel> = source.positions().collect();
    let features = match rule {
        Rule::Auto => FeatureSource::Auto,
        Rule::Threshold(t) => FeatureSource::Threshold(*t),
        Rule::Mask(picks) => {
            let mut mask = Sprite::new(source.width(), source.height());
            for i in picks {
                mask.set(*i.get(&positions), [255, 255, 255, 255]);
            }
            FeatureSource::Mask(mask)
        }
    };
    let canvas = Canvas {
        width: source.width() + 2 * pad,
        height: source.height() + 2 * pad,
        offset_x: ox.min(pad as i32),
        offset_y: oy.min(pad as i32),
    };
    Some(TweenInput {
        source,
        anchors,
        keyframes,
        method: Method::Nearest,
        features,
        canvas,
        weights: Default::default(),
        deformation: Default::default(),
    })
}

/// Every tween case holds every invariant (module doc); a failure is
/// shrunk and reported with the minimal input. The generator must mostly
/// make tweens the engine accepts, or this would test nothing.
#[test]
fn tweens_hold_every_invariant_through_every_stage_and_method() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let (tweens, ok) = (AtomicUsize::new(0), AtomicUsize::new(0));
    let mut runner = proptest::test_runner::TestRunner::new(config(256));
    let result = runner.run(&tween_case(), |case| {
        let Some(input) = case else { return Ok(()) };
        tweens.fetch_add(IMPLEMENTED_METHODS.len(), Ordering::Relaxed);
        let checked = check_tween_input(&input, "proptest case");
        prop_assert!(checked.is_ok(), "{}", checked.unwrap_err());
        ok.fetch_add(checked.unwrap_or(0), Ordering::Relaxed);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let (tweens, ok) = (tweens.into_inner(), ok.into_inner());
    eprintln!("{ok} of {tweens} generated tweens succeeded (the rest were refused)");
    assert!(ok * 2 > tweens, "only {ok} of {tweens} tweens succeeded");
}

/// The seeded sweep that came before proptest (issue 6): 700 seeds over
/// every [`Kind`] of `tests/support/generate.rs`, kept as a regression.
#[test]
fn seeded_random_sprites_and_keyframes_through_every_stage_and_method() {
    let mut failures = Vec::new();
    let (mut tweens, mut ok) = (0, 0);
    for seed in 0..700u64 {
        let kind = KINDS[(seed % KINDS.len() as u64) as usize];
        tweens += IMPLEMENTED_METHODS.len();
        match check_tween_case(seed, kind, 16, 5) {
            Ok(n) => ok += n,
            Err(e) => failures.push(e),
        }
    }
    eprintln!("{ok} of {tweens} random tweens succeeded (the rest were refused)");
    if std::env::var_os("PIXTWEEN_PROPS_ALL").is_some() {
        for f in &failures {
            eprintln!("----\n{f}");
        }
    }
    assert!(
        failures.is_empty(),
        "{} failing cases; first:\n{}",
        failures.len(),
        failures[0]
    );
    // The generator must mostly make tweens the engine accepts, or this
    // test would test nothing.
    assert!(
        ok * 2 > tweens,
        "only {ok} of {tweens} random tweens succeeded"
    );
}

// ------------------------------------------------------------ parsers

#[test]
fn seeded_random_and_damaged_request_json_is_an_error_never_a_panic() {
    let limits = Limits::default();
    let mut r = Rng::new(6);
    let valid = generate::VALID_REQUEST;
    check_request_text(valid, &limits).unwrap();
    assert!(parse_request_str(valid, Path::new("r.json"), &limits).is_ok());
    let mut failures = Vec::new();
    // Every truncation of the valid request.
    for cut in (0..valid.len()).filter(|&i| valid.is_char_boundary(i)) {
        if let Err(e) = check_request_text(&valid[..cut], &limits) {
            failures.push(e);
        }
    }
    for _ in 0..3000 {
        let text = match r.below(3) {
            0 => generate::json_soup(&mut r, 40),
            1 => generate::mutate_text(&mut r, valid),
            _ => {
                let once = generate::mutate_text(&mut r, valid);
                generate::mutate_text(&mut r, &once)
            }
        };
        if let Err(e) = check_request_text(&text, &limits) {
            failures.push(e);
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures; first: {}",
        failures.len(),
        failures[0]
    );
}

#[test]
fn seeded_random_and_damaged_png_bytes_are_an_error_never_a_panic() {
    let limits = Limits {
        max_side: 64,
        max_pixels: 64 * 64,
        ..Limits::default()
    };
    let dir = TempDir::new("png");
    let mut r = Rng::new(7);
    let seeds = seed_pngs();
    let mut failures = Vec::new();
    for png in &seeds {
        check_png_bytes(&dir.0, png, &limits).unwrap();
        for cut in (0..png.len()).step_by(7) {
            if let Err(e) = check_png_bytes(&dir.0, &png[..cut], &limits) {
                failures.push(e);
            }
        }
    }
    for _ in 0..600 {
        let png = r.pick(&seeds).clone();
        let mut bytes = generate::mutate_png(&mut r, &png);
        if r.chance(0.3) {
            bytes = generate::mutate_png(&mut r, &bytes);
        }
        if r.chance(0.05) {
            bytes = (0..r.below(80)).map(|_| r.below(256) as u8).collect();
        }
        if let Err(e) = check_png_bytes(&dir.0, &bytes, &limits) {
            failures.push(e);
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures; first: {}",
        failures.len(),
        failures[0]
    );
}

#[test]
fn seeded_random_and_damaged_aseprite_sheets_are_an_error_never_a_panic() {
    let mut r = Rng::new(8);
    let valid = generate::valid_sheet(3);
    let file = Path::new("s.json");
    let sheet = aseprite::parse_sheet(&valid, file).unwrap();
    assert_eq!(sheet.frames.len(), 3);
    let mut failures = Vec::new();
    for cut in (0..valid.len())
        .step_by(5)
        .filter(|&i| valid.is_char_boundary(i))
    {
        if let Err(e) = check_sheet_text(&valid[..cut]) {
            failures.push(e);
        }
    }
    for _ in 0..1500 {
        let text = match r.below(4) {
            0 => generate::json_soup(&mut r, 30),
            _ => {
                let mut t = generate::mutate_text(&mut r, &valid);
                for _ in 0..r.below(3) {
                    t = generate::mutate_text(&mut r, &t);
                }
                t
            }
        };
        if let Err(e) = check_sheet_text(&text) {
            failures.push(e);
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures; first: {}",
        failures.len(),
        failures[0]
    );
}

// ------------------------------------------------- parsers (proptest)

/// Text edits: cut at `cut` (`None`: keep it whole), then insert `insert`
/// at `at`.
fn edited(text: &str, cut: Option<Index>, at: Index, insert: &str) -> String {
    let bounds: Vec<usize> = (0..=text.len())
        .filter(|&i| text.is_char_boundary(i))
        .collect();
    let end = cut.map_or(text.len(), |c| *c.get(&bounds));
    let kept = &text[..end];
    let bounds: Vec<usize> = (0..=kept.len())
        .filter(|&i| kept.is_char_boundary(i))
        .collect();
    let at = *at.get(&bounds);
    format!("{}{insert}{}", &kept[..at], &kept[at..])
}

/// Bytes JSON is made of, and a few that break it.
const JSON_BITS: &str = r#"(\{|\}|\[|\]|:|,|"|\\|-|0|1|e|\.|true|null|"format"|"pixtween/1"|"frame"|"x"| |\n|é|\u{0}){0,12}"#;

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn any_request_text_is_an_error_or_a_request_never_a_panic(text in ".{0,120}") {
        let checked = check_request_text(&text, &Limits::default());
        prop_assert!(checked.is_ok(), "{}", checked.unwrap_err());
    }

    #[test]
    fn edited_request_json_is_an_error_or_a_request_never_a_panic(
        cut in any::<Index>(),
        at in any::<Index>(),
        insert in JSON_BITS,
        whole in any::<bool>(),
    ) {
        let valid = generate::VALID_REQUEST;
        let text = edited(valid, (!whole).then_some(cut), at, &insert);
        let checked = check_request_text(&text, &Limits::default());
        prop_assert!(checked.is_ok(), "{}", checked.unwrap_err());
    }

    #[test]
    fn edited_aseprite_sheets_are_an_error_or_a_sheet_never_a_panic(
        cut in any::<Index>(),
        at in any::<Index>(),
        insert in JSON_BITS,
        whole in any::<bool>(),
    ) {
        let valid = generate::valid_sheet(3);
        let checked = check_sheet_text(&edited(&valid, (!whole).then_some(cut), at, &insert));
        prop_assert!(checked.is_ok(), "{}", checked.unwrap_err());
    }

    #[test]
    fn edited_and_arbitrary_png_bytes_are_an_error_or_an_image_never_a_panic(
        seed in any::<Index>(),
        cut in any::<Index>(),
        edits in proptest::collection::vec((any::<Index>(), any::<u8>()), 0..6),
        fix_crcs in any::<bool>(),
        arbitrary in proptest::option::weighted(0.05, proptest::collection::vec(any::<u8>(), 0..80)),
    ) {
        let limits = Limits {
            max_side: 64,
            max_pixels: 64 * 64,
            ..Limits::default()
        };
        let dir = TempDir::new("png-prop");
        let bytes = match arbitrary {
            Some(bytes) => bytes,
            None => {
                let seeds = seed_pngs();
                let png = seed.get(&seeds);
                let mut bytes = png[..=cut.index(png.len())].to_vec();
                for (at, b) in &edits {
                    let i = at.index(bytes.len());
                    bytes[i] = *b;
                }
                if fix_crcs {
                    generate::fix_crcs(&mut bytes);
                }
                bytes
            }
        };
        let checked = check_png_bytes(&dir.0, &bytes, &limits);
        prop_assert!(checked.is_ok(), "{}", checked.unwrap_err());
    }
}

// ------------------------------------------------ decompression bombs

/// A PNG whose IHDR claims `w × h` pixels and whose data is tiny.
fn bomb(w: u32, h: u32) -> Vec<u8> {
    let mut png = generate::png_of(&Sprite::new(2, 2));
    png[16..20].copy_from_slice(&w.to_be_bytes());
    png[20..24].copy_from_slice(&h.to_be_bytes());
    generate::fix_crcs(&mut png);
    png
}

#[test]
fn a_png_claiming_a_huge_image_is_too_large_before_decoding() {
    let dir = TempDir::new("bomb");
    let path = dir.0.join("bomb.png");
    for (w, h, limits) in [
        (100_000, 100_000, Limits::default()),
        (u32::MAX, 1, Limits::default()),
        (4096, 4097, Limits::default()),
        (
            300,
            300,
            Limits {
                max_pixels: 300 * 299,
                ..Limits::default()
            },
        ),
    ] {
        std::fs::write(&path, bomb(w, h)).unwrap();
        let e = read_png(&path, &limits).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::TooLarge, "{w}×{h}: {e}");
    }
    // Within the limits the lie is found by the decoder: bad_image.
    std::fs::write(&path, bomb(64, 64)).unwrap();
    assert_eq!(
        read_png(&path, &Limits::default()).unwrap_err().kind(),
        ErrorKind::BadImage
    );
}

// ------------------------------------------------- regression tests

/// Found by `random_sprites_and_keyframes_through_every_stage_and_method`
/// (seed 28 and 18 others): a feature mask marking pixels where the sprite
/// is transparent made feature lines outside the mesh, and every tween
/// failed with `internal error: a feature line lies outside the mesh`.
/// Mask pixels over transparent sprite pixels are now ignored.
#[test]
fn regression_mask_over_transparent_pixels_is_ignored_there() {
    use pixtween::geom::{Pixel, Point};
    use pixtween::lines::FeatureSource;
    let mut source = Sprite::new(6, 5);
    for y in 1..4 {
        for x in 1..5 {
            source.set(Pixel::new(x, y), generate::FILLS[0]);
        }
    }
    let mut mask = Sprite::new(6, 5);
    for p in mask.positions().collect::<Vec<_>>() {
        mask.set(p, [255, 255, 255, 255]); // everything, also the transparent frame
    }
    let fs = pixtween::lines::extract(&source, &FeatureSource::Mask(mask.clone())).unwrap();
    fs.check_invariants().unwrap();
    for line in &fs.lines {
        for p in &line.pixels {
            assert!(
                source.is_opaque_at(*p),
                "feature pixel {p:?} is transparent"
            );
        }
    }
    let input = TweenInput {
        anchors: vec![Point::new(2.0, 2.0)],
        keyframes: vec![
            pixtween::pipeline::KeyPose {
                frame: 0,
                pose: vec![Point::new(2.0, 2.0)],
                easing: pixtween::arap::Easing::Linear,
            },
            pixtween::pipeline::KeyPose {
                frame: 2,
                pose: vec![Point::new(3.0, 1.0)],
                easing: pixtween::arap::Easing::Linear,
            },
        ],
        method: Method::Nearest,
        features: FeatureSource::Mask(mask),
        canvas: pixtween::raster::warp::Canvas::of_source(6, 5),
        source,
        weights: Default::default(),
        deformation: Default::default(),
    };
    for method in IMPLEMENTED_METHODS {
        let mut i = input.clone();
        i.method = method;
        let t = tween(&i, &no_progress).unwrap_or_else(|e| panic!("{method}: {e}"));
        t.check_invariants(&i).unwrap();
    }
    // And the property case that found it.
    check_tween_case(28, Kind::Outline, 14, 4).unwrap();
}
