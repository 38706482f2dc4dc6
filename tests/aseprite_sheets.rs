//! Aseprite sheet jobs convert to the `pixtween/1` request they stand for:
//! authored sheets in `fixtures/aseprite/` and the real Aseprite exports in
//! `../shared/aseprite/` (keyed, indexed and `NAME@F` forms must all equal
//! `twin.json`: same anchors, keyframes and source pixels).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs;
use std::path::{Path, PathBuf};

#[path = "support/harness.rs"]
mod harness;
use harness::{aseprite_sheet, aseprite_sprite};
use pixtween::daemon::job;
use serde_json::{Value, json};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite")
}

/// `../shared/aseprite` (CI: beside the repo), or `$PIXTWEEN_SHARED/aseprite`.
fn shared_aseprite() -> Option<PathBuf> {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Some(s) = std::env::var_os("PIXTWEEN_SHARED") {
        candidates.push(PathBuf::from(s));
    }
    candidates.push(manifest.join("../shared"));
    candidates.push(manifest.join("../../shared")); // a worktree one level down
    candidates
        .into_iter()
        .map(|c| c.join("aseprite"))
        .find(|c| c.join("twin.json").is_file())
}

/// Pixel equality with a short message (never dumps the buffers). Fully
/// transparent pixels carry no colour, so any two of them are equal.
fn assert_same_pixels(a: &image::RgbaImage, b: &image::RgbaImage, what: &str) {
    assert_eq!(a.dimensions(), b.dimensions(), "{what}: size");
    let same = |p: &image::Rgba<u8>, q: &image::Rgba<u8>| p == q || (p.0[3] == 0 && q.0[3] == 0);
    let diff: Vec<(u32, u32)> = a
        .enumerate_pixels()
        .filter(|(x, y, p)| !same(b.get_pixel(*x, *y), p))
        .map(|(x, y, _)| (x, y))
        .collect();
    assert!(
        diff.is_empty(),
        "{what}: {} pixels differ, first at {:?}",
        diff.len(),
        diff.first()
    );
}

