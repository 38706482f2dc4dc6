//! Squash, stretch and scale (issue 17, `"deformation": "stretch"`), on
//! fixtures drawn in code: a small outlined blob with an inner line and the
//! demo creature. Uniform 2× and 1.5× grows and a 0.7× shrink, and a
//! squash → stretch → rest cycle, each checked for what the paper promises
//! of its lines (one pixel wide, connected: the optimizer's
//! `check_invariants` on every frame's lines, and no more outline pieces
//! than the source), the palette kept (`Tween::check_invariants`) and the
//! final size within one pixel of the target; and, for the optimized lines
//! of scaled frames, no staircase L corner left that could be cut and no
//! 2×2 outline block outside the source's dark areas beyond the source's.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::arap::{Deformation, Easing};
use pixtween::geom::Point;
use pixtween::optimize::{Topology, check_invariants};
use pixtween::pipeline::{KeyPose, Method, Tween, TweenInput, no_progress, tween};
use pixtween::quality::{
    Outline, bottom_centre, dark_components, opaque_box, scale_canvas, size_error, spread_anchors,
};
use pixtween::raster::Sprite;

const K: [u8; 4] = [20, 18, 30, 255];
const O: [u8; 4] = [200, 120, 60, 255];
const W: [u8; 4] = [240, 240, 230, 255];

/// An outlined blob with white eyes and a dark line across its belly (a
/// second, open feature line).
fn blob() -> Sprite {
    Sprite::from_ascii(
        &[
            "......####......",
            "....##oooo##....",
            "...#oooooooo#...",
            "..#oowoooowoo#..",
            ".#oooooooooooo#.",
            ".#oooooooooooo#.",
            "#oooooooooooooo#",
            "#oooo######oooo#",
            "#oooooooooooooo#",
            ".#oooooooooooo#.",
            "..##oooooooo##..",
            "....########....",
        ],
        &[('#', K), ('o', O), ('w', W)],
    )
}

fn fixtures() -> Vec<(&'static str, Sprite)> {
    vec![("blob", blob()), ("demo", pixtween::demo::sprite())]
}

fn scaled(p: Point, pivot: Point, sx: f64, sy: f64) -> Point {
    Point::new(
        pivot.x + sx * (p.x - pivot.x),
        pivot.y + sy * (p.y - pivot.y),
    )
}

/// A stretch tween of `sprite` through `keys` = (frame, sx, sy) about the
/// bottom centre, the anchors spread over the sprite.
fn scale_tween(sprite: &Sprite, keys: &[(u32, f64, f64)], method: Method) -> TweenInput {
    let anchors = spread_anchors(sprite);
    let feet = bottom_centre(sprite);
    let (mut big_x, mut big_y) = (1.0f64, 1.0f64);
    for &(_, sx, sy) in keys {
        big_x = big_x.max(sx);
        big_y = big_y.max(sy);
    }
    TweenInput {
        source: sprite.clone(),
        keyframes: keys
            .iter()
            .map(|&(frame, sx, sy)| KeyPose {
                frame,
                pose: anchors.iter().map(|p| scaled(*p, feet, sx, sy)).collect(),
                easing: Easing::EaseInOut,
            })
            .collect(),
        anchors,
        method,
        features: pixtween::lines::FeatureSource::Auto,
        canvas: scale_canvas(sprite, big_x, big_y, feet, 3),
        weights: Default::default(),
        deformation: Deformation::Stretch,
    }
}

