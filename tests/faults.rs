//! Fault injection on the daemon through the real binary (issue 6, part 5),
//! and the path rules of part 2 as a client sees them:
//!
//! * `kill -9` at seeded random moments while 20 jobs run, restarting each
//!   time: every job ends exactly once, in `done/`, complete;
//! * a `done/` that refuses the rename (chmod 555, or — as root, where modes
//!   do not stop writes — `done` replaced by a plain file) is reported and
//!   the job stays recoverable; with `failed/` unusable too the job waits in
//!   `cur/` and the next daemon finishes it;
//! * a job folder deleted while it runs; the same id submitted twice; a
//!   half-written folder renamed into `new/`;
//! * symlinks in ROOT, paths leaving the job folder, hard links.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/generate.rs"]
mod generate;
#[path = "support/harness.rs"]
mod harness;

use std::fs;
use std::process::Command;
use std::thread;
use std::time::Duration;

use harness::{
    BIN, Proc, Root, TIMEOUT, all_names, drop_job, error_of, frame_files, is_root, job_files,
    png_bytes, request, sprite, wait_terminal, wait_until,
};
use serde_json::json;

fn visible(names: Vec<String>) -> Vec<String> {
    names.into_iter().filter(|n| !n.starts_with('.')).collect()
}

#[test]
fn kill_9_at_seeded_moments_over_20_jobs_then_restart_every_job_ends_once() {
    let root = Root::new("kill9");
    let mut rng = generate::Rng::new(0x6b696c6c);
    let jobs: Vec<(String, u32)> = (0..20)
        .map(|i| (format!("k{i:02}"), 4 + (i * 53 % 240) as u32))
        .collect();
    let args = ["--jobs", "2", "--orphan-grace", "0.5"];
    let mut d = Proc::start(&root, &args);
    for (id, last) in &jobs {
        drop_job(&root, id, &job_files(&request("bresenham", *last)));
    }
    let mut logs = String::new();
    for _ in 0..5 {
        thread::sleep(Duration::from_millis(rng.range(20, 250) as u64));
        d.kill9();
        logs.push_str(&d.log_text());
        d = Proc::start(&root, &args);
    }
    for (id, last) in &jobs {
        let (state, dir) = wait_terminal(&root, id, TIMEOUT)
            .unwrap_or_else(|| panic!("{id} never ended: {}", d.log_text()));
        harness::assert_done(state, &dir, id);
        assert_eq!(frame_files(&dir), *last as usize + 1, "{id}");
    }
    thread::sleep(Duration::from_millis(300)); // let a duplicate show up, if any
    logs.push_str(&d.log_text());
    for (id, _) in &jobs {
        let n = ["done", "failed"]
            .iter()
            .filter(|t| root.p(t).join(id).exists())
            .count();
        assert_eq!(n, 1, "{id} ends {n} times");
        let files = all_names(&root.p("done").join(id));
        for f in ["job.json", "sprite.png", "result.json", "preview.gif"] {
            assert!(files.contains(&f.to_string()), "{id}: {files:?}");
        }
        assert!(
            !files
                .iter()
                .any(|f| f.starts_with('.') || f == "progress.json"),
            "{id}: {files:?}"
        );
    }
    assert!(visible(all_names(&root.p("failed"))).is_empty());
    for d in ["new", "cur", "tmp"] {
        assert_eq!(
            all_names(&root.p(d)),
            Vec::<String>::new(),
            "{d}/ not empty"
        );
    }
    assert_eq!(
        all_names(&root.p("done")).len(),
        20,
        "staging left in done/"
    );
    let requeued = logs.matches("re-queued").count();
    eprintln!("kill -9 ×5 over 20 jobs: {requeued} re-queues");
}

/// Makes `ROOT/<dir>` refuse renames into it; returns how, for messages.
fn block(root: &Root, dir: &str) -> &'static str {
    let p = root.p(dir);
    if is_root() {
        // Root ignores modes: replace the folder by a file.
        fs::rename(&p, root.p(&format!(".{dir}.real"))).unwrap();
        fs::write(&p, b"not a folder").unwrap();
        "replaced by a file"
    } else {
        harness::set_mode(&p, 0o555).unwrap();
        "chmod 555"
    }
}

fn unblock(root: &Root, dir: &str) {
    let p = root.p(dir);
    if is_root() {
        fs::remove_file(&p).unwrap();
        fs::rename(root.p(&format!(".{dir}.real")), &p).unwrap();
    } else {
        harness::set_mode(&p, 0o755).unwrap();
    }
}

