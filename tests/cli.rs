//! The `pixtween` binary as a user meets it: successful runs write complete
//! outputs; every bad input is a clear message naming the file and field, a
//! non-zero exit, and nothing left behind.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;
use std::process::{Command, Output};

use pixtween::raster::Sprite;
use pixtween::raster::io::write_png_atomic;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pixtween"))
}

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Dir {
        let d = std::env::temp_dir().join(format!("pixtween-cli-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("mkdir");
        Dir(d)
    }
    fn p(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A 12×10 sprite: a dark ring around a green fill.
fn sprite() -> Sprite {
    Sprite::from_ascii(
        &[
            "............",
            "...######...",
            "..#gggggg#..",
            ".#gggggggg#.",
            ".#gggggggg#.",
            ".#gggggggg#.",
            ".#gggggggg#.",
            "..#gggggg#..",
            "...######...",
            "............",
        ],
        &[('#', [20, 12, 28, 255]), ('g', [60, 160, 64, 255])],
    )
}

fn request(extra: &str) -> String {
    format!(
        r#"{{"format": "pixtween/1", "source": "sprite.png",
  "anchors": {{"left": {{"x": 2, "y": 4}}, "right": {{"x": 9, "y": 4}}, "bottom": {{"x": 5, "y": 7}}}},
  "keyframes": [{{"frame": 0}}, {{"frame": 4, "anchors": {{"right": {{"x": 10, "y": 5}}}}}}],
  "method": "bresenham"{extra}}}"#
    )
}

fn setup(name: &str, req: &str) -> Dir {
    let d = Dir::new(name);
    write_png_atomic(&d.p("sprite.png"), &sprite()).expect("png");
    std::fs::write(d.p("req.json"), req).expect("req");
    d
}

fn tween(d: &Dir, extra_args: &[&str]) -> Output {
    let mut c = bin();
    c.arg("tween")
        .arg(d.p("req.json"))
        .arg("--out")
        .arg(d.p("out"))
        .args(extra_args);
    c.output().expect("run pixtween")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The run failed, said all of `needles` on stderr, and left no output.
fn assert_refused(d: &Dir, o: &Output, needles: &[&str]) {
    assert!(!o.status.success(), "expected failure, got success");
    let err = stderr(o);
    for n in needles {
        assert!(err.contains(n), "stderr {err:?} lacks {n:?}");
    }
    assert!(!d.p("out").exists(), "an output folder was left behind");
    let leftovers: Vec<_> = std::fs::read_dir(&d.0)
        .expect("ls")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

#[test]
fn tween_writes_frames_result_and_preview() {
    let d = setup("ok", &request(""));
    let o = tween(&d, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in 0..=4 {
        assert!(d.p(&format!("out/frame_{f:04}.png")).is_file(), "frame {f}");
    }
    assert!(!d.p("out/frame_0005.png").exists());
    assert!(d.p("out/preview.gif").is_file());
    let result: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.p("out/result.json")).expect("result"))
            .expect("json");
    assert_eq!(result["format"], "pixtween/1-result");
    assert_eq!(result["method"], "bresenham");
    assert_eq!(result["frames"].as_array().map(Vec::len), Some(5));
    assert_eq!(result["frames"][4]["keyframe"], true);
    assert_eq!(result["frames"][2]["keyframe"], false);
    assert_eq!(result["features"]["lines"], 1);
    assert!(result["timings_ms"]["total"].as_f64().is_some());
    // Running again must not overwrite the finished output.
    let o = tween(&d, &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("already exists"), "{}", stderr(&o));
    assert!(d.p("out/frame_0004.png").is_file());
}

/// Issue 18: the progress bar is drawn only when stderr is a terminal;
/// with stderr a pipe (CI) a successful run writes nothing there, and
/// stdout holds only the result line.
#[test]
fn progress_is_not_drawn_when_stderr_is_not_a_terminal() {
    let d = setup("quiet", &request(""));
    let o = tween(&d, &["--method", "optimized"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stderr(&o), "");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(stdout.lines().count(), 1, "{stdout}");
    assert!(
        stdout.starts_with("pixtween: 5 frames (optimized)"),
        "{stdout}"
    );
}

#[test]
fn method_flag_overrides_the_request() {
    let d = setup("method", &request(""));
    let o = tween(&d, &["--method", "nearest"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.p("out/result.json")).expect("result");
    assert!(text.contains("\"nearest\""));
}

#[test]
fn missing_source_names_the_file() {
    let d = setup("missing", &request("").replace("sprite.png", "nope.png"));
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["nope.png"]);
}

#[test]
fn non_png_source_is_refused() {
    let d = setup("nonpng", &request(""));
    std::fs::write(d.p("sprite.png"), b"GIF89a not a png").expect("write");
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["sprite.png"]);
}

#[test]
fn fully_transparent_source_is_refused() {
    let d = setup("transparent", &request(""));
    write_png_atomic(&d.p("sprite.png"), &Sprite::new(12, 10)).expect("png");
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["sprite.png", "transparent"]);
}

#[test]
fn anchor_outside_the_sprite_names_the_anchor() {
    let d = setup(
        "anchor",
        &request("").replace(
            r#""left": {"x": 2, "y": 4}"#,
            r#""left": {"x": 40, "y": 4}"#,
        ),
    );
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["req.json", "anchors.left", "outside"]);
    // On the canvas but on transparent pixels far from the shape.
    let d = setup(
        "anchor2",
        &request("").replace(
            r#""left": {"x": 2, "y": 4}"#,
            r#""left": {"x": 11, "y": 0}"#,
        ),
    );
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["anchors.left", "outside"]);
}