/// Every check of the module doc on one tween; `targets` = (frame, sx, sy).
/// The last frame must be within 1 px of its size, earlier keyframes
/// within 1.5 px (the goal: the optimizer may move an outline one
/// pixel out where its position term allows it).
fn check(name: &str, input: &TweenInput, t: &Tween, targets: &[(u32, f64, f64)]) {
    let ctx = format!("{name} {} {targets:?}", input.method);
    t.check_invariants(input)
        .unwrap_or_else(|e| panic!("{ctx}: {e}"));
    let outline = Outline::of_source(&input.source, &input.features).unwrap();
    let dark = |c| outline.is_dark(c);
    let source_pieces = dark_components(&input.source, dark);
    let topology = Topology::new(&t.features);
    for (n, f) in t.frames.iter().enumerate() {
        let pieces = dark_components(&f.image, dark);
        assert!(
            pieces <= source_pieces,
            "{ctx}: frame {} has {pieces} outline pieces, the source {source_pieces}",
            f.frame
        );
        if let Some(lines) = &t.lines {
            if input.method == Method::Optimized {
                check_invariants(&lines.frames[n], &topology)
                    .unwrap_or_else(|e| panic!("{ctx}: frame {} lines: {e}", f.frame));
            } else {
                for (m, line) in lines.frames[n].lines.iter().enumerate() {
                    for w in line.pixels.windows(2) {
                        assert!(
                            w[0].is_8_neighbour(w[1]),
                            "{ctx}: frame {} line {m} breaks",
                            f.frame
                        );
                    }
                }
            }
        }
    }
    for &(frame, sx, sy) in targets {
        let f = t.frames.iter().find(|f| f.frame == frame).unwrap();
        let err = size_error(&input.source, &f.image, sx, sy).unwrap();
        let last = t.frames.last().is_some_and(|l| l.frame == frame);
        let tolerance = if last { 1.0 } else { 1.5 };
        assert!(
            err <= tolerance,
            "{ctx}: frame {frame} is {err} px off the {sx}×{sy} size"
        );
    }
}

#[test]
fn uniform_grow_and_shrink_keep_one_pixel_connected_outlines() {
    for (name, sprite) in fixtures() {
        for s in [2.0, 1.5, 0.7] {
            for method in [Method::Bresenham, Method::Optimized] {
                let keys = [(0, 1.0, 1.0), (4, s, s)];
                let input = scale_tween(&sprite, &keys, method);
                let t = tween(&input, &no_progress).expect("tween");
                check(name, &input, &t, &keys);
            }
        }
    }
}

#[test]
fn squash_stretch_rest_cycle_keeps_the_feet_on_the_ground() {
    for (name, sprite) in fixtures() {
        let keys = [(0, 1.0, 1.0), (3, 1.3, 0.7), (6, 0.8, 1.25), (9, 1.0, 1.0)];
        for method in [Method::Bresenham, Method::Optimized] {
            let input = scale_tween(&sprite, &keys, method);
            let t = tween(&input, &no_progress).expect("tween");
            check(name, &input, &t, &keys);
            let (_, _, _, rest_bottom) = opaque_box(&t.frames[0].image).unwrap();
            for f in &t.frames {
                let (_, _, _, bottom) = opaque_box(&f.image).unwrap();
                assert!(
                    (bottom - rest_bottom).abs() <= 1,
                    "{name} {method}: frame {} bottom row {bottom}, rest {rest_bottom}",
                    f.frame
                );
            }
            // The last keyframe is the rest pose again, exactly (the
            // optimizer may keep a line where the frame before had it).
            if method == Method::Bresenham {
                assert_eq!(
                    t.frames.last().unwrap().image,
                    t.frames[0].image,
                    "{name} {method}"
                );
            }
        }
    }
}

#[test]
fn in_betweens_scale_geometrically() {
    // From 1× to 2× in 4 linear frames: frame 2 is √2×, frame 1 2^¼×.
    let sprite = blob();
    let mut input = scale_tween(&sprite, &[(0, 1.0, 1.0), (4, 2.0, 2.0)], Method::Nearest);
    for k in &mut input.keyframes {
        k.easing = Easing::Linear;
    }
    let t = tween(&input, &no_progress).expect("tween");
    let feet = bottom_centre(&sprite);
    let width = |shape: &[Point]| {
        let xs = shape.iter().map(|p| p.x);
        xs.clone().fold(f64::MIN, f64::max) - xs.fold(f64::MAX, f64::min)
    };
    let rest = width(&t.shapes[0]);
    for (n, shape) in t.shapes.iter().enumerate() {
        let want = 2f64.powf(n as f64 / 4.0);
        let got = width(shape) / rest;
        assert!(
            (got - want).abs() < 1e-9,
            "frame {n}: {got}× instead of {want}×"
        );
        // The feet (the pivot) stay where they are: the mesh's bottom
        // edge, below them, scales about them.
        let bottom = |shape: &[Point]| shape.iter().map(|p| p.y).fold(f64::MIN, f64::max);
        let below = bottom(shape) - feet.y;
        let rest_below = bottom(&t.shapes[0]) - feet.y;
        assert!(
            (below - want * rest_below).abs() < 1e-9,
            "frame {n}: {below} vs {rest_below}"
        );
    }
}

