//! Feature lines: the dark one-pixel outlines of a sprite, as pixel paths and
//! polylines (paper §3 "Preprocessing" and Appendix A).
//!
//! OWNER: lines helper. Public API below is the contract the rest of the
//! crate codes against; extend it, do not break it.
//!
//! [`extract()`] runs the preprocessing of §3 in order:
//! [`extract`](mod@extract) picks and cleans the feature pixels (threshold,
//! mask or automatic dark-cluster threshold; 2×2 dark blocks and isolated
//! pixels dropped), [`graph`] builds the 8-connected pixel graph without
//! staircase false junctions, traces lines between terminals and merges lines
//! that continue each other at a junction (< 45°), and [`vectorize`] turns
//! each line into a polyline (Appendix A) that [`bresenham`] rasterizes back
//! to the same pixels. [`FeatureSet::check_invariants`] states what the
//! result guarantees.

pub mod bresenham;
pub mod extract;
pub mod graph;
mod invariants;
pub mod spans;
pub mod structure;
pub mod vectorize;

use crate::error::Result;
use crate::geom::{Pixel, Point};
use crate::raster::Sprite;

/// How feature pixels are chosen.
#[derive(Clone, Debug, PartialEq)]
pub enum FeatureSource {
    /// Pick the darkest colour cluster of the palette that forms lines,
    /// plus line art found by structure (thin runs darker than both sides,
    /// in any colour); for coloured line art the structure alone
    /// ([`extract::auto_mask`]).
    Auto,
    /// Opaque pixels whose R, G and B are all `<=` this value.
    Threshold(u8),
    /// Any opaque pixel of this mask image (same size as the sprite) over an
    /// opaque pixel of the sprite is a feature pixel.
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
    /// Junctions this line passes through (after a merge at a junction,
    /// paper §3): `(index in pixels, index into FeatureSet::junctions)`,
    /// sorted by pixel index, never at the first or last index. Later stages
    /// keep these pixels fixed like the end junctions.
    pub through_junctions: Vec<(usize, usize)>,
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
    /// The threshold used (`None` when a mask chose the pixels, or when
    /// [`FeatureSource::Auto`] found no near-black outline and chose the
    /// pixels by structure alone, [`extract::auto_mask`]).
    pub threshold: Option<u8>,
    /// `width × height`, row-major: true for pixels that belong to a feature
    /// line (after removing isolated pixels and non-line dark areas).
    pub feature_mask: Vec<bool>,
    /// `width × height`, row-major: dark pixels that are not line pixels
    /// (2×2 blocks and solid dark areas). They are coloured like the
    /// interior, but lines that end against them must stay attached.
    pub dark_areas: Vec<bool>,
    pub junctions: Vec<Junction>,
    pub lines: Vec<FeatureLine>,
}

impl FeatureSet {
    /// Row-major index of `p` in the masks, `None` outside the sprite.
    fn index(&self, p: Pixel) -> Option<usize> {
        (p.x >= 0 && p.y >= 0 && (p.x as u32) < self.width && (p.y as u32) < self.height)
            .then(|| p.y as usize * self.width as usize + p.x as usize)
    }

    pub fn is_feature(&self, p: Pixel) -> bool {
        self.index(p).is_some_and(|i| self.feature_mask[i])
    }

    /// True for a dark pixel of a non-line dark area (see
    /// [`FeatureSet::dark_areas`]).
    pub fn is_dark_area(&self, p: Pixel) -> bool {
        self.index(p).is_some_and(|i| self.dark_areas[i])
    }

    /// Checks the structural invariants and returns the first violation:
    ///
    /// * `feature_mask` has `width × height` entries and no 2×2 block of
    ///   feature pixels (lines are one pixel wide);
    /// * junctions are distinct feature pixels in row-major order;
    /// * every line pixel is a feature pixel, and every feature pixel is on a
    ///   line or is a junction;
    /// * every line is 8-connected in order, has at least two pixels (three
    ///   when closed) and repeats no pixel except junction pixels (a loop
    ///   through a junction);
    /// * a closed line has no terminal junctions, its last pixel neighbours
    ///   its first, and it does not repeat it;
    /// * an open line's `start_junction` / `end_junction` point at junctions
    ///   whose pixel is its first / last pixel, and an end without a junction
    ///   is not a junction pixel;
    /// * `through_junctions` lists exactly the interior pixels that are
    ///   junction pixels, with the right junction indices;
    /// * the polyline is non-empty, its points are centres of the line's
    ///   pixels, it starts at the first pixel, an open one ends at the last
    ///   pixel, a closed one does not repeat its first point, and it contains
    ///   every junction the line passes through.
    pub fn check_invariants(&self) -> std::result::Result<(), String> {
        invariants::check(self)
    }
}

