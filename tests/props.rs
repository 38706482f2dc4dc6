//! Property tests (issue 6, part 3), deterministic: fixed seeds, a few
//! seconds in all.
//!
//! * Random small sprites of every [`Kind`] (outlines, blobs, noise, fully
//!   dark, single pixel, one row, strokes) with random keyframes go through
//!   feature extraction, mesh building, ARAP deformation and interpolation
//!   and every method of [`IMPLEMENTED_METHODS`]: nothing panics, the
//!   [`FeatureSet`], [`Mesh`] and [`Tween`] invariant checkers hold (so the
//!   palette stays within the source's and the frame count is right), and a
//!   valid tween never ends in an `internal` error.
//! * Random, truncated and damaged JSON and PNG bytes go into
//!   [`parse_request_str`], [`read_png`] and the Aseprite sheet parser: an
//!   error or a value, never a panic; a request that parses survives its
//!   canonical JSON unchanged.
//!
//! Every call runs under `catch_unwind`, and a failure prints the seed and
//! the input. Failures found by these tests and by `tests/fuzz.rs` are kept
//! below as named regression tests.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/checks.rs"]
mod checks;
#[path = "support/generate.rs"]
mod generate;

use std::path::Path;

use checks::{
    TempDir, check_png_bytes, check_request_text, check_sheet_text, check_tween_case, seed_pngs,
};
use generate::{KINDS, Kind, Rng};
use pixtween::error::ErrorKind;
use pixtween::pipeline::{IMPLEMENTED_METHODS, Method, TweenInput, no_progress, tween};
use pixtween::protocol::{Limits, aseprite, parse_request_str};
use pixtween::raster::Sprite;
use pixtween::raster::io::read_png;

#[test]
fn random_sprites_and_keyframes_through_every_stage_and_method() {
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
fn random_and_damaged_request_json_is_an_error_never_a_panic() {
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
fn random_and_damaged_png_bytes_are_an_error_never_a_panic() {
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
fn random_and_damaged_aseprite_sheets_are_an_error_never_a_panic() {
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