#[test]
fn stretch_at_rest_and_on_a_translation_is_the_sprite_itself() {
    for (name, sprite) in fixtures() {
        let mut input = scale_tween(&sprite, &[(0, 1.0, 1.0), (3, 1.0, 1.0)], Method::Optimized);
        input.keyframes[1].pose = input
            .anchors
            .iter()
            .map(|p| *p + pixtween::geom::Vector::new(2.0, -1.0))
            .collect();
        let t = tween(&input, &no_progress).expect("tween");
        let mut rigid = input.clone();
        rigid.deformation = Deformation::Rigid;
        let r = tween(&rigid, &no_progress).expect("tween");
        for (a, b) in t.frames.iter().zip(&r.frames) {
            assert_eq!(a.image, b.image, "{name} frame {}", a.frame);
        }
    }
}

#[test]
fn a_fold_thinner_than_a_pixel_is_cut_out_of_its_line() {
    use pixtween::geom::Pixel;
    use pixtween::raster::bresenham::{RasterLine, collapse_folds};
    let sprite = Sprite::from_ascii(&["#####"], &[('#', K)]);
    let features =
        pixtween::lines::extract(&sprite, &pixtween::lines::FeatureSource::Auto).unwrap();
    assert_eq!(features.lines.len(), 1);
    let px = |x: i32, y: i32| Pixel::new(x, y);
    // A spike folded flat: … (2,0) (1,0) (2,0) (3,0) …: the tip is dropped.
    let mut lines = vec![RasterLine {
        pixels: vec![px(0, 0), px(1, 0), px(2, 0), px(1, 0), px(2, 0), px(3, 0)],
        colours: vec![K; 6],
    }];
    collapse_folds(&mut lines, &features, &[]);
    assert_eq!(
        lines[0].pixels,
        vec![px(0, 0), px(1, 0), px(2, 0), px(3, 0)]
    );
    assert_eq!(lines[0].colours.len(), 4);
    // A repeated junction pixel is kept.
    let mut kept = vec![RasterLine {
        pixels: vec![px(0, 0), px(1, 0), px(2, 0), px(1, 0), px(2, 0), px(3, 0)],
        colours: vec![K; 6],
    }];
    collapse_folds(&mut kept, &features, &[px(1, 0), px(2, 0)]);
    assert_eq!(kept[0].pixels.len(), 6);
}

/// A leaf with a long, sharp point to the right, and a stalk below.
fn leaf() -> Sprite {
    Sprite::from_ascii(
        &[
            "....####..............",
            "...#gggg###...........",
            "..#gggggggg###........",
            ".#ggggggggggggg##.....",
            "#ggggggggggggggggg###.",
            ".#ggggggggggggggg##...",
            "..#ggggggggggg###.....",
            "...##ggggggg##........",
            ".....##ggg##..........",
            ".......###............",
            "........#.............",
            "........#.............",
        ],
        &[('#', K), ('g', [90, 170, 70, 255])],
    )
}

