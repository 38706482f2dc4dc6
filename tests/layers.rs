//! Layered sprites (issue 8, core): one mesh and motion for every layer, a
//! `lines` layer driving the outlines, per-layer output, and the `layers`
//! field of a `pixtween/1` request.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs;
use std::path::{Path, PathBuf};

use pixtween::demo::{self, OUTLINE};
use pixtween::error::ErrorKind;
use pixtween::pipeline::layers::{Layer, LayeredTween, composite, layered_input, tween_layers};
use pixtween::pipeline::{IMPLEMENTED_METHODS, Method, no_progress, run_request_file, tween};
use pixtween::protocol::{LayerRole, Limits, Request, ResultFile, parse_request_str};
use pixtween::quality::dark_components;
use pixtween::raster::io::write_png_atomic;
use pixtween::raster::{Rgba, Sprite, TRANSPARENT, is_opaque};

const RED: Rgba = [0x8b, 0x10, 0x10, 255];

/// The demo sprite split into (lines, fill): the outline-coloured pixels and
/// the rest, with the lines recoloured to `line_colour`.
fn split(line_colour: Rgba) -> (Sprite, Sprite) {
    let s = demo::sprite();
    let mut lines = Sprite::new(s.width(), s.height());
    let mut fill = Sprite::new(s.width(), s.height());
    for p in s.positions().collect::<Vec<_>>() {
        let c = s.get(p);
        if c == OUTLINE {
            lines.set(p, line_colour);
        } else if is_opaque(c) {
            fill.set(p, c);
        }
    }
    (lines, fill)
}

fn layer(name: &str, role: LayerRole, image: Sprite) -> Layer {
    Layer {
        name: name.into(),
        role,
        image,
    }
}

fn run_layers(layers: Vec<Layer>, method: Method) -> LayeredTween {
    let input = layered_input(layers, demo::input(method)).unwrap();
    tween_layers(&input, &no_progress).unwrap()
}

fn outline_pixels(img: &Sprite, colour: Rgba) -> Vec<bool> {
    img.pixels().iter().map(|c| *c == colour).collect()
}

fn palette_within(img: &Sprite, source: &Sprite) -> bool {
    let pal = source.palette();
    img.pixels()
        .iter()
        .all(|c| !is_opaque(*c) || pal.binary_search(c).is_ok())
}

#[test]
fn split_demo_has_the_single_layer_outlines_for_every_method() {
    let (lines, fill) = split(OUTLINE);
    assert_eq!(
        composite([&lines, &fill]).unwrap(),
        demo::sprite(),
        "the split stacks back to the demo sprite"
    );
    let canvas = demo::input(Method::Nearest).canvas;
    for method in IMPLEMENTED_METHODS {
        let single = tween(&demo::input(method), &no_progress).unwrap();
        let layered = run_layers(
            vec![
                layer("lines", LayerRole::Lines, lines.clone()),
                layer("flats", LayerRole::Fill, fill.clone()),
            ],
            method,
        );
        assert_eq!(layered.composite.frames.len(), single.frames.len());
        assert_eq!(layered.frames.len(), 2);
        for (i, (a, b)) in layered
            .composite
            .frames
            .iter()
            .zip(&single.frames)
            .enumerate()
        {
            let (l, f) = (&layered.frames[0][i], &layered.frames[1][i]);
            for img in [l, f, &a.image] {
                assert_eq!((img.width(), img.height()), (canvas.width, canvas.height));
            }
            let stacked = composite([l, f]).unwrap();
            assert_eq!(stacked, a.image, "{method} frame {i}: frames are the stack");
            let differ = outline_pixels(&stacked, OUTLINE)
                .iter()
                .zip(outline_pixels(&b.image, OUTLINE))
                .filter(|(x, y)| **x != *y)
                .count();
            assert_eq!(differ, 0, "{method} frame {i}: outline pixels differ");
            assert!(
                stacked == b.image,
                "{method} frame {i}: whole frame differs"
            );
            assert!(
                palette_within(l, &lines),
                "{method} frame {i}: lines palette"
            );
            assert!(palette_within(f, &fill), "{method} frame {i}: fill palette");
            // Every outline pixel of the stack is on the lines layer.
            for (c, lc) in stacked.pixels().iter().zip(l.pixels()) {
                if *c == OUTLINE {
                    assert_eq!(lc, c, "{method} frame {i}");
                }
            }
        }
        assert_eq!(
            layered.composite.features.lines.len(),
            single.features.lines.len(),
            "{method}: same feature lines"
        );
    }
}

