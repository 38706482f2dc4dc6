//! The folder protocol of `pixtween watch`, driven through the real binary
//! (child processes) and, for engine behaviour that must be controlled
//! (slow jobs, panics, cancel while running), through an in-process daemon
//! with a fake engine. Tests named `engine_*` run the real pipeline.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use pixtween::daemon::{Config, Daemon, Runner};
use pixtween::error::{Error, Result};
use pixtween::pipeline::{Progress, ProgressReport, RunSummary};
use serde_json::{Value, json};

#[path = "support/harness.rs"]
mod harness;
use harness::{
    BIN, Proc, Root, TIMEOUT, all_names, aseprite_sheet, aseprite_sprite, drop_job, job_files,
    png_bytes, sprite, wait_until,
};

// ---------------------------------------------------------------- helpers

/// A valid `pixtween/1` request naming `sprite.png`, 5 frames; `None`
/// leaves the method to the default.
fn request(method: Option<&str>) -> Value {
    let mut r = harness::request(method.unwrap_or("nearest"), 4);
    if let (None, Some(o)) = (method, r.as_object_mut()) {
        o.remove("method");
    }
    r
}

fn valid_files(method: Option<&str>) -> Vec<(String, Vec<u8>)> {
    job_files(&request(method))
}

/// Names in a folder without hidden ones, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v = all_names(dir);
    v.retain(|n| !n.starts_with('.'));
    v
}

fn wait_terminal(root: &Root, id: &str) -> (&'static str, PathBuf) {
    harness::wait_terminal(root, id, TIMEOUT).unwrap_or_else(|| panic!("job {id} never ended"))
}

/// `error.json` of a failed job, checked for what every error file has.
fn error_of(dir: &Path) -> Value {
    let v = harness::error_of(dir);
    assert_eq!(v["format"], "pixtween/1-error");
    let msg = v["message"].as_str().unwrap_or_default();
    assert!(!msg.is_empty(), "error.json without a message: {v}");
    assert!(
        !msg.contains("/cur/"),
        "message names the job's old place: {msg}"
    );
    v
}

// ------------------------------------------------- through the real binary

