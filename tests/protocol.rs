//! The `pixtween/1` file interfaces: request parsing (every bad input names
//! its field), canonical JSON and result.json snapshots, PNG/GIF I/O and
//! all-or-nothing output folders.
//!
//! Snapshots live in `fixtures/protocol/*.json`; regenerate them with
//! `UPDATE_GOLDENS=1 cargo test --release --test protocol`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use pixtween::error::{Error, ErrorKind};
use pixtween::geom::{Pixel, Point};
use pixtween::protocol::{
    Canvas, Easing, FeatureSpec, FeatureStats, Limits, Method, Request, ResultFile, Timings,
    Weights, parse_request, parse_request_str,
};
use pixtween::raster::io::{StagedDir, encode_gif, read_png, write_bytes_atomic, write_png_atomic};
use pixtween::raster::{Sprite, TRANSPARENT};

// ---------------------------------------------------------------------------
// helpers

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/protocol")
}

/// Compares `actual` with the golden file, or rewrites it when
/// `UPDATE_GOLDENS=1`.
fn check_golden(name: &str, actual: &str) {
    let path = fixtures().join(name);
    if std::env::var("UPDATE_GOLDENS").as_deref() == Ok("1") {
        fs::write(&path, actual).unwrap();
        return;
    }
    let expected = fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run with UPDATE_GOLDENS=1 to create it",
            path.display()
        )
    });
    assert_eq!(
        actual, expected,
        "snapshot {name} differs; run with UPDATE_GOLDENS=1 to accept"
    );
}

/// A fresh empty scratch folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("protocol-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

const REQ: &str = "jobs/walk/request.json";

fn parse(text: &str) -> pixtween::Result<Request> {
    parse_request_str(text, Path::new(REQ), &Limits::default())
}

/// A minimal valid request with `extra` spliced into the top-level object.
fn minimal(extra: &str) -> String {
    format!(
        r#"{{"format": "pixtween/1", "source": "s.png",
            "anchors": {{"head": {{"x": 1, "y": 2}}, "tail": {{"x": 5, "y": 6}}}}{extra}}}"#
    )
}