#[test]
fn an_unwritable_done_is_reported_and_the_job_stays_recoverable() {
    let root = Root::new("rodone");
    let d = Proc::start(&root, &["--jobs", "1"]);
    let how = block(&root, "done");

    // 1. done/ refuses: the job ends in failed/ with its own files and an
    //    error that says what happened.
    drop_job(&root, "j1", &job_files(&request("bresenham", 3)));
    let (state, dir) = wait_terminal(&root, "j1", TIMEOUT).expect("j1 never ended");
    assert_eq!(state, "failed", "done/ {how}");
    let e = error_of(&dir);
    assert_eq!(
        e["kind"], "io",
        "done/ unusable is the machine's fault: {e}"
    );
    assert_eq!(e["retry"], false, "{e}");
    assert!(e["message"].as_str().unwrap().contains("done/"), "{e}");
    assert_eq!(
        all_names(&dir),
        vec!["error.json", "job.json", "sprite.png"],
        "the job's own files are kept, the results are not half there"
    );

    // 2. failed/ refuses too: the job waits in cur/ with its files.
    let how_failed = block(&root, "failed");
    drop_job(&root, "j2", &job_files(&request("bresenham", 3)));
    assert!(
        wait_until(TIMEOUT, || d.log_text().contains("it stays in cur/j2")),
        "failed/ {how_failed}: {}",
        d.log_text()
    );
    let files = all_names(&root.p("cur/j2"));
    for f in ["job.json", "sprite.png"] {
        assert!(files.contains(&f.to_string()), "{files:?}");
    }

    // Recovery: make the folders usable again; j1 is resubmitted by hand
    // (error.json removed, folder renamed into new/), j2 is finished by
    // the next daemon on its own.
    unblock(&root, "done");
    unblock(&root, "failed");
    drop(d);
    let _d2 = Proc::start(&root, &["--jobs", "1"]);
    fs::remove_file(root.p("failed/j1/error.json")).unwrap();
    fs::rename(root.p("failed/j1"), root.p("new/j1")).unwrap();
    for id in ["j1", "j2"] {
        let (state, dir) = wait_terminal(&root, id, TIMEOUT).expect("never ended");
        harness::assert_done(state, &dir, id);
        assert_eq!(frame_files(&dir), 4, "{id}");
        assert!(!dir.join("error.json").exists(), "{id}");
    }
    assert!(all_names(&root.p("cur")).is_empty());
}

#[test]
fn a_job_folder_deleted_while_it_runs_is_reported_and_the_daemon_keeps_serving() {
    let root = Root::new("deleted");
    let d = Proc::start(&root, &["--jobs", "1"]);
    drop_job(&root, "gone", &job_files(&request("bresenham", 3000)));
    assert!(wait_until(TIMEOUT, || root
        .p("cur/gone/progress.json")
        .exists()));
    // As `rm -rf` would: the daemon may write into the folder while it is
    // being removed (then removing it fails with "not empty"): try again.
    assert!(
        wait_until(TIMEOUT, || {
            let _ = fs::remove_dir_all(root.p("cur/gone"));
            !root.p("cur/gone").exists()
        }),
        "cur/gone could not be removed"
    );
    assert!(
        wait_until(TIMEOUT, || d.log_text().contains("job gone:")),
        "{}",
        d.log_text()
    );
    // The daemon serves the next job; nothing of the deleted one reappears.
    drop_job(&root, "next", &job_files(&request("bresenham", 3)));
    let (state, _) = wait_terminal(&root, "next", TIMEOUT).expect("next never ended");
    assert_eq!(state, "done");
    for d in ["done", "failed", "cur", "new"] {
        assert!(!root.p(d).join("gone").exists(), "gone/ reappeared in {d}/");
    }
    assert!(
        all_names(&root.p("cur")).is_empty(),
        "{:?}",
        all_names(&root.p("cur"))
    );
    let log = d.log_text();
    assert!(log.contains("was removed while it ran"), "{log}");
}

fn submit(root: &Root, input: &std::path::Path, id: &str) -> std::process::Output {
    Command::new(BIN)
        .args(["submit", "--wait", "--timeout", "60", "--id", id, "--root"])
        .arg(&root.0)
        .arg(input)
        .output()
        .unwrap()
}

