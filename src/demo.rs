//! The embedded demo sprite and its tween, drawn in code.
//!
//! `pixtween demo` must work on a fresh machine with nothing but the binary,
//! so the sprite is not a file: it is built here from simple shapes (ellipses
//! and capsules), each drawn with its own one-pixel outline in the way
//! pixel artists draw them: the outline is the shape's boundary, thinned so
//! that diagonals are single steps (no staircase "L" doubles), and later
//! parts are painted over earlier ones, so limbs meet the body in junctions.

use crate::geom::{Pixel, Point, Vector};
use crate::raster::{Rgba, Sprite};

/// Near-black outline, as in GrafxKid's packs (#1b141e).
pub const OUTLINE: Rgba = [0x1b, 0x14, 0x1e, 255];
const BODY: Rgba = [0x4e, 0x9a, 0x4a, 255];
const SHADE: Rgba = [0x2e, 0x6a, 0x44, 255];
const BELLY: Rgba = [0xc8, 0xd8, 0x7a, 255];
const HORN: Rgba = [0xe8, 0xc0, 0x70, 255];
const EYE: Rgba = [0xf4, 0xf0, 0xe8, 255];
const CHEEK: Rgba = [0xe0, 0x70, 0x70, 255];

/// Side of the square demo sprite.
pub const SIZE: u32 = 48;

enum Shape {
    Ellipse { c: Point, rx: f64, ry: f64 },
    Capsule { a: Point, b: Point, r: f64 },
}

