//! Squash, stretch and scale (issue 17): `"deformation": "stretch"`.
//!
//! As-rigid-as-possible deformation (Igarashi, Moscovich, Hughes 2005,
//! [`super::deform`]) keeps every triangle's size: pose the anchors 1.5×
//! further apart and the sprite does not grow, it bends. Igarashi's step 1
//! alone (the similarity-invariant error, *as-similar-as-possible*) would let
//! each triangle scale uniformly, but it cannot squash (1.3× wide and 0.7×
//! high is not a similarity), and it lets a bent part shrink where the
//! artist asked for no scale at all. So stretch mode splits the pose in two:
//!
//! 1. **The global affine the anchors ask for** ([`Affine::fit`]): the
//!    least-squares affine map `M(x) = L x + b` from the rest anchors to
//!    the posed anchors. With three or more anchors that span the plane it
//!    is a full affine map (non-uniform scale, squash); with two anchors,
//!    or anchors (nearly) on one line, the perpendicular scale is unknown
//!    and the fit is a similarity (rotation and uniform scale); with one
//!    anchor, a translation. A fit that would fold or mirror the sprite
//!    (`det L ≤ 0`, or nearly singular) falls back to the similarity.
//! 2. **The rest, as rigid as possible.** The targets are pulled back by
//!    `M⁻¹`, the rigid two-step deformation of [`super::Deformer`] (the
//!    paper's keyframe solver, unchanged) bends the mesh to them, and `M` is
//!    applied to the result. Anchors posed at `s×` their rest spread thus
//!    pull back to the rest pose exactly, and the keyframe is the sprite at
//!    `s×`; anchors posed 1.3× wide and 0.7× high about the feet give that
//!    squash with the feet where they were. A nod *and* a squash give the
//!    bent neck of the rigid solver inside the squash.
//!
//! **In-betweens** ([`AffinePath`]) interpolate the two parts separately:
//! the pulled-back keyframes by the rigid interpolation of Alexa, Cohen-Or
//! and Levin 2000 ([`super::Interpolator`], unchanged), and the global maps
//! as Alexa does per triangle, `L = R(θ) S` by polar decomposition, but with
//! the symmetric stretch `S` interpolated in **log space**,
//! `S(t) = exp((1−t) log S_k + t log S_{k+1})` (matrix log and exp of a
//! symmetric positive definite 2×2 matrix, by its eigen decomposition), so
//! a growth from 1× to 2× passes √2× at half time and each frame grows by
//! the same factor: scale is perceived as a ratio, not a difference. The
//! angle is interpolated linearly, unwrapped the short way. The translation
//! follows a generalised screw motion: the point `q` that the two keyframe
//! maps move least (their common fixed point when there is one, e.g. the
//! feet of a squash about the feet) moves on a straight line, and the map
//! turns and scales about it. Easing is applied to `t` before, as for the
//! rigid motion. With `"deformation": "rigid"` (the default) none of this
//! runs: the pipeline calls the rigid solver and interpolator directly.
//!
//! **Lines stay lines at any size** (issue 17, item 2). Nothing in the
//! line pipeline knows the scale: every feature polyline point, junction
//! and attachment is embedded in the mesh by barycentric coordinates
//! (`pipeline::stages::prepare`), so the scaled mesh carries them to their
//! scaled places, and each frame's lines are drawn again by Bresenham
//! between them (paper §3), one pixel wide and 8-connected at 2× as at 1×.
//! The optimizer's references (`FrameLines::references`, the targets of
//! its shape and position terms, paper eq. 1–2) are those deformed
//! polylines, so they scale with the mesh too. Shrunk or squashed, points
//! a pixel apart may round onto one pixel: consecutive duplicates are
//! dropped as always, and a line whose path comes back over a pixel (a
//! spike thinner than a pixel, a narrow bay) has that fold cut out
//! ([`crate::raster::bresenham::collapse_folds`]); two distinct lines that
//! land on the same pixels are drawn over each other, each keeping its own
//! path and junctions, and two lines that round onto neighbouring rows
//! side by side (a two-pixel band) are merged there, the shorter walking
//! along the longer ([`crate::raster::collapse`]): one line on screen,
//! never scattered. The fill
//! ([`crate::fill`]) samples the nearest source pixel that is not an
//! outline pixel through the same mesh, so flat regions stay flat at any
//! scale and dark areas (eyes, visors) grow or shrink as areas, re-attached
//! to their lines; a one-pixel detail that is not an outline can still be
//! missed by a shrink below 1× (nearest sampling), which `pixtween quality`
//! does not count.

