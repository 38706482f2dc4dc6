//! The `cleanedge` peer (issue 15): torcado's cleanEdge through the
//! inverse map. Pixel-exact samples on small sprites drawn in code, the
//! palette, and what it changes against nearest-neighbour sampling (its
//! rest pose and integer translation are checked with the other peers',
//! in `tests/peers.rs`).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use pixtween::geom::Point;
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::{dark_components, turn_input};
use pixtween::raster::cleanedge::sample;
use pixtween::raster::{Rgba, Sprite, TRANSPARENT};

#[path = "support/tweens.rs"]
mod tweens;
use tweens::demo_turn;

const K: Rgba = [0, 0, 0, 255];
const A: Rgba = [200, 40, 40, 255];
const O: Rgba = [230, 200, 120, 255];

fn ascii(rows: &[&str]) -> Sprite {
    Sprite::from_ascii(rows, &[('#', K), ('a', A), ('o', O)])
}

fn at(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

/// A one-pixel 45° line on transparency.
fn diagonal() -> Sprite {
    ascii(&["#...", ".#..", "..#.", "...#"])
}

#[test]
fn every_pixel_centre_samples_its_own_pixel() {
    let sprites = [
        diagonal(),
        ascii(&["##......", "..##....", "....##..", "......##"]),
        ascii(&["#.#.", ".#.#", "#.#.", ".#.#"]),
        ascii(&[
            "..###..", ".#ooo#.", "#oaoao#", "#ooooo#", ".#ooo#.", "..###..",
        ]),
        pixtween::demo::creature(22),
        pixtween::demo::creature(18),
    ];
    for s in &sprites {
        for p in s.positions() {
            let want = if s.is_opaque_at(p) {
                s.get(p)
            } else {
                TRANSPARENT
            };
            for (dx, dy) in [(0.0, 0.0), (1e-9, -1e-9), (-1e-7, 1e-7)] {
                let c = p.center();
                assert_eq!(sample(s, at(c.x + dx, c.y + dy)), want, "{p:?}");
            }
        }
    }
}

#[test]
fn a_diagonal_line_is_bridged_between_its_pixels() {
    let s = diagonal();
    // Between (0, 0) and (1, 1), in the corners of the transparent pixels
    // (0, 1) and (1, 0) next to the shared corner: the line's band.
    assert_eq!(sample(&s, at(0.4, 0.6)), K);
    assert_eq!(sample(&s, at(0.6, 0.4)), K);
    assert_eq!(sample(&s, at(1.4, 1.6)), K);
    // Nearest-neighbour sampling leaves the gap transparent there.
    assert_eq!(s.get(at(0.4, 0.6).to_pixel()), TRANSPARENT);
    // Deeper into the transparent pixel, the band ends: 0.57 from the
    // cut line x + y = 2 of (0, 1)'s quadrant frame, beyond half a width.
    assert_eq!(sample(&s, at(0.1, 0.9)), TRANSPARENT);
    // The far corners of a line pixel are cut away in turn: (0, 0)'s
    // bottom-left corner touches (0, 1) and the transparent area.
    assert_eq!(sample(&s, at(-0.4, 0.4)), TRANSPARENT);
    assert_eq!(sample(&s, at(0.0, 0.0)), K);
}

#[test]
fn a_flat_edge_is_nearest_neighbour() {
    // A straight edge has no corner to cut: every sample is its pixel's.
    let s = ascii(&["oooo", "oooo", "####", "...."]);
    for k in 0..40 {
        let (x, y) = (0.05 + f64::from(k) * 0.07, 0.6 + f64::from(k % 7) * 0.2);
        let p = at(x, y);
        let want = s.get(p.to_pixel());
        let want = if want[3] == 0 { TRANSPARENT } else { want };
        assert_eq!(sample(&s, p), want, "{x} {y}");
    }
}

#[test]
fn a_turn_keeps_the_palette_and_differs_from_the_other_peers() {
    let input = demo_turn(Method::Cleanedge);
    let t = tween(&input, &no_progress).unwrap();
    t.check_invariants(&input).unwrap();
    let palette = input.source.palette();
    for f in &t.frames {
        for c in f.image.pixels().iter().filter(|c| c[3] > 0) {
            assert!(palette.binary_search(c).is_ok(), "{c:?}");
        }
    }
    assert_ne!(t.frames[6].image, t.frames[0].image);
    for other in [Method::Nearest, Method::Rotsprite] {
        let o = tween(&demo_turn(other), &no_progress).unwrap();
        assert_ne!(o.frames[6].image, t.frames[6].image, "{other}");
    }
}

#[test]
fn a_turned_diagonal_line_stays_one_piece() {
    // A long one-pixel 45° line on transparency, turned by 10° and 20°:
    // cleanEdge keeps it 8-connected (opaque has priority over transparent,
    // so the line keeps a band one pixel wide). On a lighter fill the
    // lighter colour has priority and the dark line thins (module doc).
    let mut rows = Vec::new();
    for y in 0..12 {
        let row: String = (0..12).map(|x| if x == y { '#' } else { '.' }).collect();
        rows.push(row);
    }
    let rows: Vec<&str> = rows.iter().map(|r| r.as_str()).collect();
    let s = ascii(&rows);
    let dark = |c: Rgba| c == K;
    for deg in [10.0f64, 20.0] {
        let input = turn_input(&s, deg.to_radians(), 3, Method::Cleanedge);
        let t = tween(&input, &no_progress).unwrap();
        for f in &t.frames {
            assert_eq!(
                dark_components(&f.image, dark),
                1,
                "{deg}° frame {}",
                f.frame
            );
        }
    }
}
