//! `cargo run --release --example blinks -- DIR`: where the one-frame
//! blinks of method `optimized` are (issue 15), per sprite of `DIR` on the
//! quality report's 30° turn and nod: whole-sprite blinks split by what the
//! pixel is in the three frames (on a near-black outline line, on a line the
//! structure pass added in another colour, or fill only), and the added
//! lines' own broken pieces and L corners (their colours as the outline),
//! and the quality report's outline flicker (blinks of the outline mask)
//! on a pixel of an optimizer line in one of the three frames or elsewhere.
//!
//! `… -- --work`: the optimizer's line evaluations on the demo tween, the
//! forward pass and the refinement sweeps apart (a deterministic measure of
//! work), and the sequence objective after each.
//!
//! `… -- SPRITE.png OUT.png [FIRST LAST]`: the turn's frames (all, or
//! `FIRST..=LAST`) side by side, 6×, every blinking pixel of an in-between
//! frame marked by a magenta frame; `BLINKS_CROP="X Y W H"` shows only
//! that box, 10×.
//!
//! `… -- --variants DIR OUT_DIR`: every sprite of `DIR` flipped left to
//! right and recoloured (R, G, B → G, B, R on every opaque colour, so a
//! colour's darkness, its max channel, is kept), written to `OUT_DIR` for
//! `pixtween quality OUT_DIR` (sprites not tuned on). A development tool:
//! it panics on bad input.

#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
use pixtween::geom::Pixel;
use pixtween::lines::FeatureSource;
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::{Outline, count_sequence, nod_input, turn_input};
use pixtween::raster::{Rgba, Sprite, is_opaque};

fn read(p: &std::path::Path) -> Sprite {
    pixtween::raster::io::read_png(p, &Default::default()).unwrap()
}

fn key(c: Rgba) -> Rgba {
    if is_opaque(c) { c } else { [0; 4] }
}

struct Run {
    frames: Vec<Sprite>,
    /// Per frame: 0 fill, 1 outline line, 2 added line.
    kind: Vec<Vec<u8>>,
    added_colours: Vec<Rgba>,
    /// The optimizer's stillness step (line-mask blinks before, after,
    /// moves, rejected: illegal, reach, shape).
    still: [usize; 6],
    /// Blinks removed, the energy they cost, energy rejections.
    cost: (usize, f64, usize),
    /// The quality report's outline flicker (blinks of the outline mask):
    /// on a pixel of an optimizer line in one of the three frames, and
    /// elsewhere (dark fill).
    flicker: [usize; 2],
}

fn run(sprite: &Sprite, turn: bool) -> Run {
    let angle = 30f64.to_radians();
    let input = if turn {
        turn_input(sprite, angle, 7, Method::Optimized)
    } else {
        nod_input(sprite, angle, 7, Method::Optimized)
    };
    let t = tween(&input, &no_progress).unwrap();
    let st = &t.optimize_trace.as_ref().unwrap().stillness;
    let still = [
        st.blinks_before,
        st.blinks_after,
        st.moves,
        st.rejected_illegal,
        st.rejected_reach,
        st.rejected_shape,
    ];
    let cost = (st.blinks_removed, st.energy_added, st.rejected_energy);
    let added = pixtween::fill::steady::added_lines(sprite, &t.features);
    let mut added_colours: Vec<Rgba> = (t.features.lines.iter().zip(&added))
        .filter(|(_, a)| **a)
        .flat_map(|(l, _)| l.pixels.iter().map(|p| sprite.get(*p)))
        .collect();
    added_colours.sort_unstable();
    added_colours.dedup();
    let frames: Vec<Sprite> = t.frames.into_iter().map(|f| f.image).collect();
    let (w, h) = (frames[0].width() as i32, frames[0].height() as i32);
    let outline = Outline::of_source(sprite, &FeatureSource::Auto).unwrap();
    let seq = t.lines.unwrap();
    let kind: Vec<Vec<u8>> = seq
        .frames
        .iter()
        .map(|f| {
            let mut k = vec![0u8; (w * h) as usize];
            for (l, a) in f.lines.iter().zip(&added) {
                for p in &l.pixels {
                    if p.x >= 0 && p.y >= 0 && p.x < w && p.y < h {
                        let i = (p.y * w + p.x) as usize;
                        k[i] = k[i].max(if *a { 2 } else { 1 });
                    }
                }
            }
            k
        })
        .collect();
    let dark: Vec<Vec<bool>> = frames
        .iter()
        .map(|f| f.pixels().iter().map(|c| outline.is_dark(*c)).collect())
        .collect();
    let mut flicker = [0; 2];
    for n in 1..frames.len() - 1 {
        for i in 0..dark[n].len() {
            if dark[n - 1][i] == dark[n + 1][i] && dark[n][i] != dark[n - 1][i] {
                let line = (n - 1..=n + 1).any(|k| kind[k][i] > 0);
                flicker[usize::from(!line)] += 1;
            }
        }
    }
    Run {
        frames,
        kind,
        added_colours,
        still,
        cost,
        flicker,
    }
}