use glam::{DMat2, DVec2};
use serde::{Deserialize, Serialize};

use crate::geom::{Point, Vector};

use std::f64::consts::{PI, TAU};

/// How keyframes may deform the sprite (request field `deformation`).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Deformation {
    /// As-rigid-as-possible (the paper's §3): triangles keep their size.
    #[default]
    Rigid,
    /// The global affine map the anchors ask for (scale, squash, stretch)
    /// times an as-rigid-as-possible bend (module doc).
    Stretch,
}

impl Deformation {
    pub const ALL: [Deformation; 2] = [Deformation::Rigid, Deformation::Stretch];

    /// The name used in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            Deformation::Rigid => "rigid",
            Deformation::Stretch => "stretch",
        }
    }

    pub fn parse(name: &str) -> Option<Deformation> {
        Deformation::ALL.into_iter().find(|d| d.as_str() == name)
    }
}

impl std::fmt::Display for Deformation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Anchors whose spread across their main direction is below this fraction
/// of the spread along it count as collinear: the fit is a similarity.
pub const COLLINEAR_RATIO: f64 = 0.2;

/// Smallest ratio of the fitted map's singular values (and smallest uniform
/// scale) accepted; below it the fit falls back (module doc).
const MIN_SCALE_RATIO: f64 = 0.02;

/// An affine map of the plane, `x ↦ L x + b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine {
    /// `L`.
    pub linear: DMat2,
    /// `b`.
    pub translation: Vector,
}

impl Affine {
    pub const IDENTITY: Affine = Affine {
        linear: DMat2::IDENTITY,
        translation: Vector::ZERO,
    };

    /// The image of `p`.
    pub fn apply(&self, p: Point) -> Point {
        Point::from_dvec2(self.linear * p.to_dvec2()) + self.translation
    }

    /// The inverse map, `None` when `L` is singular.
    pub fn inverse(&self) -> Option<Affine> {
        let det = self.linear.determinant();
        if !(det.abs() > f64::MIN_POSITIVE && det.is_finite()) {
            return None;
        }
        let inv = self.linear.inverse();
        let b = inv * self.translation.to_dvec2();
        Some(Affine {
            linear: inv,
            translation: Vector::new(-b.x, -b.y),
        })
    }

    /// The translation that takes `from` to `to`.
    fn translation(from: Point, to: Point) -> Affine {
        Affine {
            linear: DMat2::IDENTITY,
            translation: to - from,
        }
    }

    /// The least-squares map from `rest` to `posed` (pairs up to the shorter
    /// list): affine, similarity or translation as the module doc says.
    pub fn fit(rest: &[Point], posed: &[Point]) -> Affine {
        let n = rest.len().min(posed.len());
        if n == 0 {
            return Affine::IDENTITY;
        }
        let mean = |ps: &[Point]| {
            let s = ps[..n]
                .iter()
                .fold(DVec2::ZERO, |acc, p| acc + p.to_dvec2());
            Point::from_dvec2(s / n as f64)
        };
        let (cr, cp) = (mean(rest), mean(posed));
        let pairs: Vec<(DVec2, DVec2)> = (0..n)
            .map(|i| ((rest[i] - cr).to_dvec2(), (posed[i] - cp).to_dvec2()))
            .collect();
        let spread: f64 = pairs.iter().map(|(r, _)| r.length_squared()).sum();
        if n == 1 || spread.is_nan() || spread <= 1e-12 {
            return Affine::translation(cr, cp);
        }
        let with_linear = |linear: DMat2| {
            let b = cp.to_dvec2() - linear * cr.to_dvec2();
            Affine {
                linear,
                translation: Vector::new(b.x, b.y),
            }
        };
        // Covariance of the rest anchors, and the cross covariance.
        let mut c = DMat2::ZERO;
        let mut x = DMat2::ZERO;
        for (r, q) in &pairs {
            c += DMat2::from_cols(*r * r.x, *r * r.y);
            x += DMat2::from_cols(*q * r.x, *q * r.y);
        }
        let (big, small) = sym_eigenvalues(c);
        if n >= 3 && small >= COLLINEAR_RATIO * COLLINEAR_RATIO * big {
            let linear = x * c.inverse();
            let (s1, s2) = singular_values(linear);
            if linear.determinant() > 0.0 && s2 >= MIN_SCALE_RATIO * s1 && linear.is_finite() {
                return with_linear(linear);
            }
        }
        // Similarity: L = [[a, −b], [b, a]].
        let (mut dot, mut cross) = (0.0, 0.0);
        for (r, q) in &pairs {
            dot += r.dot(*q);
            cross += r.perp_dot(*q);
        }
        let (a, b) = (dot / spread, cross / spread);
        if a.hypot(b) < MIN_SCALE_RATIO || !a.is_finite() || !b.is_finite() {
            return Affine::translation(cr, cp);
        }
        with_linear(DMat2::from_cols(DVec2::new(a, b), DVec2::new(-b, a)))
    }
}