/// Regression (issue 17): under a squash the optimizer cut sharp points
/// (a wing's tip, a hat's brim) a pixel at a time — the metrics read a
/// tip as a spike and as a pixel that covers little — so the art ended up
/// to 2.7 px narrower than its anchors asked on the shared sprites. Tips
/// of the reference, and under stretch the outermost vertices, are now
/// fixed like line ends (`optimize::LineState::pin_tips`).
#[test]
fn a_squash_keeps_the_sharp_point_of_a_leaf() {
    // Without the pins: leaf 2.4 px off at 1.4×0.6 and 1.2 px at 1.2×0.8,
    // blob 2.4 and 1.2 px; with them 0.8, 0.4, 0.8 and 0.8 px.
    for (name, sprite) in [("leaf", leaf()), ("blob", blob())] {
        for (sx, sy) in [(1.4, 0.6), (1.2, 0.8)] {
            let keys = [(0, 1.0, 1.0), (6, sx, sy)];
            let input = scale_tween(&sprite, &keys, Method::Optimized);
            let t = tween(&input, &no_progress).expect("tween");
            // the last frame within 1 px of its size, and every other check
            check(name, &input, &t, &keys);
        }
    }
}

/// Issue 17: in a scaled frame the optimized lines keep no staircase "L"
/// corner that the paper's *delete* could cut (a free pixel of a line that
/// is not the artist's drawing moved, held by that line alone, whose path
/// neighbours touch): `optimize::corners` cuts them after the refinement
/// sweep.
#[test]
fn scaled_lines_keep_no_cuttable_l_corner() {
    use pixtween::optimize::LineState;
    use pixtween::optimize::corners::is_l_corner;
    use std::collections::HashMap;
    for (name, sprite) in [
        ("blob", blob()),
        ("demo", pixtween::demo::sprite()),
        ("leaf", leaf()),
    ] {
        for (sx, sy) in [(1.3, 0.7), (1.5, 1.5), (0.8, 1.2)] {
            let keys = [(0, 1.0, 1.0), (6, sx, sy)];
            let input = scale_tween(&sprite, &keys, Method::Optimized);
            let t = tween(&input, &no_progress).expect("tween");
            let topology = Topology::new(&t.features);
            let sequence = t.lines.as_ref().unwrap();
            for (n, frame) in sequence.frames.iter().enumerate() {
                let mut count: HashMap<_, usize> = HashMap::new();
                for l in &frame.lines {
                    for p in &l.pixels {
                        *count.entry(*p).or_default() += 1;
                    }
                }
                let on = |p| count.contains_key(&p);
                for (m, (line, topo)) in frame.lines.iter().zip(&topology.lines).enumerate() {
                    if LineState::new(topo, &line.pixels, &frame.junctions).frozen {
                        continue;
                    }
                    let k = line.pixels.len();
                    let inner: Vec<usize> = if topo.closed {
                        (0..k).collect()
                    } else {
                        (1..k - 1).collect()
                    };
                    for i in inner {
                        let p = line.pixels[i];
                        let prev = line.pixels[(i + k - 1) % k];
                        let next = line.pixels[(i + 1) % k];
                        let cuttable = !frame.junctions.contains(&p)
                            && count[&p] == 1
                            && prev.is_8_neighbour(next)
                            && k > if topo.closed { 4 } else { 2 };
                        assert!(
                            !(cuttable && is_l_corner(p, &on)),
                            "{name} {sx}×{sy} frame {n} line {m}: L corner at {p:?}"
                        );
                    }
                }
            }
        }
    }
}

/// Issue 17: the outlines stay one pixel wide when the art grows or
/// shrinks: no frame has a 2×2 block of outline pixels outside the
/// source's dark areas beyond the source's own
/// (`pixtween::quality::outline_blocks`), with the optimized lines.
#[test]
fn scaled_outlines_have_no_2x2_blocks_beyond_the_sources() {
    for (name, sprite) in fixtures() {
        for (sx, sy) in [(2.0, 2.0), (1.5, 1.5), (0.7, 0.7), (1.3, 0.7)] {
            let keys = [(0, 1.0, 1.0), (4, sx, sy)];
            let input = scale_tween(&sprite, &keys, Method::Optimized);
            let t = tween(&input, &no_progress).expect("tween");
            let outline = Outline::of_source(&input.source, &input.features).unwrap();
            let blocks =
                pixtween::cli::quality::scaled_outline_blocks(&sprite, &input, &t, &outline)
                    .unwrap();
            assert!(
                blocks.iter().all(|b| *b == 0),
                "{name} {sx}×{sy}: outline blocks per frame {blocks:?}"
            );
        }
    }
}

