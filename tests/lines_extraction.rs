//! Feature extraction and vectorization (paper §3 "Preprocessing", Appendix A)
//! on authored fixtures: every fixture is also checked against
//! `FeatureSet::check_invariants` and the Bresenham-reproduces-line property.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::Error;
use pixtween::geom::{Pixel, Point};
use pixtween::lines::bresenham::bresenham;
use pixtween::lines::vectorize::rasterize_polyline;
use pixtween::lines::{FeatureLine, FeatureSet, FeatureSource, extract};
use pixtween::raster::{Rgba, Sprite};

const BLACK: Rgba = [0, 0, 0, 255];
const FILL: Rgba = [200, 150, 90, 255];

fn sprite(rows: &[&str]) -> Sprite {
    Sprite::from_ascii(rows, &[('#', BLACK), ('o', FILL)])
}

fn px(x: i32, y: i32) -> Pixel {
    Pixel::new(x, y)
}

/// Extracts, then checks the invariants and the Bresenham property.
fn checked(s: &Sprite, src: &FeatureSource) -> FeatureSet {
    let fs = extract(s, src).unwrap();
    fs.check_invariants().unwrap();
    for (i, l) in fs.lines.iter().enumerate() {
        assert_eq!(
            rasterize_polyline(&l.polyline, l.closed),
            l.pixels,
            "line {i} not reproduced by Bresenham"
        );
    }
    let again = extract(s, src).unwrap();
    assert_eq!(fs, again, "extraction is not deterministic");
    fs
}

fn lines_of(rows: &[&str]) -> FeatureSet {
    checked(&sprite(rows), &FeatureSource::Threshold(20))
}

fn line_containing(fs: &FeatureSet, p: Pixel) -> Vec<&FeatureLine> {
    fs.lines.iter().filter(|l| l.pixels.contains(&p)).collect()
}

fn mask_count(fs: &FeatureSet) -> usize {
    fs.feature_mask.iter().filter(|b| **b).count()
}

