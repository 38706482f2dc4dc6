//! The peers of the paper's method (issue 3, items 5 and 6): `rotsprite`
//! and `downsample`, their exactness, palettes and line invariants, and the
//! quality counters and `compare` sheet used to measure them.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use pixtween::arap::Easing;
use pixtween::cli::compare::{Layout, default_scale, write_comparison};
use pixtween::geom::{Pixel, Point, Vector};
use pixtween::lines::{FeatureSet, FeatureSource, extract};
use pixtween::pipeline::{KeyPose, Method, TweenInput, no_progress, tween};
use pixtween::quality::{
    Outline, auto_anchors, count_sequence, dark_components, jaggies, l_corners, turn_canvas,
};
use pixtween::raster::bresenham::{RasterLine, polyline_path_indices, rasterize_lines};
use pixtween::raster::downsample::{downsample_line, downsample_lines, is_simple};
use pixtween::raster::io::read_png;
use pixtween::raster::rotsprite::{Upscaled8, scale2x, scale2x_block};
use pixtween::raster::warp::Canvas;
use pixtween::raster::{Rgba, Sprite};

#[path = "support/tweens.rs"]
mod tweens;
use tweens::{demo_turn, first_difference, with_keys};

const K: Rgba = [0, 0, 0, 255];
const A: Rgba = [200, 40, 40, 255];
const B: Rgba = [40, 200, 40, 255];
const O: Rgba = [230, 200, 120, 255];

fn ascii(rows: &[&str]) -> Sprite {
    Sprite::from_ascii(rows, &[('#', K), ('a', A), ('b', B), ('o', O)])
}

fn px(x: i32, y: i32) -> Pixel {
    Pixel::new(x, y)
}

/// Two sprites authored in code: the demo creature at 22 and at 18 pixels
/// (its outline stays one pixel wide at every size).
fn fixture_sprites() -> Vec<(String, Sprite)> {
    [22u32, 18]
        .iter()
        .map(|n| (format!("creature{n}.png"), pixtween::demo::creature(*n)))
        .collect()
}

/// A folder holding the fixture sprites as PNGs (removed on drop).
struct SpriteDir(PathBuf);

