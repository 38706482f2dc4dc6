//! Locked frames (issue 7, the refine loop): frames fixed by hand come back
//! exactly, the optimizer's neighbours follow them, nothing else breaks,
//! unmatched lines are reported, bad locks are refused before anything is
//! written, and the daemon runs a job with a locked frame.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/harness.rs"]
mod harness;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use pixtween::pipeline::{
    IMPLEMENTED_METHODS, LockedFrame, Method, TweenInput, no_progress, run_request_file, tween,
    tween_locked,
};
use pixtween::raster::{Rgba, Sprite, is_opaque};
use serde_json::{Value, json};

use harness::{
    BIN, Proc, Root, TIMEOUT, aseprite_sheet, aseprite_sprite, drop_job, png_bytes, wait_terminal,
};

const MAGENTA: Rgba = [255, 0, 255, 255];
const HALF_GREEN: Rgba = [10, 200, 30, 128];

/// A 16×16 box sprite (harness) as a request in `dir`, frames 0..=`last`.
fn write_request(dir: &Path, method: &str, last: u32, locked: Value) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    fs::write(dir.join("sprite.png"), png_bytes(&harness::sprite())).unwrap();
    let mut req = harness::request(method, last);
    if !locked.is_null() {
        req["locked"] = locked;
    }
    let path = dir.join("request.json");
    fs::write(&path, serde_json::to_vec_pretty(&req).unwrap()).unwrap();
    path
}

fn rgba_of(path: &Path) -> (u32, u32, Vec<u8>) {
    let img = image::open(path).unwrap().to_rgba8();
    (img.width(), img.height(), img.into_raw())
}

fn to_image(s: &Sprite) -> image::RgbaImage {
    image::RgbaImage::from_raw(s.width(), s.height(), s.pixels().as_flattened().to_vec()).unwrap()
}