#[test]
fn the_same_id_submitted_twice_runs_once_and_the_second_is_refused() {
    let root = Root::new("twice");
    let _d = Proc::start(&root, &["--jobs", "2"]);
    let src = Root::new("twice-src");
    fs::write(src.p("sprite.png"), png_bytes(&sprite())).unwrap();
    fs::write(src.p("walk.json"), request("bresenham", 3).to_string()).unwrap();

    let first = submit(&root, &src.p("walk.json"), "twin");
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let done = root.p("done/twin");
    let before = all_names(&done);
    // The reference client refuses a used id before writing anything.
    let second = submit(&root, &src.p("walk.json"), "twin");
    assert_eq!(second.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&second.stderr).contains("already used"),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    // A client that does not check: the daemon refuses the second folder
    // and leaves the first result alone.
    drop_job(&root, "twin", &job_files(&request("nearest", 2)));
    assert!(wait_until(TIMEOUT, || visible(all_names(
        &root.p("failed")
    ))
    .iter()
    .any(|n| n.starts_with("twin.refused-"))));
    let refused = visible(all_names(&root.p("failed")));
    assert_eq!(refused.len(), 1, "{refused:?}");
    let e = error_of(&root.p("failed").join(&refused[0]));
    assert_eq!(
        (e["kind"].as_str(), e["field"].as_str()),
        (Some("bad_request"), Some("id"))
    );
    assert_eq!(all_names(&done), before, "the first result changed");
    assert_eq!(frame_files(&done), 4);
    assert!(all_names(&root.p("new")).is_empty());
}

#[test]
fn a_half_written_folder_renamed_into_new_is_refused_at_once() {
    let root = Root::new("half");
    let d = Proc::start(&root, &["--jobs", "1"]);
    let png = png_bytes(&sprite());
    let req = request("bresenham", 3).to_string().into_bytes();
    type Files = Vec<(String, Vec<u8>)>;
    let cases: Vec<(&str, Files, &str)> = vec![
        ("empty", vec![], "bad_request"),
        (
            "nojob",
            vec![("sprite.png".into(), png.clone())],
            "bad_request",
        ),
        (
            "halfjson",
            vec![
                ("job.json".into(), req[..req.len() / 2].to_vec()),
                ("sprite.png".into(), png.clone()),
            ],
            "bad_request",
        ),
        (
            "emptyjson",
            vec![("job.json".into(), vec![])],
            "bad_request",
        ),
        // The image is not there yet: `bad_image` names the missing file
        // (docs/protocol.md: an image that is missing or cannot be read).
        ("nopng", vec![("job.json".into(), req.clone())], "bad_image"),
        (
            "halfpng",
            vec![
                ("job.json".into(), req.clone()),
                ("sprite.png".into(), png[..png.len() / 2].to_vec()),
            ],
            "bad_image",
        ),
        (
            "emptypng",
            vec![
                ("job.json".into(), req.clone()),
                ("sprite.png".into(), vec![]),
            ],
            "bad_image",
        ),
    ];
    for (id, files, _) in &cases {
        drop_job(&root, id, files);
    }
    for (id, _, kind) in &cases {
        let (state, dir) = wait_terminal(&root, id, TIMEOUT)
            .unwrap_or_else(|| panic!("{id} hangs: {}", d.log_text()));
        assert_eq!(state, "failed", "{id}");
        let e = error_of(&dir);
        assert_eq!(e["kind"], *kind, "{id}: {e}");
    }
    // And the client reports it and exits 1, no hang.
    let src = Root::new("half-src");
    fs::write(src.p("job.json"), &req[..10]).unwrap();
    let out = submit(&root, &src.0, "halfsubmit");
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad_request"));
}

// ---------------------------------------------------------------- paths