fn with_keyframes(keyframes: &str) -> String {
    minimal(&format!(r#", "keyframes": {keyframes}"#))
}

/// Asserts the error's kind, field and that its message contains `needle`.
fn expect_err(
    result: pixtween::Result<Request>,
    kind: ErrorKind,
    field: Option<&str>,
    needle: &str,
) -> Error {
    let err = match result {
        Ok(r) => panic!("expected an error, parsed {r:?}"),
        Err(e) => e,
    };
    assert_eq!(err.kind(), kind, "{err}");
    assert_eq!(err.field(), field, "{err}");
    let text = err.to_string();
    assert!(
        text.contains(needle),
        "`{text}` does not contain `{needle}`"
    );
    assert!(
        text.starts_with(REQ) || text.contains("request"),
        "error does not name the file: {text}"
    );
    err
}

// ---------------------------------------------------------------------------
// valid requests

#[test]
fn example_request_parses_to_full_poses() {
    let text = fs::read_to_string(fixtures().join("example.request.json")).unwrap();
    let r = parse(&text).unwrap();
    assert_eq!(r.source, Path::new("jobs/walk/sprite.png"));
    let names: Vec<&str> = r.anchors.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["head", "tail", "wing tip"]);
    assert_eq!(r.anchors[2].1, Point::new(20.5, -1.25));
    assert_eq!(r.frame_count(), 11);
    assert_eq!(r.keyframes.len(), 3);
    // Keyframe 0 is the rest pose.
    assert_eq!(r.keyframes[0].anchors, r.rest_pose());
    assert_eq!(r.keyframes[0].easing, Easing::Linear);
    // Keyframe 1 moves only the head.
    assert_eq!(
        r.keyframes[1].anchors,
        vec![
            Point::new(15.0, 5.0),
            Point::new(30.0, 20.0),
            Point::new(20.5, -1.25)
        ]
    );
    assert_eq!(r.keyframes[1].easing, Easing::EaseInOut);
    // Keyframe 2 keeps keyframe 1's head and moves the others.
    assert_eq!(
        r.keyframes[2].anchors,
        vec![
            Point::new(15.0, 5.0),
            Point::new(28.0, 22.0),
            Point::new(21.0, 0.0)
        ]
    );
    assert_eq!(r.method, Method::Bresenham);
    assert_eq!(r.features, FeatureSpec::Auto);
    assert_eq!(
        r.canvas,
        Some(Canvas {
            width: 64,
            height: 64,
            offset_x: 8,
            offset_y: -8
        })
    );
    assert_eq!(
        r.weights,
        Weights {
            sc: 0.25,
            tc: 3.0,
            ..Weights::default()
        }
    );
    assert_eq!(r.anchor_index("tail"), Some(1));
    assert_eq!(r.anchor_index("nose"), None);
}

#[test]
fn parse_request_reads_file_and_resolves_paths_against_its_folder() {
    let path = fixtures().join("example.request.json");
    let r = parse_request(&path, &Limits::default()).unwrap();
    assert_eq!(r.source, fixtures().join("sprite.png"));
    let text = fs::read_to_string(&path).unwrap();
    let same = parse_request_str(&text, &path, &Limits::default()).unwrap();
    assert_eq!(r, same);
}

#[test]
fn defaults_are_filled_in() {
    let r = parse(&with_keyframes(r#"[{"frame": 0}]"#)).unwrap();
    assert_eq!(r.method, Method::Optimized);
    assert_eq!(r.features, FeatureSpec::Auto);
    assert_eq!(r.canvas, None);
    assert_eq!(
        r.canvas_for(20, 10),
        Canvas {
            width: 20,
            height: 10,
            offset_x: 0,
            offset_y: 0
        }
    );
    assert_eq!(
        r.weights,
        Weights {
            so: 1.0,
            sc: 0.5,
            qs: 1.0,
            qj: 0.5,
            tc: 2.0
        }
    );
    assert_eq!(r.frame_count(), 1);
}

#[test]
fn first_keyframe_may_move_anchors() {
    let r = parse(&with_keyframes(
        r#"[{"frame": 0, "anchors": {"tail": {"x": 0, "y": 0}}}, {"frame": 2}]"#,
    ))
    .unwrap();
    assert_eq!(
        r.keyframes[0].anchors,
        vec![Point::new(1.0, 2.0), Point::ORIGIN]
    );
    assert_eq!(r.keyframes[1].anchors, r.keyframes[0].anchors);
}

#[test]
fn features_threshold_and_mask() {
    let r = parse(&minimal(
        r#", "keyframes": [{"frame": 0}], "features": {"threshold": 40}"#,
    ))
    .unwrap();
    assert_eq!(r.features, FeatureSpec::Threshold(40));
    let r = parse(&minimal(
        r#", "keyframes": [{"frame": 0}], "features": {"mask": "masks/lines.png"}"#,
    ))
    .unwrap();
    assert_eq!(
        r.features,
        FeatureSpec::Mask(PathBuf::from("jobs/walk/masks/lines.png"))
    );
    let r = parse(&minimal(r#", "keyframes": [{"frame": 0}], "features": {}"#)).unwrap();
    assert_eq!(r.features, FeatureSpec::Auto);
}

#[test]
fn every_method_name_parses() {
    for m in Method::ALL {
        let r = parse(&minimal(&format!(
            r#", "keyframes": [{{"frame": 0}}], "method": "{m}""#
        )))
        .unwrap();
        assert_eq!(r.method, m);
        assert_eq!(Method::parse(m.as_str()), Some(m));
    }
    for e in Easing::ALL {
        let r = parse(&with_keyframes(&format!(
            r#"[{{"frame": 0}}, {{"frame": 1, "easing": "{}"}}]"#,
            e.as_str()
        )))
        .unwrap();
        assert_eq!(r.keyframes[1].easing, e);
    }
}

#[test]
fn byte_order_mark_is_accepted() {
    assert!(parse(&format!("\u{feff}{}", with_keyframes(r#"[{"frame": 0}]"#))).is_ok());
}

// ---------------------------------------------------------------------------
// snapshots

#[test]
fn canonical_request_snapshot_and_round_trip() {
    let text = fs::read_to_string(fixtures().join("example.request.json")).unwrap();
    let r = parse(&text).unwrap();
    let canonical = r.to_canonical_json();
    check_golden("example.canonical.json", &canonical);

    // The canonical form is itself a valid request: from a file in the
    // current folder, it parses to the same request.
    let here = Path::new("request.json");
    let original = parse_request_str(&text, here, &Limits::default()).unwrap();
    let again = parse_request_str(&original.to_canonical_json(), here, &Limits::default()).unwrap();
    assert_eq!(again, original);
    assert_eq!(again.to_canonical_json(), original.to_canonical_json());
}

#[test]
fn canonical_json_round_trips_and_lists_only_moved_anchors() {
    let here = Path::new("request.json");
    let texts = [
        with_keyframes(r#"[{"frame": 0, "anchors": {"tail": {"x": 0, "y": 0}}}, {"frame": 2}]"#),
        // Re-listing an anchor at the same place is not a move.
        with_keyframes(
            r#"[{"frame": 0, "anchors": {"head": {"x": 1, "y": 2}}}, {"frame": 5, "anchors": {"head": {"x": 1, "y": 2}, "tail": {"x": 9, "y": 9}}, "easing": "ease-out"}]"#,
        ),
        minimal(
            r#", "keyframes": [{"frame": 0}], "features": {"threshold": 0}, "method": "rotsprite", "canvas": {"width": 1, "height": 4096}"#,
        ),
    ];
    for text in &texts {
        let r = parse_request_str(text, here, &Limits::default()).unwrap();
        let canonical = r.to_canonical_json();
        let again = parse_request_str(&canonical, here, &Limits::default()).unwrap();
        assert_eq!(again, r, "{canonical}");
    }
    let r = parse_request_str(&texts[1], here, &Limits::default()).unwrap();
    let v: serde_json::Value = serde_json::from_str(&r.to_canonical_json()).unwrap();
    assert!(v["keyframes"][0].get("anchors").is_none(), "{v}");
    assert_eq!(
        v["keyframes"][1]["anchors"],
        serde_json::json!({"tail": {"x": 9.0, "y": 9.0}})
    );
    let r = parse_request_str(&texts[0], here, &Limits::default()).unwrap();
    let v: serde_json::Value = serde_json::from_str(&r.to_canonical_json()).unwrap();
    assert_eq!(
        v["keyframes"][0]["anchors"],
        serde_json::json!({"tail": {"x": 0.0, "y": 0.0}})
    );
}

#[test]
fn canonical_request_without_canvas_snapshot() {
    let r = parse(&minimal(r#", "keyframes": [{"frame": 0}, {"frame": 3, "anchors": {"head": {"x": 1.5, "y": -2}}}], "features": {"mask": "m.png"}"#)).unwrap();
    check_golden("minimal.canonical.json", &r.to_canonical_json());
}

#[test]
fn result_file_snapshot() {
    let mut result = ResultFile::new(
        Method::Optimized,
        ResultFile::frames_for(4, &[0, 3]),
        FeatureStats {
            threshold: Some(32),
            lines: 13,
            junctions: 12,
        },
        Timings {
            extract: 1.25,
            mesh: 3.5,
            deform: 10.0,
            raster: 2.75,
            optimize: Some(120.5),
            total: 138.0,
        },
    );
    result.extra.insert(
        "energy".into(),
        serde_json::json!({"before": 4.5, "after": 1.0}),
    );
    let text = result.to_json_string();
    check_golden("result.json", &text);
    let back: ResultFile = serde_json::from_str(&text).unwrap();
    assert_eq!(back, result);

    let masked = ResultFile::new(
        Method::Nearest,
        ResultFile::frames_for(1, &[0]),
        FeatureStats {
            threshold: None,
            lines: 0,
            junctions: 0,
        },
        Timings {
            extract: 0.5,
            mesh: 0.5,
            deform: 0.5,
            raster: 0.5,
            optimize: None,
            total: 2.0,
        },
    );
    check_golden("result-mask.json", &masked.to_json_string());
}

/// `failed/<id>/error.json` as the daemon writes it (pretty JSON and a
/// newline, paths inside the job folder shown relative to it): a full disk
/// while writing frames (`io`, `retry: true`), a machine failure that will
/// not pass by itself (`io`, `retry: false`) and a bad request (`field`).
#[cfg(target_os = "linux")]
#[test]
fn error_file_snapshot() {
    let job = Path::new("/srv/pixtween/cur/walk-1");
    let render = |e: &Error| {
        let mut text = serde_json::to_string_pretty(&pixtween::daemon::error_json(e, job)).unwrap();
        text.push('\n');
        text
    };
    let full = Error::output(
        &job.join(".pixtween/.out.tmp-4242-0/.frame_0095.png.tmp-4242-96"),
        std::io::Error::from_raw_os_error(28),
    );
    assert_eq!((full.kind(), full.retry()), (ErrorKind::Io, true));
    check_golden("error-io.json", &render(&full));
    let eio = Error::output(
        &job.join(".pixtween/out/frame_0001.png"),
        std::io::Error::from_raw_os_error(5),
    );
    assert_eq!((eio.kind(), eio.retry()), (ErrorKind::Io, false));
    check_golden("error-io-no-retry.json", &render(&eio));
    let bad = Error::request(
        &job.join("job.json"),
        Some("keyframes[1].frame".to_string()),
        "frames must increase: 3 comes after 5",
    );
    check_golden("error-bad_request.json", &render(&bad));
    // A missing input stays the request's fault.
    let missing = Error::io(
        &job.join("sprite.png"),
        std::io::Error::from_raw_os_error(2),
    );
    let v = pixtween::daemon::error_json(&missing, job);
    assert_eq!(
        (v["kind"].as_str(), v["retry"].as_bool()),
        (Some("bad_request"), Some(false))
    );
}

// ---------------------------------------------------------------------------
// bad requests: each names the exact field

const BR: ErrorKind = ErrorKind::BadRequest;
const TL: ErrorKind = ErrorKind::TooLarge;

#[test]
fn unknown_top_level_field() {
    let e = expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "metod": "nearest""#,
        )),
        BR,
        Some("metod"),
        "unknown field \"metod\" (did you mean \"method\"?)",
    );
    assert!(
        e.to_string()
            .starts_with("jobs/walk/request.json: field `metod`: "),
        "{e}"
    );
}

#[test]
fn unknown_nested_fields() {
    expect_err(
        parse(&with_keyframes(r#"[{"frame": 0, "anchor": {}}]"#)),
        BR,
        Some("keyframes[0].anchor"),
        "did you mean \"anchors\"?",
    );
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0}, {"frame": 1, "anchors": {"head": {"x": 1, "y": 2, "z": 3}}}]"#,
        )),
        BR,
        Some("keyframes[1].anchors.head.z"),
        "unknown field \"z\"",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "canvas": {"width": 8, "height": 8, "offset": {"x": 0, "dy": 1}}"#,
        )),
        BR,
        Some("canvas.offset.dy"),
        "unknown field",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "weights": {"tcc": 1}"#,
        )),
        BR,
        Some("weights.tcc"),
        "did you mean \"tc\"?",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "features": {"treshold": 3}"#,
        )),
        BR,
        Some("features.treshold"),
        "did you mean \"threshold\"?",
    );
}

