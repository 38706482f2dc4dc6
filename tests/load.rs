//! Load on the daemon (issue 6, part 6), a benchmark-like run outside the
//! default test run:
//!
//! ```text
//! cargo test --release --test load -- --ignored --nocapture
//! ```
//!
//! 200 jobs (16×16 sprite, method `bresenham`, 9 frames) from 4 concurrent
//! clients, each running `pixtween submit` 50 times, against one `pixtween
//! watch`. Every job must end in `done/` exactly once, and the daemon's
//! heartbeat (`daemon.json`, rewritten every second) must never be older
//! than 2 s while it works. Prints the wall time, jobs per second, the
//! oldest heartbeat seen and the daemon's peak RSS (`VmHWM`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/harness.rs"]
mod harness;

use std::fs;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use harness::{BIN, Proc, Root, all_names, frame_files, png_bytes, request, sprite};
use serde_json::Value;

const CLIENTS: usize = 4;
const PER_CLIENT: usize = 50;

fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_millis() as u64
}

fn status_kb(pid: u32, key: &str) -> Option<u64> {
    let text = fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[test]
#[ignore = "load benchmark: cargo test --release --test load -- --ignored --nocapture"]
fn load_200_jobs_from_4_concurrent_submit_clients() {
    let root = Root::new("load");
    let src = Root::new("load-src");
    fs::write(src.p("sprite.png"), png_bytes(&sprite())).unwrap();
    fs::write(src.p("walk.json"), request("bresenham", 8).to_string()).unwrap();
    let d = Proc::start(&root, &[]);
    let pid = d.child.id();

    // Heartbeat watcher: the oldest beat seen, sampled every 20 ms.
    let stop = Arc::new(AtomicBool::new(false));
    let oldest = Arc::new(AtomicU64::new(0));
    let watcher = {
        let (stop, oldest, dj) = (stop.clone(), oldest.clone(), root.p("daemon.json"));
        thread::spawn(move || {
            while !stop.load(Ordering::SeqCst) {
                if let Some(beat) = fs::read_to_string(&dj)
                    .ok()
                    .and_then(|t| serde_json::from_str::<Value>(&t).ok())
                    .and_then(|v| v["beat_unix_ms"].as_u64())
                {
                    oldest.fetch_max(now_ms().saturating_sub(beat), Ordering::SeqCst);
                }
                thread::sleep(Duration::from_millis(20));
            }
        })
    };

    let t0 = Instant::now();
    let clients: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (root, input) = (root.0.clone(), src.p("walk.json"));
            thread::spawn(move || {
                for i in 0..PER_CLIENT {
                    let out = Command::new(BIN)
                        .args(["submit", "--id", &format!("c{c}-{i:03}"), "--root"])
                        .arg(&root)
                        .arg(&input)
                        .output()
                        .unwrap();
                    assert!(
                        out.status.success(),
                        "client {c} job {i}: {}",
                        String::from_utf8_lossy(&out.stderr)
                    );
                }
            })
        })
        .collect();
    for c in clients {
        c.join().unwrap();
    }
    let submitted = t0.elapsed();
    let total = CLIENTS * PER_CLIENT;
    let all_ended = harness::wait_until(Duration::from_secs(300), || {
        all_names(&root.p("done")).len() + all_names(&root.p("failed")).len() >= total
    });
    let elapsed = t0.elapsed();
    thread::sleep(Duration::from_millis(300));
    stop.store(true, Ordering::SeqCst);
    watcher.join().unwrap();
    let hwm = status_kb(pid, "VmHWM:");
    let rss = status_kb(pid, "VmRSS:");
    assert!(all_ended, "not every job ended: {}", d.log_text());

    let done = all_names(&root.p("done"));
    let failed = all_names(&root.p("failed"));
    let oldest = oldest.load(Ordering::SeqCst);
    eprintln!(
        "load: {total} jobs from {CLIENTS} clients: submitted in {:.2} s, all ended in {:.2} s ({:.1} jobs/s); done {}, failed {}; oldest heartbeat {oldest} ms; daemon peak RSS (VmHWM) {} KiB, RSS at end {} KiB",
        submitted.as_secs_f64(),
        elapsed.as_secs_f64(),
        total as f64 / elapsed.as_secs_f64(),
        done.len(),
        failed.len(),
        hwm.map_or("?".into(), |v| v.to_string()),
        rss.map_or("?".into(), |v| v.to_string()),
    );
    assert!(failed.is_empty(), "failed: {failed:?}");
    assert_eq!(done.len(), total, "lost or extra jobs: {done:?}");
    for c in 0..CLIENTS {
        for i in 0..PER_CLIENT {
            let dir = root.p("done").join(format!("c{c}-{i:03}"));
            assert_eq!(frame_files(&dir), 9, "{}", dir.display());
        }
    }
    for dir in ["new", "cur", "tmp"] {
        assert!(all_names(&root.p(dir)).is_empty(), "{dir}/ not empty");
    }
    assert!(oldest <= 2000, "the heartbeat was {oldest} ms old");
}
