//! The quality metrics of paper §4.1 and their weighted sum (eq. 6).
//!
//! Every metric compares one rasterized feature line, a *pixel path*
//! (`&[Pixel]`: 8-connected, one pixel wide, in path order), with its
//! *reference*: the deformed polyline of the same frame before rasterization
//! (`&[Point]`, same pixel coordinates: integer = pixel centre, y down), or,
//! for temporal coherence, with the same line in the previous frame.
//!
//! | term | equation | module | cached reference |
//! |------|----------|--------|------------------|
//! | `E_so` shape (turning functions) | eq. 1 | [`shape`] | [`shape::ShapeRef`] |
//! | `E_sc` coverage at 10× | eq. 2 | [`coverage`] | [`coverage::CoverageRef`] |
//! | `E_qs` spiky extrema | eq. 3 | [`spiky`] | [`spiky::SpikyRef`] |
//! | `E_qj` jaggy (non-monotonic spans) | eq. 4 | [`jaggy`] | initial span count |
//! | `E_tc` temporal coherence | eq. 5 | [`temporal`] | [`temporal::TemporalRef`] |
//!
//! Eq. 6 sums these over all lines of a frame; [`line_energy`] gives one
//! line's share, so the optimizer can re-evaluate only the line it changes.
//! Each metric also has a free function taking raw slices (convenient, but it
//! rebuilds the reference every call); the optimizer should build a
//! [`LineReference`] once per line and frame and call [`line_energy`] on
//! every candidate.
//!
//! Shared helpers: [`extrema`] (local extrema of Figure 7, used by `E_qs`
//! and `E_qj`) and [`span_iter`] (an allocation-free twin of
//! [`crate::lines::spans::spans`]).

pub mod coverage;
pub mod extrema;
pub mod jaggy;
pub mod shape;
pub mod span_iter;
pub mod spiky;
pub mod temporal;

use crate::geom::{Pixel, Point};

pub use coverage::CoverageRef;
pub use shape::ShapeRef;
pub use spiky::SpikyRef;
pub use temporal::TemporalRef;

/// Weights of eq. 6,
/// `E = w_so E_so + w_sc E_sc + w_qs E_qs + w_qj E_qj + w_tc E_tc`.
/// [`Default`] gives the paper's values (Algorithm 1, line 2):
/// `w_so = 1.0, w_sc = 0.5, w_qs = 1.0, w_qj = 0.5, w_tc = 2.0`. Requests
/// override them (`"weights": {...}`, see [`crate::protocol`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Weights {
    /// Shape orientation (turning functions, eq. 1).
    pub so: f64,
    /// Shape coverage (eq. 2).
    pub sc: f64,
    /// Spiky extrema (eq. 3).
    pub qs: f64,
    /// Jaggy, non-monotonic spans (eq. 4).
    pub qj: f64,
    /// Temporal coherence with the previous frame (eq. 5).
    pub tc: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            so: 1.0,
            sc: 0.5,
            qs: 1.0,
            qj: 0.5,
            tc: 2.0,
        }
    }
}

/// Everything about one line of one frame that stays fixed while the
/// optimizer changes its pixels: the cached references of `E_so`, `E_sc`,
/// `E_qs` and the span count of the initial rasterization (the denominator
/// of `E_qj`, eq. 4).
#[derive(Clone, Debug)]
pub struct LineReference {
    pub shape: ShapeRef,
    pub coverage: CoverageRef,
    pub spiky: SpikyRef,
    /// `Span(l)` of eq. 4: the number of spans of the initial line.
    pub initial_spans: usize,
    /// The pixels a new pixel of the line may take (not a metric: a
    /// legality rule of the operators, [`crate::optimize::leash`]).
    pub leash: crate::optimize::leash::Leash,
}

impl LineReference {
    /// Builds the references from the deformed polyline `reference` and the
    /// initial rasterized line `initial` (whose span count is kept).
    pub fn new(reference: &[Point], initial: &[Pixel]) -> Self {
        LineReference {
            shape: ShapeRef::new(reference),
            coverage: CoverageRef::new(reference),
            spiky: SpikyRef::new(reference),
            initial_spans: span_iter::SpanIter::new(initial).count(),
            leash: crate::optimize::leash::Leash::new(reference, initial),
        }
    }
}

/// The five terms of one line, unweighted. `tc` is `None` when there is no
/// previous frame (the first frame, §4.2).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LineEnergy {
    pub so: f64,
    pub sc: f64,
    pub qs: f64,
    pub qj: f64,
    pub tc: Option<f64>,
}

impl LineEnergy {
    /// The weighted sum of eq. 6 for this line; the temporal term is left
    /// out when `tc` is `None`.
    pub fn total(&self, w: &Weights) -> f64 {
        w.so * self.so
            + w.sc * self.sc
            + w.qs * self.qs
            + w.qj * self.qj
            + self.tc.map_or(0.0, |tc| w.tc * tc)
    }
}

/// All five terms of `pixels` against its references (and the same line in
/// the previous frame, when there is one).
pub fn line_terms(
    pixels: &[Pixel],
    reference: &LineReference,
    previous: Option<&TemporalRef>,
) -> LineEnergy {
    LineEnergy {
        so: reference.shape.evaluate(pixels),
        sc: reference.coverage.evaluate(pixels),
        qs: reference.spiky.evaluate(pixels),
        qj: jaggy::jaggy_energy(pixels, reference.initial_spans),
        tc: previous.map(|prev| prev.evaluate(pixels)),
    }
}

/// One line's contribution to the objective of eq. 6:
/// `w_so E_so + w_sc E_sc + w_qs E_qs + w_qj E_qj (+ w_tc E_tc)`.
pub fn line_energy(
    pixels: &[Pixel],
    reference: &LineReference,
    previous: Option<&TemporalRef>,
    weights: &Weights,
) -> f64 {
    line_terms(pixels, reference, previous).total(weights)
}

/// The polyline of a pixel path: the centres of its pixels, consecutive
/// repeats removed. This is the same curve as the polyline through the
/// first and last pixel centres of each span (the pixels inside a span are
/// collinear), so the metrics that need a polyline (`E_so`) see the
/// staircase exactly as drawn.
pub fn path_polyline(pixels: &[Pixel]) -> Vec<Point> {
    let mut out: Vec<Point> = Vec::with_capacity(pixels.len());
    let mut last: Option<Pixel> = None;
    for &p in pixels {
        if last != Some(p) {
            out.push(p.center());
            last = Some(p);
        }
    }
    out
}
