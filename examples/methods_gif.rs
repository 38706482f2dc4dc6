//! `cargo run --release --example methods_gif -- REQUEST.json OUT.gif`: the
//! tween of a request by `nearest`, `rotsprite`, `cleanedge` and
//! `optimized`, side by side in one looping GIF (forth and back, 4×,
//! 160 ms a frame), to watch how still each method's in-betweens stand
//! (issue 15; `docs/turn-mochi-methods.gif`). A docs tool: it panics on
//! bad input.

#![allow(clippy::unwrap_used)]
use pixtween::geom::Pixel;
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::raster::Sprite;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (_, input) =
        pixtween::pipeline::load_request(std::path::Path::new(&a[1]), None, &Default::default())
            .unwrap();
    let methods = [
        Method::Nearest,
        Method::Rotsprite,
        Method::Cleanedge,
        Method::Optimized,
    ];
    let runs: Vec<Vec<Sprite>> = methods
        .iter()
        .map(|m| {
            let mut i = input.clone();
            i.method = *m;
            tween(&i, &no_progress)
                .unwrap()
                .frames
                .into_iter()
                .map(|f| f.image)
                .collect()
        })
        .collect();
    let (w, h) = (runs[0][0].width() as i32, runs[0][0].height() as i32);
    let n = runs[0].len();
    let order: Vec<usize> = (0..n).chain((1..n - 1).rev()).collect();
    let frames: Vec<Sprite> = order
        .iter()
        .map(|&k| {
            let mut img = Sprite::new(((w + 2) * methods.len() as i32 - 2) as u32, h as u32);
            for y in 0..h {
                for x in 0..img.width() as i32 {
                    img.set(Pixel::new(x, y), [255, 255, 255, 255]);
                }
            }
            for (m, run) in runs.iter().enumerate() {
                for y in 0..h {
                    for x in 0..w {
                        let c = run[k].get(Pixel::new(x, y));
                        if c[3] > 0 {
                            img.set(Pixel::new(m as i32 * (w + 2) + x, y), c);
                        }
                    }
                }
            }
            img
        })
        .collect();
    let bytes = pixtween::raster::io::encode_gif(&frames, 4, 160).unwrap();
    std::fs::write(&a[2], bytes).unwrap();
}