#[test]
fn wrong_or_missing_format() {
    expect_err(
        parse(&minimal(r#", "keyframes": [{"frame": 0}]"#).replace("pixtween/1", "pixtween/2")),
        BR,
        Some("format"),
        "expected \"pixtween/1\", found string \"pixtween/2\"",
    );
    expect_err(
        parse(r#"{"source": "s.png", "anchors": {}, "keyframes": []}"#),
        BR,
        Some("format"),
        "missing required field",
    );
}

#[test]
fn missing_or_bad_source() {
    expect_err(
        parse(
            r#"{"format": "pixtween/1", "anchors": {"a": {"x": 0, "y": 0}}, "keyframes": [{"frame": 0}]}"#,
        ),
        BR,
        Some("source"),
        "missing required field",
    );
    expect_err(
        parse(&with_keyframes("[]").replace("\"s.png\"", "\"\"")),
        BR,
        Some("source"),
        "non-empty",
    );
    expect_err(
        parse(&with_keyframes("[]").replace("\"s.png\"", "7")),
        BR,
        Some("source"),
        "found number 7",
    );
}

#[test]
fn keyframes_out_of_order_or_duplicated() {
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0}, {"frame": 6}, {"frame": 3}]"#,
        )),
        BR,
        Some("keyframes[2].frame"),
        "strictly increase: expected a frame after 6, found 3",
    );
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0}, {"frame": 6}, {"frame": 6}]"#,
        )),
        BR,
        Some("keyframes[2].frame"),
        "after 6, found 6",
    );
    expect_err(
        parse(&with_keyframes("[]")),
        BR,
        Some("keyframes"),
        "at least one keyframe",
    );
    expect_err(
        parse(&with_keyframes(r#"[{"frame": 0}, {"frame": 1.5}]"#)),
        BR,
        Some("keyframes[1].frame"),
        "expected an integer in 0..=9999, found number 1.5",
    );
    expect_err(
        parse(&with_keyframes(r#"[{"frame": 0}, {"frame": 1e3}]"#)),
        BR,
        Some("keyframes[1].frame"),
        "found number 1000.0",
    );
    expect_err(
        parse(&with_keyframes(r#"[{"frame": -1}]"#)),
        BR,
        Some("keyframes[0].frame"),
        "found number -1",
    );
    expect_err(
        parse(&with_keyframes(r#"[{"easing": "linear"}]"#)),
        BR,
        Some("keyframes[0].frame"),
        "missing",
    );
    expect_err(
        parse(&with_keyframes(r#"{"frame": 0}"#)),
        BR,
        Some("keyframes"),
        "expected an array",
    );
}

#[test]
fn unknown_anchor_in_keyframe() {
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0}, {"frame": 4, "anchors": {"hed": {"x": 1, "y": 1}}}]"#,
        )),
        BR,
        Some("keyframes[1].anchors.hed"),
        "unknown anchor \"hed\" (did you mean \"head\"?)",
    );
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0, "anchors": {"left foot": {"x": 1, "y": 1}}}]"#,
        )),
        BR,
        Some("keyframes[0].anchors[\"left foot\"]"),
        "unknown anchor",
    );
}