#[test]
fn keyframes_out_of_order_or_duplicated_name_the_field() {
    let swapped = request("").replace(
        r#"[{"frame": 0}, {"frame": 4,"#,
        r#"[{"frame": 0}, {"frame": 0,"#,
    );
    let d = setup("dup", &swapped);
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["req.json", "keyframes[1].frame"]);
    let three = request("").replace(r#"[{"frame": 0}, "#, r#"[{"frame": 0}, {"frame": 6}, "#);
    let d = setup("order", &three);
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["keyframes[2].frame"]);
}

#[test]
fn unknown_method_and_unknown_field_are_refused() {
    let d = setup(
        "badmethod",
        &request("").replace("\"bresenham\"", "\"smooth\""),
    );
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["method", "smooth"]);
    let d = setup("badflag", &request(""));
    let o = tween(&d, &["--method", "smooth"]);
    assert_refused(&d, &o, &["--method", "smooth"]);
    let d = setup("field", &request(r#", "easing": "linear""#));
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["req.json", "easing"]);
}

#[test]
fn too_large_images_and_too_many_frames_are_refused() {
    let d = setup("wide", &request(""));
    let mut wide = Sprite::new(4097, 1);
    wide.set(pixtween::geom::Pixel::new(3, 0), [0, 0, 0, 255]);
    write_png_atomic(&d.p("sprite.png"), &wide).expect("png");
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["sprite.png", "4096"]);
    let d = setup(
        "frames",
        &request("").replace(r#"{"frame": 4,"#, r#"{"frame": 10000,"#),
    );
    let o = tween(&d, &[]);
    assert_refused(&d, &o, &["keyframes[1].frame", "10000"]);
}

#[test]
fn inspect_writes_an_overlay_and_a_summary() {
    let d = setup("inspect", &request(""));
    let o = bin()
        .arg("inspect")
        .arg(d.p("sprite.png"))
        .arg("--out")
        .arg(d.p("overlay.png"))
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("threshold: 28"), "{out}");
    assert!(out.contains("lines: 1 (0 open, 1 closed loops)"), "{out}");
    assert!(out.contains("junctions: 0"), "{out}");
    let overlay =
        pixtween::raster::io::read_png(&d.p("overlay.png"), &Default::default()).expect("overlay");
    assert_eq!((overlay.width(), overlay.height()), (12 * 12, 10 * 12));
    let o = bin()
        .arg("inspect")
        .arg(d.p("nothing.png"))
        .arg("--out")
        .arg(d.p("o2.png"))
        .output()
        .expect("run");
    assert!(!o.status.success());
    assert!(stderr(&o).contains("nothing.png"));
    assert!(!d.p("o2.png").exists());
}

