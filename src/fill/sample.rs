//! The nearest-neighbour fill between lines (paper §3, "Keyframe-based
//! animation": "a simple nearest neighbor color interpolation based on the
//! warped pixel art image"), and the rasterized lines drawn over it.
//!
//! Every canvas pixel is inverse-mapped through the deformed mesh
//! ([`crate::raster::warp::inverse_map`]) and samples the nearest source
//! pixel that is *not* a feature-line pixel, so the old outline never leaks
//! into the fill: outside the outline the fill is transparent, inside it is
//! the interior colour. The frame's own lines are then drawn over it
//! ([`draw_lines`]) in their own colours.

use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::raster::bresenham::RasterLine;
use crate::raster::warp::Canvas;
use crate::raster::{Rgba, Sprite, TRANSPARENT};

/// The fill: for each canvas pixel mapped to the source point `p`, the colour
/// of the nearest source pixel (within the 5×5 block around `p`) that is not a
/// feature-line pixel; transparent if that pixel is transparent or no such
/// pixel is near. Ties go to the first in row-major order.
pub fn fill_without_lines(
    source: &Sprite,
    features: &FeatureSet,
    map: &[Option<Point>],
    canvas: &Canvas,
) -> Sprite {
    let pixels = map
        .iter()
        .map(|m| area_colour(source, features, *m))
        .collect();
    Sprite::from_pixels(canvas.width, canvas.height, pixels)
        .unwrap_or_else(|| Sprite::new(canvas.width, canvas.height))
}

/// One pixel of [`fill_without_lines`]: the colour of the non-line source
/// pixel nearest to the source point `m` (searched within two pixels of
/// it), transparent when there is none or the pixel is unmapped.
pub fn area_colour(source: &Sprite, features: &FeatureSet, m: Option<Point>) -> Rgba {
    let Some(p) = m else { return TRANSPARENT };
    let c = p.to_pixel();
    let mut best: Option<(f64, Pixel)> = None;
    for r in 1..=2 {
        for dy in -r..=r {
            for dx in -r..=r {
                let q = c.offset(dx, dy);
                if features.is_feature(q) {
                    continue;
                }
                let d = (q.center() - p).length_squared();
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, q));
                }
            }
        }
        if best.is_some() {
            break;
        }
    }
    best.map_or(TRANSPARENT, |(_, q)| source.get(q))
}

/// Draws rasterized lines over a filled frame (canvas coordinates).
pub fn draw_lines(frame: &mut Sprite, lines: &[RasterLine]) {
    for line in lines {
        for (p, c) in line.pixels.iter().zip(&line.colours) {
            frame.set(*p, *c);
        }
    }
}