/// Blinks per class (fill, outline line, added line) and the blink mask
/// of each frame.
fn blinks(r: &Run) -> ([usize; 3], Vec<Vec<bool>>) {
    let mut by = [0; 3];
    let mut masks = vec![vec![false; r.frames[0].pixels().len()]; r.frames.len()];
    for n in 1..r.frames.len() - 1 {
        let (a, b, c) = (
            r.frames[n - 1].pixels(),
            r.frames[n].pixels(),
            r.frames[n + 1].pixels(),
        );
        for i in 0..a.len() {
            if key(a[i]) == key(c[i]) && key(b[i]) != key(a[i]) {
                masks[n][i] = true;
                let k = r.kind[n - 1][i].max(r.kind[n][i]).max(r.kind[n + 1][i]);
                by[k as usize] += 1;
            }
        }
    }
    (by, masks)
}

fn report(dir: &std::path::Path) {
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    files.sort();
    for turn in [true, false] {
        let mut total = [0usize; 3];
        let (mut broken, mut corners) = (0, 0);
        let mut still = [0usize; 6];
        let mut cost = (0usize, 0f64, 0usize);
        let mut flicker = [0usize; 2];
        println!("{}", if turn { "turn" } else { "nod" });
        for f in &files {
            let s = read(f);
            let r = run(&s, turn);
            let (by, _) = blinks(&r);
            let (b, l) = if r.added_colours.is_empty() {
                (0, 0)
            } else {
                let o = Outline {
                    threshold: None,
                    colours: r.added_colours.clone(),
                };
                let c = count_sequence(&s, &r.frames, &o).unwrap();
                (c.broken(), c.total_l_corners())
            };
            for k in 0..3 {
                total[k] += by[k];
            }
            for k in 0..6 {
                still[k] += r.still[k];
            }
            cost.0 += r.cost.0;
            cost.1 += r.cost.1;
            cost.2 += r.cost.2;
            broken += b;
            corners += l;
            flicker[0] += r.flicker[0];
            flicker[1] += r.flicker[1];
            println!(
                "  {:28} blinks fill {:4} outline-line {:4} added-line {:4}; added lines: broken {:3} L {:4}; flicker line {:4} fill {:4}",
                f.file_name().unwrap().to_string_lossy(),
                by[0],
                by[1],
                by[2],
                b,
                l,
                r.flicker[0],
                r.flicker[1]
            );
        }
        println!(
            "  total blinks fill {} outline-line {} added-line {}; added lines: broken {} L {}; outline flicker on lines {} elsewhere {}",
            total[0], total[1], total[2], broken, corners, flicker[0], flicker[1]
        );
        println!(
            "  stillness step: line-mask blinks {} -> {}, {} moves; rejected: illegal {}, reach {}, shape {}",
            still[0], still[1], still[2], still[3], still[4], still[5]
        );
        println!(
            "  stillness cost: {} blinks removed for {:.3} of the sequence objective ({:.4} a blink); {} rejected by the price",
            cost.0,
            cost.1,
            cost.1 / cost.0.max(1) as f64,
            cost.2
        );
    }
}

