//! Method `nearest`: what today's editors do.
//!
//! Every output pixel is mapped back through the deformed mesh
//! ([`super::warp::inverse_map`]) and takes the colour of the source pixel
//! nearest to the mapped point (Piskel, Spriter and game engines rotate this
//! way; the paper's §5.1 alternative (i) is the same sampling applied to the
//! feature lines). Pixels outside the deformed mesh, or mapped onto a
//! transparent source pixel, are transparent. No colour is ever blended, so
//! the palette of the result is a subset of the source's.

use super::image::{Sprite, TRANSPARENT};
use super::warp::Canvas;
use crate::geom::Point;

/// Samples `source` at the inverse-mapped points (from
/// [`super::warp::inverse_map`]) onto a canvas.
pub fn nearest(source: &Sprite, map: &[Option<Point>], canvas: &Canvas) -> Sprite {
    let pixels = map
        .iter()
        .map(|m| m.map_or(TRANSPARENT, |p| source.get(p.to_pixel())))
        .collect();
    Sprite::from_pixels(canvas.width, canvas.height, pixels)
        .unwrap_or_else(|| Sprite::new(canvas.width, canvas.height))
}
