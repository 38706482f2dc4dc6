//! The machine's faults are not the request's, and ROOT is private: the
//! real binary (`pixtween watch`, `pixtween submit --wait`) on
//!
//! * a full disk: a 400 KiB tmpfs as ROOT (mounted where the machine allows
//!   it: as root, e.g. on CI; the test prints that it skipped otherwise);
//! * the writer's fault seam (`PIXTWEEN_TEST_FAIL_WRITE=ERRNO@N`, see
//!   `pixtween::raster::io::write_bytes_atomic`), which runs everywhere;
//! * folder modes: a fresh ROOT is 0700, a shared 0777 ROOT is warned about
//!   once.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Duration;

#[path = "support/harness.rs"]
mod harness;
use harness::{BIN, Proc, Root, TIMEOUT, all_names, drop_job, error_of, job_files, request};

const WARNING: &str = "is writable by group or others";

fn wait_terminal(root: &Root, id: &str) -> (&'static str, PathBuf) {
    harness::wait_terminal(root, id, TIMEOUT).unwrap_or_else(|| panic!("job {id} never ended"))
}

/// `pixtween submit --wait` of a request file (next to its sprite in `src`)
/// into `root` as job `id`.
fn submit_wait(src: &Root, root: &Root, id: &str, frames: u32) -> Output {
    let req = src.p(&format!("{id}.json"));
    fs::write(&req, request("nearest", frames - 1).to_string()).unwrap();
    fs::write(src.p("sprite.png"), harness::png_bytes(&harness::sprite())).unwrap();
    Command::new(BIN)
        .args(["submit", "--wait", "--timeout", "60", "--id", id])
        .arg(&req)
        .arg("--root")
        .arg(&root.0)
        .output()
        .unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A failed job holds its own files and `error.json`, nothing of the
/// daemon's (no staging, no partial frames), and nothing is left in `cur/`.
fn assert_cleanly_failed(root: &Root, dir: &Path) {
    assert_eq!(
        all_names(dir),
        vec!["error.json", "job.json", "sprite.png"],
        "the job's own files are kept, no half-written results"
    );
    assert!(
        all_names(&root.p("cur")).is_empty(),
        "{:?}",
        all_names(&root.p("cur"))
    );
}

fn mode(p: &Path) -> u32 {
    fs::symlink_metadata(p).unwrap().permissions().mode() & 0o777
}

// --------------------------------------------------------- a full disk

/// A tmpfs mounted on a folder; unmounted on drop.
struct Tmpfs(PathBuf);

impl Tmpfs {
    /// Mounts a `size` tmpfs (owner-only root) on `dir`, or says why not.
    fn mount(dir: &Path, size: &str) -> Result<Tmpfs, String> {
        if !harness::is_root() {
            return Err("not running as root".into());
        }
        let out = Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                &format!("size={size},mode=0700"),
                "tmpfs",
            ])
            .arg(dir)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if !out.status.success() {
            return Err(format!("mount failed: {}", stderr(&out).trim()));
        }
        Ok(Tmpfs(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let ok = Command::new("umount")
            .arg(&self.0)
            .status()
            .is_ok_and(|s| s.success());
        if !ok {
            let _ = Command::new("umount").arg("-l").arg(&self.0).status();
        }
    }
}

#[test]
fn a_full_disk_fails_the_job_as_io_with_retry_and_the_daemon_serves_the_next() {
    let root = Root::new("full");
    let src = Root::new("full-src");
    let _mnt = match Tmpfs::mount(&root.0, "400k") {
        Ok(m) => m,
        Err(why) => {
            eprintln!(
                "skipped: cannot mount a tmpfs here ({why}); \
                 `faults_in_the_writer_are_io_errors_with_retry_when_transient` covers the io kind"
            );
            return;
        }
    };
    // Declared after the mount: the daemon stops before it is unmounted.
    let d = Proc::start(&root, &["--jobs", "1"]);
    // 400 frames: one 4 KiB page each at least, far more than 400 KiB.
    let out = submit_wait(&src, &root, "big", 400);
    let (state, dir) = wait_terminal(&root, "big");
    assert_eq!(
        state,
        "failed",
        "400 frames fitted in 400 KiB? {}",
        stderr(&out)
    );
    let e = error_of(&dir);
    assert_eq!(e["kind"], "io", "{e}");
    assert_eq!(e["retry"], true, "{e}");
    let msg = e["message"].as_str().unwrap();
    assert!(msg.contains("No space left on device"), "{msg}");
    assert!(!msg.contains("/cur/"), "{msg}");
    assert_cleanly_failed(&root, &dir);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    let said = stderr(&out);
    assert!(said.contains("failed (io)"), "{said}");
    assert!(
        said.contains("the machine's fault, not the request's: retry later"),
        "{said}"
    );
    // The space is free again: the next job is served.
    let out = submit_wait(&src, &root, "small", 5);
    let (state, dir) = wait_terminal(&root, "small");
    assert_eq!(state, "done", "{} {}", stderr(&out), d.log_text());
    assert_eq!(harness::frame_files(&dir), 5);
    assert_eq!(out.status.code(), Some(0));
    assert!(
        d.log_text().contains("job big: failed (io)"),
        "{}",
        d.log_text()
    );
    println!("ran on a 400 KiB tmpfs: {msg}");
}

// ------------------------------------------------- the writer's seam

#[test]
fn faults_in_the_writer_are_io_errors_with_retry_when_transient() {
    let src = Root::new("seam-src");

    // ENOSPC on the third file written: transient, retry.
    let root = Root::new("seam-nospace");
    let d = Proc::start_env(
        &root,
        &["--jobs", "1"],
        &[("PIXTWEEN_TEST_FAIL_WRITE", "28@3")],
    );
    let out = submit_wait(&src, &root, "full", 5);
    let (state, dir) = wait_terminal(&root, "full");
    assert_eq!(state, "failed", "{}", d.log_text());
    let e = error_of(&dir);
    assert_eq!(
        (e["kind"].as_str(), e["retry"].as_bool()),
        (Some("io"), Some(true)),
        "{e}"
    );
    let msg = e["message"].as_str().unwrap();
    assert!(
        msg.contains("No space left on device (os error 28)"),
        "{msg}"
    );
    assert!(msg.contains("frame_0002.png"), "the third frame: {msg}");
    assert_cleanly_failed(&root, &dir);
    assert_eq!(out.status.code(), Some(1));
    let said = stderr(&out);
    assert!(said.contains("failed (io)"), "{said}");
    assert!(said.contains("retry later"), "{said}");
    // Only that write failed: the daemon serves the next job.
    let out = submit_wait(&src, &root, "next", 5);
    assert_eq!(wait_terminal(&root, "next").0, "done", "{}", stderr(&out));
    assert_eq!(out.status.code(), Some(0));
    drop(d);

    // EIO on the first file: the machine's fault, but no retry.
    let root = Root::new("seam-eio");
    let d = Proc::start_env(
        &root,
        &["--jobs", "1"],
        &[("PIXTWEEN_TEST_FAIL_WRITE", "5@1")],
    );
    let out = submit_wait(&src, &root, "eio", 5);
    let (state, dir) = wait_terminal(&root, "eio");
    assert_eq!(state, "failed", "{}", d.log_text());
    let e = error_of(&dir);
    assert_eq!(
        (e["kind"].as_str(), e["retry"].as_bool()),
        (Some("io"), Some(false)),
        "{e}"
    );
    assert!(
        e["message"].as_str().unwrap().contains("(os error 5)"),
        "{e}"
    );
    assert_cleanly_failed(&root, &dir);
    let said = stderr(&out);
    assert!(
        said.contains("failed (io)") && said.contains("the machine's fault"),
        "{said}"
    );
    assert!(!said.contains("retry later"), "{said}");

    // A request's fault still says so, with retry false.
    drop_job(&root, "missing", &job_files(&request("nearest", 4))[..1]);
    let (state, dir) = wait_terminal(&root, "missing");
    assert_eq!(state, "failed");
    let e = error_of(&dir);
    assert_eq!(
        (e["kind"].as_str(), e["retry"].as_bool()),
        (Some("bad_image"), Some(false)),
        "{e}"
    );
}

// ------------------------------------------------------ folder modes

#[test]
fn a_fresh_root_and_its_folders_are_owner_only() {
    let base = Root::new("fresh");
    // The daemon creates ROOT (and a missing parent) itself.
    let root = Root(base.p("parent/root"));
    let d = Proc::start(&root, &["--jobs", "1"]);
    for dir in ["", "tmp", "new", "cur", "done", "failed", "cancel"] {
        assert_eq!(mode(&root.p(dir)), 0o700, "ROOT/{dir}");
    }
    assert!(!d.log_text().contains(WARNING), "{}", d.log_text());
    // So does the client.
    let src = Root::new("fresh-src");
    let sroot = Root(base.p("by-submit"));
    let out = Command::new(BIN)
        .arg("submit")
        .arg(&{
            fs::write(src.p("r.json"), request("nearest", 4).to_string()).unwrap();
            fs::write(src.p("sprite.png"), harness::png_bytes(&harness::sprite())).unwrap();
            src.p("r.json")
        })
        .arg("--root")
        .arg(&sroot.0)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    for dir in ["", "tmp", "new", "cur", "done", "failed", "cancel"] {
        assert_eq!(mode(&sroot.p(dir)), 0o700, "submit's ROOT/{dir}");
    }
}

#[test]
fn a_shared_root_is_warned_about_once_and_still_served() {
    let root = Root::new("shared");
    harness::set_mode(&root.0, 0o777).unwrap();
    fs::create_dir(root.p("new")).unwrap();
    harness::set_mode(&root.p("new"), 0o777).unwrap();
    let mut d = Proc::start(&root, &["--jobs", "1"]);
    // Folders it creates itself are private even in a shared ROOT.
    assert_eq!(mode(&root.p("done")), 0o700);
    assert_eq!(
        mode(&root.p("new")),
        0o777,
        "an existing folder is left as it is"
    );
    drop_job(&root, "j", &job_files(&request("nearest", 4)));
    assert_eq!(wait_terminal(&root, "j").0, "done", "{}", d.log_text());
    // Several rescans later (every 0.25 s), then a clean stop.
    std::thread::sleep(Duration::from_millis(800));
    d.signal("-TERM");
    assert!(d.wait_exit(TIMEOUT).is_some_and(|s| s.success()));
    let log = d.log_text();
    let lines: Vec<&str> = log.lines().filter(|l| l.contains(WARNING)).collect();
    assert_eq!(lines.len(), 1, "{log}");
    let line = lines[0];
    assert!(line.starts_with("pixtween watch: warning: "), "{line}");
    assert!(
        line.contains("ROOT 777") && line.contains("new/ 777"),
        "{line}"
    );
    assert!(!line.contains("done/"), "{line}");
    assert!(line.contains(root.0.to_str().unwrap()), "{line}");
}