fn temp(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("pixtween-locked-{tag}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&p);
    fs::create_dir_all(&p).unwrap();
    p
}

/// An edited frame: `base` with off-palette pixels painted in.
fn hand_edit(base: &Sprite) -> Sprite {
    let mut s = base.clone();
    s.set(pixtween::geom::Pixel::new(7, 7), MAGENTA);
    s.set(pixtween::geom::Pixel::new(8, 7), HALF_GREEN);
    s.set(pixtween::geom::Pixel::new(0, 0), MAGENTA);
    s
}

#[test]
fn locked_frame_is_byte_identical_for_every_method() {
    let dir = temp("exact");
    for method in IMPLEMENTED_METHODS {
        let mdir = dir.join(method.as_str());
        // First run without the lock to get a frame to edit.
        let req = write_request(&mdir, method.as_str(), 6, Value::Null);
        run_request_file(&req, &mdir.join("plain"), None, &no_progress).unwrap();
        let plain = image::open(mdir.join("plain/frame_0003.png"))
            .unwrap()
            .to_rgba8();
        let base = Sprite::from_pixels(
            plain.width(),
            plain.height(),
            plain.pixels().map(|p| p.0).collect(),
        )
        .unwrap();
        let edited = hand_edit(&base);
        fs::write(mdir.join("edit3.png"), png_bytes(&to_image(&edited))).unwrap();
        let req = write_request(
            &mdir,
            method.as_str(),
            6,
            json!([{"frame": 3, "file": "edit3.png"}]),
        );
        let out = mdir.join("out");
        run_request_file(&req, &out, None, &no_progress).unwrap();
        let want = rgba_of(&mdir.join("edit3.png"));
        let got = rgba_of(&out.join("frame_0003.png"));
        assert_eq!(got, want, "{method}: locked frame changed");
        assert!(
            got.2.chunks(4).any(|c| c == MAGENTA) && got.2.chunks(4).any(|c| c == HALF_GREEN),
            "{method}: off-palette colours lost"
        );
        let result: Value =
            serde_json::from_str(&fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
        assert_eq!(result["locked"][0]["frame"], json!(3), "{method}: {result}");
        assert!(
            result["locked"][0]["unmatched_lines"].is_array(),
            "{result}"
        );
        // The plain run has no `locked` entry.
        let plain: Value =
            serde_json::from_str(&fs::read_to_string(mdir.join("plain/result.json")).unwrap())
                .unwrap();
        assert!(plain.get("locked").is_none(), "{plain}");
    }
    let _ = fs::remove_dir_all(&dir);
}

/// The demo on its own canvas, method `optimized`.
fn demo() -> TweenInput {
    pixtween::demo::input(Method::Optimized)
}

/// Outline pixels of a frame: opaque pixels at most the source's
/// threshold dark.
fn outline(img: &Sprite, threshold: u8) -> Vec<bool> {
    img.pixels()
        .iter()
        .map(|c| is_opaque(*c) && c[0].max(c[1]).max(c[2]) <= threshold)
        .collect()
}

fn changed(a: &[bool], b: &[bool]) -> usize {
    a.iter().zip(b).filter(|(x, y)| x != y).count()
}

#[test]
fn neighbours_follow_a_shifted_locked_frame() {
    let input = demo();
    let plain = tween(&input, &no_progress).unwrap();
    let threshold = plain.features.threshold.expect("demo has a threshold");
    let k = 3usize;
    let frame = plain.frames[k].frame;
    assert!(!plain.frames[k].keyframe);
    let shifted = plain.frames[k].image.shifted(1, 0);
    let locks = [LockedFrame {
        frame,
        image: shifted.clone(),
    }];
    let locked = tween_locked(&input, &locks, &no_progress).unwrap();
    assert_eq!(locked.frames[k].image, shifted);
    let target = outline(&shifted, threshold);
    let count = |t: &pixtween::pipeline::Tween| -> usize {
        [k - 1, k + 1]
            .iter()
            .map(|&n| changed(&outline(&t.frames[n].image, threshold), &target))
            .sum()
    };
    let (without, with) = (count(&plain), count(&locked));
    println!(
        "outline pixels changing next to the locked frame: without lock {without}, with lock {with}"
    );
    println!("unmatched: {:?}", locked.locked);
    assert!(
        with < without,
        "neighbours did not follow the lock: {with} >= {without}"
    );
    // Every other frame keeps a valid outline.
    locked.check_invariants(&input).unwrap();
    let topology = pixtween::optimize::Topology::new(&locked.features);
    let lines = locked.lines.as_ref().unwrap();
    for (n, f) in lines.frames.iter().enumerate() {
        if n != k {
            pixtween::optimize::check_invariants(f, &topology)
                .unwrap_or_else(|e| panic!("frame {n}: {e}"));
        }
    }
}

#[test]
fn an_unchanged_locked_frame_matches_every_line_and_an_erased_line_is_reported() {
    let input = demo();
    let plain = tween(&input, &no_progress).unwrap();
    let k = 4usize;
    let frame = plain.frames[k].frame;
    let same = plain.frames[k].image.clone();
    let t = tween_locked(
        &input,
        &[LockedFrame {
            frame,
            image: same.clone(),
        }],
        &no_progress,
    )
    .unwrap();
    assert_eq!(t.locked.len(), 1);
    println!(
        "unchanged frame: unmatched {:?}",
        t.locked[0].unmatched_lines
    );
    let unchanged_unmatched = t.locked[0].unmatched_lines.clone();
    // Erase one line the unchanged frame matched.
    let lines = plain.lines.as_ref().unwrap();
    let m = (0..plain.features.lines.len())
        .filter(|m| !unchanged_unmatched.contains(m))
        .max_by_key(|m| lines.frames[k].lines[*m].pixels.len())
        .unwrap();
    let mut erased = same.clone();
    let fill = [0x80, 0x80, 0x80, 255];
    for p in &lines.frames[k].lines[m].pixels {
        erased.set(*p, fill);
    }
    let t = tween_locked(
        &input,
        &[LockedFrame {
            frame,
            image: erased.clone(),
        }],
        &no_progress,
    )
    .unwrap();
    println!(
        "erased line {m}: unmatched {:?}",
        t.locked[0].unmatched_lines
    );
    assert_eq!(t.locked[0].unmatched_lines, vec![m], "{:?}", t.locked);
    assert_eq!(t.frames[k].image, erased);
    t.check_invariants(&input).unwrap();
    // Every line of an unedited output frame is found again in it.
    assert!(
        unchanged_unmatched.is_empty(),
        "{unchanged_unmatched:?} of {} lines unmatched in an unedited frame",
        plain.features.lines.len()
    );
}

/// Runs `pixtween tween` on a request with `locked`; returns (exit code,
/// stderr, whether the output folder exists).
fn cli(dir: &Path, locked: Value) -> (i32, String, bool) {
    let req = write_request(dir, "nearest", 4, locked);
    let out = dir.join("out");
    let o = Command::new(BIN)
        .arg("tween")
        .arg(&req)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out.exists(),
    )
}

#[test]
fn bad_locks_are_typed_errors_and_write_nothing() {
    let dir = temp("bad");
    let good = Sprite::new(16, 16);
    fs::write(dir.join("ok.png"), png_bytes(&to_image(&good))).unwrap();
    fs::write(
        dir.join("small.png"),
        png_bytes(&to_image(&Sprite::new(8, 16))),
    )
    .unwrap();
    let cases = [
        (json!([{"frame": 5, "file": "ok.png"}]), "locked[0].frame"),
        (
            json!([{"frame": 1, "file": "ok.png"}, {"frame": 1, "file": "ok.png"}]),
            "locked[1].frame",
        ),
        (json!([{"frame": 1, "file": "small.png"}]), "locked[0].file"),
        (
            json!([{"frame": 1, "file": "missing.png"}]),
            "locked[0].file",
        ),
        (
            json!([{"frame": 1, "file": "ok.png", "layer": "lines"}]),
            "locked[0].layer",
        ),
        (json!([{"frame": 1}]), "locked[0].file"),
        (json!([{"frame": -1, "file": "ok.png"}]), "locked[0].frame"),
        (json!({"frame": 1}), "locked"),
    ];
    for (locked, field) in cases {
        // In process: the typed error names the field.
        let req = write_request(&dir, "nearest", 4, locked.clone());
        let e = run_request_file(&req, &dir.join("out"), None, &no_progress).unwrap_err();
        assert_eq!(e.field(), Some(field), "{locked}: {e}");
        assert_eq!(e.kind().as_str(), "bad_request", "{locked}: {e}");
        assert!(!dir.join("out").exists());
        // Through the binary: non-zero exit, the field named, nothing written.
        let (code, stderr, exists) = cli(&dir, locked.clone());
        assert_ne!(code, 0, "{locked}");
        assert!(stderr.contains(field), "{locked}: {stderr}");
        assert!(!exists, "{locked}: output written");
    }
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn canonical_json_keeps_locks() {
    let dir = temp("canon");
    let req = write_request(&dir, "nearest", 4, json!([{"frame": 2, "file": "a.png"}]));
    let limits = pixtween::protocol::Limits::default();
    let r = pixtween::protocol::parse_request(&req, &limits).unwrap();
    assert_eq!(r.locked.len(), 1);
    assert_eq!(r.locked[0].frame, 2);
    assert_eq!(r.locked[0].file, dir.join("a.png"));
    let text = r.to_canonical_json();
    let again = pixtween::protocol::parse_request_str(&text, &dir.join("x.json"), &limits).unwrap();
    assert_eq!(again, r);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn daemon_job_with_a_locked_frame() {
    let root = Root::new("locked");
    let _d = Proc::start(&root, &[]);
    let edited = hand_edit(&Sprite::new(16, 16));
    let mut req = harness::request("optimized", 4);
    req["locked"] = json!([{"frame": 2, "file": "edits/frame2.png"}]);
    let mut files = harness::job_files(&req);
    files.push(("edits/frame2.png".into(), png_bytes(&to_image(&edited))));
    drop_job(&root, "lock1", &files);
    let (state, dir) = wait_terminal(&root, "lock1", TIMEOUT).unwrap();
    harness::assert_done(state, &dir, "job");
    assert_eq!(
        rgba_of(&dir.join("frame_0002.png")),
        rgba_of(&dir.join("edits/frame2.png"))
    );
    let result: Value =
        serde_json::from_str(&fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["locked"][0]["frame"], json!(2));
    assert_eq!(
        result["locked"][0]["unmatched_lines"],
        json!([0]),
        "{result}"
    );
    // A lock outside the job folder is refused.
    let mut req = harness::request("nearest", 4);
    req["locked"] = json!([{"frame": 2, "file": "../elsewhere.png"}]);
    drop_job(&root, "lock2", &harness::job_files(&req));
    let (state, dir) = wait_terminal(&root, "lock2", TIMEOUT).unwrap();
    assert_eq!(state, "failed");
    let err = harness::error_of(&dir);
    assert_eq!(err["field"], json!("locked[0].file"), "{err}");
}

fn aseprite_job(locked: Value, edit: &image::RgbaImage) -> Vec<(String, Vec<u8>)> {
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite");
    let mut job: Value =
        serde_json::from_str(&fs::read_to_string(fx.join("job.json")).unwrap()).unwrap();
    job["method"] = json!("optimized");
    job["locked"] = locked;
    vec![
        ("job.json".into(), job.to_string().into_bytes()),
        (
            "sheet.json".into(),
            fs::read(fx.join("keyed.json")).unwrap(),
        ),
        (
            "sheet.png".into(),
            png_bytes(&aseprite_sheet(&aseprite_sprite("kgy"))),
        ),
        ("locked_0002.png".into(), png_bytes(edit)),
    ]
}

#[test]
fn daemon_aseprite_job_with_a_locked_frame() {
    let root = Root::new("locked-ase");
    let _d = Proc::start(&root, &[]);
    let sheet = aseprite_sheet(&aseprite_sprite("kgy"));
    let mut edit = image::imageops::crop_imm(&sheet, 0, 0, 12, 10).to_image();
    edit.put_pixel(5, 3, image::Rgba(MAGENTA));
    edit.put_pixel(6, 3, image::Rgba(HALF_GREEN));
    drop_job(
        &root,
        "ase-lock",
        &aseprite_job(json!([{"frame": 2, "file": "locked_0002.png"}]), &edit),
    );
    let (state, dir) = wait_terminal(&root, "ase-lock", TIMEOUT).unwrap();
    harness::assert_done(state, &dir, "job");
    assert_eq!(
        rgba_of(&dir.join("frame_0002.png")),
        (12, 10, edit.clone().into_raw())
    );
    let result: Value =
        serde_json::from_str(&fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["locked"][0]["frame"], json!(2), "{result}");
    // Refusals name the field: a frame the job does not produce, a file of
    // the wrong size, a `layer` without layers.
    let small = image::RgbaImage::new(4, 4);
    for (id, locked, img, field) in [
        (
            "bad-frame",
            json!([{"frame": 7, "file": "locked_0002.png"}]),
            &edit,
            "locked[0].frame",
        ),
        (
            "bad-size",
            json!([{"frame": 2, "file": "locked_0002.png"}]),
            &small,
            "locked[0].file",
        ),
        (
            "bad-layer",
            json!([{"frame": 2, "file": "locked_0002.png", "layer": "body"}]),
            &edit,
            "locked[0].layer",
        ),
        (
            "bad-path",
            json!([{"frame": 2, "file": "../x.png"}]),
            &edit,
            "locked[0].file",
        ),
    ] {
        drop_job(&root, id, &aseprite_job(locked, img));
        let (state, dir) = wait_terminal(&root, id, TIMEOUT).unwrap();
        assert_eq!(state, "failed", "{id}");
        let err = harness::error_of(&dir);
        assert_eq!(err["field"], json!(field), "{id}: {err}");
        assert!(!dir.join("frame_0000.png").exists(), "{id}");
    }
}

/// 8-connected pieces of the opaque pixels of `img`, the magenta test
/// mark at (0, 0) left out.
fn pieces8(img: &image::RgbaImage) -> usize {
    let (w, h) = (img.width() as i32, img.height() as i32);
    let on = |x: i32, y: i32| {
        x >= 0
            && y >= 0
            && x < w
            && y < h
            && (x, y) != (0, 0)
            && img.get_pixel(x as u32, y as u32).0[3] != 0
    };
    let mut seen = vec![false; (w * h) as usize];
    let mut pieces = 0;
    for y0 in 0..h {
        for x0 in 0..w {
            if !on(x0, y0) || seen[(y0 * w + x0) as usize] {
                continue;
            }
            pieces += 1;
            seen[(y0 * w + x0) as usize] = true;
            let mut stack = vec![(x0, y0)];
            while let Some((x, y)) = stack.pop() {
                for (dx, dy) in [
                    (-1, -1),
                    (0, -1),
                    (1, -1),
                    (-1, 0),
                    (1, 0),
                    (-1, 1),
                    (0, 1),
                    (1, 1),
                ] {
                    let (a, b) = (x + dx, y + dy);
                    if on(a, b) && !seen[(b * w + a) as usize] {
                        seen[(b * w + a) as usize] = true;
                        stack.push((a, b));
                    }
                }
            }
        }
    }
    pieces
}

/// The harness sprite split into a `lines` layer (its outline) and a
/// `flats` layer (the rest), as a layered request in `dir`.
fn write_layered_request(dir: &Path, method: &str, locked: Value) -> PathBuf {
    fs::create_dir_all(dir).unwrap();
    let sprite = harness::sprite();
    let mut lines = image::RgbaImage::new(16, 16);
    let mut flats = image::RgbaImage::new(16, 16);
    for (x, y, p) in sprite.enumerate_pixels() {
        if p.0[3] == 0 {
            continue;
        }
        if p.0[0] < 0x30 {
            lines.put_pixel(x, y, *p);
        } else {
            flats.put_pixel(x, y, *p);
        }
    }
    fs::write(dir.join("lines.png"), png_bytes(&lines)).unwrap();
    fs::write(dir.join("flats.png"), png_bytes(&flats)).unwrap();
    let mut req = harness::request(method, 4);
    let obj = req.as_object_mut().unwrap();
    obj.remove("source");
    obj.insert(
        "layers".into(),
        json!([{"name": "lines", "source": "lines.png", "role": "lines"},
               {"name": "flats", "source": "flats.png", "role": "fill"}]),
    );
    obj.insert("locked".into(), locked);
    let path = dir.join("request.json");
    fs::write(&path, serde_json::to_vec_pretty(&req).unwrap()).unwrap();
    path
}

#[test]
fn layered_locks_write_each_layer_frame_exactly() {
    let dir = temp("layered");
    for method in IMPLEMENTED_METHODS {
        let mdir = dir.join(method.as_str());
        let plain_req = write_layered_request(&mdir, method.as_str(), json!([]));
        run_request_file(&plain_req, &mdir.join("plain"), None, &no_progress).unwrap();
        let read = |p: PathBuf| image::open(p).unwrap().to_rgba8();
        let mut lines2 = read(mdir.join("plain/lines/frame_0002.png"));
        lines2.put_pixel(0, 0, image::Rgba(MAGENTA));
        let mut flats3 = read(mdir.join("plain/flats/frame_0003.png"));
        flats3.put_pixel(8, 8, image::Rgba(HALF_GREEN));
        fs::write(mdir.join("l2.png"), png_bytes(&lines2)).unwrap();
        fs::write(mdir.join("f3.png"), png_bytes(&flats3)).unwrap();
        let req = write_layered_request(
            &mdir,
            method.as_str(),
            json!([{"frame": 2, "file": "l2.png", "layer": "lines"},
                   {"frame": 3, "file": "f3.png", "layer": "flats"}]),
        );
        let out = mdir.join("out");
        run_request_file(&req, &out, None, &no_progress).unwrap();
        assert_eq!(read(out.join("lines/frame_0002.png")), lines2, "{method}");
        assert_eq!(read(out.join("flats/frame_0003.png")), flats3, "{method}");
        // The composite is the layer frames stacked (lines on top).
        for f in ["frame_0002.png", "frame_0003.png"] {
            let top = read(out.join("lines").join(f));
            let bottom = read(out.join("flats").join(f));
            let mut stacked = bottom.clone();
            for (x, y, p) in top.enumerate_pixels() {
                if p.0[3] != 0 {
                    stacked.put_pixel(x, y, *p);
                }
            }
            assert_eq!(read(out.join(f)), stacked, "{method} {f}");
        }
        let result: Value =
            serde_json::from_str(&fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
        assert_eq!(result["locked"][0]["layer"], json!("lines"), "{result}");
        // With `cleanedge` the lines layer alone (a one-pixel closed
        // outline on transparency) comes out of its edge rules with two
        // diagonal joints dropped: the loop is two open pieces, neither of
        // which lies within MATCH_DISTANCE of the whole deformed loop, so the
        // lock is written exactly (above) with its line listed as unmatched.
        // The cause is the method's own frame, not the matching: checked
        // here by the pieces of the plain lines frame.
        let pieces = pieces8(&lines2);
        if method == Method::Cleanedge {
            assert!(pieces > 1, "{method}: {pieces} pieces");
            assert_eq!(
                result["locked"][0]["unmatched_lines"],
                json!([0]),
                "{result}"
            );
        } else {
            assert_eq!(pieces, 1, "{method}");
            assert_eq!(
                result["locked"][0]["unmatched_lines"],
                json!([]),
                "{result}"
            );
        }
        // A fill lock does not drive coherence: all its lines are listed.
        let all: Vec<usize> = (0..result["features"]["lines"].as_u64().unwrap() as usize).collect();
        assert_eq!(
            result["locked"][1]["unmatched_lines"],
            json!(all),
            "{result}"
        );
    }
    // `layer` is required with layers, and must name one.
    for (locked, field) in [
        (json!([{"frame": 1, "file": "l2.png"}]), "locked[0].layer"),
        (
            json!([{"frame": 1, "file": "l2.png", "layer": "ink"}]),
            "locked[0].layer",
        ),
    ] {
        let req = write_layered_request(&dir.join("bad"), "nearest", locked);
        let e = run_request_file(&req, &dir.join("bad/out"), None, &no_progress).unwrap_err();
        assert_eq!(e.field(), Some(field), "{e}");
        assert!(!dir.join("bad/out").exists());
    }
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn compare_outlines_locked_frames() {
    use pixtween::cli::compare::{LOCKED_COLOUR, write_comparison};
    let dir = temp("compare");
    fs::write(
        dir.join("edit.png"),
        png_bytes(&to_image(&hand_edit(&Sprite::new(16, 16)))),
    )
    .unwrap();
    let orange = |sheet: &Path| {
        image::open(sheet)
            .unwrap()
            .to_rgba8()
            .pixels()
            .filter(|p| p.0 == LOCKED_COLOUR)
            .count()
    };
    let plain = write_request(&dir, "nearest", 4, Value::Null);
    write_comparison(&plain, &dir.join("plain.png"), false, Some(2)).unwrap();
    assert_eq!(orange(&dir.join("plain.png")), 0);
    let req = write_request(
        &dir,
        "nearest",
        4,
        json!([{"frame": 2, "file": "edit.png"}]),
    );
    write_comparison(&req, &dir.join("locked.png"), false, Some(2)).unwrap();
    // One 2-px frame around a 32×32 cell per method row.
    let rows = pixtween::quality::available_methods().0.len();
    assert_eq!(orange(&dir.join("locked.png")), rows * (36 * 36 - 32 * 32));
    let _ = fs::remove_dir_all(&dir);
}
