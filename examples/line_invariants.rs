//! `cargo run --release --example line_invariants -- SPRITE_DIR`: for each
//! motion of the quality report, how many frames of method `optimized` have
//! lines that fail the optimizer's own structure check
//! (`optimize::check_invariants`: every line connected, at its junctions,
//! no 2×2 block of line pixels), and the first failure of each kind. A
//! measuring tool: it panics on bad input.

#![allow(clippy::unwrap_used)]
use std::collections::BTreeMap;

use pixtween::optimize::{Topology, check_invariants};
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::{nod_input, scale_input, turn_input};
use pixtween::raster::io::read_png;

fn main() {
    let dir = std::env::args().nth(1).unwrap();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "png"));
    files.sort();
    for motion in ["turn", "nod", "grow", "squash"] {
        let (mut frames, mut failing, mut sprites) = (0, 0, 0);
        let mut kinds: BTreeMap<String, usize> = BTreeMap::new();
        for f in &files {
            let s = read_png(f, &Default::default()).unwrap();
            let m = if std::env::var_os("BRESENHAM").is_some() {
                Method::Bresenham
            } else {
                Method::Optimized
            };
            let input = match motion {
                "turn" => turn_input(&s, 30f64.to_radians(), 7, m),
                "nod" => nod_input(&s, 30f64.to_radians(), 7, m),
                "grow" => scale_input(&s, 1.5, 1.5, 7, m),
                _ => scale_input(&s, 1.3, 0.7, 7, m),
            };
            let t = tween(&input, &no_progress).unwrap();
            let topology = Topology::new(&t.features);
            let lines = t.lines.as_ref().unwrap();
            let mut bad = 0;
            for (n, fl) in lines.frames.iter().enumerate() {
                frames += 1;
                if let Err(e) = check_invariants(fl, &topology) {
                    if std::env::var_os("VERBOSE").is_some() {
                        let name = f.file_name().unwrap().to_string_lossy();
                        println!("    {motion} {name} frame {n}: {e}");
                    }
                    bad += 1;
                    let kind: String = e
                        .split(|c: char| c.is_ascii_digit() || c == '(')
                        .filter(|w| !w.trim().is_empty())
                        .collect::<Vec<_>>()
                        .join("#");
                    *kinds.entry(kind).or_default() += 1;
                }
            }
            if bad > 0 {
                sprites += 1;
                println!(
                    "  {motion} {}: {bad} frames",
                    f.file_name().unwrap().to_string_lossy()
                );
            }
            failing += bad;
        }
        println!("{motion}: {failing} of {frames} frames fail, on {sprites} sprites; {kinds:?}");
    }
}
