//! The rasterized feature lines of a tween's frames: what the line
//! rasterizers (`bresenham`, `downsample`) produce, what the optimizer
//! ([`crate::optimize`]) reads and returns, and what the fill
//! ([`crate::fill`]) colours around.
//!
//! These types sit below the pipeline and the optimizer so that the
//! dependencies run one way: `pipeline` → `optimize` → `raster`/`lines`.

use super::bresenham::RasterLine;
use crate::geom::{Pixel, Point};

/// The feature lines of one frame, as the line rasterizers and the optimizer
/// see them (canvas coordinates).
#[derive(Clone, Debug, PartialEq)]
pub struct FrameLines {
    /// One rasterized line per feature line of the source, same order.
    pub lines: Vec<RasterLine>,
    /// The deformed, un-rasterized polyline of each line: the reference of
    /// the paper's metrics (§4.1).
    pub references: Vec<Vec<Point>>,
    /// The pixel of each junction in this frame (shared by its lines).
    pub junctions: Vec<Pixel>,
}

/// The feature lines of every frame of a tween, in frame order.
#[derive(Clone, Debug, PartialEq)]
pub struct LineSequence {
    pub frames: Vec<FrameLines>,
}