/// A ladder: two rails and rungs one pixel apart (a fill row between
/// each two), like the stacked feet of `tx_nut` in the shared sprites.
fn ladder() -> Sprite {
    Sprite::from_ascii(
        &[
            "..############..",
            "..#oooooooooo#..",
            "..############..",
            "..#oooooooooo#..",
            "..############..",
            "..#oooooooooo#..",
            "..############..",
            "..#oooooooooo#..",
            "..############..",
        ],
        &[('#', K), ('o', O)],
    )
}

/// Issue 17, item 2: squashed, rungs one pixel apart come 1.4 px apart and
/// round onto neighbouring rows, a two-pixel band of line pixels. They are
/// merged into one line there (`raster::collapse`): every frame's lines,
/// the initial Bresenham raster as well as the optimized, pass the
/// optimizer's `check_invariants` (no 2×2 block of line pixels), and no
/// frame has more outline pieces than the source. Before the merge the
/// Bresenham frames of the 1.3×0.7 squash had 2×2 blocks.
#[test]
fn squashed_rungs_one_pixel_apart_merge_into_one_line() {
    let sprite = ladder();
    for (sx, sy) in [(1.3, 0.7), (1.0, 0.6), (0.7, 0.7)] {
        let keys = [(0, 1.0, 1.0), (6, sx, sy)];
        for method in [Method::Bresenham, Method::Optimized] {
            let input = scale_tween(&sprite, &keys, method);
            let t = tween(&input, &no_progress).expect("tween");
            check("ladder", &input, &t, &keys);
            let topology = Topology::new(&t.features);
            for (n, frame) in t.lines.as_ref().unwrap().frames.iter().enumerate() {
                check_invariants(frame, &topology)
                    .unwrap_or_else(|e| panic!("ladder {sx}×{sy} {method} frame {n}: {e}"));
            }
        }
    }
}

/// Issue 17: a line end joined to a dark area the stretch grew is joined
/// by the shortest way (`fill::draw_attachments` with `shortest`). The
/// moved area pixel lies inside the grown area, and the whole segment to
/// it ran along the area's edge beside it: a two-pixel-thick band of
/// outline (in `pixtween quality`, 9 of the grow's 20 blocks and 13 of the
/// squash's 26). An end that already touches the area gets nothing; one
/// that does not gets the segment up to the first pixel touching it.
#[test]
fn a_line_end_joins_a_grown_dark_area_by_the_shortest_way() {
    use pixtween::fill::{Attachment, draw_attachments};
    use pixtween::geom::Pixel;
    use pixtween::raster::bresenham::RasterLine;
    const D: [u8; 4] = [60, 40, 40, 255];
    let source = Sprite::from_ascii(&["d"], &[('d', D)]);
    // A line along row 2 ending at (2, 2); the area a bar along row 3.
    let frame = Sprite::from_ascii(
        &[
            "..........",
            "..........",
            "###.......",
            "...dddddd.",
            "..........",
        ],
        &[('#', K), ('d', D)],
    );
    let line = |xs: std::ops::RangeInclusive<i32>, y: i32| RasterLine {
        pixels: xs.clone().map(|x| Pixel::new(x, y)).collect(),
        colours: xs.map(|_| K).collect(),
    };
    let lines = [line(0..=2, 2)];
    let a = [Attachment {
        line: 0,
        at_end: true,
        area_pixel: Pixel::new(0, 0),
    }];
    // The area pixel moved to the far end of the bar.
    let target = [Pixel::new(8, 3)];
    let mut old = frame.clone();
    draw_attachments(&mut old, &source, &lines, &a, &target, false);
    let band: Vec<i32> = (3..10)
        .filter(|x| old.get(Pixel::new(*x, 2)) == D)
        .collect();
    assert!(!band.is_empty(), "the full segment runs beside the bar");
    let mut short = frame.clone();
    draw_attachments(&mut short, &source, &lines, &a, &target, true);
    assert_eq!(short, frame, "the end already touches the bar");
    // Parted by a column: one pixel joins them.
    let parted = Sprite::from_ascii(
        &[
            "..........",
            "..........",
            "##........",
            "...dddddd.",
            "..........",
        ],
        &[('#', K), ('d', D)],
    );
    let lines = [line(0..=1, 2)];
    let mut short = parted.clone();
    draw_attachments(&mut short, &source, &lines, &a, &target, true);
    let mut want = parted.clone();
    want.set(Pixel::new(2, 2), D);
    assert_eq!(short, want);
}