struct Temp(PathBuf);
impl Temp {
    fn new(tag: &str) -> Temp {
        let p = std::env::temp_dir().join(format!(
            "pixtween-asetest-{tag}-{}-{}",
            std::process::id(),
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos()
        ));
        fs::create_dir_all(&p).unwrap();
        Temp(p)
    }
}
impl Drop for Temp {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// Converts the Aseprite job in `dir` through the daemon's preparation
/// (path checks included); returns the request and the source pixels.
fn convert(dir: &Path) -> (Value, image::RgbaImage, Value) {
    let work = dir.join(".work");
    let prep = job::prepare(dir, &work).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let req: Value = serde_json::from_str(&fs::read_to_string(&prep.request).unwrap()).unwrap();
    let src = image::open(work.join("source.png")).unwrap().to_rgba8();
    (req, src, prep.sidecar.unwrap())
}

fn without_source(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("source");
    v
}

fn authored_job(tag: &str, sheet_json: &str) -> Temp {
    let t = Temp::new(tag);
    fs::copy(fixtures().join(sheet_json), t.0.join("sheet.json")).unwrap();
    fs::copy(fixtures().join("job.json"), t.0.join("job.json")).unwrap();
    aseprite_sheet(&aseprite_sprite("kgy"))
        .save(t.0.join("sheet.png"))
        .unwrap();
    t
}

#[test]
fn authored_keyed_and_named_sheets_equal_their_twin() {
    let twin: Value =
        serde_json::from_str(&fs::read_to_string(fixtures().join("twin.json")).unwrap()).unwrap();
    for sheet in ["keyed.json", "named.json"] {
        let t = authored_job(sheet.trim_end_matches(".json"), sheet);
        let (req, src, sidecar) = convert(&t.0);
        assert_eq!(
            without_source(req.clone()),
            without_source(twin.clone()),
            "{sheet}"
        );
        assert_eq!(req["source"], "source.png");
        assert_same_pixels(
            &src,
            &aseprite_sprite("kgy"),
            &format!("{sheet}: source pixels"),
        );
        let durations: Vec<u64> = sidecar["frames"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f["duration_ms"].as_u64().unwrap())
            .collect();
        assert_eq!(durations, vec![100, 100, 150, 200], "{sheet}");
        assert_eq!(sidecar["tags"][0]["direction"], "pingpong_reverse");
    }
}

#[test]
fn job_options_reach_the_request() {
    let t = authored_job("opts", "keyed.json");
    let j = json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "layer": "body", "source_frame": 0,
                   "frames": {"from": 0, "to": 5}, "method": "bresenham", "easing": "ease-in-out",
                   "features": {"threshold": 40}});
    fs::write(t.0.join("job.json"), j.to_string()).unwrap();
    let (req, _, sidecar) = convert(&t.0);
    assert_eq!(req["method"], "bresenham");
    assert_eq!(req["features"], json!({"threshold": 40}));
    let frames: Vec<u64> = req["keyframes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k["frame"].as_u64().unwrap())
        .collect();
    assert_eq!(
        frames,
        vec![0, 3, 5],
        "the range end is a keyframe holding the last pose"
    );
    assert!(req["keyframes"][0].get("easing").is_none());
    assert_eq!(req["keyframes"][1]["easing"], "ease-in-out");
    assert!(req["keyframes"][2].get("anchors").is_none());
    // Frames past the sheet take its last frame's duration.
    let d: Vec<u64> = sidecar["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["duration_ms"].as_u64().unwrap())
        .collect();
    assert_eq!(d, vec![100, 100, 150, 200, 200, 200]);
}

#[test]
fn bad_aseprite_jobs_are_refused_with_kind_and_field() {
    let cases: Vec<(&str, Value, &str, Option<&str>)> = vec![
        (
            "unknownfield",
            json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "frame": 2}),
            "bad_request",
            Some("frame"),
        ),
        (
            "nolayer",
            json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "layer": "nope"}),
            "bad_request",
            Some("layer"),
        ),
        (
            "escape",
            json!({"format": "pixtween/1-aseprite", "sheet": "../sheet.json"}),
            "bad_request",
            Some("sheet"),
        ),
        (
            "srcframe",
            json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "source_frame": 4}),
            "bad_request",
            Some("source_frame"),
        ),
    ];
    for (tag, j, kind, field) in cases {
        let t = authored_job(tag, "keyed.json");
        fs::write(t.0.join("job.json"), j.to_string()).unwrap();
        let e = job::prepare(&t.0, &t.0.join(".work")).unwrap_err();
        assert_eq!((e.kind().as_str(), e.field()), (kind, field), "{tag}: {e}");
    }
    // Missing sheet PNG: bad_image.
    let t = authored_job("nopng", "keyed.json");
    fs::remove_file(t.0.join("sheet.png")).unwrap();
    let e = job::prepare(&t.0, &t.0.join(".work")).unwrap_err();
    assert_eq!(e.kind().as_str(), "bad_image", "{e}");
    // A sheet PNG that is not a PNG: bad_image.
    let t = authored_job("notpng", "keyed.json");
    fs::write(t.0.join("sheet.png"), b"GIF89a not really").unwrap();
    assert_eq!(
        job::prepare(&t.0, &t.0.join(".work"))
            .unwrap_err()
            .kind()
            .as_str(),
        "bad_image"
    );
}

#[test]
fn real_exports_equal_twin_json() {
    let Some(shared) = shared_aseprite() else {
        eprintln!(
            "SKIPPED: ../shared/aseprite not found (set PIXTWEEN_SHARED to run against the real exports)"
        );
        return;
    };
    let twin: Value =
        serde_json::from_str(&fs::read_to_string(shared.join("twin.json")).unwrap()).unwrap();
    let twin_src = image::open(shared.join(twin["source"].as_str().unwrap()))
        .unwrap()
        .to_rgba8();
    for form in ["keyed", "indexed", "named"] {
        for frames in [Some(json!({"from": 0, "to": 6})), None] {
            let t = Temp::new(form);
            fs::copy(shared.join(form).join("sheet.json"), t.0.join("sheet.json")).unwrap();
            fs::copy(shared.join(form).join("sheet.png"), t.0.join("sheet.png")).unwrap();
            let mut j = json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "layer": "body", "source_frame": 0});
            if let Some(f) = &frames {
                j["frames"] = f.clone();
            }
            fs::write(t.0.join("job.json"), j.to_string()).unwrap();
            let (req, src, _) = convert(&t.0);
            assert_eq!(
                without_source(req),
                without_source(twin.clone()),
                "{form} (frames {frames:?})"
            );
            assert_same_pixels(&src, &twin_src, &format!("{form}: source pixels"));
        }
    }
}

