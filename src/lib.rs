//! pixtween: keyframe animation for pixel art that keeps outlines clean.
//!
//! An implementation of "Feature-Aware Pixel Art Animation" (Kuo, Yang, Chu,
//! 2016). The modules follow the pipeline:
//!
//! 1. [`lines`]: dark feature pixels → feature lines and junctions → polylines
//!    (paper §3 "Preprocessing", Appendix A);
//! 2. [`mesh`]: constrained Delaunay mesh over the sprite (§3);
//! 3. [`arap`]: as-rigid-as-possible keyframes (Igarashi 2005) and
//!    interpolation (Alexa 2000);
//! 4. [`raster`]: rasterize every frame (`nearest`, `rotsprite`) or its
//!    feature lines (`bresenham`, `downsample`);
//! 5. [`optimize`]: feature-aware optimization of the lines (§4);
//! 6. [`fill`]: colour the pixels between the lines (nearest-neighbour fill,
//!    §3);
//! 7. [`pipeline`]: a request in, frames out; [`protocol`] and [`daemon`]
//!    are the file interfaces, [`cli`] the command line.
//!
//! Coordinates are documented once, in [`geom`].

pub mod arap;
pub mod cli;
pub mod daemon;
pub mod demo;
pub mod error;
pub mod fill;
pub mod geom;
pub mod lines;
pub mod mesh;
pub mod optimize;
pub mod pipeline;
pub mod protocol;
pub mod quality;
pub mod raster;

pub use error::{Error, ErrorKind, Result};