#[test]
fn demo_runs_and_refuses_to_replace_a_folder_it_did_not_write() {
    let d = Dir::new("demo");
    let out = d.p("pixtween-demo");
    let run = || {
        bin()
            .arg("demo")
            .arg("--out")
            .arg(&out)
            .output()
            .expect("run")
    };
    let o = run();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("frame_0012.png").is_file() && out.join("preview.gif").is_file());
    // A second run replaces its own output.
    let o = run();
    assert!(o.status.success(), "{}", stderr(&o));
    // A folder the user made is never replaced.
    std::fs::remove_dir_all(&out).expect("rm");
    std::fs::create_dir_all(&out).expect("mkdir");
    std::fs::write(out.join("mine.txt"), "keep me").expect("write");
    let o = run();
    assert!(!o.status.success());
    assert_eq!(
        std::fs::read_to_string(out.join("mine.txt")).expect("kept"),
        "keep me"
    );
}

#[test]
fn paths_in_requests_are_relative_to_the_request_file() {
    let d = setup("relative", &request(""));
    let o = bin()
        .current_dir(std::env::temp_dir())
        .arg("tween")
        .arg(d.p("req.json"))
        .arg("--out")
        .arg(d.p("out"))
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
}

/// Regression: `pixtween bench | head -1` panicked ("failed printing to
/// stdout: Broken pipe") once `head` had gone. A closed stdout now ends
/// the command quietly with exit code 0.
#[test]
fn regression_a_closed_stdout_pipe_is_a_quiet_exit_not_a_panic() {
    use std::io::{BufRead, BufReader};
    let mut child = bin()
        .args(["bench", "--runs", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("stdout"))
        .read_line(&mut first)
        .expect("first line");
    // The reader is dropped here: the pipe is closed while bench still runs.
    assert!(first.starts_with("sprite:"), "{first}");
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.code(), Some(0), "{stderr}");
}

/// `package-extension` twice: the same bytes (fixed dates and order), a
/// zip the `zip` crate reads back with every file of the extension
/// stored, `package.json` first and at the root.
#[test]
fn package_extension_is_reproducible_and_reads_back_with_the_zip_crate() {
    use std::io::Read;
    let d = Dir::new("package");
    let mut written = Vec::new();
    for run in ["a", "b"] {
        let o = bin()
            .args(["package-extension", "--out"])
            .arg(d.p(run))
            .output()
            .expect("run");
        assert!(o.status.success(), "{}", stderr(&o));
        let path = d.p(run).join("pixtween.aseprite-extension");
        assert_eq!(
            String::from_utf8_lossy(&o.stdout).trim(),
            path.display().to_string()
        );
        written.push(std::fs::read(&path).expect("read"));
    }
    assert!(written[0] == written[1], "two runs gave different bytes");
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(&written[0])).expect("a zip");
    let files = pixtween::cli::package::FILES;
    assert_eq!(zip.len(), files.len());
    for (i, (name, bytes)) in files.iter().enumerate() {
        let mut entry = zip.by_index(i).expect("entry");
        assert_eq!(entry.name_raw(), name.as_bytes());
        assert_eq!(entry.compression(), zip::CompressionMethod::Stored);
        assert_eq!(entry.last_modified(), Some(zip::DateTime::default()));
        let mut got = Vec::new();
        entry.read_to_end(&mut got).expect("contents");
        assert!(got == *bytes, "{name} differs");
    }
    assert_eq!(files[0].0, "package.json");
}