fn fixture_file(name: &str) -> Vec<String> {
    let path = format!("{}/fixtures/lines/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect()
}

#[test]
fn ring_is_one_closed_line() {
    let rows = fixture_file("ring.txt");
    let rows: Vec<&str> = rows.iter().map(String::as_str).collect();
    let fs = lines_of(&rows);
    assert!(fs.junctions.is_empty());
    assert_eq!(fs.lines.len(), 1);
    let l = &fs.lines[0];
    assert!(l.closed);
    assert_eq!((l.start_junction, l.end_junction), (None, None));
    assert_eq!(l.pixels.len(), mask_count(&fs));
    assert_eq!(l.pixels.len(), 16);
    assert_eq!(l.pixels[0], px(2, 0));
    assert_eq!(fs.threshold, Some(20));
}

#[test]
fn t_bar_merges_through_the_junction_and_stem_stays() {
    let fs = lines_of(&[
        "#########",
        "....#....",
        "....#....",
        "....#....",
        "....#....",
    ]);
    assert_eq!(fs.junctions.len(), 1);
    assert_eq!(fs.junctions[0].pixel, px(4, 0));
    assert_eq!(fs.lines.len(), 2);
    let bar = &fs.lines[0];
    assert_eq!(bar.pixels, (0..9).map(|x| px(x, 0)).collect::<Vec<_>>());
    assert_eq!((bar.start_junction, bar.end_junction), (None, None));
    assert_eq!(bar.through_junctions, vec![(4, 0)]);
    assert!(bar.polyline.contains(&Point::new(4.0, 0.0)));
    let stem = &fs.lines[1];
    assert_eq!(stem.pixels, (0..5).map(|y| px(4, y)).collect::<Vec<_>>());
    assert_eq!((stem.start_junction, stem.end_junction), (Some(0), None));
    assert!(stem.through_junctions.is_empty());
}

#[test]
fn shallow_fork_is_three_lines_at_one_junction() {
    let fs = lines_of(&[
        "##.......##",
        "..##...##..",
        "....#.#....",
        ".....#.....",
        ".....#.....",
        ".....#.....",
    ]);
    assert_eq!(fs.junctions.len(), 1);
    assert_eq!(fs.junctions[0].pixel, px(5, 3));
    assert_eq!(fs.lines.len(), 3);
    for l in &fs.lines {
        let ends = [l.start_junction, l.end_junction];
        assert_eq!(ends.iter().filter(|e| **e == Some(0)).count(), 1);
        assert!(l.through_junctions.is_empty());
    }
}

#[test]
fn plus_gives_two_crossing_lines() {
    let fs = lines_of(&[
        "...#...", "...#...", "...#...", "#######", "...#...", "...#...", "...#...",
    ]);
    assert_eq!(fs.junctions.len(), 1);
    assert_eq!(fs.lines.len(), 2);
    assert!(
        fs.lines
            .iter()
            .all(|l| l.through_junctions == vec![(3, 0)] && l.pixels.len() == 7)
    );
}

#[test]
fn staircase_diagonal_has_no_false_junction() {
    let fs = lines_of(&["##......", ".##.....", "..###...", "....##..", ".....###"]);
    assert!(fs.junctions.is_empty());
    assert_eq!(fs.lines.len(), 1);
    assert_eq!(fs.lines[0].pixels.len(), 12);
    assert_eq!(fs.lines[0].pixels.first(), Some(&px(0, 0)));
    assert_eq!(fs.lines[0].pixels.last(), Some(&px(7, 4)));
    // A pure 8-connected diagonal as well.
    let fs = lines_of(&["#....", ".#...", "..#..", "...#.", "....#"]);
    assert!(fs.junctions.is_empty());
    assert_eq!(fs.lines.len(), 1);
    assert_eq!(fs.lines[0].polyline.len(), 5);
}

#[test]
fn isolated_pixel_is_removed() {
    let fs = lines_of(&["#####", ".....", "..#..", "....."]);
    assert!(!fs.is_feature(px(2, 2)));
    assert_eq!(mask_count(&fs), 5);
    assert_eq!(fs.lines.len(), 1);
    let only = lines_of(&["...", ".#.", "..."]);
    assert!(only.lines.is_empty() && mask_count(&only) == 0);
}

#[test]
fn shallow_angle_merges_right_angle_does_not() {
    // A comes from the left into J = (6, 4); B leaves at ~27° (2-pixel
    // spans), C leaves straight up. A+B continue each other; C does not.
    let fs = lines_of(&[
        "......#.......",
        "......#.......",
        "......#.......",
        "......#.......",
        "#######.......",
        ".......##.....",
        ".........##...",
        "...........##.",
    ]);
    assert_eq!(fs.junctions.len(), 1);
    assert_eq!(fs.lines.len(), 2);
    let ab = line_containing(&fs, px(0, 4));
    assert_eq!(ab.len(), 1);
    assert!(ab[0].pixels.contains(&px(12, 7)));
    assert_eq!(ab[0].through_junctions.len(), 1);
    assert!(!ab[0].pixels.contains(&px(6, 0)));

    // Same, but B leaves straight down (90° from A): A and B stay apart (B
    // continues C instead, 0°).
    let fs = lines_of(&[
        "......#", "......#", "......#", "......#", "#######", "......#", "......#", "......#",
    ]);
    assert_eq!(fs.lines.len(), 2);
    let a = line_containing(&fs, px(0, 4));
    assert_eq!(a.len(), 1);
    assert!(!a[0].pixels.contains(&px(6, 7)));
    assert_eq!(a[0].pixels.len(), 7);
    assert_eq!(line_containing(&fs, px(6, 7))[0].pixels.len(), 8);
}

#[test]
fn exactly_45_degrees_is_not_merged() {
    // A left, B down, C up-right diagonal: every pair deflects by ≥ 45°.
    let fs = lines_of(&[
        "..........#",
        ".........#.",
        "........#..",
        ".......#...",
        "#######....",
        "......#....",
        "......#....",
        "......#....",
        "......#....",
    ]);
    assert_eq!(fs.junctions.len(), 1);
    assert_eq!(fs.lines.len(), 3);
    assert!(fs.lines.iter().all(|l| l.through_junctions.is_empty()));
}

#[test]
fn lollipop_loop_stays_an_open_line_from_its_junction() {
    let fs = lines_of(&[
        "...#######...",
        "..#.......#..",
        ".#.........#.",
        "#...........#",
        "#...........#",
        ".#.........#.",
        "..#.......#..",
        "...#######...",
        "......#......",
        "......#......",
        "......#......",
    ]);
    assert_eq!(fs.junctions.len(), 1);
    assert_eq!(fs.junctions[0].pixel, px(6, 7));
    assert_eq!(fs.lines.len(), 2);
    let lp = line_containing(&fs, px(0, 3));
    assert_eq!(lp.len(), 1);
    let lp = lp[0];
    assert!(!lp.closed);
    assert_eq!((lp.start_junction, lp.end_junction), (Some(0), Some(0)));
    assert_eq!(lp.pixels.first(), lp.pixels.last());
    assert_eq!(lp.pixels.len(), 27);
    let stick = line_containing(&fs, px(6, 10));
    assert_eq!(stick[0].pixels.len(), 4);
}

#[test]
fn figure_eight_through_one_junction() {
    let fs = lines_of(&[".#...#.", "#.#.#.#", "#..#..#", "#.#.#.#", ".#...#."]);
    assert_eq!(fs.junctions.len(), 1);
    assert_eq!(fs.junctions[0].pixel, px(3, 2));
    // Both loops continue each other at the junction; the second merge would
    // close the line on itself and is skipped.
    assert_eq!(fs.lines.len(), 1);
    let l = &fs.lines[0];
    assert_eq!((l.start_junction, l.end_junction), (Some(0), Some(0)));
    assert_eq!(l.through_junctions.len(), 1);
    assert_eq!(l.pixels.len(), 17);
}

/// Deterministic pseudo-random masks (LCG): every result satisfies the
/// invariants and the Bresenham property.
#[test]
fn random_masks_satisfy_invariants() {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 33) as u32
    };
    let (mut junctions, mut through, mut closed, mut loops) = (0, 0, 0, 0);
    for round in 0..300 {
        let (w, h) = (3 + next() % 14, 3 + next() % 14);
        let density = 20 + next() % 40;
        let mut s = Sprite::new(w, h);
        for p in s.positions().collect::<Vec<_>>() {
            if next() % 100 < density {
                s.set(p, BLACK);
            } else if next() % 3 == 0 {
                s.set(p, FILL);
            }
        }
        let fs = extract(&s, &FeatureSource::Threshold(0)).unwrap();
        if let Err(e) = fs.check_invariants() {
            panic!("round {round}: {e}");
        }
        for l in &fs.lines {
            assert_eq!(
                rasterize_polyline(&l.polyline, l.closed),
                l.pixels,
                "round {round}"
            );
            through += l.through_junctions.len();
            closed += usize::from(l.closed);
            loops += usize::from(!l.closed && l.pixels.first() == l.pixels.last());
        }
        junctions += fs.junctions.len();
    }
    // The masks exercise every case.
    println!("junctions {junctions}, through {through}, closed {closed}, loops {loops}");
    assert!(junctions > 100 && through > 50 && closed > 0 && loops > 0);
}

