//! Pixels in and out: the sprite buffer, PNG/GIF files, and the baseline
//! rasterizers (`nearest`, `bresenham`).

pub mod bresenham;
pub mod image;
pub mod io;
pub mod nearest;
pub mod overlay;
pub mod warp;

pub use image::{Rgba, Sprite, TRANSPARENT, is_opaque};