impl SpriteDir {
    fn new(tag: &str) -> SpriteDir {
        let dir = std::env::temp_dir().join(format!("pixtween-peers-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for (name, s) in fixture_sprites() {
            pixtween::raster::io::write_png_atomic(&dir.join(name), &s).unwrap();
        }
        SpriteDir(dir)
    }
}

impl Drop for SpriteDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A tween input for `sprite` with its automatic anchors and `method`.
fn sprite_input(sprite: &Sprite, method: Method) -> TweenInput {
    let anchors = auto_anchors(sprite);
    TweenInput {
        source: sprite.clone(),
        keyframes: vec![KeyPose {
            frame: 0,
            pose: anchors.clone(),
            easing: Easing::Linear,
        }],
        anchors,
        method,
        features: FeatureSource::Auto,
        canvas: Canvas::of_source(sprite.width(), sprite.height()),
        weights: Default::default(),
        deformation: Default::default(),
    }
}

/// Every input the exactness tests run on: the demo and the fixtures.
fn all_inputs(method: Method) -> Vec<(String, TweenInput)> {
    let mut out = vec![("demo".to_string(), pixtween::demo::input(method))];
    for (name, s) in fixture_sprites() {
        out.push((name, sprite_input(&s, method)));
    }
    out
}

// ---------------------------------------------------------------- Scale2x

#[test]
fn scale2x_rules_on_one_block() {
    // B = D = a, F = H = b: E0 copies D, E3 copies F, E1 and E2 stay E.
    assert_eq!(scale2x_block(O, A, A, B, B), [A, O, O, B]);
    // B = F and D = H: E1 copies F and E2 copies D.
    assert_eq!(scale2x_block(O, A, B, A, B), [O, A, B, O]);
    // Only B = F: E1 alone copies.
    assert_eq!(scale2x_block(O, A, B, A, O), [O, A, O, O]);
    // All four neighbours equal: nothing copies (a lone pixel stays square).
    assert_eq!(scale2x_block(O, A, A, A, A), [O, O, O, O]);
    // D = H (and not B, F): E2 copies.
    assert_eq!(scale2x_block(O, A, B, O, B), [O, O, B, O]);
}

#[test]
fn scale2x_of_a_diagonal_is_a_staircase() {
    // Worked by hand from the four rules (outside the sprite is
    // transparent, like '.').
    let src = ascii(&["#..", ".#.", "..#"]);
    let want = ascii(&["##....", "###...", ".###..", "..###.", "...###", "....##"]);
    assert_eq!(first_difference(&scale2x(&src), &want), None);
}

#[test]
fn scale2x_of_a_coloured_corner() {
    let src = ascii(&[".a.", "aob", ".b."]);
    let got = scale2x(&src);
    let block: Vec<Rgba> = [(2, 2), (3, 2), (2, 3), (3, 3)]
        .iter()
        .map(|&(x, y)| got.get(px(x, y)))
        .collect();
    assert_eq!(block, vec![A, O, O, B]);
    // The transparent corner pixel (0, 0) has a to its right and below, so
    // its bottom-right sub-pixel joins them (H = F = a); its top-left stays
    // transparent.
    assert_eq!(got.get(px(1, 1)), A);
    assert_eq!(got.get(px(0, 0)), [0, 0, 0, 0]);
}

#[test]
fn lazy_8x_equals_scale2x_three_times() {
    for (_, s) in fixture_sprites()
        .into_iter()
        .chain([("demo".to_string(), pixtween::demo::sprite())])
    {
        let twice = scale2x(&scale2x(&s));
        assert_eq!(
            first_difference(&Upscaled8::with_levels(&s, 2).to_sprite(), &twice),
            None
        );
        let thrice = scale2x(&twice);
        let lazy = Upscaled8::new(&s).to_sprite();
        assert_eq!(first_difference(&lazy, &thrice), None);
        assert_eq!(lazy.palette(), s.palette(), "Scale2x invents no colour");
    }
}

/// Every colouring of the 13 source pixels within Manhattan distance 2 of
/// a pixel (all that its inner 8× sub-pixels depend on), up to `k`
/// distinct colours, as restricted-growth strings.
fn for_each_diamond_colouring(k: u8, mut f: impl FnMut(&Sprite)) -> u64 {
    let cells: Vec<Pixel> = (0..5)
        .flat_map(|y| (0..5).map(move |x| Pixel::new(x, y)))
        .filter(|p| (p.x - 2).abs() + (p.y - 2).abs() <= 2)
        .collect();
    let mut a = vec![0u8; cells.len()];
    let mut s = Sprite::new(5, 5);
    let mut count = 0;
    fn rec(i: usize, blocks: u8, k: u8, a: &mut Vec<u8>, visit: &mut dyn FnMut(&[u8])) {
        if i == a.len() {
            visit(a);
            return;
        }
        for v in 0..=blocks.min(k - 1) {
            a[i] = v;
            rec(i + 1, blocks.max(v + 1), k, a, visit);
        }
    }
    rec(0, 0, k, &mut a, &mut |a: &[u8]| {
        for (c, v) in cells.iter().zip(a) {
            s.set(*c, [*v * 40, 10, 10, 255]);
        }
        count += 1;
        f(&s);
    });
    count
}

#[test]
fn scale2x_three_times_keeps_every_pixel_at_its_block_centre() {
    // The rest pose of rotsprite samples the sub-pixels around each block
    // centre; they must be the source pixel. Exhaustive over up to 3
    // colours (PEERS_SCALE2X_COLOURS raises it; 5 was run once).
    let k = std::env::var("PEERS_SCALE2X_COLOURS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let mut bad = 0u64;
    let n = for_each_diamond_colouring(k, |s| {
        let up = Upscaled8::new(s);
        let own = s.get(Pixel::new(2, 2));
        if [(19, 19), (20, 19), (19, 20), (20, 20)]
            .iter()
            .any(|&(x, y)| up.get(Pixel::new(x, y)) != own)
        {
            bad += 1;
        }
    });
    println!("{n} colourings with up to {k} colours");
    assert_eq!(bad, 0);
}

// --------------------------------------------------------------- rotsprite

#[test]
fn rotsprite_rest_pose_and_integer_translation_are_exact() {
    rest_pose_and_integer_translation_are_exact(Method::Rotsprite);
}

#[test]
fn cleanedge_rest_pose_and_integer_translation_are_exact() {
    rest_pose_and_integer_translation_are_exact(Method::Cleanedge);
}

/// A peer at rest gives the source, pixel for pixel, and moved by whole
/// pixels gives the source moved, on the demo and every fixture.
fn rest_pose_and_integer_translation_are_exact(method: Method) {
    for (name, base) in all_inputs(method) {
        let rest = base.anchors.clone();
        let mut own = with_keys(&base, &[(0, rest.clone()), (3, rest.clone())]);
        own.canvas = Canvas::of_source(base.source.width(), base.source.height());
        let t = tween(&own, &no_progress).unwrap();
        for f in &t.frames {
            assert_eq!(
                first_difference(&f.image, &own.source),
                None,
                "{name} rest frame {}",
                f.frame
            );
        }
        let mut moved_input = own.clone();
        moved_input.canvas = Canvas {
            width: base.source.width() + 12,
            height: base.source.height() + 12,
            offset_x: 6,
            offset_y: 6,
        };
        let d = Vector::new(-3.0, 5.0);
        let moved: Vec<Point> = rest.iter().map(|p| *p + d).collect();
        let moved_input = with_keys(&moved_input, &[(0, rest.clone()), (2, moved)]);
        let t = tween(&moved_input, &no_progress).unwrap();
        let want = {
            let mut w = Sprite::new(moved_input.canvas.width, moved_input.canvas.height);
            for p in base.source.positions() {
                w.set(p.offset(6 - 3, 6 + 5), base.source.get(p));
            }
            w
        };
        let last = t.frames.last().unwrap();
        assert_eq!(
            first_difference(&last.image, &want),
            None,
            "{name} translated"
        );
    }
}

#[test]
fn palette_stays_the_source_on_a_30_degree_turn() {
    for method in [Method::Rotsprite, Method::Downsample] {
        let input = demo_turn(method);
        let t = tween(&input, &no_progress).unwrap();
        t.check_invariants(&input).unwrap();
        // Not trivially: the turn moves pixels.
        assert_ne!(t.frames[6].image, t.frames[0].image, "{method}");
        for (name, s) in fixture_sprites() {
            let input = pixtween::quality::turn_input(&s, 30f64.to_radians(), 7, method);
            let t = tween(&input, &no_progress).unwrap();
            t.check_invariants(&input)
                .unwrap_or_else(|e| panic!("{method} {name}: {e}"));
        }
    }
}

#[test]
fn rotsprite_is_not_nearest() {
    // On a turn the 8× sampling differs from sampling the source directly
    // (otherwise the method would be pointless).
    let r = tween(&demo_turn(Method::Rotsprite), &no_progress).unwrap();
    let n = tween(&demo_turn(Method::Nearest), &no_progress).unwrap();
    assert_ne!(r.frames[6].image, n.frames[6].image);
}

// -------------------------------------------------------------- downsample

#[test]
fn simple_points() {
    let set = |rows: &'static [&'static str]| {
        move |p: Pixel| {
            rows.get(p.y as usize)
                .and_then(|r| r.as_bytes().get(p.x as usize))
                .is_some_and(|c| *c == b'#')
        }
    };
    // The end of a line and an L corner are simple; the middle of a line,
    // an isolated pixel and a pixel of a one-pixel ring are not.
    assert!(is_simple(set(&["...", ".##", "..."]), px(1, 1)));
    assert!(is_simple(set(&["...", ".##", "..#"]), px(2, 1)));
    assert!(!is_simple(set(&["...", "###", "..."]), px(1, 1)));
    assert!(!is_simple(set(&["...", ".#.", "..."]), px(1, 1)));
    assert!(!is_simple(set(&[".#.", "#.#", ".#."]), px(1, 0)));
    // Inside a blob: removing it would open a hole.
    assert!(!is_simple(set(&["###", "###", "###"]), px(1, 1)));
}

fn line(pixels: &[(i32, i32)]) -> RasterLine {
    RasterLine {
        pixels: pixels.iter().map(|&(x, y)| px(x, y)).collect(),
        colours: vec![K; pixels.len()],
    }
}

fn sorted(pixels: &[Pixel]) -> Vec<Pixel> {
    let mut v = pixels.to_vec();
    v.sort();
    v
}

#[test]
fn downsample_keeps_straight_lines() {
    let h: Vec<(i32, i32)> = (0..7).map(|x| (x, 0)).collect();
    let r = downsample_line(
        &[Point::new(0.0, 0.0), Point::new(6.0, 0.0)],
        &line(&h),
        &[],
        false,
    );
    assert_eq!(r.pixels, line(&h).pixels);
    let d: Vec<(i32, i32)> = (0..6).map(|i| (i, i)).collect();
    let r = downsample_line(
        &[Point::new(0.0, 0.0), Point::new(5.0, 5.0)],
        &line(&d),
        &[],
        false,
    );
    // The diagonal's stroke also covers the corners of the pixels beside
    // it; they go first, leaving the diagonal.
    assert_eq!(sorted(&r.pixels), sorted(&line(&d).pixels));
}

#[test]
fn downsample_follows_the_reference_not_the_bresenham_line() {
    // A reference one pixel above the given raster in its middle: the
    // middle pixels move up, the fixed ends stay.
    let raster = line(&[(0, 1), (1, 1), (2, 1), (3, 1), (4, 1)]);
    let reference = [
        Point::new(0.0, 1.0),
        Point::new(1.0, 0.0),
        Point::new(3.0, 0.0),
        Point::new(4.0, 1.0),
    ];
    let r = downsample_line(&reference, &raster, &[], false);
    assert_eq!(
        sorted(&r.pixels),
        sorted(&[px(0, 1), px(1, 0), px(2, 0), px(3, 0), px(4, 1)])
    );
    assert!(r.colours.iter().all(|c| *c == K));
}

#[test]
fn downsample_keeps_loops_closed() {
    // A 4-pixel diamond: its stroke covers the centre pixel, but the loop
    // must keep its hole.
    let ring = line(&[(1, 0), (2, 1), (1, 2), (0, 1)]);
    let reference = [
        Point::new(1.0, 0.0),
        Point::new(2.0, 1.0),
        Point::new(1.0, 2.0),
        Point::new(0.0, 1.0),
        Point::new(1.0, 0.0),
    ];
    let r = downsample_line(&reference, &ring, &[], true);
    assert_eq!(sorted(&r.pixels), sorted(&ring.pixels));
    // A square loop of 12 pixels: its four corner pixels are staircase
    // corners (simple points), so they go; the 8-pixel ring stays closed.
    let mut sq = Vec::new();
    for i in 0..3 {
        sq.push((i, 0));
    }
    for i in 0..3 {
        sq.push((3, i));
    }
    for i in (1..4).rev() {
        sq.push((i, 3));
    }
    for i in (1..4).rev() {
        sq.push((0, i));
    }
    let reference: Vec<Point> = [(0, 0), (3, 0), (3, 3), (0, 3), (0, 0)]
        .iter()
        .map(|&(x, y)| Point::new(f64::from(x), f64::from(y)))
        .collect();
    let r = downsample_line(&reference, &line(&sq), &[], true);
    let corners = [px(0, 0), px(3, 0), px(3, 3), px(0, 3)];
    let want: Vec<Pixel> = line(&sq)
        .pixels
        .into_iter()
        .filter(|p| !corners.contains(p))
        .collect();
    assert_eq!(sorted(&r.pixels), sorted(&want));
}

/// Checks one line: 8-connected as a set, no 2×2 block, holds `must`.
fn check_line(l: &RasterLine, must: &[Pixel]) -> Result<(), String> {
    if l.pixels.is_empty() {
        return Err("empty line".into());
    }
    let mut seen = vec![false; l.pixels.len()];
    let mut stack = vec![0];
    seen[0] = true;
    while let Some(i) = stack.pop() {
        for (j, q) in l.pixels.iter().enumerate() {
            if !seen[j] && l.pixels[i].is_8_neighbour(*q) {
                seen[j] = true;
                stack.push(j);
            }
        }
    }
    if seen.iter().any(|s| !s) {
        return Err(format!("not 8-connected: {:?}", l.pixels));
    }
    for p in &l.pixels {
        let block = [p.offset(1, 0), p.offset(0, 1), p.offset(1, 1)];
        if block.iter().all(|q| l.pixels.contains(q)) {
            return Err(format!("2×2 block at {p:?}"));
        }
    }
    for m in must {
        if !l.pixels.contains(m) {
            return Err(format!("{m:?} missing"));
        }
    }
    Ok(())
}

#[test]
fn downsample_lines_stay_connected_and_attached_on_a_turn() {
    // The demo's lines turned rigidly by several angles (the references
    // and junctions move exactly as a rigid mesh would move them).
    let source = pixtween::demo::sprite();
    let features: FeatureSet = extract(&source, &FeatureSource::Auto).unwrap();
    let idx = polyline_path_indices(&features);
    let c = Point::new(24.0, 26.0);
    let off = Vector::new(11.0, 11.0);
    let mut checked = 0;
    for deg in [0.0f64, 5.0, 13.0, 30.0, 45.0, 71.0] {
        let a = deg.to_radians();
        let turn = |p: Point| c + (p - c).rotate(a) + off;
        let polys: Vec<Vec<Point>> = features
            .lines
            .iter()
            .map(|l| l.polyline.iter().map(|p| turn(*p)).collect())
            .collect();
        let js: Vec<Point> = features
            .junctions
            .iter()
            .map(|j| turn(j.pixel.center()))
            .collect();
        let bres = rasterize_lines(&source, &features, &idx, &polys, &js);
        let jp: Vec<Pixel> = js.iter().map(|p| p.to_pixel()).collect();
        let ds = downsample_lines(&features, &polys, &bres, &jp);
        assert_eq!(ds.len(), features.lines.len());
        for (m, (l, fl)) in ds.iter().zip(&features.lines).enumerate() {
            let mut must: Vec<Pixel> = fl
                .start_junction
                .iter()
                .chain(fl.end_junction.iter())
                .chain(fl.through_junctions.iter().map(|(_, j)| j))
                .map(|&j| jp[j])
                .collect();
            if !fl.closed {
                must.push(bres[m].pixels[0]);
                must.push(*bres[m].pixels.last().unwrap());
            }
            check_line(l, &must).unwrap_or_else(|e| panic!("{deg}° line {m}: {e}"));
            // Colours come from the line's own Bresenham pixels.
            assert!(l.colours.iter().all(|c| bres[m].colours.contains(c)));
            checked += 1;
        }
    }
    assert!(checked > 30);
}

/// An L-corner pixel of the outline (as [`l_corners`] counts them).
fn is_l_corner(img: &Sprite, dark: &impl Fn(Rgba) -> bool, p: Pixel) -> bool {
    let m = |q: Pixel| dark(img.get(q));
    m(p) && [(1, 1), (1, -1), (-1, 1), (-1, -1)]
        .iter()
        .any(|&(dx, dy)| m(p.offset(dx, 0)) && m(p.offset(0, dy)) && !m(p.offset(dx, dy)))
}

#[test]
fn downsample_rest_pose_only_drops_staircase_corners() {
    // Not exact by nature: the method thins every line to one pixel
    // without removable "L" corner pixels, so a source drawn with such
    // corners loses them at rest. Everything else is exactly the source,
    // and the demo does lose some (so this test can fail both ways).
    let mut dropped = 0;
    for (name, base) in all_inputs(Method::Downsample) {
        let mut input = with_keys(&base, &[(0, base.anchors.clone())]);
        input.canvas = Canvas::of_source(base.source.width(), base.source.height());
        let t = tween(&input, &no_progress).unwrap();
        let img = &t.frames[0].image;
        let outline = Outline::of_source(&input.source, &input.features).unwrap();
        let dark = |c: Rgba| outline.is_dark(c);
        let features = extract(&input.source, &input.features).unwrap();
        for p in img.positions() {
            if img.get(p) == input.source.get(p) {
                continue;
            }
            assert!(
                features.is_feature(p) && is_l_corner(&input.source, &dark, p) && !dark(img.get(p)),
                "{name}: {p:?} changed and is not a dropped L corner"
            );
            dropped += 1;
        }
        assert!(l_corners(img, dark) <= l_corners(&input.source, dark));
    }
    assert!(dropped > 0);
}

#[test]
fn downsample_integer_translation_is_the_rest_pose_shifted() {
    for (name, base) in all_inputs(Method::Downsample) {
        let mut input = base.clone();
        input.canvas = Canvas {
            width: base.source.width() + 12,
            height: base.source.height() + 12,
            offset_x: 6,
            offset_y: 6,
        };
        let d = Vector::new(4.0, -3.0);
        let moved: Vec<Point> = base.anchors.iter().map(|p| *p + d).collect();
        let input = with_keys(&input, &[(0, base.anchors.clone()), (3, moved)]);
        let t = tween(&input, &no_progress).unwrap();
        let first = &t.frames[0].image;
        let last = &t.frames[3].image;
        assert_eq!(
            first_difference(&first.shifted(4, -3), last),
            None,
            "{name}"
        );
    }
}

// ----------------------------------------------------------------- quality

#[test]
fn jaggies_count_non_monotonic_triplets_of_frame_lines() {
    let outline = Outline {
        threshold: Some(20),
        colours: vec![K],
    };
    // Spans 3, 1, 3 (horizontal runs): one non-monotonic triplet.
    let jag = ascii(&["###......", "...#.....", "....###..", "........."]);
    assert_eq!(jaggies(&jag, &outline).unwrap(), 1);
    // Spans 3, 2, 1: monotone.
    let smooth = ascii(&["###....", "...##..", ".....#.", "......#"]);
    assert_eq!(jaggies(&smooth, &outline).unwrap(), 0);
    // A mask outline sees the same lines.
    let by_colour = Outline {
        threshold: None,
        colours: vec![K],
    };
    assert_eq!(jaggies(&jag, &by_colour).unwrap(), 1);
}

#[test]
fn sequence_counts_on_tiny_frames() {
    let outline = Outline {
        threshold: Some(20),
        colours: vec![K],
    };
    let src = ascii(&["#####", "ooooo"]);
    let broken = ascii(&["##.##", "ooooo"]);
    let thick = ascii(&["###..", "oo###"]);
    let foreign = Sprite::from_ascii(&["#####", "xxxxx"], &[('#', K), ('x', [1, 2, 3, 255])]);
    let c = count_sequence(
        &src,
        &[src.clone(), broken.clone(), src.clone(), thick.clone()],
        &outline,
    )
    .unwrap();
    assert_eq!(c.source_components, 1);
    assert_eq!(c.extra_components, vec![0, 1, 0, 0]);
    assert_eq!(c.broken(), 1);
    assert_eq!(c.worst_broken(), 1);
    assert_eq!(c.l_corners, vec![0, 0, 0, 2]);
    // (2, 0) blinks off in frame 1 and back on in frame 2.
    assert_eq!(c.flicker, 1);
    assert!(c.palette_ok);
    let c = count_sequence(&src, &[foreign], &outline).unwrap();
    assert!(!c.palette_ok);
    assert_eq!(dark_components(&broken, |x| outline.is_dark(x)), 2);
}

#[test]
fn auto_anchors_and_turn_canvas() {
    let s = ascii(&["..#..", ".#o#.", "#ooo#", ".#o#.", "..#.."]);
    let a = auto_anchors(&s);
    assert_eq!(
        a,
        vec![
            Point::new(2.0, 2.0),
            Point::new(2.0, 0.0),
            Point::new(2.0, 4.0)
        ]
    );
    let c = turn_canvas(&s, 3);
    // The circle through the corners has diameter √50 ≈ 7.07 → 8, plus 3
    // each side; the sprite centre (2, 2) lands on the canvas centre.
    assert_eq!((c.width, c.height), (14, 14));
    assert_eq!((c.offset_x, c.offset_y), (5, 5));
    // Every rotation of the sprite fits.
    let centre = Point::new(2.0, 2.0);
    for deg in (0..360).step_by(15) {
        let a = f64::from(deg).to_radians();
        for p in s.positions() {
            for (dx, dy) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)] {
                let q = centre + (p.center() + Vector::new(dx, dy) - centre).rotate(a);
                let (x, y) = (q.x + f64::from(c.offset_x), q.y + f64::from(c.offset_y));
                assert!(
                    x >= -0.5
                        && y >= -0.5
                        && x <= f64::from(c.width) - 0.5
                        && y <= f64::from(c.height) - 0.5
                );
            }
        }
    }
}