impl Shape {
    fn contains(&self, p: Point) -> bool {
        match self {
            Shape::Ellipse { c, rx, ry } => {
                let d = p - *c;
                (d.x / rx).powi(2) + (d.y / ry).powi(2) <= 1.0
            }
            Shape::Capsule { a, b, r } => {
                let ab = *b - *a;
                let t = ((p - *a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                (p - (*a + ab * t)).length() <= *r
            }
        }
    }
}

fn pt(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

/// Paints one outlined part: interior in `fill`, boundary in [`OUTLINE`].
fn paint(sprite: &mut Sprite, shape: &Shape, fill: Rgba) {
    let n = sprite.width() as i32;
    let inside =
        |p: Pixel| p.x >= 0 && p.y >= 0 && p.x < n && p.y < n && shape.contains(p.center());
    let mut member: Vec<bool> = (0..n * n)
        .map(|i| inside(Pixel::new(i % n, i / n)))
        .collect();
    let at = |m: &Vec<bool>, p: Pixel| {
        p.x >= 0 && p.y >= 0 && p.x < n && p.y < n && m[(p.y * n + p.x) as usize]
    };
    let on_edge = |m: &Vec<bool>, p: Pixel| at(m, p) && p.neighbours4().iter().any(|q| !at(m, *q));
    // Thin the boundary: a boundary pixel whose two boundary 4-neighbours form
    // an "L" through it, with the outside on its two other sides, is a
    // staircase double; drop it from the part.
    for i in 0..n * n {
        let p = Pixel::new(i % n, i / n);
        if !on_edge(&member, p) {
            continue;
        }
        let [e, s, w, nn] = p.neighbours4().map(|q| on_edge(&member, q));
        let [oe, os, ow, on] = p.neighbours4().map(|q| !at(&member, q));
        let l_shape = (e && s && ow && on)
            || (s && w && on && oe)
            || (w && nn && oe && os)
            || (nn && e && os && ow);
        if l_shape {
            member[i as usize] = false;
        }
    }
    for i in 0..n * n {
        let p = Pixel::new(i % n, i / n);
        if at(&member, p) {
            sprite.set(p, if on_edge(&member, p) { OUTLINE } else { fill });
        }
    }
}

/// The demo creature: a 48×48 horned frog-dragon with a tail, two legs and an
/// arm, outlined in near-black.
pub fn sprite() -> Sprite {
    creature(SIZE)
}

/// The demo creature drawn on a `size × size` canvas (its shapes scale, its
/// outline stays one pixel wide). The benchmark uses it at 64×64.
pub fn creature(size: u32) -> Sprite {
    let k = f64::from(size) / f64::from(SIZE);
    let pt = |x: f64, y: f64| Point::new(x * k, y * k);
    let mut s = Sprite::new(size, size);
    // Back to front.
    paint(
        &mut s,
        &Shape::Capsule {
            a: pt(35.0, 31.0),
            b: pt(44.0, 21.0),
            r: 2.6,
        },
        BODY,
    );
    paint(
        &mut s,
        &Shape::Capsule {
            a: pt(29.0, 34.0),
            b: pt(31.0, 42.0),
            r: 3.0,
        },
        SHADE,
    );
    paint(
        &mut s,
        &Shape::Ellipse {
            c: pt(24.0, 29.5),
            rx: 12.5,
            ry: 10.0,
        },
        BODY,
    );
    paint(
        &mut s,
        &Shape::Ellipse {
            c: pt(23.0, 32.0),
            rx: 6.5,
            ry: 5.5,
        },
        BELLY,
    );
    paint(
        &mut s,
        &Shape::Capsule {
            a: pt(18.0, 36.0),
            b: pt(16.0, 42.0),
            r: 3.0,
        },
        BODY,
    );
    paint(
        &mut s,
        &Shape::Capsule {
            a: pt(18.0, 9.0),
            b: pt(14.0, 3.5),
            r: 2.2,
        },
        HORN,
    );
    paint(
        &mut s,
        &Shape::Capsule {
            a: pt(30.0, 9.0),
            b: pt(34.0, 3.5),
            r: 2.2,
        },
        HORN,
    );
    paint(
        &mut s,
        &Shape::Ellipse {
            c: pt(24.0, 15.5),
            rx: 9.5,
            ry: 7.5,
        },
        BODY,
    );
    paint(
        &mut s,
        &Shape::Capsule {
            a: pt(14.0, 27.0),
            b: pt(6.0, 31.0),
            r: 2.5,
        },
        BODY,
    );
    // Face: eyes with a one-pixel pupil, a cheek, a mouth line.
    let px = |x: i32, y: i32| pt(f64::from(x), f64::from(y)).to_pixel();
    let set = |s: &mut Sprite, x: i32, y: i32, c: Rgba| s.set(px(x, y), c);
    for (x, y) in [
        (20, 13),
        (21, 13),
        (20, 14),
        (21, 14),
        (27, 13),
        (28, 13),
        (27, 14),
        (28, 14),
    ] {
        set(&mut s, x, y, EYE);
    }
    set(&mut s, 21, 14, OUTLINE);
    set(&mut s, 28, 14, OUTLINE);
    let (m0, m1) = (px(22, 19).x, px(26, 19).x);
    for x in m0..=m1 {
        s.set(Pixel::new(x, px(22, 19).y), OUTLINE);
    }
    set(&mut s, 21, 18, OUTLINE);
    set(&mut s, 27, 18, OUTLINE);
    set(&mut s, 18, 17, CHEEK);
    set(&mut s, 30, 17, CHEEK);
    s
}

/// The benchmark's sprite with about 15 lines (`pixtween bench`, issue 15
/// "Speed"): [`creature`] with five inner lines drawn in the outline
/// colour, each at least two pixels clear of the outlines: two creases
/// across the belly, a stripe on each side of the back and a snout line
/// between the eyes and the mouth. The strokes are polylines placed on the
/// 64-pixel creature (scaled for other sizes), drawn one pixel thin (a DDA
/// step per pixel of the longer axis, 8-connected).
pub fn lined_creature(size: u32) -> Sprite {
    let k = f64::from(size) / 64.0;
    let mut s = creature(size);
    let strokes: [&[(f64, f64)]; 5] = [
        &[(28.0, 41.0), (31.0, 41.5), (34.0, 41.0)],
        &[(28.0, 44.0), (31.0, 44.5), (34.0, 44.0)],
        &[(39.0, 33.0), (41.0, 39.0)],
        &[(25.5, 31.5), (24.0, 36.0)],
        &[(30.0, 21.5), (34.0, 21.5)],
    ];
    for stroke in strokes {
        for w in stroke.windows(2) {
            let (a, b) = (pt(w[0].0 * k, w[0].1 * k), pt(w[1].0 * k, w[1].1 * k));
            let d = b - a;
            let steps = d.x.abs().max(d.y.abs()).round().max(1.0) as i32;
            for t in 0..=steps {
                let f = f64::from(t) / f64::from(steps);
                s.set((a + d * f).to_pixel(), OUTLINE);
            }
        }
    }
    s
}

/// [`bench_input`] on [`lined_creature`] (the same anchors and poses).
pub fn lined_bench_input(method: crate::pipeline::Method) -> crate::pipeline::TweenInput {
    crate::pipeline::TweenInput {
        source: lined_creature(64),
        ..bench_input(method)
    }
}

/// Anchor names and rest positions of the demo.
pub fn anchors() -> Vec<(&'static str, Point)> {
    vec![
        ("body", pt(24.0, 29.0)),
        ("foot_l", pt(16.0, 43.0)),
        ("foot_r", pt(31.0, 43.0)),
        ("head", pt(24.0, 12.0)),
        ("tail", pt(43.0, 22.0)),
        ("hand", pt(7.0, 30.0)),
    ]
}

/// The demo's keyframes: frame number and the anchors that move there.
/// A nod with a tail swish and a wave: rest, pose, rest.
pub fn keyframes_spec() -> Vec<(u32, Vec<(&'static str, Point)>)> {
    let head = pt(24.0, 12.0);
    let body = pt(24.0, 29.0);
    let nod = body + (head - body).rotate(-0.35);
    let tail = pt(43.0, 22.0);
    let swish = pt(38.0, 31.0) + (tail - pt(38.0, 31.0)).rotate(-0.5);
    let hand = pt(7.0, 30.0);
    let wave = pt(14.0, 27.0) + (hand - pt(14.0, 27.0)).rotate(0.6);
    vec![
        (0, vec![]),
        (
            6,
            vec![
                ("head", nod),
                ("tail", swish),
                ("hand", wave + Vector::new(0.0, 0.0)),
            ],
        ),
        (12, vec![("head", head), ("tail", tail), ("hand", hand)]),
    ]
}

/// The demo's tween input: a canvas with room around the sprite for the
/// pose, automatic outline threshold, ease-in-out.
pub fn input(method: crate::pipeline::Method) -> crate::pipeline::TweenInput {
    use crate::pipeline::{KeyPose, TweenInput};
    let names: Vec<(&str, Point)> = anchors();
    let mut pose: Vec<Point> = names.iter().map(|(_, p)| *p).collect();
    let mut keyframes = Vec::new();
    for (frame, moves) in keyframes_spec() {
        for (name, p) in moves {
            if let Some(i) = names.iter().position(|(n, _)| *n == name) {
                pose[i] = p;
            }
        }
        keyframes.push(KeyPose {
            frame,
            pose: pose.clone(),
            easing: crate::arap::Easing::EaseInOut,
        });
    }
    TweenInput {
        source: sprite(),
        anchors: names.iter().map(|(_, p)| *p).collect(),
        keyframes,
        method,
        features: crate::lines::FeatureSource::Auto,
        canvas: crate::raster::warp::Canvas {
            width: SIZE + 16,
            height: SIZE + 8,
            offset_x: 8,
            offset_y: 6,
        },
        weights: crate::optimize::Weights::default(),
        deformation: crate::arap::Deformation::Rigid,
    }
}

/// The benchmark tween (`pixtween bench`, `cargo bench --bench optimize`):
/// the creature drawn at 64×64 and the demo's anchors scaled to it, 12
/// frames from the rest pose (frame 0) to the demo's first pose (frame 11),
/// with `method`.
pub fn bench_input(method: crate::pipeline::Method) -> crate::pipeline::TweenInput {
    let mut input = self::input(method);
    let k = 64.0 / f64::from(SIZE);
    let scale = |p: Point| Point::new((p.x * k).round(), (p.y * k).round());
    input.source = creature(64);
    input.canvas = crate::raster::warp::Canvas::of_source(64, 64);
    input.anchors = input.anchors.iter().map(|p| scale(*p)).collect();
    for key in &mut input.keyframes {
        key.pose = key.pose.iter().map(|p| scale(*p)).collect();
    }
    if let (Some(first), Some(mid)) = (
        input.keyframes.first().cloned(),
        input.keyframes.get(1).cloned(),
    ) {
        input.keyframes = vec![first, crate::pipeline::KeyPose { frame: 11, ..mid }];
    }
    input
}