/// A block of outline pixels in `img` not inside a dark area of `sample`
/// (as `quality::outline_blocks` counts them).
fn blocks_of(img: &Sprite, sample: &Sprite, dark: impl Fn([u8; 4]) -> bool + Copy) -> usize {
    pixtween::quality::outline_blocks(img, sample, dark)
}

/// Issue 17: a line drawn along the edge of a grown dark area (the line's
/// end ran two pixels under it: `cr_elephant`'s foot, `cr_hog`'s snout in
/// the shared sprites) makes a 2×2 block of outline colours; the thinning
/// (`fill::attach::thin_beside_areas`) cuts the line's end back by two
/// pixels, so that it meets the area at the area's corner column, as in
/// the source, rather than painting the grown area's pixels over. Exact,
/// and the outline stays one 8-connected piece.
#[test]
fn a_line_end_along_a_grown_dark_area_is_cut_back() {
    use pixtween::fill::attach::thin_beside_areas;
    use pixtween::raster::bresenham::RasterLine;
    const D: [u8; 4] = [10, 10, 10, 255];
    // The source: one open line (the frame's line is its deformed copy).
    let source = Sprite::from_ascii(&["o#######o"], &[('#', K), ('o', O)]);
    let features =
        pixtween::lines::extract(&source, &pixtween::lines::FeatureSource::Threshold(40)).unwrap();
    assert_eq!(features.lines.len(), 1);
    assert!(!features.lines[0].closed && features.lines[0].start_junction.is_none());
    let frame = Sprite::from_ascii(
        &[
            "oooooooo..",
            "ooooDDDD..",
            "ooooDDDD..",
            "#######...",
            "..........",
        ],
        &[('#', K), ('o', O), ('D', D)],
    );
    let sample = Sprite::from_ascii(
        &[
            "oooooooo..",
            "ooooDDDD..",
            "ooooDDDD..",
            "..........",
            "..........",
        ],
        &[('o', O), ('D', D)],
    );
    let line = RasterLine {
        pixels: (0..=6).map(|x| pixtween::geom::Pixel::new(x, 3)).collect(),
        colours: vec![K; 7],
    };
    let dark = |c: [u8; 4]| c[3] > 0 && c[0] <= 40 && c[1] <= 40 && c[2] <= 40;
    assert_eq!(blocks_of(&frame, &sample, dark), 2);
    let map = vec![None; (frame.width() * frame.height()) as usize];
    let mut img = frame.clone();
    let changed = thin_beside_areas(
        &mut img,
        &sample,
        (&source, &features),
        std::slice::from_ref(&line),
        &map,
        &|c| c,
    );
    let want = Sprite::from_ascii(
        &[
            "oooooooo..",
            "ooooDDDD..",
            "ooooDDDD..",
            "#####.....",
            "..........",
        ],
        &[('#', K), ('o', O), ('D', D)],
    );
    assert_eq!((&img, changed), (&want, 2));
    assert_eq!(blocks_of(&want, &sample, dark), 0);
    assert_eq!(dark_components(&want, dark), 1);
}
