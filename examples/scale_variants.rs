//! `cargo run --release --example scale_variants -- SPRITE_DIR`: the scale
//! motions of the quality report (issue 17) on versions of the sprites not
//! tuned on: each sprite mirrored left-right with its colours' channels
//! rotated (R, G, B → B, R, G; dark stays dark), squashed 1.3× wide and
//! 0.7× high and grown 1.5×; and the originals stretched 0.8× wide and
//! 1.2× high and squashed 1.2× wide and 0.8× high. Prints, per scenario
//! and method, the sums over the sprites of what the report counts. A
//! measuring tool: it panics on bad input.

#![allow(clippy::unwrap_used)]
use pixtween::geom::Pixel;
use pixtween::lines::FeatureSource;
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::{Outline, count_sequence, scale_input, size_error};
use pixtween::raster::Sprite;
use pixtween::raster::io::read_png;

fn mirrored_recoloured(s: &Sprite) -> Sprite {
    let mut out = Sprite::new(s.width(), s.height());
    for p in s.positions() {
        let c = s.get(p);
        out.set(
            Pixel::new(s.width() as i32 - 1 - p.x, p.y),
            [c[2], c[0], c[1], c[3]],
        );
    }
    out
}

fn main() {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    let files = pixtween::cli::quality::sprite_files(&dir).unwrap();
    let sprites: Vec<Sprite> = files
        .iter()
        .map(|f| read_png(f, &Default::default()).unwrap())
        .collect();
    let scenarios: [(&str, bool, f64, f64); 4] = [
        ("mirrored+recoloured squash 1.3x0.7", true, 1.3, 0.7),
        ("mirrored+recoloured grow 1.5x", true, 1.5, 1.5),
        ("stretch 0.8x1.2", false, 0.8, 1.2),
        ("squash 1.2x0.8", false, 1.2, 0.8),
    ];
    for (name, flip, sx, sy) in scenarios {
        println!("## {name}");
        println!(
            "| method | sprites broken | broken Σ | L corners Σ | sprites with outline blocks | outline blocks worst Σ | size error max | palette ok |"
        );
        for method in [Method::Nearest, Method::Rotsprite, Method::Optimized] {
            let (mut sb, mut b, mut l, mut sbl, mut bl, mut se, mut ok) =
                (0, 0, 0, 0, 0, 0.0f64, 0);
            for s in &sprites {
                let s = if flip {
                    mirrored_recoloured(s)
                } else {
                    s.clone()
                };
                let outline = Outline::of_source(&s, &FeatureSource::Auto).unwrap();
                let input = scale_input(&s, sx, sy, 7, method);
                let t = tween(&input, &no_progress).unwrap();
                let imgs: Vec<Sprite> = t.frames.iter().map(|f| f.image.clone()).collect();
                let c = count_sequence(&s, &imgs, &outline).unwrap();
                let blocks =
                    pixtween::cli::quality::scaled_outline_blocks(&s, &input, &t, &outline)
                        .unwrap();
                let worst = blocks.iter().copied().max().unwrap_or(0);
                sb += usize::from(c.broken() > 0);
                b += c.broken();
                l += c.total_l_corners();
                sbl += usize::from(worst > 0);
                bl += worst;
                se = se.max(size_error(&s, imgs.last().unwrap(), sx, sy).unwrap_or(0.0));
                ok += usize::from(c.palette_ok);
            }
            let n = sprites.len();
            println!(
                "| {method} | {sb} of {n} | {b} | {l} | {sbl} of {n} | {bl} | {se:.1} | {ok} of {n} |"
            );
        }
    }
}