/// Dark pixels that are not line pixels and touch another dark pixel (single
/// isolated pixels are neither lines nor areas).
fn areas_of(raw: &[bool], lines: &[bool], width: u32, height: u32) -> Vec<bool> {
    let (w, h) = (width as i32, height as i32);
    let at = |p: Pixel| p.x >= 0 && p.y >= 0 && p.x < w && p.y < h && raw[(p.y * w + p.x) as usize];
    (0..w * h)
        .map(|i| {
            let p = Pixel::new(i % w, i / w);
            raw[i as usize] && !lines[i as usize] && p.neighbours8().iter().any(|q| at(*q))
        })
        .collect()
}

/// Extracts the feature lines of `sprite` (paper §3 "Preprocessing",
/// Appendix A). Lines are ordered by their pixel sequence in row-major order
/// (first pixel first); an open line starts at its row-major smaller end.
/// Errors: a [`FeatureSource::Mask`] of another size than the sprite gives
/// [`crate::Error::Image`] with file `<mask>` (callers put the real path).
pub fn extract(sprite: &Sprite, source: &FeatureSource) -> Result<FeatureSet> {
    let (width, height) = (sprite.width(), sprite.height());
    let (raw, threshold) = extract::dark_mask(sprite, source)?;
    let feature_mask = extract::clean(&raw, width, height);
    let dark_areas = areas_of(&raw, &feature_mask, width, height);
    let g = graph::PixelGraph::new(&feature_mask, width, height);
    let (junction_pixels, segments) = graph::trace(&g);
    let mut chains = graph::merge(&junction_pixels, &segments);
    for c in &mut chains {
        normalize_orientation(c);
    }
    let key = |p: &Pixel| (p.y, p.x);
    chains.sort_by(|a, b| a.pixels.iter().map(key).cmp(b.pixels.iter().map(key)));
    let junction_index = |p: Pixel| junction_pixels.binary_search_by_key(&(p.y, p.x), key).ok();
    let lines = chains
        .into_iter()
        .map(|c| {
            let n = c.pixels.len();
            let (start_junction, end_junction) = if c.closed {
                (None, None)
            } else {
                (junction_index(c.pixels[0]), junction_index(c.pixels[n - 1]))
            };
            let through_junctions: Vec<(usize, usize)> = c
                .through
                .iter()
                .filter_map(|&(i, p)| junction_index(p).map(|j| (i, j)))
                .collect();
            let through_idx: Vec<usize> = through_junctions.iter().map(|t| t.0).collect();
            let polyline = vectorize::polyline(&c.pixels, c.closed, &through_idx);
            FeatureLine {
                pixels: c.pixels,
                closed: c.closed,
                start_junction,
                end_junction,
                through_junctions,
                polyline,
            }
        })
        .collect();
    Ok(FeatureSet {
        width,
        height,
        threshold,
        feature_mask,
        dark_areas,
        junctions: junction_pixels
            .into_iter()
            .map(|pixel| Junction { pixel })
            .collect(),
        lines,
    })
}

/// Orients an open chain so it starts at its row-major smaller end (for a
/// loop from a junction back to it: towards the smaller second pixel).
/// Closed chains already start at their first pixel in row-major order.
fn normalize_orientation(c: &mut graph::Chain) {
    let n = c.pixels.len();
    if c.closed || n < 2 {
        return;
    }
    let key = |p: Pixel| (p.y, p.x);
    let (a, b) = if c.pixels[0] == c.pixels[n - 1] && n > 2 {
        (c.pixels[1], c.pixels[n - 2])
    } else {
        (c.pixels[0], c.pixels[n - 1])
    };
    if key(b) < key(a) {
        c.pixels.reverse();
        for t in &mut c.through {
            t.0 = n - 1 - t.0;
        }
        c.through.reverse();
    }
}
