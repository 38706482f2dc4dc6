//! `cargo run --release --example scale_look -- SPRITE.png grow|squash OUT_DIR`:
//! where the L corners and 2×2 dark blocks of the quality report's scale
//! motions (issue 17) are. For `nearest` and `optimized` it writes, per
//! frame, the frame and a map of it side by side (8×): outline pixels that
//! are line pixels grey, other dark (fill) pixels brown, L corners red on a
//! line, magenta in the fill, orange where a line meets fill, and pixels of
//! 2×2 dark blocks with a blue dot; and it prints the counts per class. A
//! diagnosis tool: it panics on bad input.

#![allow(clippy::unwrap_used)]
use std::collections::HashSet;

use pixtween::geom::Pixel;
use pixtween::lines::FeatureSource;
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::{Outline, scale_input};
use pixtween::raster::io::{read_png, write_png_atomic};
use pixtween::raster::warp::inverse_map;
use pixtween::raster::{Rgba, Sprite};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sprite = read_png(std::path::Path::new(&a[1]), &Default::default()).unwrap();
    let (sx, sy) = if a[2] == "grow" {
        (1.5, 1.5)
    } else {
        (1.3, 0.7)
    };
    let out = std::path::Path::new(&a[3]);
    std::fs::create_dir_all(out).unwrap();
    let outline = Outline::of_source(&sprite, &FeatureSource::Auto).unwrap();
    let features = pixtween::lines::extract(&sprite, &FeatureSource::Auto).unwrap();
    for method in [Method::Nearest, Method::Optimized] {
        let input = scale_input(&sprite, sx, sy, 7, method);
        let t = tween(&input, &no_progress).unwrap();
        let mut totals = [0usize; 3];
        let mut block_totals = [0usize; 3];
        for (n, f) in t.frames.iter().enumerate() {
            let img = &f.image;
            let line: HashSet<Pixel> = t.lines.as_ref().map_or_else(HashSet::new, |s| {
                s.frames[n]
                    .lines
                    .iter()
                    .flat_map(|l| l.pixels.iter().copied())
                    .collect()
            });
            let dark = |p: Pixel| img.contains(p) && outline.is_dark(img.get(p));
            let mut map = Sprite::new(img.width(), img.height());
            for p in img.positions() {
                if dark(p) {
                    let c: Rgba = if line.contains(&p) {
                        [150, 150, 150, 255]
                    } else {
                        [120, 70, 30, 255]
                    };
                    map.set(p, c);
                } else if img.is_opaque_at(p) {
                    map.set(p, [235, 235, 225, 255]);
                }
            }
            let mut counts = [0usize; 3];
            for p in img.positions().filter(|p| dark(*p)) {
                let arms: Vec<(Pixel, Pixel)> = [(1, 1), (1, -1), (-1, 1), (-1, -1)]
                    .iter()
                    .filter(|&&(dx, dy)| {
                        dark(p.offset(dx, 0)) && dark(p.offset(0, dy)) && !dark(p.offset(dx, dy))
                    })
                    .map(|&(dx, dy)| (p.offset(dx, 0), p.offset(0, dy)))
                    .collect();
                if arms.is_empty() {
                    continue;
                }
                let on_line = |q: &Pixel| line.contains(q);
                let all_line = on_line(&p) && arms.iter().all(|(h, v)| on_line(h) && on_line(v));
                let no_line = !on_line(&p) && arms.iter().all(|(h, v)| !on_line(h) && !on_line(v));
                let (k, c) = if all_line {
                    (0, [230, 0, 0, 255])
                } else if no_line {
                    (1, [230, 0, 230, 255])
                } else {
                    (2, [255, 150, 0, 255])
                };
                counts[k] += 1;
                map.set(p, c);
            }
            let mut blocks = [0usize; 3];
            let mut in_block = HashSet::new();
            let back = inverse_map(&t.mesh, &t.shapes[n], &input.canvas);
            let areas =
                pixtween::fill::fill_without_lines(&sprite, &features, &back, &input.canvas);
            let in_solid = |p: &Pixel| {
                areas.contains(*p) && outline.is_dark(areas.get(*p)) && areas.is_opaque_at(*p)
            };
            for p in img.positions() {
                let quad = [p, p.offset(1, 0), p.offset(0, 1), p.offset(1, 1)];
                if quad.iter().all(|q| dark(*q)) && !quad.iter().all(in_solid) {
                    if std::env::var_os("BLOCKS").is_some() {
                        let flags: Vec<(bool, bool)> = quad
                            .iter()
                            .map(|q| (line.contains(q), in_solid(q)))
                            .collect();
                        println!("frame {n} block at {p:?} (line, solid): {flags:?}");
                    }
                    let l = quad.iter().filter(|q| line.contains(q)).count();
                    blocks[if l == 4 {
                        0
                    } else if l == 0 {
                        1
                    } else {
                        2
                    }] += 1;
                    in_block.extend(quad);
                }
            }
            for k in 0..3 {
                totals[k] += counts[k];
                block_totals[k] += blocks[k];
            }
            println!(
                "{method} frame {n}: L line/fill/mixed {counts:?}, blocks line/fill/mixed {blocks:?}"
            );
            let s = 8;
            let mut sheet = Sprite::new(img.width() * s * 2 + s, img.height() * s);
            for p in img.positions() {
                for dy in 0..s as i32 {
                    for dx in 0..s as i32 {
                        let q = Pixel::new(p.x * s as i32 + dx, p.y * s as i32 + dy);
                        let c = img.get(p);
                        sheet.set(q, if c[3] > 0 { c } else { [255, 255, 255, 255] });
                        let r = q.offset((img.width() * s + s) as i32, 0);
                        let mut m = map.get(p);
                        if m[3] == 0 {
                            m = [255, 255, 255, 255];
                        }
                        let mid = (s as i32 / 2 - 1..=s as i32 / 2).contains(&dx)
                            && (s as i32 / 2 - 1..=s as i32 / 2).contains(&dy);
                        if mid && in_block.contains(&p) {
                            m = [0, 60, 255, 255];
                        }
                        if dx == 0 || dy == 0 {
                            m = [m[0] / 2 + 100, m[1] / 2 + 100, m[2] / 2 + 100, 255];
                        }
                        sheet.set(r, m);
                    }
                }
            }
            write_png_atomic(&out.join(format!("{method}_{}_{n}.png", a[2])), &sheet).unwrap();
        }
        println!(
            "{method} {}: L line/fill/mixed {totals:?} blocks {block_totals:?}",
            a[2]
        );
    }
}
