//! `E_qs`, the spiky artifact metric (paper §4.1, eq. 3, Figure 7).
//!
//! Spikes are implausible local extrema. Each vertical and horizontal
//! extremum `e` of the line (definitions in [`super::extrema`]: a pixel
//! plateau, its width = its pixel count) is looked up among the reference's
//! extrema (widths measured on the polyline, extrema lower than one pixel
//! filtered out). A reference extremum *corresponds* when it has the same
//! axis and kind and its position is within [`MATCH_DISTANCE`] (2 px,
//! Euclidean); the nearest such one is taken (the first on ties), and
//! several line extrema may share one reference extremum. Then
//!
//! `E_qs = Σ_matched |W(e) − W(e')| / (W(e) + W(e')) + Σ_unmatched 1 / W(e)`
//!
//! so an unmatched one-pixel spike costs 1, a matched extremum as wide as its
//! reference costs 0. (Pixel widths are at least 1; a zero-width pair costs
//! 0 and an unmatched zero width costs 1, which only polylines can reach.)

use super::extrema::{Axis, Extremum, PathExtrema, reference_extrema};
use crate::geom::{Pixel, Point};

/// Distance (pixels) within which a reference extremum corresponds.
pub const MATCH_DISTANCE: f64 = 2.0;

/// The cost of one line extremum given its corresponding reference
/// extremum, if any.
pub fn extremum_cost(e: &Extremum, matched: Option<&Extremum>) -> f64 {
    match matched {
        Some(r) => {
            let s = e.width + r.width;
            if s > 0.0 {
                (e.width - r.width).abs() / s
            } else {
                0.0
            }
        }
        None if e.width > 0.0 => 1.0 / e.width,
        None => 1.0,
    }
}

/// The reference's filtered extrema (both axes), cached for evaluating
/// many candidate lines. Evaluation allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct SpikyRef {
    extrema: Vec<Extremum>,
}

impl SpikyRef {
    pub fn new(reference: &[Point]) -> Self {
        let mut extrema = reference_extrema(reference, Axis::Vertical);
        extrema.extend(reference_extrema(reference, Axis::Horizontal));
        SpikyRef { extrema }
    }

    /// The reference extrema, vertical ones first, each axis in line order.
    pub fn extrema(&self) -> &[Extremum] {
        &self.extrema
    }

    /// The corresponding reference extremum of `e` (module doc).
    pub fn matching(&self, e: &Extremum) -> Option<&Extremum> {
        let mut best: Option<(&Extremum, f64)> = None;
        for r in &self.extrema {
            if r.axis != e.axis || r.kind != e.kind {
                continue;
            }
            // `hypot` is at least either coordinate difference, so a
            // reference extremum farther than the match distance along an
            // axis is out without computing it (the same outcome).
            let (dx, dy) = (e.position.x - r.position.x, e.position.y - r.position.y);
            if dx.abs() > MATCH_DISTANCE + 1e-9 || dy.abs() > MATCH_DISTANCE + 1e-9 {
                continue;
            }
            let d = e.position.distance(r.position);
            if d <= MATCH_DISTANCE + 1e-9 && best.is_none_or(|(_, bd)| d < bd) {
                best = Some((r, d));
            }
        }
        best.map(|(r, _)| r)
    }

    /// `E_qs` of a pixel path against this reference (eq. 3).
    pub fn evaluate(&self, pixels: &[Pixel]) -> f64 {
        Axis::BOTH
            .iter()
            .flat_map(|&axis| PathExtrema::new(pixels, axis))
            .fold(0.0, |acc, e| acc + extremum_cost(&e, self.matching(&e)))
    }
}

/// `E_qs` of one line against `reference`; use [`SpikyRef`] for repeated
/// evaluation.
pub fn spiky_energy(pixels: &[Pixel], reference: &[Point]) -> f64 {
    SpikyRef::new(reference).evaluate(pixels)
}