#[test]
fn coloured_line_art_animates_with_unbroken_outlines() {
    let (lines, fill) = split(RED);
    let red = |c: Rgba| c == RED;
    let source_pieces = dark_components(&lines, red);
    assert!(source_pieces >= 1);
    for method in [Method::Bresenham, Method::Optimized, Method::Downsample] {
        let layered = run_layers(
            vec![
                layer("ink", LayerRole::Lines, lines.clone()),
                layer("flats", LayerRole::Fill, fill.clone()),
            ],
            method,
        );
        assert!(
            !layered.composite.features.lines.is_empty(),
            "the red lines are feature lines"
        );
        assert_eq!(layered.composite.features.threshold, None);
        for (i, f) in layered.frames[0].iter().enumerate() {
            let pieces = dark_components(f, red);
            assert!(
                pieces <= source_pieces,
                "{method} frame {i}: {pieces} red pieces, the source has {source_pieces}"
            );
            let stacked = &layered.composite.frames[i].image;
            assert!(dark_components(stacked, red) <= source_pieces);
        }
    }
}

#[test]
fn a_layer_empty_on_the_source_gives_empty_frames() {
    let (lines, fill) = split(OUTLINE);
    let empty = Sprite::new(lines.width(), lines.height());
    for method in IMPLEMENTED_METHODS {
        let layered = run_layers(
            vec![
                layer("lines", LayerRole::Lines, lines.clone()),
                layer("ghost", LayerRole::Fill, empty.clone()),
                layer("flats", LayerRole::Fill, fill.clone()),
            ],
            method,
        );
        assert_eq!(layered.frames[1].len(), layered.composite.frames.len());
        for f in &layered.frames[1] {
            assert!(f.pixels().iter().all(|c| *c == TRANSPARENT), "{method}");
        }
        assert!(layered.frames[2].iter().any(|f| f.opaque_count() > 0));
    }
    // An empty lines layer: no feature lines at all, still no error.
    let layered = run_layers(
        vec![
            layer("lines", LayerRole::Lines, empty.clone()),
            layer("all", LayerRole::Fill, demo::sprite()),
        ],
        Method::Bresenham,
    );
    assert!(layered.composite.features.lines.is_empty());
    assert!(layered.frames[0].iter().all(|f| f.opaque_count() == 0));
}

#[test]
fn without_a_lines_layer_the_dark_pixels_of_the_composite_are_the_lines() {
    let (lines, fill) = split(OUTLINE);
    let single = tween(&demo::input(Method::Bresenham), &no_progress).unwrap();
    let layered = run_layers(
        vec![
            layer("a", LayerRole::Fill, lines.clone()),
            layer("b", LayerRole::Fill, fill.clone()),
        ],
        Method::Bresenham,
    );
    assert_eq!(
        layered.composite.features.threshold,
        single.features.threshold
    );
    for (a, b) in layered.composite.frames.iter().zip(&single.frames) {
        assert_eq!(a.image, b.image);
    }
}

