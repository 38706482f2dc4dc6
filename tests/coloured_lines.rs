//! Issue 16: line art found by structure. Fixtures drawn here in code: a
//! sel-out sprite (each stretch of outline a darker shade of the colour it
//! borders), a black-outlined sprite with inner lines in two other dark
//! colours, and a face with one-pixel eyes and a highlight.

use pixtween::geom::Pixel;
use pixtween::lines::{FeatureSource, extract};
use pixtween::pipeline::{Method, no_progress, tween};
use pixtween::quality::{Outline, count_sequence, turn_input};
use pixtween::raster::{Rgba, Sprite};

const GREEN: Rgba = [70, 180, 60, 255];
const DARK_GREEN: Rgba = [30, 80, 25, 255];
const BROWN: Rgba = [170, 110, 60, 255];
const DARK_BROWN: Rgba = [75, 48, 26, 255];
const SKIN: Rgba = [230, 190, 150, 255];
const BLACK: Rgba = [0, 0, 0, 255];
const NAVY: Rgba = [20, 22, 60, 255];
const MAROON: Rgba = [90, 20, 25, 255];
const WHITE: Rgba = [255, 255, 255, 255];
const BLUE: Rgba = [60, 90, 230, 255];

/// A 14×14 blob: green top, brown bottom, its one-pixel outline in dark
/// green around the green and dark brown around the brown.
fn selout() -> Sprite {
    Sprite::from_ascii(
        &[
            "....GGGGGG....",
            "..GGgggggggG..",
            ".GggggggggggG.",
            ".Gggggggggggg.",
            "Gggggggggggggg",
            "Gggggggggggggg",
            "Gggggggggggggg",
            "Bbbbbbbbbbbbbb",
            "Bbbbbbbbbbbbbb",
            "Bbbbbbbbbbbbbb",
            ".Bbbbbbbbbbbb.",
            ".Bbbbbbbbbbbb.",
            "..BBbbbbbbbB..",
            "....BBBBBB....",
        ]
        .iter()
        .map(|r| fix_right(r))
        .collect::<Vec<_>>()
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>(),
        &[
            ('G', DARK_GREEN),
            ('g', GREEN),
            ('B', DARK_BROWN),
            ('b', BROWN),
        ],
    )
}

/// Rows are drawn with their left outline; the right outline mirrors it.
fn fix_right(row: &str) -> String {
    let chars: Vec<char> = row.chars().collect();
    let n = chars.len();
    let mut out = chars.clone();
    for (i, c) in chars.iter().enumerate().take(n / 2) {
        out[n - 1 - i] = *c;
    }
    out.into_iter().collect()
}

/// A black-outlined 14×12 face with a navy line (a fold) and a maroon mouth.
fn inner_lines() -> Sprite {
    Sprite::from_ascii(
        &[
            "..##########..",
            ".#ssssssssss#.",
            "#ssssssssssss#",
            "#ssnnnnnnssss#",
            "#ssssssssnsss#",
            "#sssssssssnss#",
            "#ssssssssssss#",
            "#ssssssssssss#",
            "#sssmmmmmssss#",
            "#ssssssssssss#",
            ".#ssssssssss#.",
            "..##########..",
        ],
        &[('#', BLACK), ('s', SKIN), ('n', NAVY), ('m', MAROON)],
    )
}

