//! Pixels in and out: the sprite buffer, PNG/GIF files, and the baseline
//! rasterizers (`nearest`, `bresenham`) and the peers of the paper's
//! method (`rotsprite`, `downsample`).

pub mod bresenham;
pub mod downsample;
pub mod image;
pub mod io;
pub mod nearest;
pub mod overlay;
pub mod rotsprite;
pub mod warp;

pub use image::{Rgba, Sprite, TRANSPARENT, is_opaque};