/// Eigenvalues of a symmetric 2×2 matrix, largest first.
fn sym_eigenvalues(m: DMat2) -> (f64, f64) {
    let (a, b, d) = (m.x_axis.x, m.y_axis.x, m.y_axis.y);
    let mid = (a + d) / 2.0;
    let r = ((a - d) / 2.0).hypot(b);
    (mid + r, mid - r)
}

/// Singular values of a 2×2 matrix, largest first.
fn singular_values(m: DMat2) -> (f64, f64) {
    let (l1, l2) = sym_eigenvalues(m.transpose() * m);
    (l1.max(0.0).sqrt(), l2.max(0.0).sqrt())
}

/// `f(M)` for a symmetric 2×2 matrix `M` (through its eigen decomposition),
/// `None` when `f` is not finite on an eigenvalue.
fn sym_apply(m: DMat2, f: impl Fn(f64) -> f64) -> Option<DMat2> {
    let (a, b, d) = (m.x_axis.x, (m.y_axis.x + m.x_axis.y) / 2.0, m.y_axis.y);
    let mid = (a + d) / 2.0;
    let h = (a - d) / 2.0;
    let r = h.hypot(b);
    let out = if r <= 1e-15 * (mid.abs() + 1.0) {
        DMat2::from_diagonal(DVec2::splat(f(mid)))
    } else {
        // Unit eigenvector of the larger eigenvalue: angle φ with
        // tan 2φ = 2b / (a − d); P = v vᵀ projects on it.
        let phi = 0.5 * b.atan2(h);
        let v = DVec2::new(phi.cos(), phi.sin());
        let p = DMat2::from_cols(v * v.x, v * v.y);
        p * f(mid + r) + (DMat2::IDENTITY - p) * f(mid - r)
    };
    out.is_finite().then_some(out)
}

/// Polar decomposition `L = R(θ) S` (as in [`super::interpolate`]): `θ`
/// and the symmetric `S`.
fn polar(l: DMat2) -> (f64, DMat2) {
    let (a11, a21, a12, a22) = (l.x_axis.x, l.x_axis.y, l.y_axis.x, l.y_axis.y);
    let theta = (a21 - a12).atan2(a11 + a22);
    (theta, DMat2::from_angle(-theta) * l)
}

/// One keyframe's global map, decomposed for interpolation.
#[derive(Clone, Debug)]
struct Key {
    map: Affine,
    /// Unwrapped rotation angle of `L`.
    theta: f64,
    /// `log S` (the zero matrix when `S` is not positive definite; then
    /// `stretch` is interpolated linearly).
    log_stretch: Option<DMat2>,
    stretch: DMat2,
}

/// The global maps of a tween's keyframes and their in-betweens (module
/// doc: log-space stretch, linear angle, screw-like translation).
#[derive(Clone, Debug)]
pub struct AffinePath {
    keys: Vec<Key>,
    /// Per segment: the pivot `q` that moves on a straight line.
    pivots: Vec<Point>,
}

