//! Sealed job folders (issue 19): a hostile client swaps a job's
//! `sprite.png` between a plain file and a symlink to a PNG outside the job
//! folder, as fast as it can, while the jobs are queued and running. The
//! daemon opens every file beneath the job folder's handle with symlinks
//! refused (`src/protocol/sealed.rs`), so no result may ever hold the
//! outside file's pixels, and a job that met the symlink fails with a
//! clear `bad_request` naming it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/harness.rs"]
mod harness;

use std::fs;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use harness::{Proc, Root, TIMEOUT, drop_job, error_of, png_bytes, request, sprite, wait_terminal};

/// The outside file: the job's sprite recoloured (same shape, so a job
/// that read it would succeed), with a colour the job's sprite never has.
const OUTSIDE: [u8; 4] = [0xff, 0x00, 0xff, 255];

fn outside_sprite() -> image::RgbaImage {
    let mut img = sprite();
    for p in img.pixels_mut() {
        if p.0[3] != 0 {
            p.0 = OUTSIDE;
        }
    }
    img
}

#[test]
fn a_source_swapped_for_an_outside_symlink_in_a_loop_never_leaks_into_done() {
    let root = Root::new("swaprace");
    let outside = Root::new("swapoutside");
    let secret = outside.p("secret.png");
    fs::write(&secret, png_bytes(&outside_sprite())).unwrap();
    let inside = png_bytes(&sprite());
    let _d = Proc::start(&root, &["--jobs", "2"]);

    let stop = Arc::new(AtomicBool::new(false));
    let swaps = Arc::new(AtomicU64::new(0));
    let swapper = {
        let (stop, swaps) = (stop.clone(), swaps.clone());
        let (new, cur, tmp) = (root.p("new"), root.p("cur"), root.p("tmp"));
        let (secret, inside) = (secret.clone(), inside.clone());
        thread::spawn(move || {
            let mut n = 0u64;
            while !stop.load(Ordering::SeqCst) {
                let dirs: Vec<_> = [&new, &cur]
                    .iter()
                    .filter_map(|d| fs::read_dir(d).ok())
                    .flat_map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.path()))
                    .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
                    .collect();
                if dirs.is_empty() {
                    thread::yield_now();
                }
                for d in dirs {
                    // Made outside the job folder and renamed in, so the
                    // job only ever holds job.json and sprite.png.
                    n += 1;
                    let link = tmp.join(format!(".l{n}"));
                    let _ = std::os::unix::fs::symlink(&secret, &link);
                    if fs::rename(&link, d.join("sprite.png")).is_err() {
                        let _ = fs::remove_file(&link);
                        continue;
                    }
                    let plain = tmp.join(format!(".p{n}"));
                    let _ = fs::write(&plain, &inside);
                    if fs::rename(&plain, d.join("sprite.png")).is_err() {
                        let _ = fs::remove_file(&plain);
                    }
                    swaps.fetch_add(1, Ordering::Relaxed);
                }
            }
        })
    };

    let ids: Vec<String> = (0..60).map(|i| format!("s{i:02}")).collect();
    let t0 = Instant::now();
    for id in &ids {
        let req = request("nearest", 2);
        drop_job(
            &root,
            id,
            &[
                ("job.json".into(), req.to_string().into_bytes()),
                ("sprite.png".into(), inside.clone()),
            ],
        );
        thread::sleep(Duration::from_millis(15));
    }
    let mut ended = Vec::new();
    for id in &ids {
        ended.push(wait_terminal(&root, id, TIMEOUT).unwrap_or_else(|| panic!("{id} never ended")));
    }
    stop.store(true, Ordering::SeqCst);
    swapper.join().unwrap();
    let elapsed = t0.elapsed();

    let (mut done, mut refused) = (0, 0);
    for (id, (state, dir)) in ids.iter().zip(&ended) {
        if *state == "done" {
            done += 1;
            let frames: Vec<_> = fs::read_dir(dir)
                .unwrap()
                .filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| {
                    p.extension().is_some_and(|x| x == "png")
                        && p.file_name()
                            .unwrap()
                            .to_string_lossy()
                            .starts_with("frame_")
                })
                .collect();
            assert_eq!(frames.len(), 3, "{id}");
            for f in frames {
                let img = image::open(&f).unwrap().to_rgba8();
                assert!(
                    !img.pixels().any(|p| p.0 == OUTSIDE),
                    "{id}: {} holds the outside file's pixels",
                    f.display()
                );
            }
        } else {
            refused += 1;
            let e = error_of(dir);
            let msg = e["message"].as_str().unwrap_or_default();
            assert_eq!(e["kind"], "bad_request", "{id}: {e}");
            assert!(
                msg.contains("symlink") && msg.contains("sprite.png"),
                "{id}: {e}"
            );
        }
    }
    println!(
        "swap race: {} swaps over {} jobs in {:.1} s: {done} done (none with outside pixels), {refused} refused (symlink)",
        swaps.load(Ordering::Relaxed),
        ids.len(),
        elapsed.as_secs_f64()
    );
    assert!(swaps.load(Ordering::Relaxed) > 0);
    // The outside file was never touched.
    assert_eq!(fs::read(&secret).unwrap(), png_bytes(&outside_sprite()));
}