#[test]
fn daemon_json_heartbeat_and_clean_stop_on_sigterm() {
    let root = Root::new("beat");
    let mut d = Proc::start(&root, &["--jobs", "1"]);
    let read = || -> Value {
        serde_json::from_str(&fs::read_to_string(root.p("daemon.json")).unwrap()).unwrap()
    };
    let first = read();
    assert_eq!(first["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(first["format"], "pixtween/1-daemon");
    for k in ["started", "beat"] {
        let s = first[k].as_str().unwrap();
        assert!(
            s.len() == 24 && s.ends_with('Z') && &s[10..11] == "T",
            "{k}: {s}"
        );
    }
    // Rewritten every second: the beat moves on.
    assert!(
        wait_until(Duration::from_secs(5), || {
            let v = read();
            v["beat_unix_ms"].as_u64() > first["beat_unix_ms"].as_u64()
                && v["beat"] != first["beat"]
        }),
        "beat never changed"
    );
    for dir in ["tmp", "new", "cur", "done", "failed", "cancel"] {
        assert!(root.p(dir).is_dir(), "{dir}/ missing");
    }
    d.signal("-TERM");
    let status = d
        .wait_exit(TIMEOUT)
        .expect("daemon did not stop on SIGTERM");
    assert!(status.success(), "exit status {status:?}: {}", d.log_text());
    assert!(
        !root.p("daemon.json").exists(),
        "daemon.json left behind after a clean stop"
    );
}

#[test]
fn bad_jobs_end_in_failed_with_the_right_kind_and_the_daemon_keeps_serving() {
    let root = Root::new("bad");
    let outside = root.p("outside.png");
    fs::write(&outside, png_bytes(&sprite())).unwrap();
    let outside_before = fs::read(&outside).unwrap();
    let _d = Proc::start(&root, &["--jobs", "2"]);
    let png = png_bytes(&sprite());
    let job = |v: Value| ("job.json".to_string(), v.to_string().into_bytes());
    let with_source = |src: &str| {
        let mut r = request(None);
        r["source"] = json!(src);
        r
    };
    let sheet =
        fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite/keyed.json"))
            .unwrap();
    type Case = (
        &'static str,
        Vec<(String, Vec<u8>)>,
        &'static str,
        Option<&'static str>,
    );
    let cases: Vec<Case> = vec![
        (
            "malformed",
            vec![("job.json".into(), b"{\"format\": \"pixtween/1\",".to_vec())],
            "bad_request",
            None,
        ),
        ("missingpng", vec![job(request(None))], "bad_image", None),
        (
            "wrongformat",
            vec![
                job(json!({"format": "pixtween/9", "source": "sprite.png"})),
                ("sprite.png".into(), png.clone()),
            ],
            "bad_request",
            Some("format"),
        ),
        (
            "dotdot",
            vec![job(with_source("../../outside.png"))],
            "bad_request",
            Some("source"),
        ),
        (
            "absolute",
            vec![job(with_source(outside.to_str().unwrap()))],
            "bad_request",
            Some("source"),
        ),
        (
            "nojobjson",
            vec![("sprite.png".into(), png.clone())],
            "bad_request",
            None,
        ),
        (
            "asepritenopng",
            vec![
                job(json!({"format": "pixtween/1-aseprite", "sheet": "sheet.json"})),
                ("sheet.json".into(), sheet),
            ],
            "bad_image",
            None,
        ),
        (
            "reserved",
            {
                let mut f = valid_files(None);
                f.push(("result.json".into(), b"{}".to_vec()));
                f
            },
            "bad_request",
            None,
        ),
    ];
    for (id, files, _, _) in &cases {
        drop_job(&root, id, files);
    }
    // A symlink pointing outside the job folder.
    #[cfg(unix)]
    {
        let tmp = root.p("tmp/symlink");
        fs::create_dir_all(&tmp).unwrap();
        fs::write(tmp.join("job.json"), request(None).to_string()).unwrap();
        std::os::unix::fs::symlink(&outside, tmp.join("sprite.png")).unwrap();
        fs::rename(&tmp, root.p("new/symlink")).unwrap();
    }
    // An invalid id and an entry that is not a folder.
    drop_job(&root, "bad.id", &valid_files(None));
    fs::write(root.p("tmp/plainfile"), b"{}").unwrap();
    fs::rename(root.p("tmp/plainfile"), root.p("new/plainfile")).unwrap();

    for (id, files, kind, field) in &cases {
        let (state, dir) = wait_terminal(&root, id);
        assert_eq!(state, "failed", "{id}");
        let e = error_of(&dir);
        assert_eq!(e["kind"], *kind, "{id}: {e}");
        assert_eq!(e.get("field").and_then(Value::as_str), *field, "{id}: {e}");
        // The job's own files are kept, nothing of the daemon's is left.
        let mut want: Vec<String> = files.iter().map(|(n, _)| n.clone()).collect();
        want.push("error.json".into());
        want.sort();
        assert_eq!(all_names(&dir), want, "{id}");
    }
    #[cfg(unix)]
    {
        let (state, dir) = wait_terminal(&root, "symlink");
        assert_eq!(state, "failed");
        let e = error_of(&dir);
        assert_eq!(
            (e["kind"].as_str(), e["field"].as_str()),
            (Some("bad_request"), Some("source")),
            "{e}"
        );
    }
    for refused in ["bad.id", "plainfile"] {
        let (state, dir) = wait_terminal(&root, refused);
        assert_eq!(state, "failed");
        let e = error_of(&dir);
        assert_eq!(e["kind"], "bad_request", "{refused}: {e}");
        assert_eq!(
            all_names(&dir),
            vec!["error.json", "job"],
            "{refused}: the entry is kept as `job`"
        );
    }
    assert_eq!(
        names(&root.p("failed"))
            .iter()
            .filter(|n| !n.contains(".refused"))
            .count(),
        cases.len() + 3
    );
    assert_eq!(
        fs::read(&outside).unwrap(),
        outside_before,
        "a file outside the job was touched"
    );
    // The daemon lives on: the next valid job ends too.
    drop_job(&root, "next", &valid_files(None));
    let (state, dir) = wait_terminal(&root, "next");
    harness::assert_done(state, &dir, "job");
    assert!(names(&root.p("new")).is_empty() && names(&root.p("cur")).is_empty());
}

#[test]
fn a_cancel_file_cancels_the_job() {
    let root = Root::new("cancel");
    let _d = Proc::start(&root, &["--jobs", "1"]);
    fs::write(root.p("cancel/c1"), b"").unwrap();
    drop_job(&root, "c1", &valid_files(None));
    let (state, dir) = wait_terminal(&root, "c1");
    assert_eq!(state, "failed");
    assert_eq!(error_of(&dir)["kind"], "cancelled");
    assert!(
        wait_until(TIMEOUT, || !root.p("cancel/c1").exists()),
        "the cancel file was not consumed"
    );
    assert_eq!(
        all_names(&dir),
        vec!["error.json", "job.json", "sprite.png"]
    );
}

#[test]
fn a_duplicate_id_is_refused_and_the_first_result_is_untouched() {
    let root = Root::new("dup");
    let _d = Proc::start(&root, &["--jobs", "1"]);
    drop_job(&root, "dup", &[("job.json".into(), b"not json".to_vec())]);
    let (state, first) = wait_terminal(&root, "dup");
    assert_eq!(state, "failed");
    let before = fs::read(first.join("error.json")).unwrap();
    drop_job(&root, "dup", &valid_files(None));
    let failed = root.p("failed");
    assert!(
        wait_until(TIMEOUT, || names(&failed)
            .iter()
            .any(|n| n.starts_with("dup.refused-"))),
        "duplicate not refused"
    );
    let refused = names(&failed)
        .into_iter()
        .find(|n| n.starts_with("dup.refused-"))
        .unwrap();
    let e = error_of(&failed.join(&refused));
    assert_eq!(
        (e["kind"].as_str(), e["field"].as_str()),
        (Some("bad_request"), Some("id"))
    );
    assert!(failed.join(&refused).join("job/job.json").is_file());
    assert_eq!(fs::read(first.join("error.json")).unwrap(), before);
    assert_eq!(all_names(&first), vec!["error.json", "job.json"]);
    assert!(!root.p("done/dup").exists());
}

#[test]
fn a_job_of_a_killed_daemon_is_requeued_and_ends_once() {
    let root = Root::new("kill");
    let mut a = Proc::start(&root, &["--jobs", "1"]);
    let dead_pid = a.child.id();
    a.child.kill().unwrap(); // SIGKILL
    a.child.wait().unwrap();
    // What daemon A left while running job k1: claimed folder, owner
    // record, progress, partial engine output, a result already moved in.
    let cur = root.p("cur/k1");
    fs::create_dir_all(cur.join(".pixtween/out.tmp")).unwrap();
    for (n, b) in valid_files(None) {
        fs::write(cur.join(n), b).unwrap();
    }
    fs::write(
        cur.join("progress.json"),
        r#"{"state": "running", "stage": "raster"}"#,
    )
    .unwrap();
    fs::write(cur.join("frame_0000.png"), b"partial").unwrap();
    fs::write(cur.join(".pixtween/out.tmp/frame_0001.png"), b"partial").unwrap();
    let owner = json!({"pid": dead_pid, "token": "killed", "proc_start": null, "claimed": "",
                       "files": ["job.json", "sprite.png"]});
    fs::write(cur.join(".pixtween/owner.json"), owner.to_string()).unwrap();
    // And a job dropped while no daemon ran.
    drop_job(&root, "k2", &valid_files(None));

    let b = Proc::start(&root, &["--jobs", "1"]);
    for id in ["k1", "k2"] {
        let (state, dir) = wait_terminal(&root, id);
        thread::sleep(Duration::from_millis(50));
        let in_done = root.p("done").join(id).exists() as u8;
        let in_failed = root.p("failed").join(id).exists() as u8;
        assert_eq!(in_done + in_failed, 1, "{id} ended in both");
        let files = all_names(&dir);
        assert!(
            files.contains(&"job.json".to_string()) && files.contains(&"sprite.png".to_string()),
            "{id}: {files:?}"
        );
        assert!(
            !files
                .iter()
                .any(|f| f == ".pixtween" || f == "progress.json"),
            "{id}: {files:?}"
        );
        if state == "failed" {
            assert_eq!(
                files,
                vec!["error.json", "job.json", "sprite.png"],
                "{id}: stale results were not removed"
            );
        } else {
            assert_ne!(fs::read(dir.join("frame_0000.png")).unwrap(), b"partial");
        }
    }
    assert!(names(&root.p("new")).is_empty() && names(&root.p("cur")).is_empty());
    assert!(
        all_names(&root.p("cur")).is_empty(),
        "staging folders left: {:?}",
        all_names(&root.p("cur"))
    );
    assert!(
        b.log_text().contains("k1: re-queued"),
        "log: {}",
        b.log_text()
    );
}

#[test]
fn fifty_jobs_at_once_each_end_in_exactly_one_terminal_folder() {
    let root = Root::new("fifty");
    let _d = Proc::start(&root, &["--jobs", "2"]);
    let ids: Vec<String> = (0..50).map(|i| format!("j{i:02}")).collect();
    fs::create_dir_all(root.p("tmp")).unwrap();
    for id in &ids {
        let tmp = root.p("tmp").join(id);
        fs::create_dir_all(&tmp).unwrap();
        for (n, b) in valid_files(None) {
            fs::write(tmp.join(n), b).unwrap();
        }
    }
    for id in &ids {
        fs::rename(root.p("tmp").join(id), root.p("new").join(id)).unwrap();
    }
    let count = || names(&root.p("done")).len() + names(&root.p("failed")).len();
    assert!(
        wait_until(Duration::from_secs(60), || count() >= 50),
        "only {} of 50 ended",
        count()
    );
    thread::sleep(Duration::from_millis(100));
    assert_eq!(count(), 50);
    for id in &ids {
        let d = root.p("done").join(id).is_dir();
        let f = root.p("failed").join(id).is_dir();
        assert!(d ^ f, "{id}: done={d} failed={f}");
    }
    assert!(names(&root.p("new")).is_empty() && names(&root.p("cur")).is_empty());
}

#[test]
fn submit_writes_tmp_then_new_and_wait_reports_the_outcome() {
    let root = Root::new("submit");
    let src = Root::new("submit-src");
    // A request file next to its sprite: submit copies both.
    fs::write(src.p("walk.json"), request(None).to_string()).unwrap();
    fs::write(src.p("sprite.png"), png_bytes(&sprite())).unwrap();
    // Without a daemon: the job waits in new/, and --wait warns and times out.
    let out = Command::new(BIN)
        .args(["submit"])
        .arg(src.p("walk.json"))
        .arg("--root")
        .arg(&root.0)
        .output()
        .unwrap();
    assert!(out.status.success());
    let id = String::from_utf8(out.stdout).unwrap().trim().to_string();
    assert!(pixtween::daemon::valid_id(&id), "{id}");
    assert_eq!(
        all_names(&root.p("new").join(&id)),
        vec!["job.json", "sprite.png"]
    );
    assert!(names(&root.p("tmp")).is_empty());
    let out = Command::new(BIN)
        .args(["submit", "--wait", "--timeout", "1.5", "--id", "lonely"])
        .arg(src.p("walk.json"))
        .arg("--root")
        .arg(&root.0)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no daemon"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let _d = Proc::start(&root, &["--jobs", "1"]);
    // A bad job folder: exit 1 and the error on stderr.
    fs::create_dir_all(src.p("badjob")).unwrap();
    fs::write(src.p("badjob/job.json"), b"{oops").unwrap();
    let out = Command::new(BIN)
        .args(["submit", "--wait", "--timeout", "30", "--id", "badjob"])
        .arg(src.p("badjob"))
        .arg("--root")
        .arg(&root.0)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad_request"));
    // A good request: exit 0 with the done folder, or 1 while the engine is a stub.
    let out = Command::new(BIN)
        .args(["submit", "--wait", "--timeout", "30", "--id", "good"])
        .arg(src.p("walk.json"))
        .arg("--root")
        .arg(&root.0)
        .output()
        .unwrap();
    let (state, dir) = wait_terminal(&root, "good");
    match state {
        "done" => {
            assert_eq!(out.status.code(), Some(0));
            assert_eq!(
                String::from_utf8(out.stdout).unwrap().trim(),
                dir.to_str().unwrap()
            );
        }
        _ => assert_eq!(out.status.code(), Some(1)),
    }
    assert!(dir.join("sprite.png").is_file() && dir.join("job.json").is_file());
    // The job queued before the daemon started was served too.
    wait_terminal(&root, &id);
}

/// Claim latency when idle: rename into `new/` → the folder leaves `new/`.
/// Run with `cargo test --release --test daemon claim_latency -- --ignored --nocapture`.
#[test]
#[ignore = "benchmark: prints the claim latency"]
fn claim_latency_when_idle() {
    let root = Root::new("latency");
    let _d = Proc::start(&root, &["--jobs", "1"]);
    thread::sleep(Duration::from_millis(300));
    let mut samples = Vec::new();
    for i in 0..30 {
        let id = format!("lat{i}");
        let tmp = root.p("tmp").join(&id);
        fs::create_dir_all(&tmp).unwrap();
        fs::write(tmp.join("job.json"), b"{}").unwrap();
        let new = root.p("new").join(&id);
        let t0 = Instant::now();
        fs::rename(&tmp, &new).unwrap();
        while new.exists() {
            std::hint::spin_loop();
            if t0.elapsed() > Duration::from_secs(10) {
                panic!("never claimed");
            }
        }
        samples.push(t0.elapsed());
        wait_terminal(&root, &id);
        thread::sleep(Duration::from_millis(150)); // idle again
    }
    samples.sort();
    let ms = |d: Duration| d.as_secs_f64() * 1000.0;
    println!(
        "claim latency over {} idle jobs: median {:.2} ms, p90 {:.2} ms, max {:.2} ms",
        samples.len(),
        ms(samples[samples.len() / 2]),
        ms(samples[samples.len() * 9 / 10]),
        ms(samples[samples.len() - 1])
    );
}

// --------------------------------------- in-process, with a fake engine

/// Behaves by the request's `method`: `panic`, `slow` (reports progress
/// until cancelled) or anything else (writes two frames and a result).
struct Fake;

impl Runner for Fake {
    fn run(&self, request: &Path, out_dir: &Path, progress: Progress<'_>) -> Result<RunSummary> {
        let text = fs::read_to_string(request).map_err(|e| Error::io(request, e))?;
        let req: Value = serde_json::from_str(&text).map_err(|e| Error::Internal(e.to_string()))?;
        match req["method"].as_str() {
            Some("panic") => panic!("fake engine panic"),
            Some("slow") => {
                for i in 0..4000 {
                    if !progress(&ProgressReport {
                        stage: "optimize",
                        frames_done: i,
                        frames_total: 1000,
                    }) {
                        return Err(Error::Cancelled);
                    }
                    thread::sleep(Duration::from_millis(5));
                }
                Err(Error::Internal("slow job was never cancelled".into()))
            }
            _ => {
                progress(&ProgressReport {
                    stage: "extract",
                    frames_done: 0,
                    frames_total: 2,
                });
                let tmp = out_dir.with_extension("fake-tmp");
                fs::create_dir_all(&tmp).unwrap();
                let src = request
                    .parent()
                    .unwrap()
                    .join(req["source"].as_str().unwrap());
                for f in 0..2 {
                    fs::copy(&src, tmp.join(format!("frame_{f:04}.png"))).unwrap();
                }
                fs::write(
                    tmp.join("result.json"),
                    r#"{"format": "pixtween/1-result"}"#,
                )
                .unwrap();
                fs::write(tmp.join("preview.gif"), b"GIF89a").unwrap();
                fs::write(tmp.join("request_seen.json"), &text).unwrap();
                fs::rename(&tmp, out_dir).unwrap();
                Ok(RunSummary {
                    frames: 2,
                    method: pixtween::pipeline::Method::Bresenham,
                })
            }
        }
    }
}

struct InProc {
    stop: Arc<AtomicBool>,
    handle: Option<thread::JoinHandle<Result<()>>>,
}

impl InProc {
    fn start(root: &Root, jobs: usize) -> InProc {
        let mut cfg = Config::new(&root.0);
        cfg.jobs = jobs;
        cfg.rescan = Duration::from_millis(500);
        let d = Daemon::new(cfg, Arc::new(Fake));
        let stop = d.stop_flag();
        let handle = thread::spawn(move || d.run());
        assert!(wait_until(TIMEOUT, || root.p("daemon.json").exists()));
        InProc {
            stop,
            handle: Some(handle),
        }
    }
    fn stop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let t0 = Instant::now();
            while !h.is_finished() {
                assert!(t0.elapsed() < TIMEOUT, "daemon did not stop");
                thread::sleep(Duration::from_millis(10));
            }
            h.join().unwrap().unwrap();
        }
    }
}