impl AffinePath {
    /// `maps`: one per keyframe. `centre` is the pivot of segments whose
    /// maps differ only by a translation (then every point moves the same).
    pub fn new(maps: &[Affine], centre: Point) -> AffinePath {
        let mut keys: Vec<Key> = Vec::with_capacity(maps.len());
        for m in maps {
            let (raw, stretch) = polar(m.linear);
            let theta = match keys.last() {
                None => raw,
                Some(prev) => {
                    let mut d = raw - prev.theta;
                    d -= TAU * (d / TAU).round();
                    if d <= -PI {
                        d += TAU;
                    }
                    prev.theta + d
                }
            };
            keys.push(Key {
                map: *m,
                theta,
                log_stretch: sym_apply(stretch, f64::ln),
                stretch,
            });
        }
        let pivots = keys
            .windows(2)
            .map(|w| least_moved_point(&w[0].map, &w[1].map, centre))
            .collect();
        AffinePath { keys, pivots }
    }

    /// The map at eased fraction `s` of segment `segment` (clamped as
    /// [`super::Interpolator::at`]); exactly keyframe `segment`'s map at
    /// `s = 0` and the next one's at `s = 1`.
    pub fn at(&self, segment: usize, s: f64) -> Affine {
        let Some(last) = self.keys.len().checked_sub(1) else {
            return Affine::IDENTITY;
        };
        if last == 0 {
            return self.keys[0].map;
        }
        let k = segment.min(last - 1);
        let s = if s.is_nan() { 0.0 } else { s.clamp(0.0, 1.0) };
        if s == 0.0 {
            return self.keys[k].map;
        }
        if s == 1.0 {
            return self.keys[k + 1].map;
        }
        let (a, b) = (&self.keys[k], &self.keys[k + 1]);
        let stretch = match (a.log_stretch, b.log_stretch) {
            (Some(la), Some(lb)) => sym_apply(la * (1.0 - s) + lb * s, f64::exp)
                .unwrap_or(a.stretch * (1.0 - s) + b.stretch * s),
            _ => a.stretch * (1.0 - s) + b.stretch * s,
        };
        let linear = DMat2::from_angle((1.0 - s) * a.theta + s * b.theta) * stretch;
        let q = self.pivots[k];
        let moved = a.map.apply(q).lerp(b.map.apply(q), s);
        let t = moved.to_dvec2() - linear * q.to_dvec2();
        Affine {
            linear,
            translation: Vector::new(t.x, t.y),
        }
    }
}

