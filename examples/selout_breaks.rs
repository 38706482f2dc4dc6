//! `cargo run --release --example selout_breaks -- DIR [OUT_DIR]`: where the
//! coloured lines of `optimized` break (issue 16). For every sprite of `DIR`
//! and each sel-out version of `pixtween quality --selout` (2: ×0.45, 3:
//! mirrored + channels rotated ×0.6, 4: every colour up to max channel 64),
//! the 30° turn is tweened and, per frame with extra 8-connected components
//! of the line pixels (line colours known from the recolouring), the
//! smallest components are listed with what the source pixel under them
//! was (a detected feature pixel, or a line-colour pixel the detector
//! missed). With `OUT_DIR`, one sheet per broken case: the source (missed
//! line pixels marked red, features found that are no line colour marked
//! blue) and the frames, 6×, the extra pieces marked magenta.
//! A development tool: it panics on bad input.

#![allow(clippy::unwrap_used, clippy::needless_range_loop)]
use pixtween::geom::Pixel;
use pixtween::lines::extract::{auto_threshold, darkness};
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::selout::{Shade, channels_rotated, mirrored, selout};
use pixtween::quality::{Outline, turn_input};
use pixtween::raster::{Rgba, Sprite, is_opaque};

fn read(p: &std::path::Path) -> Sprite {
    pixtween::raster::io::read_png(p, &Default::default()).unwrap()
}

fn dark_outline(sp: &Sprite) -> Option<Outline> {
    auto_threshold(sp).map(|t| Outline {
        threshold: Some(t),
        colours: Vec::new(),
    })
}

fn versions(sp: &Sprite) -> Vec<(usize, Sprite, Outline)> {
    let mut out = Vec::new();
    let Some(black) = dark_outline(sp) else {
        return out;
    };
    let sel = selout(sp, |c| black.is_dark(c), Shade::default());
    out.push((2, sel.sprite.clone(), sel.outline()));
    let turned = channels_rotated(&mirrored(sp));
    if let Some(o) = dark_outline(&turned) {
        let r = selout(&turned, |c| o.is_dark(c), Shade { factor: 0.6 });
        out.push((3, r.sprite.clone(), r.outline()));
    }
    let inner: Vec<Rgba> = sp
        .palette()
        .into_iter()
        .filter(|c| darkness(*c) <= 64)
        .collect();
    if inner.iter().any(|c| !black.is_dark(*c)) {
        out.push((
            4,
            sp.clone(),
            Outline {
                threshold: None,
                colours: inner,
            },
        ));
    }
    out
}

/// 8-connected components of the pixels `on`, each as its pixels.
fn components(img: &Sprite, on: &dyn Fn(Rgba) -> bool) -> Vec<Vec<Pixel>> {
    let mut seen = vec![false; img.pixels().len()];
    img.positions()
        .map(|p| img.region8(p, &mut seen, |i| on(img.pixels()[i])))
        .filter(|r| !r.is_empty())
        .collect()
}