#[test]
fn bad_points() {
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0, "anchors": {"head": {"x": 1}}}]"#,
        )),
        BR,
        Some("keyframes[0].anchors.head.y"),
        "missing required field",
    );
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0, "anchors": {"head": [1, 2]}}]"#,
        )),
        BR,
        Some("keyframes[0].anchors.head"),
        "expected a point",
    );
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0, "anchors": {"head": {"x": "1", "y": 2}}}]"#,
        )),
        BR,
        Some("keyframes[0].anchors.head.x"),
        "found string \"1\"",
    );
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0, "anchors": {"head": {"x": 1e9, "y": 2}}}]"#,
        )),
        BR,
        Some("keyframes[0].anchors.head.x"),
        "expected a number in -65536..=65536",
    );
}

#[test]
fn unknown_method_and_easing() {
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "method": "smooth""#,
        )),
        BR,
        Some("method"),
        "expected one of nearest, bresenham, optimized, downsample, rotsprite, cleanedge, found string \"smooth\"",
    );
    expect_err(
        parse(&with_keyframes(
            r#"[{"frame": 0}, {"frame": 1, "easing": "ease"}]"#,
        )),
        BR,
        Some("keyframes[1].easing"),
        "expected one of linear, ease-in, ease-out, ease-in-out",
    );
}

#[test]
fn bad_features() {
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "features": {"threshold": 300}"#,
        )),
        BR,
        Some("features.threshold"),
        "expected an integer in 0..=255, found number 300",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "features": {"threshold": "high"}"#,
        )),
        BR,
        Some("features.threshold"),
        "\"auto\" or an integer",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "features": {"threshold": 3, "mask": "m.png"}"#,
        )),
        BR,
        Some("features"),
        "not both",
    );
}

#[test]
fn bad_canvas_and_weights() {
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "canvas": {"width": 0, "height": 8}"#,
        )),
        BR,
        Some("canvas.width"),
        "expected an integer in 1..=4096",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "canvas": {"width": 5000, "height": 8}"#,
        )),
        TL,
        Some("canvas.width"),
        "above the limit 4096",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "canvas": {"width": 8}"#,
        )),
        BR,
        Some("canvas.height"),
        "missing",
    );
    let tight = Limits {
        max_pixels: 1000,
        ..Limits::default()
    };
    let text = minimal(r#", "keyframes": [{"frame": 0}], "canvas": {"width": 100, "height": 100}"#);
    let e = parse_request_str(&text, Path::new(REQ), &tight).unwrap_err();
    assert_eq!((e.kind(), e.field()), (TL, Some("canvas")));
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "weights": {"so": -1}"#,
        )),
        BR,
        Some("weights.so"),
        "expected a finite number >= 0",
    );
}