impl Drop for InProc {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

#[test]
fn fake_engine_results_and_job_files_are_published_together() {
    let root = Root::new("publish");
    let mut d = InProc::start(&root, 2);
    drop_job(&root, "ok1", &valid_files(None));
    // An Aseprite job from the authored fixture: its request and sidecar.
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite");
    let sheet_png = aseprite_sheet(&image::imageops::crop_imm(&sprite(), 0, 0, 12, 10).to_image());
    drop_job(
        &root,
        "ase1",
        &[
            ("job.json".into(), fs::read(fx.join("job.json")).unwrap()),
            (
                "sheet.json".into(),
                fs::read(fx.join("keyed.json")).unwrap(),
            ),
            ("sheet.png".into(), png_bytes(&sheet_png)),
        ],
    );
    let (state, dir) = wait_terminal(&root, "ok1");
    assert_eq!(state, "done");
    assert_eq!(
        all_names(&dir),
        vec![
            "frame_0000.png",
            "frame_0001.png",
            "job.json",
            "preview.gif",
            "request_seen.json",
            "result.json",
            "sprite.png"
        ]
    );
    let (state, dir) = wait_terminal(&root, "ase1");
    harness::assert_done(state, &dir, "job");
    let mut seen: Value =
        serde_json::from_str(&fs::read_to_string(dir.join("request_seen.json")).unwrap()).unwrap();
    let mut twin: Value =
        serde_json::from_str(&fs::read_to_string(fx.join("twin.json")).unwrap()).unwrap();
    seen.as_object_mut().unwrap().remove("source");
    twin.as_object_mut().unwrap().remove("source");
    assert_eq!(seen, twin);
    let sidecar: Value =
        serde_json::from_str(&fs::read_to_string(dir.join("aseprite.json")).unwrap()).unwrap();
    assert_eq!(sidecar["format"], "pixtween/1-aseprite-frames");
    assert_eq!(
        sidecar["frames"][3],
        json!({"frame": 3, "duration_ms": 200})
    );
    assert!(
        !all_names(&dir)
            .iter()
            .any(|n| n.starts_with('.') || n == "progress.json")
    );
    d.stop();
}

#[test]
fn a_panicking_engine_fails_the_job_as_internal_and_the_daemon_lives_on() {
    let root = Root::new("panic");
    let mut d = InProc::start(&root, 1);
    drop_job(&root, "boom", &valid_files(Some("panic")));
    drop_job(&root, "after", &valid_files(None));
    let (state, dir) = wait_terminal(&root, "boom");
    assert_eq!(state, "failed");
    let e = error_of(&dir);
    assert_eq!(e["kind"], "internal");
    assert!(e["message"].as_str().unwrap().contains("fake engine panic"));
    assert_eq!(wait_terminal(&root, "after").0, "done");
    d.stop();
}

#[test]
fn progress_json_is_kept_up_to_date_and_a_running_job_can_be_cancelled() {
    let root = Root::new("progress");
    let mut d = InProc::start(&root, 1);
    drop_job(&root, "slow1", &valid_files(Some("slow")));
    let prog = root.p("cur/slow1/progress.json");
    let read = || -> Option<Value> { serde_json::from_str(&fs::read_to_string(&prog).ok()?).ok() };
    assert!(wait_until(TIMEOUT, || read().is_some_and(|v| v["stage"]
        == "optimize"
        && v["frames_done"].as_u64() >= Some(1))));
    let v = read().unwrap();
    assert_eq!(v["state"], "running");
    assert_eq!(v["frames_total"], 1000);
    assert!(v["updated"].as_str().unwrap().ends_with('Z'));
    fs::write(root.p("cancel/slow1"), b"").unwrap();
    let (state, dir) = wait_terminal(&root, "slow1");
    assert_eq!(state, "failed");
    assert_eq!(error_of(&dir)["kind"], "cancelled");
    assert_eq!(
        all_names(&dir),
        vec!["error.json", "job.json", "sprite.png"]
    );
    assert!(wait_until(TIMEOUT, || !root.p("cancel/slow1").exists()));
    d.stop();
}

#[test]
fn stopping_requeues_a_running_job_and_the_next_daemon_takes_it() {
    let root = Root::new("stop");
    let mut d = InProc::start(&root, 1);
    drop_job(&root, "s1", &valid_files(Some("slow")));
    assert!(wait_until(TIMEOUT, || root
        .p("cur/s1/progress.json")
        .exists()));
    d.stop();
    assert_eq!(
        all_names(&root.p("new/s1")),
        vec!["job.json", "sprite.png"],
        "re-queued as it came"
    );
    assert!(
        names(&root.p("cur")).is_empty()
            && names(&root.p("done")).is_empty()
            && names(&root.p("failed")).is_empty()
    );
    let mut d2 = InProc::start(&root, 1);
    assert!(
        wait_until(TIMEOUT, || root.p("cur/s1/progress.json").exists()),
        "restarted daemon did not take the job"
    );
    fs::write(root.p("cancel/s1"), b"").unwrap();
    assert_eq!(wait_terminal(&root, "s1").0, "failed");
    d2.stop();
}

// ------------------------------------------------ with the real engine

/// Frames of a folder: name → RGBA pixels.
fn frames_of(dir: &Path) -> Vec<(String, image::RgbaImage)> {
    names(dir)
        .into_iter()
        .filter(|n| n.starts_with("frame_") && n.ends_with(".png"))
        .map(|n| {
            let img = image::open(dir.join(&n)).unwrap().to_rgba8();
            (n, img)
        })
        .collect()
}

#[test]
fn engine_job_ends_in_done_with_the_frames_of_a_direct_run() {
    let root = Root::new("engine");
    let _d = Proc::start(&root, &["--jobs", "1"]);
    drop_job(&root, "e1", &valid_files(Some("nearest")));
    let (state, dir) = wait_terminal(&root, "e1");
    harness::assert_done(state, &dir, "job");
    assert!(dir.join("result.json").is_file() && dir.join("preview.gif").is_file());
    let direct = Root::new("engine-direct");
    fs::write(direct.p("job.json"), request(Some("nearest")).to_string()).unwrap();
    fs::write(direct.p("sprite.png"), png_bytes(&sprite())).unwrap();
    pixtween::pipeline::run_request_file(&direct.p("job.json"), &direct.p("out"), None, &|_| true)
        .unwrap();
    let (a, b) = (frames_of(&dir), frames_of(&direct.p("out")));
    assert_eq!(a.len(), 5);
    assert_eq!(a, b);
}

#[test]
fn engine_aseprite_fixture_job_gives_the_frames_of_its_twin_request() {
    let root = Root::new("engine-ase");
    let _d = Proc::start(&root, &["--jobs", "2"]);
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite");
    let sprite = aseprite_sprite("kgy");
    let sheet = aseprite_sheet(&sprite);
    for (id, sheet_json) in [("keyed", "keyed.json"), ("named", "named.json")] {
        drop_job(
            &root,
            id,
            &[
                ("job.json".into(), fs::read(fx.join("job.json")).unwrap()),
                ("sheet.json".into(), fs::read(fx.join(sheet_json)).unwrap()),
                ("sheet.png".into(), png_bytes(&sheet)),
            ],
        );
    }
    drop_job(
        &root,
        "twin",
        &[
            ("job.json".into(), fs::read(fx.join("twin.json")).unwrap()),
            ("source.png".into(), png_bytes(&sprite)),
        ],
    );
    let (s, twin) = wait_terminal(&root, "twin");
    assert_eq!(s, "done");
    for id in ["keyed", "named"] {
        let (s, dir) = wait_terminal(&root, id);
        harness::assert_done(s, &dir, id);
        assert_eq!(frames_of(&dir), frames_of(&twin), "{id}");
    }
}

#[test]
fn engine_kill_9_mid_job_then_restart_completes_once() {
    let root = Root::new("engine-kill");
    let mut a = Proc::start(&root, &["--jobs", "1"]);
    // A long job: many frames.
    let mut r = request(Some("optimized"));
    r["keyframes"] = json!([{"frame": 0}, {"frame": 2000, "anchors": {"r": {"x": 11, "y": 5}}}]);
    drop_job(
        &root,
        "long",
        &[
            ("job.json".into(), r.to_string().into_bytes()),
            ("sprite.png".into(), png_bytes(&sprite())),
        ],
    );
    assert!(wait_until(TIMEOUT, || root
        .p("cur/long/progress.json")
        .exists()));
    a.child.kill().unwrap();
    a.child.wait().unwrap();
    let _b = Proc::start(&root, &["--jobs", "1"]);
    let (state, dir) = wait_terminal(&root, "long");
    harness::assert_done(state, &dir, "job");
    assert!(!root.p("failed/long").exists());
    assert_eq!(frames_of(&dir).len(), 2001);
}

#[test]
fn engine_fifty_jobs_all_end_in_done() {
    let root = Root::new("engine-fifty");
    let _d = Proc::start(&root, &[]);
    for i in 0..50 {
        drop_job(&root, &format!("f{i}"), &valid_files(Some("nearest")));
    }
    for i in 0..50 {
        let (state, dir) = wait_terminal(&root, &format!("f{i}"));
        harness::assert_done(state, &dir, &format!("f{i}"));
    }
}

#[test]
fn engine_layered_job_ends_in_done_with_each_layers_frames() {
    let root = Root::new("layers");
    let _d = Proc::start(&root, &["--jobs", "1"]);
    let mut r = request(Some("bresenham"));
    r.as_object_mut().unwrap().remove("source");
    r["layers"] = json!([{"name": "top", "source": "sprite.png", "role": "fill"},
                         {"name": "under", "source": "under.png", "role": "fill"}]);
    let under = image::RgbaImage::new(sprite().width(), sprite().height());
    drop_job(
        &root,
        "layered",
        &[
            ("job.json".into(), r.to_string().into_bytes()),
            ("sprite.png".into(), png_bytes(&sprite())),
            ("under.png".into(), png_bytes(&under)),
        ],
    );
    let (state, dir) = wait_terminal(&root, "layered");
    harness::assert_done(state, &dir, "job");
    assert!(dir.join("top/frame_0004.png").is_file());
    assert!(dir.join("under/frame_0004.png").is_file());
    // A layer whose image lies outside the job folder is refused.
    r["layers"][1]["source"] = json!("../under.png");
    drop_job(
        &root,
        "escape",
        &[
            ("job.json".into(), r.to_string().into_bytes()),
            ("sprite.png".into(), png_bytes(&sprite())),
        ],
    );
    let (state, dir) = wait_terminal(&root, "escape");
    assert_eq!(state, "failed");
    assert_eq!(error_of(&dir)["kind"], "bad_request");
    assert_eq!(error_of(&dir)["field"], "layers[1].source");
}

/// The layered fixture job (`fixtures/aseprite/layers/`) with its sheet PNGs.
fn layered_aseprite_files() -> Vec<(String, Vec<u8>)> {
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite/layers");
    let mut files: Vec<(String, Vec<u8>)> = ["job.json", "lines.json", "flats.json", "shade.json"]
        .iter()
        .map(|f| (f.to_string(), fs::read(fx.join(f)).unwrap()))
        .collect();
    for (name, letter) in [("lines", "k"), ("flats", "g"), ("shade", "y")] {
        let sheet = aseprite_sheet(&aseprite_sprite(letter));
        files.push((format!("{name}.png"), png_bytes(&sheet)));
    }
    files
}

#[test]
fn engine_layered_aseprite_job_writes_each_layers_frames_and_aseprite_json() {
    let root = Root::new("ase-layers");
    let _d = Proc::start(&root, &["--jobs", "2"]);
    drop_job(&root, "alayers", &layered_aseprite_files());
    // Its twin: the layered pixtween/1 request with the same layer images.
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/aseprite");
    let mut twin: Value =
        serde_json::from_str(&fs::read_to_string(fx.join("twin.json")).unwrap()).unwrap();
    twin.as_object_mut().unwrap().remove("source");
    twin["layers"] = json!([{"name": "lines", "source": "l.png", "role": "lines"},
                            {"name": "flats", "source": "f.png", "role": "fill"},
                            {"name": "shade", "source": "s.png", "role": "fill"}]);
    drop_job(
        &root,
        "ltwin",
        &[
            ("job.json".into(), twin.to_string().into_bytes()),
            ("l.png".into(), png_bytes(&aseprite_sprite("k"))),
            ("f.png".into(), png_bytes(&aseprite_sprite("g"))),
            ("s.png".into(), png_bytes(&aseprite_sprite("y"))),
        ],
    );
    // A sheet of another sprite (one frame fewer) is refused, naming it.
    let mut bad = layered_aseprite_files();
    for (name, bytes) in &mut bad {
        if name == "shade.json" {
            let mut s: Value = serde_json::from_slice(bytes).unwrap();
            s["frames"].as_array_mut().unwrap().pop();
            *bytes = s.to_string().into_bytes();
        }
    }
    drop_job(&root, "abad", &bad);

    let (state, twin_dir) = wait_terminal(&root, "ltwin");
    harness::assert_done(state, &twin_dir, "job");
    let (state, dir) = wait_terminal(&root, "alayers");
    harness::assert_done(state, &dir, "job");
    let composite = frames_of(&dir);
    assert_eq!(
        composite
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>(),
        [
            "frame_0000.png",
            "frame_0001.png",
            "frame_0002.png",
            "frame_0003.png"
        ]
    );
    assert_eq!(composite, frames_of(&twin_dir));
    for layer in ["lines", "flats", "shade"] {
        let frames = frames_of(&dir.join(layer));
        assert_eq!(frames.len(), 4, "{layer}");
        assert_eq!(frames, frames_of(&twin_dir.join(layer)), "{layer}");
    }
    // The layers stacked (top first) are the composite.
    for (i, (_, c)) in composite.iter().enumerate() {
        let name = format!("frame_{i:04}.png");
        let mut stacked = image::RgbaImage::new(c.width(), c.height());
        for layer in ["shade", "flats", "lines"] {
            let img = image::open(dir.join(layer).join(&name)).unwrap().to_rgba8();
            for (o, p) in stacked.pixels_mut().zip(img.pixels()) {
                if p.0[3] != 0 {
                    *o = *p;
                }
            }
        }
        assert_eq!(&stacked, c, "{name}");
    }
    let side: Value =
        serde_json::from_str(&fs::read_to_string(dir.join("aseprite.json")).unwrap()).unwrap();
    assert_eq!(side["format"], "pixtween/1-aseprite-frames");
    assert_eq!(
        side["layers"],
        json!([{"name": "lines", "dir": "lines"}, {"name": "flats", "dir": "flats"},
               {"name": "shade", "dir": "shade"}])
    );
    let result: Value =
        serde_json::from_str(&fs::read_to_string(dir.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["layers"].as_array().unwrap().len(), 3);
    // The job's own files are kept as they came.
    for f in ["job.json", "lines.json", "lines.png", "shade.json"] {
        assert!(dir.join(f).is_file(), "{f}");
    }

    let (state, dir) = wait_terminal(&root, "abad");
    assert_eq!(state, "failed");
    let e = error_of(&dir);
    assert_eq!(e["kind"], "bad_request");
    assert_eq!(e["field"], "layers[2].sheet");
}

/// Every file under `dir`, as sorted relative paths.
fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().to_string_lossy().into_owned());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn submit_copies_every_layer_image_of_a_layered_request_and_aseprite_job() {
    let root = Root::new("submit-layers");
    let src = Root::new("submit-layers-src");
    // A layered pixtween/1 request, one layer in a sub-folder.
    let mut r = request(Some("nearest"));
    r.as_object_mut().unwrap().remove("source");
    r["layers"] = json!([{"name": "top", "source": "sprite.png", "role": "fill"},
                         {"name": "under", "source": "art/under.png", "role": "fill"}]);
    fs::write(src.p("layered.json"), r.to_string()).unwrap();
    fs::write(src.p("sprite.png"), png_bytes(&sprite())).unwrap();
    fs::create_dir_all(src.p("art")).unwrap();
    let under = image::RgbaImage::new(16, 16);
    fs::write(src.p("art/under.png"), png_bytes(&under)).unwrap();
    fs::write(src.p("unrelated.png"), b"not copied").unwrap();
    // A layered Aseprite job whose sheets live in `sheets/`.
    let mut job: Value = serde_json::from_slice(
        &layered_aseprite_files()
            .iter()
            .find(|(n, _)| n == "job.json")
            .unwrap()
            .1,
    )
    .unwrap();
    for l in job["layers"].as_array_mut().unwrap() {
        l["sheet"] = json!(format!("sheets/{}", l["sheet"].as_str().unwrap()));
    }
    fs::write(src.p("ase.json"), job.to_string()).unwrap();
    fs::create_dir_all(src.p("sheets")).unwrap();
    for (name, bytes) in layered_aseprite_files() {
        if name != "job.json" {
            fs::write(src.p("sheets").join(name), bytes).unwrap();
        }
    }
    let submit = |file: &str, id: &str| {
        let out = Command::new(BIN)
            .args(["submit", "--id", id])
            .arg(src.p(file))
            .arg("--root")
            .arg(&root.0)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    submit("layered.json", "req");
    submit("ase.json", "ase");
    assert_eq!(
        tree(&root.p("new/req")),
        ["art/under.png", "job.json", "sprite.png"]
    );
    assert_eq!(
        tree(&root.p("new/ase")),
        [
            "job.json",
            "sheets/flats.json",
            "sheets/flats.png",
            "sheets/lines.json",
            "sheets/lines.png",
            "sheets/shade.json",
            "sheets/shade.png"
        ]
    );
    // A layer outside the request's folder is refused by submit itself.
    r["layers"][1]["source"] = json!("../under.png");
    fs::write(src.p("escape.json"), r.to_string()).unwrap();
    let out = Command::new(BIN)
        .args(["submit", "--id", "esc"])
        .arg(src.p("escape.json"))
        .arg("--root")
        .arg(&root.0)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("layers[1].source"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!root.p("new/esc").exists() && names(&root.p("tmp")).is_empty());
    // Both run to the end.
    let _d = Proc::start(&root, &["--jobs", "2"]);
    for id in ["req", "ase"] {
        let (state, dir) = wait_terminal(&root, id);
        harness::assert_done(state, &dir, id);
    }
    assert!(root.p("done/req/under/frame_0004.png").is_file());
    assert!(root.p("done/ase/shade/frame_0003.png").is_file());
}
