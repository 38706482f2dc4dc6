//! Pixels in and out: the sprite buffer, PNG/GIF files, and the
//! rasterizers: the baselines (`nearest`, which samples every pixel, and
//! `bresenham`, which rasterizes the feature lines) and the peers of the
//! paper's method (`rotsprite` and `cleanedge`, every pixel; `downsample`, the lines). The
//! rasterized lines of a tween ([`FrameLines`], [`LineSequence`]) live here
//! too; the colours between the lines are the fill stage's
//! ([`crate::fill`]).

pub mod bresenham;
pub mod cleanedge;
pub mod collapse;
pub mod downsample;
pub mod frame_lines;
pub mod image;
pub mod io;
pub mod legalize;
pub mod nearest;
pub mod overlay;
pub mod rotsprite;
pub mod warp;

pub use frame_lines::{FrameLines, LineSequence};
pub use image::{Rgba, Sprite, TRANSPARENT, is_opaque};