/// The point `q` minimising `|A(q) − B(q)|` (regularised towards `centre`,
/// which it is when the linear parts agree).
fn least_moved_point(a: &Affine, b: &Affine, centre: Point) -> Point {
    let d = a.linear - b.linear;
    let norm2 = d.x_axis.length_squared() + d.y_axis.length_squared();
    if norm2.is_nan() || norm2 <= 1e-18 {
        return centre;
    }
    // Residual at the centre, then δ = −D⁻¹ r (the common fixed point), or
    // when D is (nearly) singular the regularised −(DᵀD + εI)⁻¹ Dᵀ r.
    let r = a.apply(centre) - b.apply(centre);
    let delta = if d.determinant().abs() > 1e-6 * norm2 {
        -(d.inverse() * r.to_dvec2())
    } else {
        let dtd = d.transpose() * d + DMat2::from_diagonal(DVec2::splat(1e-9 * norm2));
        -(dtd.inverse() * (d.transpose() * r.to_dvec2()))
    };
    let q = centre + Vector::from_dvec2(delta);
    if q.is_finite() { q } else { centre }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn close(a: Point, b: Point) -> bool {
        a.distance(b) < 1e-9
    }

    fn scaled_about(p: Point, pivot: Point, sx: f64, sy: f64) -> Point {
        Point::new(
            pivot.x + sx * (p.x - pivot.x),
            pivot.y + sy * (p.y - pivot.y),
        )
    }

    #[test]
    fn names_round_trip() {
        for d in Deformation::ALL {
            assert_eq!(Deformation::parse(d.as_str()), Some(d));
        }
        assert_eq!(Deformation::default(), Deformation::Rigid);
        assert_eq!(Deformation::parse("squash"), None);
    }

    #[test]
    fn fit_is_exact_for_affine_similarity_and_translation() {
        let rest = [
            Point::new(0.0, 0.0),
            Point::new(10.0, 1.0),
            Point::new(3.0, 12.0),
            Point::new(7.0, 7.0),
        ];
        let feet = Point::new(5.0, 12.0);
        let posed: Vec<Point> = rest
            .iter()
            .map(|p| scaled_about(*p, feet, 1.3, 0.7))
            .collect();
        let m = Affine::fit(&rest, &posed);
        for (r, p) in rest.iter().zip(&posed) {
            assert!(close(m.apply(*r), *p));
        }
        assert!(close(m.apply(feet), feet));
        // Two anchors: a similarity (uniform 2× about the first one).
        let two = [rest[0], rest[1]];
        let posed2 = [rest[0], scaled_about(rest[1], rest[0], 2.0, 2.0)];
        let m2 = Affine::fit(&two, &posed2);
        assert!(close(
            m2.apply(rest[2]),
            scaled_about(rest[2], rest[0], 2.0, 2.0)
        ));
        // Collinear anchors: a similarity too.
        let line = [
            Point::new(0.0, 0.0),
            Point::new(0.0, 5.0),
            Point::new(0.0, 10.0),
        ];
        let up: Vec<Point> = line
            .iter()
            .map(|p| scaled_about(*p, line[2], 1.0, 0.5))
            .collect();
        let m3 = Affine::fit(&line, &up);
        let (s1, s2) = singular_values(m3.linear);
        assert!((s1 - s2).abs() < 1e-12 && (s1 - 0.5).abs() < 1e-12);
        // One anchor: a translation.
        let m1 = Affine::fit(&rest[..1], &[Point::new(3.0, -2.0)]);
        assert_eq!(m1.linear, DMat2::IDENTITY);
        assert!(close(m1.apply(Point::new(1.0, 1.0)), Point::new(4.0, -1.0)));
        // A mirror falls back to the similarity (no fold).
        let mirrored: Vec<Point> = rest.iter().map(|p| Point::new(-p.x, p.y)).collect();
        assert!(Affine::fit(&rest, &mirrored).linear.determinant() > 0.0);
    }

    #[test]
    fn log_exp_round_trip() {
        let s = DMat2::from_cols(DVec2::new(2.0, 0.5), DVec2::new(0.5, 1.0));
        let l = sym_apply(s, f64::ln).unwrap();
        let back = sym_apply(l, f64::exp).unwrap();
        assert!((back - s).abs_diff_eq(DMat2::ZERO, 1e-12));
        assert!(sym_apply(DMat2::from_diagonal(DVec2::new(1.0, -1.0)), f64::ln).is_none());
    }

    #[test]
    fn path_grows_geometrically_about_the_fixed_point() {
        let feet = Point::new(10.0, 20.0);
        let grow = Affine {
            linear: DMat2::from_diagonal(DVec2::splat(2.0)),
            translation: Vector::new(-feet.x, -feet.y),
        };
        assert!(close(grow.apply(feet), feet));
        let path = AffinePath::new(&[Affine::IDENTITY, grow], Point::new(0.0, 0.0));
        let half = path.at(0, 0.5);
        assert!((half.linear.x_axis.x - 2f64.sqrt()).abs() < 1e-12);
        assert!(close(half.apply(feet), feet), "the feet stay");
        assert_eq!(path.at(0, 0.0), Affine::IDENTITY);
        assert_eq!(path.at(0, 1.0), grow);
        // A rigid turn is the rigid in-between.
        let c = Point::new(3.0, 4.0);
        let rot = DMat2::from_angle(1.0);
        let t = c.to_dvec2() - rot * c.to_dvec2();
        let turn = Affine {
            linear: rot,
            translation: Vector::new(t.x, t.y),
        };
        let path = AffinePath::new(&[Affine::IDENTITY, turn], Point::ORIGIN);
        let mid = path.at(0, 0.5);
        let p = Point::new(9.0, -1.0);
        assert!(close(mid.apply(p), c + (p - c).rotate(0.5)));
    }
}