#[test]
fn paths_leaving_the_job_folder_symlinks_and_hard_links_are_refused() {
    let root = Root::new("paths");
    let outside = Root::new("outside");
    let secret = outside.p("secret.png");
    fs::write(&secret, png_bytes(&sprite())).unwrap();
    let _d = Proc::start(&root, &["--jobs", "1"]);
    let with_source = |s: &str| {
        let mut r = request("bresenham", 3);
        r["source"] = json!(s);
        r.to_string().into_bytes()
    };
    let png = png_bytes(&sprite());
    // (id, job.json, extra setup in tmp/<id> before the rename)
    type Setup = Box<dyn Fn(&std::path::Path)>;
    let secret2 = secret.clone();
    let secret3 = secret.clone();
    let outside_dir = outside.0.clone();
    let cases: Vec<(&str, Vec<u8>, Setup, &str)> = vec![
        (
            "absolute",
            with_source(secret.to_str().unwrap()),
            Box::new(|_| {}),
            "source",
        ),
        (
            "dotdot",
            with_source("../../outside.png"),
            Box::new(|_| {}),
            "source",
        ),
        (
            "symlink",
            with_source("link.png"),
            Box::new(move |d| std::os::unix::fs::symlink(&secret2, d.join("link.png")).unwrap()),
            "source",
        ),
        (
            "dirlink",
            with_source("sub/secret.png"),
            Box::new(move |d| std::os::unix::fs::symlink(&outside_dir, d.join("sub")).unwrap()),
            "source",
        ),
        (
            "hardlink",
            with_source("hard.png"),
            Box::new(move |d| fs::hard_link(&secret3, d.join("hard.png")).unwrap()),
            "source",
        ),
        (
            "masklink",
            {
                let mut r = request("bresenham", 3);
                r["features"] = json!({"mask": "../mask.png"});
                r.to_string().into_bytes()
            },
            Box::new(|_| {}),
            "features.mask",
        ),
        (
            "joblink",
            vec![],
            Box::new({
                let outside_job = outside.p("job.json");
                fs::write(&outside_job, request("bresenham", 3).to_string()).unwrap();
                move |d: &std::path::Path| {
                    fs::remove_file(d.join("job.json")).unwrap();
                    std::os::unix::fs::symlink(&outside_job, d.join("job.json")).unwrap()
                }
            }),
            "job.json",
        ),
    ];
    for (id, job, setup, _) in &cases {
        let tmp = root.p("tmp").join(id);
        fs::create_dir_all(&tmp).unwrap();
        fs::write(tmp.join("job.json"), job).unwrap();
        fs::write(tmp.join("sprite.png"), &png).unwrap();
        setup(&tmp);
        fs::rename(&tmp, root.p("new").join(id)).unwrap();
    }
    for (id, _, _, field) in &cases {
        let (state, dir) = wait_terminal(&root, id, TIMEOUT).expect("never ended");
        assert_eq!(state, "failed", "{id}");
        let e = error_of(&dir);
        assert_eq!(
            (e["kind"].as_str(), e["field"].as_str()),
            (Some("bad_request"), Some(*field)),
            "{id}: {e}"
        );
    }
    let e = error_of(&root.p("failed/hardlink"));
    assert!(e["message"].as_str().unwrap().contains("hard link"), "{e}");
    // Nothing outside was touched.
    assert_eq!(all_names(&outside.0), vec!["job.json", "secret.png"]);
}

