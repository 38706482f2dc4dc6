//! The long fuzz run (issue 6, part 4), outside the default test run:
//!
//! ```text
//! PIXTWEEN_FUZZ_SECS=600 cargo test --release -- --ignored fuzz
//! ```
//!
//! It runs the properties of `tests/props.rs` on fresh random inputs until
//! the time budget is spent (`PIXTWEEN_FUZZ_SECS`, default 600 s; the start
//! seed is `PIXTWEEN_FUZZ_SEED`, default 1, so a run is reproducible up to
//! where the time ran out): random tweens on larger sprites and longer
//! gaps, damaged requests, PNGs and Aseprite sheets, and whole job folders
//! (damaged `job.json`, sheets and images) through the daemon's job checks.
//! It prints how many cases of each kind ran and fails with the first few
//! failing inputs.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "support/checks.rs"]
mod checks;
#[path = "support/generate.rs"]
mod generate;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::{Duration, Instant};

use checks::{TempDir, check_png_bytes, check_request_text, check_sheet_text, check_tween_case};
use generate::{KINDS, Rng};
use pixtween::protocol::Limits;

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A job folder with a damaged `job.json` (plain or Aseprite) and its
/// files through the daemon's checks and conversion.
fn check_job_folder(r: &mut Rng, dir: &Path, pngs: &[Vec<u8>]) -> Result<(), String> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).unwrap();
    let aseprite = r.chance(0.5);
    let job = if aseprite {
        let job = r#"{"format": "pixtween/1-aseprite", "sheet": "sheet.json", "source_frame": 0,
            "frames": {"from": 0, "to": 2}, "method": "bresenham", "easing": "linear",
            "features": {"threshold": 40}}"#;
        let sheet = generate::valid_sheet(3);
        let sheet = if r.chance(0.7) {
            generate::mutate_text(r, &sheet)
        } else {
            sheet
        };
        std::fs::write(dir.join("sheet.json"), sheet).unwrap();
        let img = image::RgbaImage::from_fn(12, 3, |x, y| {
            image::Rgba(if (x + y) % 3 == 0 {
                generate::DARK
            } else {
                generate::FILLS[1]
            })
        });
        let mut png = std::io::Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png).unwrap();
        let mut png = png.into_inner();
        if r.chance(0.3) {
            png = generate::mutate_png(r, &png);
        }
        std::fs::write(dir.join("sheet.png"), png).unwrap();
        job.to_string()
    } else {
        std::fs::write(
            dir.join("sprite.png"),
            &pngs[r.below(pngs.len() as u64) as usize],
        )
        .unwrap();
        generate::VALID_REQUEST.to_string()
    };
    let job = if r.chance(0.8) {
        generate::mutate_text(r, &job)
    } else {
        job
    };
    std::fs::write(dir.join("job.json"), &job).unwrap();
    let limits = Limits {
        max_side: 256,
        max_pixels: 256 * 256,
        max_job_bytes: 1 << 20,
        ..Limits::default()
    };
    let res = catch_unwind(AssertUnwindSafe(|| {
        pixtween::daemon::job::prepare_limited(dir, &dir.join(".work"), &limits)
    }));
    res.map(|_| ()).map_err(|_| {
        format!(
            "job::prepare panicked on job.json {}",
            generate::show(job.as_bytes())
        )
    })
}

#[test]
#[ignore = "long fuzz run: PIXTWEEN_FUZZ_SECS=600 cargo test --release -- --ignored fuzz"]
fn fuzz_all_inputs_for_a_time_budget() {
    let budget = Duration::from_secs(env_u64("PIXTWEEN_FUZZ_SECS", 600));
    let start_seed = env_u64("PIXTWEEN_FUZZ_SEED", 1);
    let t0 = Instant::now();
    let dir = TempDir::new("fuzz");
    let pngs = checks::seed_pngs();
    let png_limits = Limits {
        max_side: 64,
        max_pixels: 64 * 64,
        ..Limits::default()
    };
    let mut failures: Vec<String> = Vec::new();
    let mut counts = [0u64; 5];
    let mut tweens_ok = 0usize;
    let mut case = 0u64;
    while t0.elapsed() < budget && failures.len() < 10 {
        let seed = start_seed.wrapping_mul(1_000_000_007).wrapping_add(case);
        let mut r = Rng::new(seed);
        let target = (case % 5) as usize;
        let res = match target {
            0 => {
                let kind = KINDS[(seed % KINDS.len() as u64) as usize];
                let (side, gap) = (r.range(4, 28) as u32, r.range(1, 10) as u32);
                check_tween_case(seed, kind, side, gap).map(|n| tweens_ok += n)
            }
            1 => {
                let text = match r.below(3) {
                    0 => generate::json_soup(&mut r, 60),
                    _ => {
                        let mut t = generate::mutate_text(&mut r, generate::VALID_REQUEST);
                        for _ in 0..r.below(4) {
                            t = generate::mutate_text(&mut r, &t);
                        }
                        t
                    }
                };
                check_request_text(&text, &Limits::default())
            }
            2 => {
                let seed_png = pngs[r.below(pngs.len() as u64) as usize].clone();
                let mut bytes = generate::mutate_png(&mut r, &seed_png);
                for _ in 0..r.below(3) {
                    bytes = generate::mutate_png(&mut r, &bytes);
                }
                check_png_bytes(&dir.0, &bytes, &png_limits)
            }
            3 => {
                let sheet = generate::valid_sheet(1 + r.below(4) as usize);
                let mut t = generate::mutate_text(&mut r, &sheet);
                for _ in 0..r.below(4) {
                    t = generate::mutate_text(&mut r, &t);
                }
                check_sheet_text(&t)
            }
            _ => check_job_folder(&mut r, &dir.0.join("job"), &pngs),
        };
        counts[target] += 1;
        if let Err(e) = res {
            eprintln!("FUZZ FAILURE (seed {seed}):\n{e}\n");
            failures.push(format!("seed {seed}: {e}"));
        }
        case += 1;
    }
    eprintln!(
        "fuzz: {case} cases in {:.0} s (start seed {start_seed}): tweens {} ({tweens_ok} method runs succeeded), requests {}, PNGs {}, sheets {}, job folders {}; {} failures",
        t0.elapsed().as_secs_f64(),
        counts[0],
        counts[1],
        counts[2],
        counts[3],
        counts[4],
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{} failures; first: {}",
        failures.len(),
        failures[0]
    );
}