#[test]
fn line_along_the_border() {
    let fs = lines_of(&["#####"]);
    assert_eq!(fs.lines.len(), 1);
    assert_eq!(
        fs.lines[0].pixels,
        (0..5).map(|x| px(x, 0)).collect::<Vec<_>>()
    );
    assert_eq!(
        fs.lines[0].polyline,
        vec![Point::new(0.0, 0.0), Point::new(4.0, 0.0)]
    );
    let fs = lines_of(&["#..", "#..", "###"]);
    assert_eq!(fs.lines.len(), 1);
    assert_eq!(fs.lines[0].pixels.len(), 5);
}

#[test]
fn adjacent_junctions_are_joined_and_bar_merges_through_both() {
    let fs = lines_of(&[
        "...#....", "...#....", "...#....", "########", "....#...", "....#...", "....#...",
    ]);
    assert_eq!(
        fs.junctions.iter().map(|j| j.pixel).collect::<Vec<_>>(),
        vec![px(3, 3), px(4, 3)]
    );
    assert_eq!(fs.lines.len(), 3);
    let bar = line_containing(&fs, px(0, 3));
    assert_eq!(bar.len(), 1);
    assert_eq!(bar[0].pixels.len(), 8);
    assert_eq!(bar[0].through_junctions, vec![(3, 0), (4, 1)]);
    assert!(fs.lines.iter().all(|l| l.pixels.len() >= 2));
}