fn sheet(sprite: &std::path::Path, out: &std::path::Path, frames: Option<(usize, usize)>) {
    let s = read(sprite);
    let r = run(&s, true);
    let (_, masks) = blinks(&r);
    if let Ok(dir) = std::env::var("BLINKS_FRAMES") {
        for (k, f) in r.frames.iter().enumerate() {
            let p = std::path::Path::new(&dir).join(format!("{k}.png"));
            pixtween::raster::io::write_png_atomic(&p, f).unwrap();
        }
    }
    let (fw, fh) = (r.frames[0].width() as i32, r.frames[0].height() as i32);
    // `BLINKS_CROP="X Y W H"`: only that box of each frame, 10×.
    let crop: Option<Vec<i32>> = std::env::var("BLINKS_CROP")
        .ok()
        .map(|c| c.split_whitespace().map(|v| v.parse().unwrap()).collect());
    let (x0, y0, w, h, z) = match crop.as_deref() {
        Some(&[x, y, w, h]) => (x, y, w.min(fw - x), h.min(fh - y), 10),
        _ => (0, 0, fw, fh, 6),
    };
    let (k0, k1) = frames.unwrap_or((0, r.frames.len() - 1));
    let k1 = k1.min(r.frames.len() - 1);
    let n = (k1 + 1).saturating_sub(k0) as i32;
    let mut img = Sprite::new(((w * z + 4) * n) as u32, (h * z) as u32);
    for p in img.positions().collect::<Vec<_>>() {
        img.set(p, [230, 230, 230, 255]);
    }
    for j in 0..n {
        let k = j + k0 as i32;
        for y in 0..h {
            for x in 0..w {
                let i = ((y + y0) * fw + x + x0) as usize;
                let c = r.frames[k as usize].pixels()[i];
                let c = if is_opaque(c) {
                    c
                } else {
                    [255, 255, 255, 255]
                };
                let mark = masks[k as usize][i];
                for dy in 0..z {
                    for dx in 0..z {
                        let t = z / 6;
                        let edge = dx <= t || dy <= t || dx >= z - 1 - t || dy >= z - 1 - t;
                        let v = if mark && edge { [255, 0, 255, 255] } else { c };
                        img.set(Pixel::new(j * (w * z + 4) + x * z + dx, y * z + dy), v);
                    }
                }
            }
        }
    }
    pixtween::raster::io::write_png_atomic(out, &img).unwrap();
}

fn variants(dir: &std::path::Path, out: &std::path::Path) {
    std::fs::create_dir_all(out).unwrap();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|e| e != "png") {
            continue;
        }
        let s = read(&p);
        let (w, h) = (s.width() as i32, s.height() as i32);
        let mut v = Sprite::new(s.width(), s.height());
        for y in 0..h {
            for x in 0..w {
                let c = s.get(Pixel::new(w - 1 - x, y));
                v.set(Pixel::new(x, y), [c[1], c[2], c[0], c[3]]);
            }
        }
        pixtween::raster::io::write_png_atomic(&out.join(p.file_name().unwrap()), &v).unwrap();
    }
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    match a.len() {
        2 if a[1] == "--work" => {
            let t = tween(&pixtween::demo::input(Method::Optimized), &no_progress).unwrap();
            let tr = t.optimize_trace.unwrap();
            let f: usize = tr.frames.iter().map(|f| f.line_evaluations).sum();
            let r: usize = tr.refinement.iter().map(|f| f.line_evaluations).sum();
            println!(
                "demo: line evaluations forward {f} refinement {r} ({} sweeps, {} frame refinements); sequence energy {:?}",
                tr.sweeps,
                tr.refinement.len(),
                tr.sequence_energy
            );
            let st = &tr.stillness;
            println!(
                "demo: stillness step {} candidate energies, {} moves, line-mask blinks {} -> {}, energy {} -> {}",
                st.evaluations,
                st.moves,
                st.blinks_before,
                st.blinks_after,
                st.energy_before,
                st.energy_after
            );
        }
        2 => report(std::path::Path::new(&a[1])),
        3 => sheet(
            std::path::Path::new(&a[1]),
            std::path::Path::new(&a[2]),
            None,
        ),
        5 => sheet(
            std::path::Path::new(&a[1]),
            std::path::Path::new(&a[2]),
            Some((a[3].parse().unwrap(), a[4].parse().unwrap())),
        ),
        4 if a[1] == "--variants" => {
            variants(std::path::Path::new(&a[2]), std::path::Path::new(&a[3]))
        }
        _ => panic!(
            "usage: blinks DIR | blinks SPRITE.png OUT.png [FIRST LAST] | blinks --variants DIR OUT"
        ),
    }
}