#[test]
fn real_probe_sheet_parses_with_negative_bounds_pivot_and_pingpong_reverse() {
    let Some(shared) = shared_aseprite() else {
        eprintln!("SKIPPED: ../shared/aseprite not found");
        return;
    };
    let t = Temp::new("probe");
    fs::copy(shared.join("probe/sheet.json"), t.0.join("sheet.json")).unwrap();
    fs::copy(shared.join("probe/sheet.png"), t.0.join("sheet.png")).unwrap();
    fs::write(
        t.0.join("job.json"),
        r#"{"format": "pixtween/1-aseprite", "sheet": "sheet.json"}"#,
    )
    .unwrap();
    let (req, src, sidecar) = convert(&t.0);
    // tail@3: bounds (-2, 5) + pivot (1, 2) → (-1, 7), posed on frame index 2;
    // head: 1×1 at (4, 3). Rest pose = values on frame 0 (tail: its only key).
    assert_eq!(
        req["anchors"],
        json!({"head": {"x": 4.0, "y": 3.0}, "tail": {"x": -1.0, "y": 7.0}})
    );
    let frames: Vec<u64> = req["keyframes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k["frame"].as_u64().unwrap())
        .collect();
    assert_eq!(frames, vec![0, 2]);
    assert_eq!((src.width(), src.height()), (16, 12));
    let d: Vec<u64> = sidecar["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["duration_ms"].as_u64().unwrap())
        .collect();
    assert_eq!(d, vec![100, 250, 100]);
    assert_eq!(sidecar["tags"][0]["direction"], "pingpong_reverse");
}

// ------------------------------------------------------- layered jobs

/// The layers of `fixtures/aseprite/layers/`: the sprite's pixels of one
/// letter each (`k` lines, `g` flats, `y` shade).
const LAYERS: [(&str, &str, &str); 3] = [
    ("lines", "k", "lines"),
    ("flats", "g", "fill"),
    ("shade", "y", "fill"),
];

/// A job folder holding the layered fixture job, its three sheets and
/// their PNGs (the layer on frame 0, frames 1–3 empty).
fn layered_job(tag: &str) -> Temp {
    let t = Temp::new(tag);
    let fx = fixtures().join("layers");
    for f in ["job.json", "lines.json", "flats.json", "shade.json"] {
        fs::copy(fx.join(f), t.0.join(f)).unwrap();
    }
    for (name, letter, _) in LAYERS {
        let sheet = aseprite_sheet(&aseprite_sprite(letter));
        sheet.save(t.0.join(format!("{name}.png"))).unwrap();
    }
    t
}

fn edit_json(path: &Path, f: impl FnOnce(&mut Value)) {
    let mut v: Value = serde_json::from_str(&fs::read_to_string(path).unwrap()).unwrap();
    f(&mut v);
    fs::write(path, v.to_string()).unwrap();
}

#[test]
fn layered_job_converts_to_the_layered_twin_request() {
    let t = layered_job("layered");
    let work = t.0.join(".work");
    let prep = job::prepare(&t.0, &work).unwrap();
    let req: Value = serde_json::from_str(&fs::read_to_string(&prep.request).unwrap()).unwrap();
    let mut want: Value =
        serde_json::from_str(&fs::read_to_string(fixtures().join("twin.json")).unwrap()).unwrap();
    let obj = want.as_object_mut().unwrap();
    obj.remove("source");
    obj.insert(
        "layers".into(),
        json!([{"name": "lines", "source": "layers/lines.png", "role": "lines"},
               {"name": "flats", "source": "layers/flats.png", "role": "fill"},
               {"name": "shade", "source": "layers/shade.png", "role": "fill"}]),
    );
    assert_eq!(req, want);
    assert!(
        !work.join("source.png").exists(),
        "a layered job has no single source"
    );
    for (name, letter, _) in LAYERS {
        let img = image::open(work.join(format!("layers/{name}.png")))
            .unwrap()
            .to_rgba8();
        assert_same_pixels(&img, &aseprite_sprite(letter), name);
    }
    // The request is a valid layered pixtween/1 request.
    let parsed = pixtween::protocol::parse_request(&prep.request, &Default::default()).unwrap();
    assert_eq!(parsed.layers.len(), 3);
    assert_eq!(parsed.layers[0].role, pixtween::protocol::LayerRole::Lines);
    let side = prep.sidecar.unwrap();
    assert_eq!(
        side["layers"],
        json!([{"name": "lines", "dir": "lines"}, {"name": "flats", "dir": "flats"},
               {"name": "shade", "dir": "shade"}])
    );
    assert_eq!(side["sheet"], "lines.json");
    let d: Vec<u64> = side["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["duration_ms"].as_u64().unwrap())
        .collect();
    assert_eq!(d, vec![100, 100, 150, 200]);
    assert_eq!(side["tags"][0]["direction"], "pingpong_reverse");
}

#[test]
fn layered_job_trimmed_sheets_and_method_reach_the_request() {
    // A trimmed layer sheet (Aseprite trims each layer on its own) and a
    // job without a `lines` layer, whose `features` pass through.
    let t = layered_job("layered-trim");
    edit_json(&t.0.join("job.json"), |j| {
        j["layers"][0]["role"] = json!("fill");
        j["method"] = json!("nearest");
        j["features"] = json!({"threshold": 40});
    });
    // flats: only the `g` pixels' bounding box, at its offset.
    let flats = aseprite_sprite("g");
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, p) in flats.enumerate_pixels() {
        if p.0[3] != 0 {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    }
    let (w, h) = (x1 - x0 + 1, y1 - y0 + 1);
    let cut = image::imageops::crop_imm(&flats, x0, y0, w, h).to_image();
    cut.save(t.0.join("flats.png")).unwrap();
    edit_json(&t.0.join("flats.json"), |s| {
        for (i, f) in s["frames"].as_array_mut().unwrap().iter_mut().enumerate() {
            f["trimmed"] = json!(true);
            f["frame"] = if i == 0 {
                json!({"x": 0, "y": 0, "w": w, "h": h})
            } else {
                json!({"x": 0, "y": 0, "w": 1, "h": 1})
            };
            f["spriteSourceSize"] = json!({"x": x0, "y": y0, "w": w, "h": h});
        }
        s["meta"]["size"] = json!({"w": w, "h": h});
    });
    let prep = job::prepare(&t.0, &t.0.join(".work")).unwrap();
    let req: Value = serde_json::from_str(&fs::read_to_string(&prep.request).unwrap()).unwrap();
    assert_eq!(req["method"], "nearest");
    assert_eq!(req["features"], json!({"threshold": 40}));
    assert_eq!(req["layers"][0]["role"], "fill");
    let img = image::open(t.0.join(".work/layers/flats.png"))
        .unwrap()
        .to_rgba8();
    assert_same_pixels(&img, &flats, "trimmed flats back on the canvas");
}

#[test]
fn bad_layered_jobs_are_refused_naming_the_field() {
    type Edit = Box<dyn Fn(&Path)>;
    let job_edit =
        |f: fn(&mut Value)| -> Edit { Box::new(move |d: &Path| edit_json(&d.join("job.json"), f)) };
    let cases: Vec<(&str, Edit, &str, Option<&str>)> = vec![
        (
            "framecount",
            Box::new(|d: &Path| {
                edit_json(&d.join("flats.json"), |s| {
                    s["frames"].as_array_mut().unwrap().pop();
                })
            }),
            "bad_request",
            Some("layers[1].sheet"),
        ),
        (
            "size",
            Box::new(|d: &Path| {
                edit_json(&d.join("shade.json"), |s| {
                    s["frames"][2]["sourceSize"] = json!({"w": 13, "h": 10});
                })
            }),
            "bad_request",
            Some("layers[2].sheet"),
        ),
        (
            "duration",
            Box::new(|d: &Path| {
                edit_json(&d.join("flats.json"), |s| {
                    s["frames"][3]["duration"] = json!(90)
                })
            }),
            "bad_request",
            Some("layers[1].sheet"),
        ),
        (
            "both",
            job_edit(|j| j["sheet"] = json!("lines.json")),
            "bad_request",
            Some("layers"),
        ),
        (
            "neither",
            job_edit(|j| {
                j.as_object_mut().unwrap().remove("layers");
            }),
            "bad_request",
            Some("sheet"),
        ),
        (
            "layerfield",
            job_edit(|j| j["layer"] = json!("body")),
            "bad_request",
            Some("layer"),
        ),
        (
            "norole",
            job_edit(|j| {
                j["layers"][0].as_object_mut().unwrap().remove("role");
            }),
            "bad_request",
            Some("layers[0].role"),
        ),
        (
            "badrole",
            job_edit(|j| j["layers"][2]["role"] = json!("ink")),
            "bad_request",
            Some("layers[2].role"),
        ),
        (
            "twolines",
            job_edit(|j| j["layers"][1]["role"] = json!("lines")),
            "bad_request",
            Some("layers[1].role"),
        ),
        (
            "dupname",
            job_edit(|j| j["layers"][2]["name"] = json!("Flats")),
            "bad_request",
            Some("layers[2].name"),
        ),
        (
            "spacename",
            job_edit(|j| j["layers"][0]["name"] = json!("Line Art")),
            "bad_request",
            Some("layers[0].name"),
        ),
        (
            "unknown",
            job_edit(|j| j["layers"][0]["opacity"] = json!(255)),
            "bad_request",
            Some("layers[0].opacity"),
        ),
        (
            "escape",
            job_edit(|j| j["layers"][1]["sheet"] = json!("../flats.json")),
            "bad_request",
            Some("layers[1].sheet"),
        ),
        (
            "features",
            job_edit(|j| j["features"] = json!({"threshold": 20})),
            "bad_request",
            Some("features"),
        ),
        (
            "collide",
            Box::new(|d: &Path| fs::create_dir(d.join("shade")).unwrap()),
            "bad_request",
            Some("layers[2].name"),
        ),
        (
            "nopng",
            Box::new(|d: &Path| fs::remove_file(d.join("shade.png")).unwrap()),
            "bad_image",
            None,
        ),
    ];
    for (tag, edit, kind, field) in cases {
        let t = layered_job(tag);
        edit(&t.0);
        let e = job::prepare(&t.0, &t.0.join(".work")).unwrap_err();
        assert_eq!((e.kind().as_str(), e.field()), (kind, field), "{tag}: {e}");
    }
}

/// Regression: an Aseprite job whose range starts after sheet frame 0
/// (the artist tweens frames 2-4, posed from frame 1) used to build a
/// request the engine refused ("the first keyframe must be frame 0").
/// Now the request's keyframes keep the sheet's frame numbers and the run
/// writes exactly `frame_0001.png ..= frame_0003.png`.
#[test]
fn regression_a_job_starting_after_frame_0_runs_and_keeps_the_sheet_numbers() {
    let t = authored_job("late", "keyed.json");
    fs::write(
        t.0.join("job.json"),
        json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json", "source_frame": 0,
               "frames": {"from": 1, "to": 3}, "method": "bresenham"})
        .to_string(),
    )
    .unwrap();
    let work = t.0.join(".work");
    let prep = job::prepare(&t.0, &work).unwrap_or_else(|e| panic!("prepare: {e}"));
    let req: Value = serde_json::from_str(&fs::read_to_string(&prep.request).unwrap()).unwrap();
    let frames: Vec<u64> = req["keyframes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k["frame"].as_u64().unwrap())
        .collect();
    assert_eq!(frames, vec![1, 3], "{req}");
    let out = t.0.join("out");
    let summary = pixtween::pipeline::run_request_file(
        &prep.request,
        &out,
        None,
        &pixtween::pipeline::no_progress,
    )
    .unwrap_or_else(|e| panic!("run: {e}"));
    let mut files: Vec<String> = fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("frame_"))
        .collect();
    files.sort();
    assert_eq!(
        files,
        vec!["frame_0001.png", "frame_0002.png", "frame_0003.png"],
        "{summary:?}"
    );
}