#[test]
fn dark_2x2_block_is_not_a_line() {
    let fs = lines_of(&["......", ".##...", ".##...", "......"]);
    assert!(fs.lines.is_empty());
    assert_eq!(mask_count(&fs), 0);
    let solid = lines_of(&["####", "####", "####"]);
    assert!(solid.lines.is_empty() && mask_count(&solid) == 0);
}

#[test]
fn line_sticking_out_of_a_blob_is_kept() {
    let fs = lines_of(&["####.....", "#########", "####.....", "####....."]);
    assert_eq!(fs.lines.len(), 1);
    assert_eq!(
        fs.lines[0].pixels,
        (4..9).map(|x| px(x, 1)).collect::<Vec<_>>()
    );
    assert_eq!(mask_count(&fs), 5);
    assert!(!fs.is_feature(px(3, 1)));
}

/// An outline sprite: `#` outline, `s` dark shading, `e` a near-black eye.
fn shaded(outline: Rgba, shading: Rgba, eye: Rgba) -> Sprite {
    Sprite::from_ascii(
        &[
            "..######..",
            ".#oooooo#.",
            "#oossseoo#",
            "#osssssoo#",
            "#oosssooo#",
            ".#oooooo#.",
            "..######..",
        ],
        &[('#', outline), ('o', FILL), ('s', shading), ('e', eye)],
    )
}

#[test]
fn auto_threshold_picks_the_outline_not_the_shading() {
    let s = shaded([0x1b, 0x14, 0x1e, 255], [0x38, 0x38, 0x4c, 255], FILL);
    let fs = checked(&s, &FeatureSource::Auto);
    assert_eq!(fs.threshold, Some(0x1e));
    assert_eq!(fs.lines.len(), 1);
    assert!(fs.lines[0].closed);
    assert_eq!(fs.lines[0].pixels.len(), 22);
    // Shading only 10 levels lighter joins the cluster (and is a blob).
    let s = shaded([0x1b, 0x14, 0x1e, 255], [0x28, 0x10, 0x10, 255], FILL);
    assert_eq!(checked(&s, &FeatureSource::Auto).threshold, Some(0x28));
}

#[test]
fn auto_threshold_skips_a_darker_colour_that_forms_no_line() {
    // A single #000000 eye pixel inside a #211f30 outline.
    let s = shaded([0x21, 0x1f, 0x30, 255], [0x70, 0x60, 0x50, 255], BLACK);
    let fs = checked(&s, &FeatureSource::Auto);
    assert_eq!(fs.threshold, Some(0x30));
    assert_eq!(fs.lines.len(), 1);
    assert!(!fs.is_feature(px(6, 2)));
}

#[test]
fn explicit_threshold_is_used_as_given() {
    let s = shaded([0x1b, 0x14, 0x1e, 255], [0x38, 0x38, 0x4c, 255], FILL);
    let low = checked(&s, &FeatureSource::Threshold(0x1d));
    assert_eq!(low.threshold, Some(0x1d));
    assert!(low.lines.is_empty());
    let high = checked(&s, &FeatureSource::Threshold(0x4c));
    assert_eq!(high.threshold, Some(0x4c));
    // The shading blob is dropped; the outline remains.
    assert!(high.lines.iter().map(|l| l.pixels.len()).sum::<usize>() >= 22);
    assert!(!high.is_feature(px(4, 3)));
}

#[test]
fn mask_chooses_the_pixels() {
    let s = sprite(&["oooooo", "oooooo", "oooooo"]);
    let mask = Sprite::from_ascii(&["......", ".####.", "......"], &[('#', [255, 0, 0, 255])]);
    let fs = checked(&s, &FeatureSource::Mask(mask));
    assert_eq!(fs.threshold, None);
    assert_eq!(fs.lines.len(), 1);
    assert_eq!(
        fs.lines[0].pixels,
        (1..5).map(|x| px(x, 1)).collect::<Vec<_>>()
    );
    let wrong = Sprite::new(5, 3);
    match extract(&s, &FeatureSource::Mask(wrong)) {
        Err(Error::Image { file, message }) => {
            assert_eq!(file, std::path::PathBuf::from("<mask>"));
            assert!(message.contains("5×3"), "{message}");
        }
        other => panic!("expected an image error, got {other:?}"),
    }
}

