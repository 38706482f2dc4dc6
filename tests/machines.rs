//! Daemons on several machines sharing one ROOT (issue 19): a job's owner
//! of another pid realm (another machine, or another PID namespace) is
//! judged by its lease only (`src/daemon/owner.rs`).
//!
//! * two daemons in separate PID namespaces (`unshare --pid --fork
//!   --mount-proc`, as root) — the second never takes a running job of
//!   the first, and takes it over after the lease bound once the first is
//!   killed; skipped, saying so, where `unshare` is not allowed;
//! * two daemons "on different machines" through the test seam
//!   `PIXTWEEN_TEST_MACHINE_ID`: many jobs, each done exactly once;
//! * a killed (-9) owner's job taken over only after the lease bound.
//!
//! Leases are renewed every 0.1 s here (`watch --lease 0.1`), so the
//! bound is 1 s.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/harness.rs"]
mod harness;

use std::fs;
use std::process::{Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use harness::{BIN, Proc, Root, TIMEOUT, drop_job, job_files, request, wait_terminal, wait_until};

const RENEW: &str = "0.1";
const BOUND: Duration = Duration::from_secs(1);
/// The slow-write seam (`src/raster/io.rs`): ms before every file written.
const SLOW: &str = "PIXTWEEN_TEST_SLOW_WRITE_MS";
const SLOW_MS: &str = "20";

fn ends(root: &Root, id: &str) -> usize {
    ["done", "failed"]
        .iter()
        .filter(|t| root.p(t).join(id).exists())
        .count()
}

fn owned(root: &Root, id: &str) -> bool {
    root.p("cur").join(id).join(".pixtween/owner.json").exists()
}

/// Waits for `text` in a daemon's log.
fn wait_log(p: &Proc, text: &str, timeout: Duration) -> bool {
    wait_until(timeout, || p.log_text().contains(text))
}

/// `pixtween watch` started with `envs`, waiting for its "serving" line
/// (daemon.json is shared by the daemons, so it cannot tell them apart).
fn start(root: &Root, envs: &[(&str, &str)]) -> Proc {
    let p = Proc::spawn_env(root, &["--jobs", "2", "--lease", RENEW], envs);
    assert!(
        wait_log(&p, "serving", TIMEOUT),
        "daemon did not start: {}",
        p.log_text()
    );
    p
}

#[test]
fn two_daemons_on_different_machines_run_each_of_many_jobs_once() {
    let root = Root::new("twomachines");
    let a = start(&root, &[("PIXTWEEN_TEST_MACHINE_ID", "machine-a")]);
    let b = start(&root, &[("PIXTWEEN_TEST_MACHINE_ID", "machine-b")]);
    let ids: Vec<String> = (0..40).map(|i| format!("m{i:02}")).collect();
    for (i, id) in ids.iter().enumerate() {
        drop_job(
            &root,
            id,
            &job_files(&request("bresenham", 4 + (i as u32 * 7) % 30)),
        );
    }
    for id in &ids {
        let (state, dir) = wait_terminal(&root, id, TIMEOUT).expect("never ended");
        harness::assert_done(state, &dir, id);
    }
    thread::sleep(BOUND + Duration::from_millis(500)); // a duplicate would show now
    let (la, lb) = (a.log_text(), b.log_text());
    for id in &ids {
        assert_eq!(ends(&root, id), 1, "{id}");
        assert!(!root.p("new").join(id).exists() && !root.p("cur").join(id).exists());
    }
    let count = |log: &str| log.matches(": done frames=").count();
    let (na, nb) = (count(&la), count(&lb));
    println!("two fake machines: {na} + {nb} jobs of {}", ids.len());
    assert_eq!(na + nb, ids.len(), "{la}\n{lb}");
    assert!(na > 0 && nb > 0, "both daemons work: {na}/{nb}");
    assert!(
        !la.contains("re-queued") && !lb.contains("re-queued"),
        "{la}\n{lb}"
    );
}

/// Kills `victim` (-9) while it runs `id`, with `taker` watching, and
/// checks that `taker` takes the job over only after the lease bound and
/// that it ends once. Returns the takeover time after the kill.
fn take_over_after_kill(root: &Root, id: &str, mut victim: Proc, taker: &Proc) -> Duration {
    // While the owner lives, its job is never taken, for well over a bound.
    thread::sleep(BOUND + Duration::from_millis(500));
    assert!(
        owned(root, id),
        "the job ended too soon to be killed: make it longer"
    );
    assert!(
        !taker.log_text().contains("re-queued"),
        "{}",
        taker.log_text()
    );
    victim.kill9();
    let killed = Instant::now();
    assert!(
        wait_log(taker, &format!("job {id}: re-queued"), TIMEOUT),
        "never taken over: {}",
        taker.log_text()
    );
    let took = killed.elapsed();
    let (state, dir) = wait_terminal(root, id, TIMEOUT).expect("never ended");
    harness::assert_done(state, &dir, "job");
    thread::sleep(Duration::from_millis(300));
    assert_eq!(ends(root, id), 1);
    let log = taker.log_text();
    assert!(log.contains("lease expired"), "{log}");
    // The last renewal came at most one period before the kill.
    assert!(
        took + Duration::from_millis(100) >= BOUND,
        "taken over {took:?} after the kill, before the lease bound {BOUND:?}"
    );
    assert!(took < BOUND + Duration::from_secs(3), "{took:?}");
    took
}

#[test]
fn a_killed_owner_on_another_machine_is_taken_over_only_after_its_lease() {
    let root = Root::new("leasekill");
    // A slow disk for the victim only: its job is still running when it is
    // killed, however fast the machine (the taker writes at full speed).
    let a = start(
        &root,
        &[("PIXTWEEN_TEST_MACHINE_ID", "machine-a"), (SLOW, SLOW_MS)],
    );
    drop_job(&root, "long", &job_files(&request("bresenham", 600)));
    assert!(wait_until(TIMEOUT, || owned(&root, "long")));
    let b = start(&root, &[("PIXTWEEN_TEST_MACHINE_ID", "machine-b")]);
    let took = take_over_after_kill(&root, "long", a, &b);
    println!(
        "fake machines: taken over {:.2} s after kill -9 (bound {BOUND:?})",
        took.as_secs_f64()
    );
}

/// The daemon in its own PID namespace, as another host's daemon sees it:
/// its pid (1 there) means nothing outside. `--kill-child`: killing the
/// `unshare` process kills the daemon.
fn start_in_pid_namespace(root: &Root) -> Proc {
    let log = std::env::temp_dir().join(format!(
        "pixtween-ns-log-{}-{}.txt",
        std::process::id(),
        root.0.file_name().unwrap().to_string_lossy()
    ));
    let child = Command::new("unshare")
        .args(["--pid", "--fork", "--kill-child", "--mount-proc"])
        .arg(BIN)
        .arg("watch")
        .arg(&root.0)
        .args(["--rescan", "0.25", "--jobs", "2", "--lease", RENEW])
        .env_remove("PIXTWEEN_TEST_MACHINE_ID")
        .env(SLOW, SLOW_MS)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let p = Proc { child, log };
    assert!(wait_log(&p, "serving", TIMEOUT), "{}", p.log_text());
    p
}

fn unshare_works() -> bool {
    Command::new("unshare")
        .args(["--pid", "--fork", "--mount-proc", "true"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

#[test]
fn daemons_in_separate_pid_namespaces_share_jobs_by_lease() {
    if !unshare_works() {
        println!(
            "SKIPPED: `unshare --pid --fork --mount-proc` is not allowed here (needs root); the fake machine ids above stand in"
        );
        return;
    }
    let root = Root::new("pidns");
    let a = start_in_pid_namespace(&root);
    drop_job(&root, "nslong", &job_files(&request("bresenham", 600)));
    assert!(wait_until(TIMEOUT, || owned(&root, "nslong")));
    let owner: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(root.p("cur/nslong/.pixtween/owner.json")).unwrap(),
    )
    .unwrap();
    // Same machine id and host, another PID namespace: another realm.
    let b = start(&root, &[]);
    println!(
        "owner in the namespace: pid {} realm {}",
        owner["pid"], owner["realm"]
    );
    let took = take_over_after_kill(&root, "nslong", a, &b);
    println!(
        "PID namespaces (unshare): taken over {:.2} s after kill -9 (bound {BOUND:?})",
        took.as_secs_f64()
    );
}