#[test]
fn quality_report_covers_every_sprite_and_method() {
    let sprites = SpriteDir::new("quality");
    let text = pixtween::cli::quality::report(&sprites.0, 4, 30.0).unwrap();
    let (methods, _) = pixtween::quality::available_methods();
    assert!(text.contains("## Rigid turn") && text.contains("## Nod"));
    // The scale motions of issue 17, with their 2×2-block and size columns.
    assert!(text.contains("## Grow 1.5×") && text.contains("## Squash 1.3× wide, 0.7× high"));
    assert_eq!(text.matches("| size error max (px) |").count(), 2);
    for m in &methods {
        let rows = text
            .lines()
            .filter(|l| l.starts_with(&format!("| {m} | ")))
            .count();
        assert_eq!(rows, 4, "{m}");
    }
    for (name, _) in fixture_sprites() {
        assert_eq!(text.matches(&format!("| {name} (")).count(), 4, "{name}");
    }
    assert!(!text.contains("error:"));
}

// ----------------------------------------------------------------- compare

#[test]
fn compare_writes_a_sheet_of_rows_by_columns() {
    let dir = std::env::temp_dir().join(format!("pixtween-peers-compare-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let knight = pixtween::demo::creature(20);
    pixtween::raster::io::write_png_atomic(&dir.join("knight.png"), &knight).unwrap();
    let request = dir.join("req.json");
    std::fs::write(
        &request,
        r#"{"format": "pixtween/1", "source": "knight.png", "method": "optimized",
            "anchors": {"c": {"x": 10, "y": 12}, "t": {"x": 10, "y": 5}},
            "keyframes": [{"frame": 0}, {"frame": 4, "anchors": {"t": {"x": 13, "y": 6}}}],
            "canvas": {"width": 26, "height": 24, "offset": {"x": 4, "y": 2}}}"#,
    )
    .unwrap();
    let out = dir.join("sheet.png");
    let notes = write_comparison(&request, &out, true, None).unwrap();
    let sheet = read_png(&out, &Default::default()).unwrap();
    let (methods, skipped) = pixtween::quality::available_methods();
    let ablation_rows = if pixtween::cli::compare::ablation_unavailable().is_none() {
        3
    } else {
        0
    };
    assert_eq!(
        notes.len(),
        skipped.len() + usize::from(ablation_rows == 0),
        "{notes:?}"
    );
    let layout = Layout {
        frame_w: 26,
        frame_h: 24,
        scale: default_scale(26, 24),
        columns: 5,
        rows: methods.len() as u32 + ablation_rows,
        text_scale: 2,
    };
    // The widest caption decides the width when the frames are narrower.
    let (w, h) = (sheet.width(), sheet.height());
    assert_eq!(h, layout.size(0).1);
    assert!(w >= layout.size(0).0);
    // Row 0 is `nearest`, frame 0 is the source placed on the canvas.
    let (x0, y0) = layout.frame_origin(0, 0);
    let s = layout.scale as i32;
    for p in knight.positions().filter(|p| knight.is_opaque_at(*p)) {
        let q = px(x0 as i32 + (p.x + 4) * s, y0 as i32 + (p.y + 2) * s);
        assert_eq!(sheet.get(q), knight.get(p), "{p:?}");
    }
    // And the last row's last frame sits inside the sheet.
    let (xl, yl) = layout.frame_origin(layout.rows - 1, 4);
    assert!(xl + 26 * layout.scale <= w && yl + 24 * layout.scale <= h);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Regression (found by `examples/line_invariants` on the shared sprites'
/// turn): a two-pixel line turned so that both of its ends round to one
/// pixel was drawn one pixel long, which the optimizer's structure check
/// refuses and cannot repair. It keeps its second pixel, the 8-neighbour
/// in the direction of its deformed polyline.
#[test]
fn regression_a_short_line_turned_into_one_pixel_keeps_two() {
    let source = Sprite::from_ascii(
        &["wwwwww", "w##www", "wwwwww", "wwwwww"],
        &[('w', [240, 240, 240, 255]), ('#', [0, 0, 0, 255])],
    );
    let features = extract(&source, &FeatureSource::Threshold(20)).unwrap();
    features.check_invariants().unwrap();
    let m = features
        .lines
        .iter()
        .position(|l| l.pixels.len() == 2 && !l.closed)
        .expect("the dash is one open two-pixel line");
    let idx = polyline_path_indices(&features);
    // Turned 20° and moved: 1 px apart, both ends inside pixel (3, 3).
    let (a, b) = (Point::new(2.55, 2.7), Point::new(3.49, 3.04));
    assert_eq!(
        (a.to_pixel(), b.to_pixel()),
        (Pixel::new(3, 3), Pixel::new(3, 3))
    );
    let polys: Vec<Vec<Point>> = features
        .lines
        .iter()
        .enumerate()
        .map(|(k, l)| {
            if k == m {
                let n = l.polyline.len();
                (0..n)
                    .map(|i| {
                        if i == 0 {
                            a
                        } else if i + 1 == n {
                            b
                        } else {
                            a + (b - a) * 0.5
                        }
                    })
                    .collect()
            } else {
                l.polyline.clone()
            }
        })
        .collect();
    let js: Vec<Point> = features
        .junctions
        .iter()
        .map(|j| j.pixel.center())
        .collect();
    let lines = rasterize_lines(&source, &features, &idx, &polys, &js);
    assert_eq!(lines[m].pixels, vec![Pixel::new(3, 3), Pixel::new(4, 3)]);
    assert_eq!(lines[m].colours, vec![[0, 0, 0, 255]; 2]);
}

/// Regression (found by `examples/line_invariants` on the shared sprites'
/// turn and squash): a free line end a pixel or two beyond a junction the
/// line passes through, squashed into that junction's pixel, made the line
/// *start* at its through-junction, which the optimizer's structure check
/// refuses. The end keeps a pixel of its own beyond the junction.
#[test]
fn regression_a_free_end_squashed_into_its_junction_keeps_its_pixel() {
    use pixtween::optimize::{Topology, check_invariants};
    use pixtween::raster::FrameLines;
    let source = Sprite::from_ascii(
        &[
            "wwwwwww", "www#www", "www#www", "#######", "www#www", "www#www", "wwwwwww",
        ],
        &[('w', [240, 240, 240, 255]), ('#', [0, 0, 0, 255])],
    );
    let features = extract(&source, &FeatureSource::Threshold(20)).unwrap();
    features.check_invariants().unwrap();
    assert_eq!(features.junctions.len(), 1);
    let across = features
        .lines
        .iter()
        .position(|l| l.pixels.iter().all(|p| p.y == 3))
        .expect("the horizontal bar is one line through the junction");
    assert_eq!(features.lines[across].through_junctions.len(), 1);
    // Squashed to 0.1× across about x = 3: both ends round into (3, 3).
    let squash = |p: Point| Point::new(3.0 + 0.1 * (p.x - 3.0), p.y);
    let polys: Vec<Vec<Point>> = (features.lines.iter())
        .map(|l| l.polyline.iter().map(|p| squash(*p)).collect())
        .collect();
    let js: Vec<Point> = (features.junctions.iter())
        .map(|j| squash(j.pixel.center()))
        .collect();
    let idx = polyline_path_indices(&features);
    let lines = rasterize_lines(&source, &features, &idx, &polys, &js);
    assert_eq!(lines[across].pixels, vec![px(2, 3), px(3, 3), px(4, 3)]);
    let frame = FrameLines {
        lines,
        references: polys,
        junctions: vec![px(3, 3)],
    };
    check_invariants(&frame, &Topology::new(&features)).unwrap();
}
