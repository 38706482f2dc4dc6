//! Feature lines: the dark one-pixel outlines of a sprite, as pixel paths and
//! polylines (paper §3 "Preprocessing" and Appendix A).
//!
//! OWNER: lines helper. Public API below is the contract the rest of the
//! crate codes against; extend it, do not break it.

pub mod spans;

use crate::error::Result;
use crate::geom::{Pixel, Point};
use crate::raster::Sprite;

/// How feature pixels are chosen.
#[derive(Clone, Debug, PartialEq)]
pub enum FeatureSource {
    /// Pick the darkest colour cluster of the palette that forms lines.
    Auto,
    /// Opaque pixels whose R, G and B are all `<=` this value.
    Threshold(u8),
    /// Any opaque pixel of this mask image (same size as the sprite) is a
    /// feature pixel.
    Mask(Sprite),
}

/// A junction: a terminal pixel where more than two lines meet.
#[derive(Clone, Debug, PartialEq)]
pub struct Junction {
    pub pixel: Pixel,
}

/// One feature line.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureLine {
    /// The pixels in path order, 8-connected. For an open line the first and
    /// last pixels are its terminals (ends or junction pixels, included). For
    /// a closed line without a junction the path does not repeat its first
    /// pixel; the last pixel neighbours the first.
    pub pixels: Vec<Pixel>,
    /// True for a closed loop without terminals.
    pub closed: bool,
    /// Index into [`FeatureSet::junctions`] of the junction at the start / end.
    pub start_junction: Option<usize>,
    pub end_junction: Option<usize>,
    /// The vectorized polyline (Appendix A), in source pixel coordinates,
    /// joined to the centres of its junction pixels at the ends. For a closed
    /// line the last point does not repeat the first.
    pub polyline: Vec<Point>,
}

/// Everything extraction finds in one sprite.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureSet {
    pub width: u32,
    pub height: u32,
    /// The threshold used (`None` when a mask chose the pixels).
    pub threshold: Option<u8>,
    /// `width × height`, row-major: true for pixels that belong to a feature
    /// line (after removing isolated pixels and non-line dark areas).
    pub feature_mask: Vec<bool>,
    pub junctions: Vec<Junction>,
    pub lines: Vec<FeatureLine>,
}

impl FeatureSet {
    pub fn is_feature(&self, p: Pixel) -> bool {
        p.x >= 0
            && p.y >= 0
            && (p.x as u32) < self.width
            && (p.y as u32) < self.height
            && self.feature_mask[p.y as usize * self.width as usize + p.x as usize]
    }

    /// Checks the structural invariants (see the lines helper's docs).
    pub fn check_invariants(&self) -> std::result::Result<(), String> {
        Err("not implemented yet".into())
    }
}

/// Extracts the feature lines of `sprite`.
pub fn extract(_sprite: &Sprite, _source: &FeatureSource) -> Result<FeatureSet> {
    Err(crate::error::Error::Internal("lines::extract not implemented yet".into()))
}