/// One colour of `s` described: pixels, on features / dark areas, luma,
/// and how many of its pixels' other-colour neighbours are lighter.
fn describe(s: &Sprite, f: &pixtween::lines::FeatureSet, c: Rgba, what: &str) {
    use pixtween::lines::structure::luma;
    let (mut n, mut feat, mut area, mut lighter, mut darker, mut clear) = (0, 0, 0, 0, 0, 0);
    for p in s.positions() {
        if s.get(p) != c {
            continue;
        }
        n += 1;
        feat += usize::from(f.is_feature(p));
        area += usize::from(f.is_dark_area(p));
        for q in p.neighbours8() {
            let d = s.get(q);
            if !is_opaque(d) {
                clear += 1;
            } else if d != c {
                if luma(d) > luma(c) {
                    lighter += 1;
                } else {
                    darker += 1;
                }
            }
        }
    }
    println!(
        "    {what} {c:?} luma {} darkness {}: {n} px, {feat} feature, {area} area; neighbours lighter {lighter} darker {darker} clear {clear}",
        luma(c),
        darkness(c)
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = std::path::Path::new(&args[0]);
    let out = args.get(1).map(std::path::PathBuf::from);
    if let Some(o) = &out {
        std::fs::create_dir_all(o).unwrap();
    }
    let only = std::env::var("ONLY").ok();
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    files.sort();
    let mut totals = [0usize; 5];
    for f in &files {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        if only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let sp = read(f);
        for (v, s, o) in versions(&sp) {
            let on = |c: Rgba| o.is_dark(c);
            let input = turn_input(&s, 30f64.to_radians(), 7, Method::Optimized);
            let t = tween(&input, &no_progress).unwrap();
            let src_n = components(&s, &on).len();
            let frames: Vec<Sprite> = t.frames.into_iter().map(|f| f.image).collect();
            let mut marks: Vec<Vec<Pixel>> = Vec::new();
            let mut broken = 0;
            for (k, fr) in frames.iter().enumerate() {
                let mut cs = components(fr, &on);
                cs.sort_by_key(Vec::len);
                let extra = cs.len().saturating_sub(src_n);
                broken += extra;
                let small: Vec<Pixel> = cs[..extra].iter().flatten().copied().collect();
                if extra > 0 {
                    let desc: Vec<String> = cs[..extra]
                        .iter()
                        .map(|c| format!("{}px@({},{})", c.len(), c[0].x, c[0].y))
                        .collect();
                    println!("{name} v{v} frame {k}: +{extra}: {}", desc.join(" "));
                }
                marks.push(small);
            }
            totals[v] += broken;
            if broken == 0 {
                continue;
            }
            let missed = s
                .positions()
                .filter(|p| on(s.get(*p)) && !t.features.is_feature(*p))
                .count();
            let extra_f = s
                .positions()
                .filter(|p| !on(s.get(*p)) && t.features.is_feature(*p))
                .count();
            let con = pixtween::fill::connect::Connect::new(&s, &t.features, &|c| c);
            let metric: Vec<Rgba> = s.palette().into_iter().filter(|c| on(*c)).collect();
            let not_in_con = metric
                .iter()
                .filter(|c| con.colours.binary_search(c).is_err())
                .count();
            let not_in_metric = con.colours.iter().filter(|c| !on(**c)).count();
            if std::env::var("COLOURS").is_ok() {
                for c in metric
                    .iter()
                    .filter(|c| con.colours.binary_search(c).is_err())
                {
                    describe(&s, &t.features, *c, "missed");
                }
                for c in con.colours.iter().filter(|c| !on(**c)) {
                    describe(&s, &t.features, *c, "extra");
                }
            }
            let mut again = 0;
            for fr in &frames {
                let mut f2 = fr.clone();
                again += con.keep_lines_whole(&mut f2, &[], None, &|c| c);
            }
            // The repair with the metric's own colours (an oracle): how many
            // breaks its bridge and erase steps could mend if the engine
            // knew the line colours.
            let mut oracle = con.clone();
            oracle.colours = metric.clone();
            oracle.source_pieces = components(&s, &on).len();
            let (mut mended, mut left) = (0, 0);
            for fr in &frames {
                let mut f2 = fr.clone();
                mended += oracle.keep_lines_whole(&mut f2, &[], None, &|c| c);
                left += components(&f2, &on).len().saturating_sub(src_n);
            }
            println!("  oracle repair (metric colours): mended {mended}, left {left}");
            println!(
                "  colours: metric {} not in repair's {not_in_con}; repair's {} not metric's {not_in_metric}; repairs possible on final frames {again}",
                metric.len(),
                con.colours.len()
            );
            println!(
                "{name} v{v}: broken {broken}; source line pixels missed by the detector {missed}, features of no line colour {extra_f}, threshold {:?}",
                t.features.threshold
            );
            let Some(o) = &out else { continue };
            let z = 6;
            let (w, h) = (frames[0].width() as i32, frames[0].height() as i32);
            let (sw, sh) = (s.width() as i32, s.height() as i32);
            let n = frames.len() as i32 + 1;
            let cw = w.max(sw) * z + 4;
            let mut img = Sprite::new((cw * n) as u32, (h.max(sh) * z) as u32);
            for p in img.positions().collect::<Vec<_>>() {
                img.set(p, [230, 230, 230, 255]);
            }
            let mut put = |k: i32, x: i32, y: i32, c: Rgba, mark: Option<Rgba>| {
                let c = if is_opaque(c) {
                    c
                } else {
                    [255, 255, 255, 255]
                };
                for dy in 0..z {
                    for dx in 0..z {
                        let edge = dx == 0 || dy == 0 || dx == z - 1 || dy == z - 1;
                        let v = match mark {
                            Some(m) if edge => m,
                            _ => c,
                        };
                        img.set(Pixel::new(k * cw + x * z + dx, y * z + dy), v);
                    }
                }
            };
            for p in s.positions() {
                let c = s.get(p);
                let f = t.features.is_feature(p);
                let mark = if on(c) && !f {
                    Some([255, 0, 0, 255])
                } else if !on(c) && f {
                    Some([0, 0, 255, 255])
                } else {
                    None
                };
                put(0, p.x, p.y, c, mark);
            }
            for (k, fr) in frames.iter().enumerate() {
                for p in fr.positions() {
                    let m = marks[k].contains(&p).then_some([255, 0, 255, 255]);
                    put(k as i32 + 1, p.x, p.y, fr.get(p), m);
                }
            }
            pixtween::raster::io::write_png_atomic(&o.join(format!("{name}.v{v}.png")), &img)
                .unwrap();
        }
    }
    println!(
        "total broken: sel-out {} unseen {} all-dark {}",
        totals[2], totals[3], totals[4]
    );
}