// ---------------------------------------------------------------------------
// files: request in, per-layer folders out

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pixtween-layers-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn request_text(layers: &str) -> String {
    let anchors: Vec<String> = demo::anchors()
        .iter()
        .map(|(n, p)| format!(r#""{n}": {{"x": {}, "y": {}}}"#, p.x, p.y))
        .collect();
    let (frame, moves) = &demo::keyframes_spec()[1];
    let moved: Vec<String> = moves
        .iter()
        .map(|(n, p)| format!(r#""{n}": {{"x": {}, "y": {}}}"#, p.x, p.y))
        .collect();
    format!(
        r#"{{"format": "pixtween/1", "layers": {layers}, "method": "bresenham",
            "anchors": {{{}}},
            "keyframes": [{{"frame": 0}}, {{"frame": {frame}, "anchors": {{{}}}}}]}}"#,
        anchors.join(", "),
        moved.join(", ")
    )
}

#[test]
fn a_layered_request_writes_each_layer_and_lists_it() {
    let dir = scratch("run");
    let (lines, fill) = split(RED);
    write_png_atomic(&dir.join("lines.png"), &lines).unwrap();
    write_png_atomic(&dir.join("flats.png"), &fill).unwrap();
    write_png_atomic(
        &dir.join("empty.png"),
        &Sprite::new(lines.width(), lines.height()),
    )
    .unwrap();
    let req = dir.join("request.json");
    fs::write(
        &req,
        request_text(
            r#"[{"name": "lines", "source": "lines.png", "role": "lines"},
                {"name": "Flat_1", "source": "flats.png"},
                {"name": "empty", "source": "empty.png", "role": "fill"}]"#,
        ),
    )
    .unwrap();
    let out = dir.join("out");
    let summary = run_request_file(&req, &out, None, &no_progress).unwrap();
    let result: ResultFile =
        serde_json::from_str(&fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(result.frames.len(), summary.frames);
    let names: Vec<(&str, &str)> = result
        .layers
        .iter()
        .map(|l| (l.name.as_str(), l.role.as_str()))
        .collect();
    assert_eq!(
        names,
        [("lines", "lines"), ("Flat_1", "fill"), ("empty", "fill")]
    );
    assert!(out.join("preview.gif").is_file());
    let limits = Limits::default();
    for (i, f) in result.frames.iter().enumerate() {
        let comp = pixtween::raster::io::read_png(&out.join(&f.file), &limits).unwrap();
        let per: Vec<Sprite> = result
            .layers
            .iter()
            .map(|l| {
                assert_eq!(l.files[i], format!("{}/{}", l.name, f.file));
                pixtween::raster::io::read_png(&out.join(&l.files[i]), &limits).unwrap()
            })
            .collect();
        assert_eq!(composite(&per).unwrap(), comp, "frame {i}");
        assert_eq!(per[2].opaque_count(), 0);
        assert!(palette_within(&per[0], &lines) && palette_within(&per[1], &fill));
    }
    // Layers of different sizes are refused, naming the layer's file.
    write_png_atomic(&dir.join("small.png"), &Sprite::new(3, 3)).unwrap();
    fs::write(
        &req,
        request_text(
            r#"[{"name": "a", "source": "lines.png"}, {"name": "b", "source": "small.png"}]"#,
        ),
    )
    .unwrap();
    let err = run_request_file(&req, &dir.join("out2"), None, &no_progress).unwrap_err();
    assert_eq!(err.kind(), ErrorKind::BadImage, "{err}");
    assert!(err.to_string().contains("small.png") && err.to_string().contains("same size"));
    assert!(!dir.join("out2").exists());
    let _ = fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------
// parsing

const REQ: &str = "jobs/layered/request.json";

fn parse(layers_and_more: &str) -> pixtween::Result<Request> {
    let text = format!(
        r#"{{"format": "pixtween/1", {layers_and_more},
            "anchors": {{"a": {{"x": 1, "y": 2}}}}, "keyframes": [{{"frame": 0}}]}}"#
    );
    parse_request_str(&text, Path::new(REQ), &Limits::default())
}

fn expect_err(text: &str, field: Option<&str>, needle: &str) {
    let err = match parse(text) {
        Ok(r) => panic!("expected an error, parsed {r:?}"),
        Err(e) => e,
    };
    assert_eq!(err.kind(), ErrorKind::BadRequest, "{err}");
    assert_eq!(err.field(), field, "{err}");
    assert!(err.to_string().contains(needle), "`{err}` lacks `{needle}`");
}

#[test]
fn layers_parse_resolve_and_round_trip() {
    let r = parse(
        r#""layers": [{"name": "lines", "source": "l.png", "role": "lines"},
                      {"name": "flats-2", "source": "sub/f.png"}]"#,
    )
    .unwrap();
    assert_eq!(r.source, PathBuf::new());
    assert_eq!(r.layers.len(), 2);
    assert_eq!(r.layers[0].source, Path::new("jobs/layered/l.png"));
    assert_eq!(r.layers[0].role, LayerRole::Lines);
    assert_eq!(
        (r.layers[1].name.as_str(), r.layers[1].role),
        ("flats-2", LayerRole::Fill)
    );
    let canonical = r.to_canonical_json();
    assert!(canonical.contains("\"layers\"") && !canonical.contains("\"source\": \"\""));
    let again = parse_request_str(&canonical, Path::new("here.json"), &Limits::default()).unwrap();
    assert_eq!(again, r);
}