#[test]
fn empty_and_light_sprites_have_no_lines() {
    for s in [
        Sprite::new(0, 0),
        Sprite::new(5, 4),
        sprite(&["ooo", "ooo"]),
    ] {
        let fs = checked(&s, &FeatureSource::Auto);
        assert!(fs.lines.is_empty() && fs.junctions.is_empty());
        assert_eq!(fs.threshold, None);
        assert_eq!(fs.feature_mask.len(), (s.width() * s.height()) as usize);
    }
    // Translucent-but-opaque dark pixels count; fully transparent black does not.
    let s = Sprite::from_ascii(
        &["aaaa", "bbbb"],
        &[('a', [0, 0, 0, 0]), ('b', [0, 0, 0, 1])],
    );
    let fs = checked(&s, &FeatureSource::Threshold(20));
    assert_eq!(fs.lines.len(), 1);
    assert_eq!(fs.lines[0].pixels[0], px(0, 1));
}

#[test]
fn lines_are_ordered_by_first_pixel() {
    let fs = lines_of(&[
        "....###", ".......", "###....", ".......", "..#....", "..#....",
    ]);
    let firsts: Vec<Pixel> = fs.lines.iter().map(|l| l.pixels[0]).collect();
    assert_eq!(firsts, vec![px(4, 0), px(0, 2), px(2, 4)]);
}

#[test]
fn invariants_catch_broken_sets() {
    let good = lines_of(&["#########", "....#....", "....#....", "....#...."]);
    let mut bad = good.clone();
    bad.lines.pop();
    assert!(bad.check_invariants().unwrap_err().contains("on no line"));
    let mut bad = good.clone();
    bad.lines[1].start_junction = None;
    assert!(bad.check_invariants().is_err());
    let mut bad = good.clone();
    bad.lines[0].through_junctions.clear();
    assert!(bad.check_invariants().is_err());
    let mut bad = good.clone();
    bad.lines[0].polyline.clear();
    assert!(
        bad.check_invariants()
            .unwrap_err()
            .contains("empty polyline")
    );
    let mut bad = good.clone();
    bad.lines[0].polyline[1] = Point::new(4.5, 0.0);
    assert!(bad.check_invariants().is_err());
    let mut bad = good.clone();
    bad.lines[0].pixels.swap(1, 2);
    assert!(bad.check_invariants().unwrap_err().contains("8-neighbours"));
    let mut bad = good.clone();
    bad.feature_mask[9 + 3] = true;
    assert!(bad.check_invariants().unwrap_err().contains("2×2"));
    let mut bad = good;
    bad.lines[1].pixels.push(Pixel::new(4, 2));
    assert!(bad.check_invariants().is_err());
}

#[test]
fn polylines_are_compact_on_straight_runs() {
    let fs = lines_of(&["..........", ".########.", ".#......#.", ".########."]);
    let l = &fs.lines[0];
    assert!(l.closed);
    // Corners plus the centres of the four extremum spans, at most.
    assert!(l.polyline.len() <= 8, "{:?}", l.polyline);
    assert!(
        l.polyline.contains(&Point::new(1.0, 1.0)) && l.polyline.contains(&Point::new(8.0, 3.0))
    );
    let _ = bresenham(px(0, 0), px(1, 1));
}

// ---- real sprites (not part of the default run) ----

fn load_png(path: &std::path::Path) -> Sprite {
    let img = image::open(path).unwrap().to_rgba8();
    let (w, h) = img.dimensions();
    Sprite::from_pixels(w, h, img.pixels().map(|p| p.0).collect()).unwrap()
}

/// Writes `/tmp/lines_overlay/<name>.png`: the sprite greyed out, each line in
/// its own colour, junctions red, scaled ×8.
fn save_overlay(s: &Sprite, fs: &FeatureSet, path: &std::path::Path) {
    let mut out = Sprite::new(s.width(), s.height());
    for p in s.positions().collect::<Vec<_>>() {
        let c = s.get(p);
        if c[3] != 0 {
            let g = ((u32::from(c[0]) + u32::from(c[1]) + u32::from(c[2])) / 6 + 128) as u8;
            out.set(p, [g, g, g, 255]);
        }
    }
    let palette: [Rgba; 6] = [
        [0, 90, 255, 255],
        [0, 170, 0, 255],
        [200, 0, 200, 255],
        [0, 170, 170, 255],
        [230, 140, 0, 255],
        [90, 40, 160, 255],
    ];
    for (i, l) in fs.lines.iter().enumerate() {
        for p in &l.pixels {
            out.set(*p, palette[i % palette.len()]);
        }
    }
    for j in &fs.junctions {
        out.set(j.pixel, [255, 0, 0, 255]);
    }
    let big = out.scaled(8);
    let dir = std::path::Path::new("/tmp/lines_overlay");
    std::fs::create_dir_all(dir).unwrap();
    let img = image::RgbaImage::from_raw(
        big.width(),
        big.height(),
        big.pixels().iter().flatten().copied().collect(),
    )
    .unwrap();
    img.save(dir.join(path.file_name().unwrap())).unwrap();
}

