//! Small builders shared by the engine and peer tests: keyframes on an
//! existing input, a rigid turn, and the first differing pixel of two
//! sprites (for readable failure messages).

#![allow(dead_code)]

use pixtween::arap::Easing;
use pixtween::geom::{Pixel, Point};
use pixtween::pipeline::{KeyPose, Method, TweenInput};
use pixtween::raster::warp::Canvas;
use pixtween::raster::{Rgba, Sprite};

/// A copy of `input` whose keyframes are `(frame, pose)`, all linear.
pub fn with_keys(input: &TweenInput, keys: &[(u32, Vec<Point>)]) -> TweenInput {
    let mut out = input.clone();
    out.keyframes = keys
        .iter()
        .map(|(f, p)| KeyPose {
            frame: *f,
            pose: p.clone(),
            easing: Easing::Linear,
        })
        .collect();
    out
}

/// `base` turned rigidly by `angle` radians about `centre` from frame 0 to
/// frame `frames`.
pub fn turned(base: &TweenInput, centre: Point, angle: f64, frames: u32) -> TweenInput {
    let pose: Vec<Point> = base
        .anchors
        .iter()
        .map(|p| centre + (*p - centre).rotate(angle))
        .collect();
    with_keys(base, &[(0, base.anchors.clone()), (frames, pose)])
}

/// The first pixel (in row order) where `a` and `b` differ, with both
/// colours.
pub fn first_difference(a: &Sprite, b: &Sprite) -> Option<(Pixel, Rgba, Rgba)> {
    a.positions()
        .find(|p| a.get(*p) != b.get(*p))
        .map(|p| (p, a.get(p), b.get(p)))
}

/// The demo turned rigidly by 30° about (24, 26) over frames 0–6, on a
/// 70×70 canvas with the sprite 11 px in, by `method`.
pub fn demo_turn(method: Method) -> TweenInput {
    let mut base = pixtween::demo::input(method);
    base.canvas = Canvas {
        width: 70,
        height: 70,
        offset_x: 11,
        offset_y: 11,
    };
    turned(&base, Point::new(24.0, 26.0), 30f64.to_radians(), 6)
}