#[test]
fn too_many_frames() {
    expect_err(
        parse(&with_keyframes(r#"[{"frame": 0}, {"frame": 10000}]"#)),
        TL,
        Some("keyframes[1].frame"),
        "10000 is above the limit 9999",
    );
    // The last allowed frame.
    assert_eq!(
        parse(&with_keyframes(r#"[{"frame": 0}, {"frame": 9999}]"#))
            .unwrap()
            .frame_count(),
        10_000
    );
}

#[test]
fn too_many_or_bad_anchors() {
    let anchors: Vec<String> = (0..257)
        .map(|i| format!(r#""a{i:03}": {{"x": {i}, "y": 0}}"#))
        .collect();
    let text = format!(
        r#"{{"format": "pixtween/1", "source": "s.png", "anchors": {{{}}}, "keyframes": [{{"frame": 0}}]}}"#,
        anchors.join(", ")
    );
    expect_err(
        parse(&text),
        TL,
        Some("anchors"),
        "257 anchors; at most 256",
    );
    let ok = text.replace(r#", "a256": {"x": 256, "y": 0}"#, "");
    assert_eq!(parse(&ok).unwrap().anchors.len(), 256);

    let long = "n".repeat(65);
    let text = format!(
        r#"{{"format": "pixtween/1", "source": "s.png", "anchors": {{"{long}": {{"x": 0, "y": 0}}}}, "keyframes": [{{"frame": 0}}]}}"#
    );
    expect_err(
        parse(&text),
        BR,
        Some(&format!("anchors.{long}")),
        "1 to 64 characters, found 65",
    );
    let text = r#"{"format": "pixtween/1", "source": "s.png", "anchors": {}, "keyframes": [{"frame": 0}]}"#;
    expect_err(parse(text), BR, Some("anchors"), "at least one anchor");
}

#[test]
fn oversized_json() {
    let mut text = with_keyframes(r#"[{"frame": 0}]"#);
    text.push_str(&" ".repeat(4 * 1024 * 1024));
    let e = expect_err(parse(&text), TL, None, "at most 4194304 bytes");
    assert!(e.to_string().starts_with(REQ), "{e}");

    // From a file: refused by its size before reading it.
    let dir = scratch("oversized");
    let path = dir.join("request.json");
    fs::write(&path, with_keyframes(r#"[{"frame": 0}]"#)).unwrap();
    let tight = Limits {
        max_json_bytes: 64,
        ..Limits::default()
    };
    let e = parse_request(&path, &tight).unwrap_err();
    assert_eq!((e.kind(), e.field()), (TL, None));
    assert!(e.to_string().contains("request.json"), "{e}");
    assert!(parse_request(&path, &Limits::default()).is_ok());
}

#[test]
fn invalid_json_has_line_and_column() {
    let text = "{\"format\": \"pixtween/1\",\n \"source\": \"s.png\",\n \"anchors\": {\"a\": {\"x\": 1 \"y\": 2}}}";
    expect_err(
        parse(text),
        BR,
        None,
        "invalid JSON: expected `,` or `}` at line 3 column 27",
    );
    expect_err(
        parse("{\"format\": \"pixtween/1\""),
        BR,
        None,
        "EOF while parsing an object at line 1",
    );
    expect_err(
        parse(&format!("{} {{}}", with_keyframes(r#"[{"frame": 0}]"#))),
        BR,
        None,
        "trailing characters",
    );
}

#[test]
fn duplicate_keys_are_refused() {
    expect_err(
        parse(&with_keyframes(r#"[{"frame": 0, "frame": 1}]"#)),
        BR,
        Some("keyframes[0].frame"),
        "duplicate field `frame` at line",
    );
}

#[test]
fn non_object_request() {
    for (text, found) in [
        ("[1, 2]", "an array"),
        ("\"pixtween/1\"", "string"),
        ("null", "null"),
        ("3", "number 3"),
    ] {
        expect_err(
            parse(text),
            BR,
            None,
            &format!("expected a JSON object at the top level, found {found}"),
        );
    }
}

#[test]
fn missing_or_non_utf8_request_file() {
    let dir = scratch("missing");
    let path = dir.join("nope.json");
    let e = parse_request(&path, &Limits::default()).unwrap_err();
    assert!(matches!(e, Error::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("nope.json"), "{e}");

    let bad = dir.join("latin1.json");
    fs::write(&bad, b"{\"format\": \"pixtw\xe9en\"}").unwrap();
    let e = parse_request(&bad, &Limits::default()).unwrap_err();
    assert_eq!(e.kind(), BR);
    assert!(e.to_string().contains("not UTF-8"), "{e}");
}

// ---------------------------------------------------------------------------
// PNG reading

/// CRC-32 (ISO 3309, as used by PNG chunks).
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

fn adler32(bytes: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in bytes {
        a = (a + u32::from(x)) % 65521;
        b = (b + a) % 65521;
    }
    (b << 16) | a
}

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let mut body = kind.to_vec();
    body.extend_from_slice(data);
    out.extend_from_slice(&body);
    out.extend_from_slice(&crc32(&body).to_be_bytes());
}

fn png_start(width: u32, height: u32, bit_depth: u8, colour_type: u8) -> Vec<u8> {
    let mut out = vec![0x89, b'P', b'N', b'G', 0x0D, 0x0A, 0x1A, 0x0A];
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[bit_depth, colour_type, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    out
}

fn encode(img: image::DynamicImage) -> Vec<u8> {
    let mut bytes = Vec::new();
    img.write_to(&mut Cursor::new(&mut bytes), image::ImageFormat::Png)
        .unwrap();
    bytes
}

#[test]
fn crc32_matches_known_value() {
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    assert_eq!(crc32(b"IEND"), 0xAE42_6082);
}

#[test]
fn reads_rgba_png_and_clears_transparent_colour() {
    let dir = scratch("rgba");
    let mut img = image::RgbaImage::new(3, 2);
    img.put_pixel(0, 0, image::Rgba([10, 20, 30, 255]));
    img.put_pixel(2, 1, image::Rgba([200, 100, 50, 128]));
    img.put_pixel(1, 0, image::Rgba([99, 99, 99, 0])); // colour under zero alpha
    let path = dir.join("a.png");
    fs::write(&path, encode(img.into())).unwrap();
    let s = read_png(&path, &Limits::default()).unwrap();
    assert_eq!((s.width(), s.height()), (3, 2));
    assert_eq!(s.get(Pixel::new(0, 0)), [10, 20, 30, 255]);
    assert_eq!(s.get(Pixel::new(2, 1)), [200, 100, 50, 128]);
    assert_eq!(s.get(Pixel::new(1, 0)), TRANSPARENT);
    assert_eq!(s.opaque_count(), 2);
}

#[test]
fn reads_grey_rgb16_and_grey_alpha_as_rgba8() {
    let dir = scratch("grey");
    let grey = image::GrayImage::from_fn(2, 2, |x, y| image::Luma([(x * 100 + y * 50) as u8]));
    let p = dir.join("g.png");
    fs::write(&p, encode(grey.into())).unwrap();
    let s = read_png(&p, &Limits::default()).unwrap();
    assert_eq!(
        s.pixels(),
        &[
            [0, 0, 0, 255],
            [100, 100, 100, 255],
            [50, 50, 50, 255],
            [150, 150, 150, 255]
        ]
    );

    let rgb16 = image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::from_fn(2, 1, |x, _| {
        if x == 0 {
            image::Rgb([65535, 0, 257 * 7])
        } else {
            image::Rgb([0, 65535, 0])
        }
    });
    let p = dir.join("rgb16.png");
    fs::write(&p, encode(image::DynamicImage::ImageRgb16(rgb16))).unwrap();
    let s = read_png(&p, &Limits::default()).unwrap();
    assert_eq!(s.pixels(), &[[255, 0, 7, 255], [0, 255, 0, 255]]);

    let la = image::GrayAlphaImage::from_fn(2, 1, |x, _| {
        image::LumaA([40, if x == 0 { 255 } else { 0 }])
    });
    let p = dir.join("la.png");
    fs::write(&p, encode(la.into())).unwrap();
    let s = read_png(&p, &Limits::default()).unwrap();
    assert_eq!(s.pixels(), &[[40, 40, 40, 255], TRANSPARENT]);
}

#[test]
fn reads_indexed_png_with_transparency() {
    // 3×2, 2 bits per pixel, palette of 3 with index 0 transparent (tRNS).
    let mut png = png_start(3, 2, 2, 3);
    chunk(&mut png, b"PLTE", &[0, 0, 0, 255, 0, 0, 0, 0, 255]);
    chunk(&mut png, b"tRNS", &[0]);
    // Rows (filter byte 0, then 3 pixels × 2 bits, left-aligned):
    // row 0: indices 0,1,2 → 00 01 10 00; row 1: 2,2,1 → 10 10 01 00
    let raw = [0u8, 0b0001_1000, 0, 0b1010_0100];
    let mut z = vec![0x78, 0x01, 0x01];
    z.extend_from_slice(&(raw.len() as u16).to_le_bytes());
    z.extend_from_slice(&(!(raw.len() as u16)).to_le_bytes());
    z.extend_from_slice(&raw);
    z.extend_from_slice(&adler32(&raw).to_be_bytes());
    chunk(&mut png, b"IDAT", &z);
    chunk(&mut png, b"IEND", &[]);
    let dir = scratch("indexed");
    let p = dir.join("i.png");
    fs::write(&p, &png).unwrap();
    let s = read_png(&p, &Limits::default()).unwrap();
    assert_eq!(
        s.pixels(),
        &[
            TRANSPARENT,
            [255, 0, 0, 255],
            [0, 0, 255, 255],
            [0, 0, 255, 255],
            [0, 0, 255, 255],
            [255, 0, 0, 255]
        ]
    );
}

#[test]
fn non_png_and_truncated_png_are_image_errors() {
    let dir = scratch("badpng");
    let p = dir.join("hello.png");
    fs::write(&p, b"hello, not a picture").unwrap();
    let e = read_png(&p, &Limits::default()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::BadImage, "{e}");
    assert!(
        e.to_string().contains("hello.png") && e.to_string().contains("not a PNG"),
        "{e}"
    );

    let full = encode(image::RgbaImage::from_pixel(16, 16, image::Rgba([1, 2, 3, 255])).into());
    for cut in [20, 40, full.len() / 2, full.len() - 13] {
        let p = dir.join(format!("cut{cut}.png"));
        fs::write(&p, &full[..cut]).unwrap();
        let e = read_png(&p, &Limits::default()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::BadImage, "cut at {cut}: {e}");
        assert!(e.to_string().contains(&format!("cut{cut}.png")), "{e}");
    }

    // A corrupted IHDR CRC is caught by the decoder.
    let mut bad_crc = full.clone();
    bad_crc[29] ^= 0xFF;
    let p = dir.join("crc.png");
    fs::write(&p, &bad_crc).unwrap();
    assert_eq!(
        read_png(&p, &Limits::default()).unwrap_err().kind(),
        ErrorKind::BadImage
    );

    let e = read_png(&dir.join("absent.png"), &Limits::default()).unwrap_err();
    assert!(
        matches!(e, Error::Io { .. }) && e.to_string().contains("absent.png"),
        "{e}"
    );
}

#[test]
fn decompression_bomb_header_is_too_large_before_decoding() {
    // A valid signature and IHDR claiming 5000×5000 RGBA, and no data at
    // all: only a header check can answer TooLarge (decoding would fail
    // with "truncated" instead, after allocating 100 MB).
    let dir = scratch("bomb");
    let p = dir.join("bomb.png");
    fs::write(&p, png_start(5000, 5000, 8, 6)).unwrap();
    let e = read_png(&p, &Limits::default()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
    assert!(e.to_string().contains("5000×5000"), "{e}");

    // The same header within the limits reaches the decoder, which then
    // reports the missing data.
    let p = dir.join("small-header.png");
    fs::write(&p, png_start(100, 100, 8, 6)).unwrap();
    assert_eq!(
        read_png(&p, &Limits::default()).unwrap_err().kind(),
        ErrorKind::BadImage
    );

    // The pixel-count limit applies too (4096×4097 passes max_side? no; use a tight limit).
    let tight = Limits {
        max_pixels: 99,
        ..Limits::default()
    };
    let p = dir.join("ten.png");
    fs::write(&p, encode(image::RgbaImage::new(10, 10).into())).unwrap();
    assert_eq!(
        read_png(&p, &tight).unwrap_err().kind(),
        ErrorKind::TooLarge
    );
    assert!(
        read_png(
            &p,
            &Limits {
                max_pixels: 100,
                ..Limits::default()
            }
        )
        .is_ok()
    );
}

// ---------------------------------------------------------------------------
// writing

fn test_sprite() -> Sprite {
    Sprite::from_ascii(
        &["#a.", ".#a"],
        &[('#', [0, 0, 0, 255]), ('a', [200, 40, 10, 255])],
    )
}

#[test]
fn write_png_atomic_round_trips_and_leaves_no_temp_files() {
    let dir = scratch("atomic");
    let p = dir.join("frame_0000.png");
    write_png_atomic(&p, &test_sprite()).unwrap();
    assert_eq!(listing(&dir), ["frame_0000.png"]);
    assert_eq!(read_png(&p, &Limits::default()).unwrap(), test_sprite());
    // Replacing keeps exactly one file, with the new content.
    let other = test_sprite().shifted(1, 0);
    write_png_atomic(&p, &other).unwrap();
    assert_eq!(listing(&dir), ["frame_0000.png"]);
    assert_eq!(read_png(&p, &Limits::default()).unwrap(), other);

    // Into a missing folder: an error naming it, nothing left behind.
    let e = write_bytes_atomic(&dir.join("no/such/x.bin"), b"1").unwrap_err();
    assert!(
        matches!(e, Error::Output { .. }) && e.to_string().contains("no/such"),
        "{e}"
    );
    assert_eq!(
        e.kind(),
        ErrorKind::Io,
        "a failed write is the machine's fault: {e}"
    );
    assert_eq!(listing(&dir), ["frame_0000.png"]);
    write_bytes_atomic(&dir.join("b.bin"), b"bytes").unwrap();
    assert_eq!(fs::read(dir.join("b.bin")).unwrap(), b"bytes");
    assert_eq!(listing(&dir), ["b.bin", "frame_0000.png"]);
}

#[test]
fn gif_loops_scales_and_keeps_transparency() {
    use image::AnimationDecoder;
    let a = test_sprite();
    let b = a.shifted(1, 0);
    let bytes = encode_gif(&[a.clone(), b.clone()], 3, 100).unwrap();
    // NETSCAPE2.0 application extension with loop count 0 = forever.
    let ext = b"NETSCAPE2.0\x03\x01\x00\x00";
    assert!(
        bytes.windows(ext.len()).any(|w| w == ext),
        "no infinite-loop extension"
    );

    let frames = image::codecs::gif::GifDecoder::new(Cursor::new(&bytes))
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 2);
    for (frame, sprite) in frames.iter().zip([&a, &b]) {
        assert_eq!(frame.delay().numer_denom_ms(), (100, 1));
        let buf = frame.buffer();
        assert_eq!(buf.dimensions(), (9, 6));
        for y in 0..6 {
            for x in 0..9 {
                let want = sprite.get(Pixel::new(x as i32 / 3, y as i32 / 3));
                let got = buf.get_pixel(x, y).0;
                if want[3] == 0 {
                    assert_eq!(got[3], 0, "({x},{y}) should be transparent");
                } else {
                    assert_eq!(got, want, "({x},{y})");
                }
            }
        }
    }
    assert!(encode_gif(&[], 1, 100).is_err());
    assert!(encode_gif(&[a.clone(), Sprite::new(1, 1)], 1, 100).is_err());
    assert!(encode_gif(&[Sprite::new(40_000, 1)], 2, 100).is_err());
}

#[test]
fn staged_dir_commit_makes_it_appear_complete() {
    let dir = scratch("staged");
    let out = dir.join("run1");
    let staged = StagedDir::new(&out).unwrap();
    let temp = staged.path().to_path_buf();
    let temp_name = temp.file_name().unwrap().to_string_lossy().into_owned();
    assert!(temp_name.starts_with(".run1.tmp-"), "{temp_name}");
    assert_eq!(temp.parent(), Some(dir.as_path()));
    assert!(!out.exists());
    write_png_atomic(&staged.path().join("frame_0000.png"), &test_sprite()).unwrap();
    assert_eq!(staged.final_path(), out);
    assert_eq!(staged.commit().unwrap(), out);
    assert_eq!(listing(&dir), ["run1"]);
    assert_eq!(listing(&out), ["frame_0000.png"]);

    // An existing folder is refused and left untouched.
    let e = StagedDir::new(&out).unwrap_err();
    assert!(e.to_string().contains("already exists"), "{e}");
    assert_eq!(listing(&out), ["frame_0000.png"]);
}

#[test]
fn staged_dir_drop_removes_everything() {
    let dir = scratch("staged-drop");
    let out = dir.join("nested/run2");
    {
        let staged = StagedDir::new(&out).unwrap();
        fs::write(staged.path().join("partial.png"), b"x").unwrap();
        fs::create_dir(staged.path().join("sub")).unwrap();
    }
    assert!(!out.exists());
    assert!(listing(&dir.join("nested")).is_empty());

    // Commit refuses if the final folder appeared meanwhile, and cleans up.
    let staged = StagedDir::new(&out).unwrap();
    fs::create_dir(&out).unwrap();
    let e = staged.commit().unwrap_err();
    assert!(e.to_string().contains("already exists"), "{e}");
    assert_eq!(listing(&dir.join("nested")), ["run2"]);
    assert!(listing(&out).is_empty());
}

// ---------------------------------------------------------------------------
// locked frames (issue 7)

#[test]
fn locked_frames_snapshot_and_round_trip() {
    let r = parse(&minimal(
        r#", "keyframes": [{"frame": 0}, {"frame": 6}], "locked": [{"frame": 3, "file": "edits/frame3.png"}, {"frame": 0, "file": "f0.png"}]"#,
    ))
    .unwrap();
    assert_eq!(r.locked.len(), 2);
    assert_eq!(r.locked[0].frame, 3);
    assert_eq!(r.locked[0].file, Path::new("jobs/walk/edits/frame3.png"));
    assert_eq!(r.locked[0].layer, None);
    check_golden("locked.canonical.json", &r.to_canonical_json());
    let here = Path::new("request.json");
    let again = parse_request_str(&r.to_canonical_json(), here, &Limits::default()).unwrap();
    assert_eq!(again.locked, r.locked);

    let mut result = ResultFile::new(
        Method::Optimized,
        ResultFile::frames_for(2, &[0, 1]),
        FeatureStats {
            threshold: Some(20),
            lines: 6,
            junctions: 0,
        },
        Timings::default(),
    );
    result.locked = vec![
        pixtween::protocol::ResultLocked {
            frame: 1,
            layer: None,
            unmatched_lines: vec![2, 5],
        },
        pixtween::protocol::ResultLocked {
            frame: 0,
            layer: Some("lines".into()),
            unmatched_lines: vec![],
        },
    ];
    let text = result.to_json_string();
    check_golden("result-locked.json", &text);
    let back: ResultFile = serde_json::from_str(&text).unwrap();
    assert_eq!(back, result);
}

#[test]
fn bad_locked_frames() {
    let keys = r#", "keyframes": [{"frame": 0}, {"frame": 6}]"#;
    let with = |locked: &str| parse(&minimal(&format!(r#"{keys}, "locked": {locked}"#)));
    expect_err(
        with(r#"[{"frame": 7, "file": "a.png"}]"#),
        BR,
        Some("locked[0].frame"),
        "frame 7 is outside the animation: expected an output frame in 0..=6",
    );
    expect_err(
        with(r#"[{"frame": 2, "file": "a.png"}, {"frame": 2, "file": "b.png"}]"#),
        BR,
        Some("locked[1].frame"),
        "frame 2 is already locked by locked[0]",
    );
    expect_err(
        with(r#"[{"frame": 1.5, "file": "a.png"}]"#),
        BR,
        Some("locked[0].frame"),
        "expected an integer",
    );
    expect_err(
        with(r#"[{"frame": 1}]"#),
        BR,
        Some("locked[0].file"),
        "missing required field",
    );
    expect_err(
        with(r#"[{"frame": 1, "file": ""}]"#),
        BR,
        Some("locked[0].file"),
        "non-empty file path",
    );
    expect_err(
        with(r#"[{"frame": 1, "file": "a.png", "layer": "lines"}]"#),
        BR,
        Some("locked[0].layer"),
        "only for a request with `layers`",
    );
    expect_err(
        with(r#"[{"frame": 1, "file": "a.png", "fram": 2}]"#),
        BR,
        Some("locked[0].fram"),
        "unknown field",
    );
    expect_err(with(r#"{"frame": 1}"#), BR, Some("locked"), "an array");
    // With layers, `layer` is required and names a layer.
    let layered = |locked: &str| {
        parse(&format!(
            r#"{{"format": "pixtween/1", "layers": [{{"name": "ink", "source": "i.png", "role": "lines"}}, {{"name": "flat", "source": "f.png"}}],
                "anchors": {{"a": {{"x": 1, "y": 2}}}}{keys}, "locked": {locked}}}"#
        ))
    };
    expect_err(
        layered(r#"[{"frame": 1, "file": "a.png"}]"#),
        BR,
        Some("locked[0].layer"),
        "missing required field",
    );
    expect_err(
        layered(r#"[{"frame": 1, "file": "a.png", "layer": "ink2"}]"#),
        BR,
        Some("locked[0].layer"),
        "one of the layer names \"ink\", \"flat\"",
    );
    expect_err(
        layered(
            r#"[{"frame": 1, "file": "a.png", "layer": "ink"}, {"frame": 1, "file": "b.png", "layer": "ink"}]"#,
        ),
        BR,
        Some("locked[1].frame"),
        "frame 1 of layer \"ink\" is already locked",
    );
    let ok = layered(r#"[{"frame": 1, "file": "a.png", "layer": "ink"}, {"frame": 1, "file": "b.png", "layer": "flat"}]"#).unwrap();
    assert_eq!(ok.locked[1].layer.as_deref(), Some("flat"));
    let again = parse_request_str(
        &ok.to_canonical_json(),
        Path::new("r.json"),
        &Limits::default(),
    )
    .unwrap();
    assert_eq!(again.locked.len(), 2);
}

// ---------------------------------------------------------------------------
// deformation (issue 17)

#[test]
fn deformation_defaults_to_rigid_and_takes_stretch() {
    use pixtween::arap::Deformation;
    let r = parse(&with_keyframes(r#"[{"frame": 0}]"#)).unwrap();
    assert_eq!(r.deformation, Deformation::Rigid);
    let v: serde_json::Value = serde_json::from_str(&r.to_canonical_json()).unwrap();
    assert_eq!(v["deformation"], "rigid", "the default is spelled out");
    let r = parse(&minimal(
        r#", "keyframes": [{"frame": 0}], "deformation": "stretch""#,
    ))
    .unwrap();
    assert_eq!(r.deformation, Deformation::Stretch);
    let canonical = r.to_canonical_json();
    check_golden("stretch.canonical.json", &canonical);
    let again = parse_request_str(&canonical, Path::new("here.json"), &Limits::default()).unwrap();
    assert_eq!(again.deformation, Deformation::Stretch);
}

#[test]
fn unknown_deformation_is_a_typed_error_naming_the_field() {
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "deformation": "squash""#,
        )),
        BR,
        Some("deformation"),
        "expected one of rigid, stretch, found string \"squash\"",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "deformation": 2"#,
        )),
        BR,
        Some("deformation"),
        "expected one of rigid, stretch",
    );
    expect_err(
        parse(&minimal(
            r#", "keyframes": [{"frame": 0}], "deformaton": "stretch""#,
        )),
        BR,
        Some("deformaton"),
        "did you mean \"deformation\"?",
    );
}

/// `cur/<id>/.pixtween/owner.json` and `lease` (issue 19: the owner names
/// its pid realm and holds a lease; docs/protocol.md, *Owners and leases*).
#[test]
fn owner_and_lease_snapshot() {
    use pixtween::daemon::owner::{Lease, Owner};
    let owner = Owner {
        pid: 4242,
        token: "4242-1766052000000-1f3a9c0e".into(),
        proc_start: Some(123_456),
        claimed: "2026-12-18T11:20:00.000Z".into(),
        files: vec!["job.json".into(), "sprite.png".into()],
        host: Some("render-2".into()),
        realm: Some("0123456789abcdef/boot-id/pid:[4026531836]".into()),
        renew_ms: Some(1000),
    };
    let text = serde_json::to_string_pretty(&owner).unwrap() + "\n";
    check_golden("owner.json", &text);
    assert_eq!(serde_json::from_str::<Owner>(&text).unwrap(), owner);
    let lease = Lease {
        token: owner.token.clone(),
        seq: 17,
        renewed: "2026-12-18T11:20:17.003Z".into(),
        renew_ms: 1000,
    };
    let text = serde_json::to_string_pretty(&lease).unwrap() + "\n";
    check_golden("lease.json", &text);
    assert_eq!(serde_json::from_str::<Lease>(&text).unwrap(), lease);
}