#[test]
#[ignore]
fn shared_sprites_report() {
    let dir = std::path::Path::new("/work/shared/sprites");
    let mut paths: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "png"))
        .collect();
    paths.sort();
    println!(
        "sprite\tsize\tthreshold\tfeature_px\tlines\tclosed\tjunctions\tthrough\tpoly_pts\tus"
    );
    for p in paths {
        let s = load_png(&p);
        let t0 = std::time::Instant::now();
        let fs = extract(&s, &FeatureSource::Auto).unwrap();
        let us = t0.elapsed().as_micros();
        fs.check_invariants().unwrap();
        for l in &fs.lines {
            assert_eq!(rasterize_polyline(&l.polyline, l.closed), l.pixels);
        }
        save_overlay(&s, &fs, &p);
        println!(
            "{}\t{}x{}\t{:?}\t{}\t{}\t{}\t{}\t{}\t{}\t{}",
            p.file_stem().unwrap().to_string_lossy(),
            s.width(),
            s.height(),
            fs.threshold,
            mask_count(&fs),
            fs.lines.len(),
            fs.lines.iter().filter(|l| l.closed).count(),
            fs.junctions.len(),
            fs.lines
                .iter()
                .map(|l| l.through_junctions.len())
                .sum::<usize>(),
            fs.lines.iter().map(|l| l.polyline.len()).sum::<usize>(),
            us
        );
    }
}

#[test]
#[ignore]
fn timing_64x64() {
    // A dense 64×64 line drawing: concentric rings plus crossing diagonals.
    let mut s = Sprite::new(64, 64);
    for p in s.positions().collect::<Vec<_>>() {
        let (dx, dy) = (p.x - 32, p.y - 32);
        let r = f64::from(dx * dx + dy * dy).sqrt();
        let ring = (r.round() as i32) % 4 == 0 && (r - r.round()).abs() < 0.5;
        if ring || p.x == p.y || p.x + p.y == 63 {
            s.set(p, BLACK);
        }
    }
    let n = 200;
    let t0 = std::time::Instant::now();
    let mut fs = None;
    for _ in 0..n {
        fs = Some(extract(&s, &FeatureSource::Auto).unwrap());
    }
    let per = t0.elapsed().as_secs_f64() / f64::from(n) * 1e3;
    let fs = fs.unwrap();
    fs.check_invariants().unwrap();
    println!(
        "64x64: {per:.3} ms per extract, {} lines, {} junctions, {} feature px",
        fs.lines.len(),
        fs.junctions.len(),
        mask_count(&fs)
    );
}

#[test]
#[ignore]
fn dump_sprite_ascii() {
    let name = std::env::var("LINES_SPRITE").unwrap_or_else(|_| "cr_hippogriff".into());
    let s = load_png(&std::path::Path::new("/work/shared/sprites").join(format!("{name}.png")));
    let fs = extract(&s, &FeatureSource::Auto).unwrap();
    let t = fs.threshold.unwrap_or(0);
    for y in 0..s.height() as i32 {
        let row: String = (0..s.width() as i32)
            .map(|x| {
                let p = px(x, y);
                let c = s.get(p);
                if fs.junctions.iter().any(|j| j.pixel == p) {
                    'J'
                } else if fs.is_feature(p) {
                    '#'
                } else if c[3] != 0 && c[0].max(c[1]).max(c[2]) <= t {
                    'x'
                } else if c[3] != 0 {
                    'o'
                } else {
                    '.'
                }
            })
            .collect();
        println!("{y:2} {row}");
    }
}