#[test]
fn bad_layers_are_refused_with_their_field() {
    let l = r#"{"name": "a", "source": "a.png"}"#;
    expect_err(
        &format!(r#""source": "s.png", "layers": [{l}]"#),
        Some("layers"),
        "not both",
    );
    expect_err(r#""method": "nearest""#, Some("source"), "layers");
    expect_err(r#""layers": []"#, Some("layers"), "at least one");
    expect_err(r#""layers": {"a": 1}"#, Some("layers"), "an array");
    expect_err(
        r#""layers": [{"name": "a", "source": "a.png", "colour": 3}]"#,
        Some("layers[0].colour"),
        "unknown field",
    );
    expect_err(
        &format!(r#""layers": [{l}, {{"name": "a/b", "source": "b.png"}}]"#),
        Some("layers[1].name"),
        "A-Z",
    );
    expect_err(
        r#""layers": [{"name": "", "source": "b.png"}]"#,
        Some("layers[0].name"),
        "1 to 64",
    );
    let long = "x".repeat(65);
    expect_err(
        &format!(r#""layers": [{{"name": "{long}", "source": "b.png"}}]"#),
        Some("layers[0].name"),
        "1 to 64",
    );
    expect_err(
        &format!(r#""layers": [{l}, {{"name": "A", "source": "b.png"}}]"#),
        Some("layers[1].name"),
        "already used by layers[0]",
    );
    expect_err(
        r#""layers": [{"name": "a"}]"#,
        Some("layers[0].source"),
        "missing",
    );
    expect_err(
        r#""layers": [{"source": "a.png"}]"#,
        Some("layers[0].name"),
        "missing",
    );
    expect_err(
        r#""layers": [{"name": "a", "source": "a.png", "role": "ink"}]"#,
        Some("layers[0].role"),
        "lines, fill",
    );
    expect_err(
        r#""layers": [{"name": "a", "source": "a.png", "role": "lines"},
                      {"name": "b", "source": "b.png", "role": "lines"}]"#,
        Some("layers[1].role"),
        "only one",
    );
    expect_err(
        r#""layers": [{"name": "a", "source": "a.png", "role": "lines"}],
           "features": {"threshold": 20}"#,
        Some("features"),
        "lines",
    );
    // Features without a lines layer are fine.
    assert!(
        parse(&format!(
            r#""layers": [{l}], "features": {{"threshold": 20}}"#
        ))
        .is_ok()
    );
}

// ---------------------------------------------------------------------------
// compare

#[test]
fn compare_takes_a_layered_request_and_each_row_shows_the_composite() {
    use pixtween::cli::compare::{Layout, MARGIN, TEXT_PAD, draw_text, write_comparison};
    use pixtween::geom::Pixel;
    let dir = scratch("compare");
    let (lines, fill) = split(RED);
    write_png_atomic(&dir.join("lines.png"), &lines).unwrap();
    write_png_atomic(&dir.join("flats.png"), &fill).unwrap();
    let req = dir.join("request.json");
    fs::write(
        &req,
        request_text(
            r#"[{"name": "lines", "source": "lines.png", "role": "lines"},
                {"name": "flats", "source": "flats.png", "role": "fill"}]"#,
        ),
    )
    .unwrap();
    let out = dir.join("sheet.png");
    write_comparison(&req, &out, false, Some(1)).unwrap();
    let limits = Limits::default();
    let sheet = pixtween::raster::io::read_png(&out, &limits).unwrap();

    // Every row is the layered tween's composite by that row's method.
    let parsed = pixtween::protocol::parse_request(&req, &limits).unwrap();
    let input = pixtween::pipeline::layers::load_layered(&req, &parsed, None, &limits).unwrap();
    let (methods, _) = pixtween::quality::available_methods();
    let (fw, fh) = (input.base.canvas.width, input.base.canvas.height);
    let frames = parsed.frame_count();
    let layout = Layout {
        frame_w: fw,
        frame_h: fh,
        scale: 1,
        columns: frames,
        rows: methods.len() as u32,
        text_scale: 2,
    };
    assert_eq!(sheet.height(), layout.size(0).1);
    for (r, m) in methods.iter().enumerate() {
        let mut inp = input.clone();
        inp.base.method = *m;
        let t = tween_layers(&inp, &no_progress).unwrap();
        assert_eq!(t.composite.frames.len() as u32, frames);
        for (c, f) in t.composite.frames.iter().enumerate() {
            let (x0, y0) = layout.frame_origin(r as u32, c as u32);
            assert!(f.image.opaque_count() > 0);
            for p in f.image.positions().filter(|p| f.image.is_opaque_at(*p)) {
                let q = Pixel::new(x0 as i32 + p.x, y0 as i32 + p.y);
                assert_eq!(sheet.get(q), f.image.get(p), "{m} frame {c} at {p:?}");
            }
        }
    }
    // The title (the legend) says the rows are the composite of the layers.
    let title = format!(
        "pixtween compare request.json: frames 0-{}, scale 1 - rows show the composite of layers lines, flats",
        frames - 1
    );
    let mut want = Sprite::new(sheet.width(), sheet.height());
    for p in want.positions().collect::<Vec<_>>() {
        want.set(p, [0xff, 0xff, 0xff, 255]);
    }
    draw_text(
        &mut want,
        MARGIN as i32,
        (MARGIN + TEXT_PAD) as i32,
        &title,
        2,
        [0x20, 0x20, 0x28, 255],
    );
    let band = MARGIN + layout.text_h();
    for y in 0..band as i32 {
        for x in 0..sheet.width() as i32 {
            let q = Pixel::new(x, y);
            assert_eq!(sheet.get(q), want.get(q), "title at {q:?}");
        }
    }
    let _ = fs::remove_dir_all(&dir);
}