fn features(s: &Sprite) -> pixtween::lines::FeatureSet {
    let f = extract(s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
    f.check_invariants().unwrap_or_else(|e| panic!("{e}"));
    f
}

#[test]
fn a_selout_outline_is_found_whole_in_both_colours() {
    let s = selout();
    let f = features(&s);
    assert_eq!(f.threshold, None, "coloured art is chosen by structure");
    for p in s.positions() {
        let c = s.get(p);
        let line = c == DARK_GREEN || c == DARK_BROWN;
        assert_eq!(f.is_feature(p), line, "{p:?}");
    }
}

#[test]
fn inner_lines_in_two_colours_are_found_next_to_a_black_outline() {
    let s = inner_lines();
    let f = features(&s);
    assert_eq!(f.threshold, Some(0));
    for p in s.positions() {
        let c = s.get(p);
        assert_eq!(f.is_feature(p), c != SKIN && c[3] != 0, "{p:?}");
    }
    // The outline loop, the fold and the mouth: three lines.
    assert_eq!(f.lines.len(), 3);
}

#[test]
fn shading_ramps_and_dithering_stay_fill() {
    // Black outline, a two-tone ramp and a checkerboard dither inside.
    let s = Sprite::from_ascii(
        &[
            "##########",
            "#aaaaaaaa#",
            "#bbbbbbbb#",
            "#cdcdcdcd#",
            "#dcdcdcdc#",
            "#cdcdcdcd#",
            "##########",
        ],
        &[
            ('#', BLACK),
            ('a', [200, 200, 200, 255]),
            ('b', [170, 170, 170, 255]),
            ('c', [150, 150, 150, 255]),
            ('d', [110, 110, 110, 255]),
        ],
    );
    let f = features(&s);
    for p in s.positions() {
        assert_eq!(f.is_feature(p), s.get(p) == BLACK, "{p:?}");
    }
}

/// Every method of ours keeps every line in one piece, the palette, and the
/// rest pose, on a 30° turn in 7 frames.
fn turn_keeps_lines(s: &Sprite, line_colours: &[Rgba]) {
    let mut colours = line_colours.to_vec();
    colours.sort_unstable();
    let outline = Outline {
        threshold: None,
        colours,
    };
    for m in [Method::Bresenham, Method::Downsample, Method::Optimized] {
        let input = turn_input(s, 30f64.to_radians(), 7, m);
        let t = tween(&input, &no_progress).unwrap_or_else(|e| panic!("{m}: {e}"));
        let frames: Vec<Sprite> = t.frames.iter().map(|f| f.image.clone()).collect();
        let c = count_sequence(s, &frames, &outline).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.extra_components, vec![0; 7], "{m}: broken lines");
        assert!(c.palette_ok, "{m}: palette");
        let canvas = &input.canvas;
        for p in s.positions() {
            let q = Pixel::new(p.x + canvas.offset_x, p.y + canvas.offset_y);
            assert_eq!(frames[0].get(q), s.get(p), "{m}: rest pose at {p:?}");
        }
    }
}

#[test]
fn a_selout_sprite_turns_without_breaking_its_outline() {
    turn_keeps_lines(&selout(), &[DARK_GREEN, DARK_BROWN]);
}

#[test]
fn inner_lines_turn_without_breaking() {
    turn_keeps_lines(&inner_lines(), &[BLACK, NAVY, MAROON]);
}

#[test]
fn one_pixel_eyes_and_a_highlight_survive_a_turn() {
    let s = Sprite::from_ascii(
        &[
            "..########..",
            ".#ssssssss#.",
            "#ssssssssss#",
            "#ssesssesss#",
            "#ssssssssss#",
            "#sssssshsss#",
            "#ssssssssss#",
            ".#ssssssss#.",
            "..########..",
        ],
        &[('#', BLACK), ('s', BLUE), ('e', WHITE), ('h', SKIN)],
    );
    let details = pixtween::quality::selout::small_details(&s, |c| c == BLACK);
    assert_eq!(details.len(), 3);
    // Plain `nearest` loses an eye in frame 4 of this turn; the line
    // methods carry the details as units (src/fill/details.rs).
    for m in [Method::Bresenham, Method::Optimized] {
        let t = tween(&turn_input(&s, 30f64.to_radians(), 7, m), &no_progress)
            .unwrap_or_else(|e| panic!("{m}: {e}"));
        for (k, f) in t.frames.iter().enumerate() {
            let lost = pixtween::quality::selout::details_lost(&details, &f.image);
            assert_eq!(lost, 0, "{m} frame {k}");
        }
    }
}

/// A locked frame of black-outlined art with inner lines of other colours
/// finds those lines again (`pipeline::locked::locked_feature_source`): an
/// unedited optimized frame matches every line, the navy fold and the
/// maroon mouth included (before, a threshold-only rule saw just the black
/// outline and reported both unmatched).
#[test]
fn a_locked_frame_finds_inner_lines_of_other_colours() {
    use pixtween::pipeline::{LockedFrame, tween_locked};
    let s = inner_lines();
    let input = turn_input(&s, 30f64.to_radians(), 7, Method::Optimized);
    let plain = tween(&input, &no_progress).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(plain.features.lines.len(), 3);
    let k = 3;
    let locked = [LockedFrame {
        frame: plain.frames[k].frame,
        image: plain.frames[k].image.clone(),
    }];
    let t = tween_locked(&input, &locked, &no_progress).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(t.locked.len(), 1);
    assert_eq!(t.locked[0].unmatched_lines, Vec::<usize>::new());
    t.check_invariants(&input).unwrap_or_else(|e| panic!("{e}"));
}