#[test]
fn a_symlink_in_root_is_never_followed() {
    // new/<id> that is a symlink to a job folder elsewhere: refused as it
    // is (the link is moved, the folder it names is not touched).
    let root = Root::new("rootlink");
    let elsewhere = Root::new("elsewhere");
    for (n, b) in job_files(&request("bresenham", 3)) {
        fs::write(elsewhere.p(&n), b).unwrap();
    }
    let d = Proc::start(&root, &["--jobs", "1"]);
    std::os::unix::fs::symlink(&elsewhere.0, root.p("tmp/evil")).unwrap();
    fs::rename(root.p("tmp/evil"), root.p("new/evil")).unwrap();
    let (state, dir) = wait_terminal(&root, "evil", TIMEOUT).expect("never ended");
    assert_eq!(state, "failed");
    assert_eq!(error_of(&dir)["kind"], "bad_request");
    assert!(
        fs::symlink_metadata(dir.join("job"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert_eq!(all_names(&elsewhere.0), vec!["job.json", "sprite.png"]);
    drop(d);

    // A ROOT folder that is a symlink (results would land outside ROOT):
    // the daemon refuses to start and says why.
    let root2 = Root::new("rootlink2");
    let out = Root::new("rootlink2-out");
    fs::create_dir_all(root2.p("tmp")).unwrap();
    std::os::unix::fs::symlink(&out.0, root2.p("done")).unwrap();
    let mut p = Proc::spawn(&root2, &["--jobs", "1"]);
    let status = p.wait_exit(TIMEOUT).expect("the daemon did not exit");
    assert!(!status.success());
    let log = p.log_text();
    assert!(log.contains("done") && log.contains("symlink"), "{log}");
    assert!(all_names(&out.0).is_empty());
}

#[test]
fn a_job_folder_over_the_size_limit_is_too_large() {
    let root = Root::new("bigjob");
    let _d = Proc::start(&root, &["--jobs", "1", "--max-job-bytes", "100000"]);
    let mut files = job_files(&request("bresenham", 3));
    files.push(("padding.bin".into(), vec![0u8; 200_000]));
    drop_job(&root, "big", &files);
    drop_job(&root, "small", &job_files(&request("bresenham", 3)));
    let (state, dir) = wait_terminal(&root, "big", TIMEOUT).expect("never ended");
    assert_eq!(state, "failed");
    assert_eq!(error_of(&dir)["kind"], "too_large");
    let (state, _) = wait_terminal(&root, "small", TIMEOUT).expect("never ended");
    assert_eq!(state, "done");
}

/// Found while reviewing the client for this issue: `pixtween submit DIR`
/// followed symlinks while copying the job folder, so a folder holding a
/// link to itself (`a -> .`) was copied into itself level after level until
/// the kernel's symlink limit (40) stopped the copy with an error: the
/// submit failed (and with several such links the copy grows as a tree
/// before it fails). Symlinks are now copied as symlinks; the daemon judges
/// them (one leading out of the job folder is refused if a job names it).
#[test]
fn regression_submit_of_a_folder_with_symlink_loops_terminates() {
    let root = Root::new("looproot");
    let src = Root::new("loopsrc");
    for (n, b) in job_files(&request("bresenham", 3)) {
        fs::write(src.p(&n), b).unwrap();
    }
    std::os::unix::fs::symlink(".", src.p("a")).unwrap();
    std::os::unix::fs::symlink(".", src.p("b")).unwrap();
    std::os::unix::fs::symlink("sprite.png", src.p("alias.png")).unwrap();
    let mut child = Command::new(BIN)
        .args(["submit", "--id", "loops", "--root"])
        .arg(&root.0)
        .arg(&src.0)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let ended = wait_until(Duration::from_secs(20), || {
        child.try_wait().unwrap().is_some()
    });
    if !ended {
        let _ = child.kill();
        let _ = child.wait();
        panic!("pixtween submit did not finish on a folder with symlink loops");
    }
    assert!(child.wait().unwrap().success());
    let job = root.p("new/loops");
    assert_eq!(
        all_names(&job),
        vec!["a", "alias.png", "b", "job.json", "sprite.png"]
    );
    assert!(
        fs::symlink_metadata(job.join("a"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    // And the daemon runs it (the links stay inside the folder).
    let _d = Proc::start(&root, &["--jobs", "1"]);
    let (state, dir) = wait_terminal(&root, "loops", TIMEOUT).expect("never ended");
    harness::assert_done(state, &dir, "job");
}

/// Found by `kill_9_at_seeded_moments_over_20_jobs_then_restart_every_job_ends_once`
/// (one run in several): a daemon killed while publishing — results
/// already moved next to the job's files, owner record removed, final
/// rename to `done/` not done — left `cur/<id>` without an owner. The next
/// daemon re-queued it with the results still inside, and the job then
/// failed as `bad_request` ("may not hold `frame_0000.png`"). Re-queuing an
/// ownerless job now removes every name the daemon writes.
#[test]
fn regression_a_daemon_killed_while_publishing_leaves_a_job_that_reruns() {
    let root = Root::new("killpublish");
    let cur = root.p("cur/p1");
    fs::create_dir_all(&cur).unwrap();
    for (n, b) in job_files(&request("bresenham", 3)) {
        fs::write(cur.join(n), b).unwrap();
    }
    for n in [
        "frame_0000.png",
        "frame_0001.png",
        "result.json",
        "preview.gif",
    ] {
        fs::write(cur.join(n), b"from the killed daemon").unwrap();
    }
    let _d = Proc::start(&root, &["--jobs", "1", "--orphan-grace", "0.2"]);
    let (state, dir) = wait_terminal(&root, "p1", TIMEOUT).expect("never ended");
    harness::assert_done(state, &dir, "job");
    assert_eq!(frame_files(&dir), 4);
    assert_ne!(
        fs::read(dir.join("result.json")).unwrap(),
        b"from the killed daemon"
    );
}
