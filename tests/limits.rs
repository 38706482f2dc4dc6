//! The limits of `docs/limits.md` (issue 6, part 1): each is overridable on
//! the command line of `pixtween tween` and `pixtween watch`, refusals are
//! `too_large` with a clear message and a non-zero exit, and the run's time
//! budget stops a long run as `too_large` (a user's cancel stays
//! `cancelled`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/harness.rs"]
mod harness;

use std::fs;
use std::process::Command;
use std::time::Duration;

use harness::{
    BIN, Proc, Root, TIMEOUT, aseprite_sheet, aseprite_sprite, error_of, png_bytes, request,
    sprite, wait_terminal,
};
use pixtween::error::{Error, ErrorKind};
use pixtween::pipeline::run_request_file_limited;
use pixtween::protocol::Limits;

fn setup(tag: &str, last: u32) -> Root {
    let d = Root::new(tag);
    fs::write(d.p("sprite.png"), png_bytes(&sprite())).unwrap();
    fs::write(d.p("req.json"), request("bresenham", last).to_string()).unwrap();
    d
}

fn tween(d: &Root, args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(BIN)
        .arg("tween")
        .arg(d.p("req.json"))
        .arg("--out")
        .arg(d.p("out"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn every_limit_can_be_tightened_on_the_tween_command_line() {
    let d = setup("cli", 4);
    for (args, needle) in [
        (&["--max-frames", "3"][..], "keyframes[1].frame"),
        (&["--max-side", "8"][..], "16×16"),
        (&["--max-pixels", "255"][..], "16×16"),
        (&["--max-anchors", "1"][..], "anchors"),
        (&["--max-output-pixels", "1279"][..], "output pixels"),
        (&["--max-json-bytes", "50"][..], "bytes"),
        (&["--time-budget-secs", "0.000001"][..], "time budget"),
    ] {
        let (code, err) = tween(&d, args);
        assert_eq!(code, Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!d.p("out").exists(), "{args:?} left output");
    }
    // Within the limits (and with them loosened) the run succeeds.
    let (code, err) = tween(
        &d,
        &[
            "--max-frames",
            "5",
            "--max-output-pixels",
            "1280",
            "--time-budget-secs",
            "600",
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    // Nonsense values are refused by the argument parser.
    for bad in [
        &["--time-budget-secs", "0"][..],
        &["--time-budget-secs", "-1"][..],
        &["--max-side", "0"][..],
    ] {
        let (code, err) = tween(&d, bad);
        assert_eq!(code, Some(2), "{bad:?}: {err}");
    }
}

#[test]
fn the_time_budget_stops_a_long_run_as_too_large_and_a_cancel_stays_cancelled() {
    let d = setup("budget", 3000);
    let limits = Limits {
        time_budget: Duration::from_millis(1),
        ..Limits::default()
    };
    let e = run_request_file_limited(&d.p("req.json"), &d.p("out"), None, &limits, &|_| true)
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::TooLarge, "{e}");
    assert!(e.to_string().contains("time budget of 0.001 s"), "{e}");
    assert!(!d.p("out").exists());
    let e = run_request_file_limited(
        &d.p("req.json"),
        &d.p("out"),
        None,
        &Limits::default(),
        &|_| false,
    )
    .unwrap_err();
    assert!(matches!(e, Error::Cancelled), "{e}");
}

#[test]
fn the_daemon_applies_its_command_line_limits_to_every_job() {
    let root = Root::new("watchlimits");
    let _d = Proc::start(
        &root,
        &[
            "--jobs",
            "1",
            "--time-budget-secs",
            "0.001",
            "--max-frames",
            "100",
        ],
    );
    harness::drop_job(
        &root,
        "long",
        &harness::job_files(&request("bresenham", 99)),
    );
    harness::drop_job(
        &root,
        "many",
        &harness::job_files(&request("bresenham", 100)),
    );
    let (state, dir) = wait_terminal(&root, "long", TIMEOUT).expect("never ended");
    assert_eq!(state, "failed");
    let e = error_of(&dir);
    assert_eq!(e["kind"], "too_large", "{e}");
    assert!(
        e["message"].as_str().unwrap().contains("time budget"),
        "{e}"
    );
    let (state, dir) = wait_terminal(&root, "many", TIMEOUT).expect("never ended");
    assert_eq!(state, "failed");
    let e = error_of(&dir);
    assert_eq!(
        (e["kind"].as_str(), e["field"].as_str()),
        (Some("too_large"), Some("keyframes[1].frame")),
        "{e}"
    );
}

#[test]
fn the_output_pixel_limit_counts_every_layers_frames_and_the_composite() {
    // Two 16×16 layers, 5 frames: 5 × 256 × (2 layers + 1 composite) = 3840
    // output pixels (a single sprite of that size would be 1280).
    let d = Root::new("layers-output");
    fs::write(d.p("sprite.png"), png_bytes(&sprite())).unwrap();
    let under = image::RgbaImage::new(16, 16);
    fs::write(d.p("under.png"), png_bytes(&under)).unwrap();
    let mut r = request("nearest", 4);
    r.as_object_mut().unwrap().remove("source");
    r["layers"] = serde_json::json!([{"name": "top", "source": "sprite.png", "role": "fill"},
                                     {"name": "under", "source": "under.png", "role": "fill"}]);
    fs::write(d.p("req.json"), r.to_string()).unwrap();
    let (code, err) = tween(&d, &["--max-output-pixels", "3839"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("3840 output pixels"), "{err}");
    assert!(err.contains("2 layers + the composite"), "{err}");
    assert!(!d.p("out").exists());
    let limits = Limits {
        max_output_pixels: 3839,
        ..Limits::default()
    };
    let e = run_request_file_limited(&d.p("req.json"), &d.p("out"), None, &limits, &|_| true)
        .unwrap_err();
    assert_eq!(
        (e.kind(), e.field()),
        (ErrorKind::TooLarge, Some("keyframes"))
    );
    let (code, err) = tween(&d, &["--max-output-pixels", "3840"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(d.p("out/under/frame_0004.png").is_file());
}

#[test]
fn the_daemon_counts_the_layers_of_a_layered_aseprite_job_in_the_output_limit() {
    // The fixture job of fixtures/aseprite/layers: 3 layers of 12×10,
    // frames 0..=3: 4 × 120 × (3 + 1) = 1920 output pixels.
    let fx = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite");
    let mut files: Vec<(String, Vec<u8>)> = ["job.json", "lines.json", "flats.json", "shade.json"]
        .iter()
        .map(|f| (f.to_string(), fs::read(fx.join("layers").join(f)).unwrap()))
        .collect();
    for (name, letter) in [("lines", "k"), ("flats", "g"), ("shade", "y")] {
        let sheet = aseprite_sheet(&aseprite_sprite(letter));
        files.push((format!("{name}.png"), png_bytes(&sheet)));
    }
    for (limit, want) in [("1919", "failed"), ("1920", "done")] {
        let root = Root::new(&format!("ase-layers-limit-{limit}"));
        let _d = Proc::start(&root, &["--jobs", "1", "--max-output-pixels", limit]);
        harness::drop_job(&root, "j", &files);
        let (state, dir) = wait_terminal(&root, "j", TIMEOUT).expect("never ended");
        assert_eq!(state, want, "limit {limit}");
        if want == "failed" {
            let e = error_of(&dir);
            assert_eq!(e["kind"], "too_large", "{e}");
            assert!(
                e["message"]
                    .as_str()
                    .unwrap()
                    .contains("1920 output pixels"),
                "{e}"
            );
        } else {
            assert!(dir.join("shade/frame_0003.png").is_file());
        }
    }
}
