//! `cargo run --release --example details_steps -- SPRITE.png ...`: where
//! method `optimized` (and `bresenham`) lose small details (issue 16), per
//! sprite on the quality report's 30° turn (`DETAILS_NOD=1`: the nod), in
//! the black-outline version and the sel-out version (×0.45) of each
//! sprite. A detail is what the quality report counts
//! ([`pixtween::quality::selout::small_details`], line colours excluded);
//! the lost ones are split by what the detector made of the detail's
//! colour in the source: **line** (some of its pixels are feature-line
//! pixels, so the rasterized lines redraw it), **area** (dark-area pixels)
//! or **fill** (neither: [`pixtween::fill::details`] carries it).
//!
//! `DETAILS_PNG=DIR`: every frame of both methods written (1×) to
//! `DIR/<sprite>.<version>.<method>.f<N>.png`, for looking. To find which
//! pipeline step loses details, run it on a build with that step switched
//! off (issue 16, step 1). A development tool: it panics on bad input.

#![allow(clippy::unwrap_used)]
use pixtween::lines::extract::auto_threshold;
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::selout::{Detail, Shade, details_lost, selout, small_details};
use pixtween::quality::{Outline, nod_input, turn_input};
use pixtween::raster::{Rgba, Sprite};

fn read(p: &str) -> Sprite {
    pixtween::raster::io::read_png(std::path::Path::new(p), &Default::default()).unwrap()
}

/// Lost details per class (line, area, fill) of one frame.
fn lost_by_class(details: &[Detail], frame: &Sprite, class: &dyn Fn(Rgba) -> usize) -> [usize; 3] {
    let mut out = [0; 3];
    let mut colours: Vec<Rgba> = details.iter().map(|d| d.colour).collect();
    colours.sort_unstable();
    colours.dedup();
    for c in colours {
        let of: Vec<Detail> = details.iter().filter(|d| d.colour == c).cloned().collect();
        out[class(c)] += details_lost(&of, frame);
    }
    out
}

fn main() {
    let nod = std::env::var_os("DETAILS_NOD").is_some();
    let png = std::env::var("DETAILS_PNG").ok();
    let mut total = [[0usize; 3]; 2];
    let mut frames_total = 0;
    for path in std::env::args().skip(1) {
        let sp = read(&path);
        let name = std::path::Path::new(&path)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let t = auto_threshold(&sp).unwrap();
        let black = Outline {
            threshold: Some(t),
            colours: Vec::new(),
        };
        let sel = selout(&sp, |c| black.is_dark(c), Shade::default());
        for (version, sprite, outline) in [
            ("black", sp.clone(), black.clone()),
            ("selout", sel.sprite.clone(), sel.outline()),
        ] {
            let details = small_details(&sprite, |c| outline.is_dark(c));
            let features =
                pixtween::lines::extract(&sprite, &pixtween::lines::FeatureSource::Auto).unwrap();
            let class = |c: Rgba| {
                let px: Vec<_> = sprite.positions().filter(|p| sprite.get(*p) == c).collect();
                if px.iter().any(|p| features.is_feature(*p)) {
                    0
                } else if px.iter().any(|p| features.is_dark_area(*p)) {
                    1
                } else {
                    2
                }
            };
            let mut row = format!("{name:24} {version:6} {:4} details", details.len());
            for (mi, m) in [Method::Bresenham, Method::Optimized]
                .into_iter()
                .enumerate()
            {
                let input = if nod {
                    nod_input(&sprite, 30f64.to_radians(), 7, m)
                } else {
                    turn_input(&sprite, 30f64.to_radians(), 7, m)
                };
                let tw = tween(&input, &no_progress).unwrap();
                let mut sum = [0usize; 3];
                for (n, f) in tw.frames.iter().enumerate() {
                    let l = lost_by_class(&details, &f.image, &class);
                    for k in 0..3 {
                        sum[k] += l[k];
                    }
                    if let Some(dir) = &png {
                        std::fs::create_dir_all(dir).unwrap();
                        let big = f.image.clone();
                        pixtween::raster::io::write_png_atomic(
                            &std::path::Path::new(dir)
                                .join(format!("{name}.{version}.{m}.f{n}.png")),
                            &big,
                        )
                        .unwrap();
                    }
                }
                let nf = tw.frames.len();
                if version == "black" {
                    for k in 0..3 {
                        total[mi][k] += sum[k];
                    }
                    if mi == 1 {
                        frames_total += nf;
                    }
                }
                let per = |v: usize| v as f64 / nf as f64;
                row += &format!(
                    " | {m}: {:.2} (line {:.2} area {:.2} fill {:.2})",
                    per(sum.iter().sum()),
                    per(sum[0]),
                    per(sum[1]),
                    per(sum[2])
                );
            }
            println!("{row}");
        }
    }
    let per = |v: usize| v as f64 / frames_total.max(1) as f64;
    for (mi, m) in ["bresenham", "optimized"].iter().enumerate() {
        println!(
            "black total {m}: {:.2} per frame (line {:.2} area {:.2} fill {:.2})",
            per(total[mi].iter().sum()),
            per(total[mi][0]),
            per(total[mi][1]),
            per(total[mi][2])
        );
    }
}
