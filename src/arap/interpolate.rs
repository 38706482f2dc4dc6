//! In-betweens: as-rigid-as-possible shape interpolation (Alexa, Cohen-Or,
//! Levin 2000), as used by the paper (§3: "the intermediate frames are
//! interpolated using the method by \[ACOL00\]").
//!
//! **Per-triangle maps (§3 of Alexa et al.).** For keyframe `k` and triangle
//! `t`, the linear part of the affine map from the *rest* triangle to the
//! keyframe triangle is `A = Q P⁻¹` (`P`, `Q` the edge matrices). It is split
//! by polar decomposition into `A = R(θ) S`, `S` symmetric (positive definite
//! unless the triangle is reflected); in 2-D, `θ = atan2(a₂₁ − a₁₂, a₁₁ + a₂₂)`.
//! Alexa's `A(t) = R(tθ)((1−t)I + tS)` is the case "keyframe k = rest"; between
//! any two keyframes we use `A(s) = R((1−s)θ_k + sθ_{k+1}) ((1−s)S_k + sS_{k+1})`.
//!
//! **Angle unwrapping.** Angles are only known modulo 2π. For keyframe 0 they
//! are made consistent across the mesh by a breadth-first walk over triangles
//! sharing a vertex (from the lowest-numbered triangle of each part, seeded in
//! `(−π, π]`, each triangle taking the `θ + 2πm` closest to its parent's); for
//! later keyframes each triangle's turn since the previous keyframe is taken
//! closest to its parent's turn (the root's in `(−π, π]`), so the whole mesh
//! turns one way, even at exactly half a turn. Keyframes at 0°, 120°, 240°, 360° therefore turn
//! a full circle, and turns past 180° between keyframes that are split into
//! smaller steps are followed.
//!
//! **Vertex least squares (§4 of Alexa et al.).** The in-between positions
//! minimise `Σ_t area_t ‖J_t(X) − A_t(s)‖²_F`, `J_t(X)` being the linear part
//! of the map from the rest triangle to `X`'s triangle. x and y decouple and
//! share one matrix (the cotangent Laplacian of the rest mesh), factored once
//! with one vertex per mesh part pinned to remove the translation.
//!
//! **Placement.** The energy ignores translation, so each part is placed by
//! its anchors' centroid (all its vertices if it has no anchor), moved along
//! the screw motion that takes keyframe `k`'s centroid to keyframe `k+1`'s
//! while turning by `Δφ`, the area-weighted mean of the triangles' angle
//! change. For a rigid motion this is exactly the rigid in-between.

use glam::{DMat2, DVec2};

use super::sparse::SpdSolver;
use super::{dedupe_anchors, mean, request_error, validate_mesh, vertex_components};
use crate::error::Result;
use crate::geom::{Point, Vector};
use crate::mesh::Mesh;

use std::f64::consts::{PI, TAU};

/// Precomputed as-rigid-as-possible interpolation between keyframes.
#[derive(Clone, Debug)]
pub struct Interpolator {
    keyframes: Vec<Vec<Point>>,
    triangles: Vec<[usize; 3]>,
    /// Per triangle: rest area (0 when degenerate) and the gradients of the
    /// three barycentric coordinates.
    area: Vec<f64>,
    grads: Vec<[DVec2; 3]>,
    /// `theta[k][t]`, unwrapped.
    theta: Vec<Vec<f64>>,
    /// `stretch[k][t]`: the symmetric factor `S`.
    stretch: Vec<Vec<DMat2>>,
    /// Vertex → free unknown (None: pinned or unused).
    free: Vec<Option<usize>>,
    solver: SpdSolver,
    /// Vertex → part (None: used by no triangle).
    part: Vec<Option<usize>>,
    parts: Vec<Part>,
}

/// One vertex-connected part of the mesh.
#[derive(Clone, Debug)]
struct Part {
    /// The vertices whose centroid places the part (its anchors, or all its
    /// vertices when it has none).
    placement: Vec<usize>,
    /// Centroid of `placement` in each keyframe.
    centroid: Vec<Point>,
    /// Area-weighted mean angle change over each segment.
    turn: Vec<f64>,
}

/// `R(θ)` (positive angles turn towards +y, as [`Vector::rotate`]).
fn rotation(theta: f64) -> DMat2 {
    DMat2::from_angle(theta)
}

/// Polar decomposition `A = R(θ)S` of a 2×2 matrix. `reference` is used as
/// the angle when it is undetermined (`A` with no rotation part, e.g. zero).
fn polar(a: DMat2, reference: f64) -> (f64, DMat2) {
    // glam is column-major: a.x_axis = (a11, a21), a.y_axis = (a12, a22).
    let (a11, a21, a12, a22) = (a.x_axis.x, a.x_axis.y, a.y_axis.x, a.y_axis.y);
    let (num, den) = (a21 - a12, a11 + a22);
    let scale = a11.abs() + a21.abs() + a12.abs() + a22.abs();
    let theta = if num.hypot(den) > 1e-12 * scale && num.hypot(den) > 0.0 {
        num.atan2(den)
    } else {
        reference
    };
    (theta, rotation(-theta) * a)
}

/// The `θ + 2πm` closest to `reference`.
fn unwrap_near(theta: f64, reference: f64) -> f64 {
    theta + TAU * ((reference - theta) / TAU).round()
}

impl Interpolator {
    /// Prepares the interpolation of `keyframes` (vertex positions of each
    /// keyframe, in key order; keyframe 0 may differ from the rest mesh).
    /// `anchors` place the in-betweens; duplicates are merged and an empty
    /// list places every part by the centroid of all its vertices.
    ///
    /// Errors (`Error::Request`): no keyframe (field `keyframes`), a keyframe
    /// of the wrong length or with a non-finite position (`keyframes[k]`), an
    /// anchor out of range (`anchors`). A mesh whose Laplacian is singular
    /// (a part made only of degenerate triangles) is `Error::Internal`.
    pub fn new(mesh: &Mesh, keyframes: &[Vec<Point>], anchors: &[usize]) -> Result<Interpolator> {
        validate_mesh(mesh)?;
        if keyframes.is_empty() {
            return Err(request_error(
                "keyframes",
                "at least one keyframe is needed",
            ));
        }
        let n = mesh.vertices.len();
        for (k, key) in keyframes.iter().enumerate() {
            let field = format!("keyframes[{k}]");
            if key.len() != n {
                return Err(request_error(
                    &field,
                    format!("{} positions given for a mesh of {n} vertices", key.len()),
                ));
            }
            if let Some(i) = key.iter().position(|p| !p.is_finite()) {
                return Err(request_error(&field, format!("position {i} is not finite")));
            }
        }
        let anchors = if anchors.is_empty() {
            Vec::new()
        } else {
            dedupe_anchors(mesh, anchors)?.0
        };

        let rest = &mesh.vertices;
        let tris = &mesh.triangles;
        let nt = tris.len();

        // Rest geometry: area and barycentric gradients; degenerate triangles
        // get zero weight.
        let mut area = vec![0.0; nt];
        let mut grads = vec![[DVec2::ZERO; 3]; nt];
        let mut rest_inv = vec![None; nt];
        for (t, tri) in tris.iter().enumerate() {
            let e1 = (rest[tri[1]] - rest[tri[0]]).to_dvec2();
            let e2 = (rest[tri[2]] - rest[tri[0]]).to_dvec2();
            let p = DMat2::from_cols(e1, e2);
            let det = p.determinant();
            let size = e1.length_squared().max(e2.length_squared());
            if det.abs() > 1e-12 * size && det.abs() > f64::MIN_POSITIVE {
                let inv = p.inverse();
                // Rows of P⁻¹ are the gradients of barycentric coordinates 1, 2.
                let g1 = DVec2::new(inv.x_axis.x, inv.y_axis.x);
                let g2 = DVec2::new(inv.x_axis.y, inv.y_axis.y);
                grads[t] = [-g1 - g2, g1, g2];
                area[t] = det.abs() / 2.0;
                rest_inv[t] = Some(inv);
            }
        }

        // Breadth-first order over triangles sharing a vertex.
        let mut by_vertex: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (t, tri) in tris.iter().enumerate() {
            for &v in tri {
                by_vertex[v].push(t);
            }
        }
        let mut order = Vec::with_capacity(nt);
        let mut parent: Vec<Option<usize>> = vec![None; nt];
        let mut seen = vec![false; nt];
        for root in 0..nt {
            if seen[root] {
                continue;
            }
            seen[root] = true;
            let start = order.len();
            order.push(root);
            let mut head = start;
            while head < order.len() {
                let t = order[head];
                head += 1;
                let mut next: Vec<usize> = tris[t]
                    .iter()
                    .flat_map(|&v| by_vertex[v].iter().copied())
                    .collect();
                next.sort_unstable();
                next.dedup();
                for u in next {
                    if !seen[u] {
                        seen[u] = true;
                        parent[u] = Some(t);
                        order.push(u);
                    }
                }
            }
        }

        // Polar decomposition and unwrapping, keyframe by keyframe, in BFS
        // order (so parents come first).
        let mut theta = vec![vec![0.0; nt]; keyframes.len()];
        let mut stretch = vec![vec![DMat2::IDENTITY; nt]; keyframes.len()];
        for (k, key) in keyframes.iter().enumerate() {
            for &t in &order {
                let reference = if k > 0 {
                    theta[k - 1][t]
                } else {
                    parent[t].map_or(0.0, |p| theta[0][p])
                };
                let tri = tris[t];
                let Some(inv) = rest_inv[t] else {
                    // Degenerate rest triangle: no map; follow the reference.
                    let th = if k > 0 {
                        parent[t].map_or(reference, |p| theta[k][p])
                    } else {
                        reference
                    };
                    theta[k][t] = th;
                    continue;
                };
                let q = DMat2::from_cols(
                    (key[tri[1]] - key[tri[0]]).to_dvec2(),
                    (key[tri[2]] - key[tri[0]]).to_dvec2(),
                );
                let (raw, _) = polar(q * inv, reference);
                let th = match (k, parent[t]) {
                    (0, None) => {
                        if raw <= -PI {
                            raw + TAU
                        } else {
                            raw
                        }
                    }
                    (0, Some(_)) => unwrap_near(raw, reference),
                    // Later keyframes: the turn since the previous keyframe
                    // follows the parent's turn, so a whole mesh turns one way
                    // even at exactly half a turn, where each triangle alone
                    // could go either way. The root takes the short way.
                    (_, None) => {
                        let d = unwrap_near(raw - reference, 0.0);
                        reference + if d <= -PI { d + TAU } else { d }
                    }
                    (_, Some(p)) => unwrap_near(raw, reference + (theta[k][p] - theta[k - 1][p])),
                };
                theta[k][t] = th;
                stretch[k][t] = rotation(-th) * (q * inv);
            }
        }

        // The Laplacian, one pinned vertex (the smallest) per part.
        let (part, nparts) = vertex_components(mesh);
        let mut pinned = vec![false; nparts];
        let mut free = vec![None; n];
        let mut nfree = 0;
        for v in 0..n {
            if let Some(c) = part[v] {
                if pinned[c] {
                    free[v] = Some(nfree);
                    nfree += 1;
                } else {
                    pinned[c] = true;
                }
            }
        }
        let mut entries = Vec::new();
        for (t, tri) in tris.iter().enumerate() {
            if area[t] == 0.0 {
                continue;
            }
            for a in 0..3 {
                let Some(fa) = free[tri[a]] else { continue };
                for b in 0..3 {
                    let Some(fb) = free[tri[b]] else { continue };
                    entries.push((fa, fb, area[t] * grads[t][a].dot(grads[t][b])));
                }
            }
        }
        let solver = SpdSolver::new(nfree, &entries, "ARAP interpolation (Laplacian)")?;

        // Parts: placement vertices, keyframe centroids, mean turn per segment.
        let mut placement: Vec<Vec<usize>> = vec![Vec::new(); nparts];
        for &a in &anchors {
            if let Some(c) = part[a] {
                placement[c].push(a);
            }
        }
        for v in 0..n {
            if let Some(c) = part[v]
                && !anchors.iter().any(|&a| part[a] == Some(c))
            {
                placement[c].push(v);
            }
        }
        let mut part_area = vec![0.0; nparts];
        for (t, tri) in tris.iter().enumerate() {
            if let Some(c) = part[tri[0]] {
                part_area[c] += area[t];
            }
        }
        let segments = keyframes.len().saturating_sub(1);
        let mut parts = Vec::with_capacity(nparts);
        for (c, place) in placement.into_iter().enumerate() {
            let centroid = keyframes
                .iter()
                .map(|key| mean(place.iter().map(|&v| key[v])).unwrap_or(Point::ORIGIN))
                .collect();
            let mut turn = vec![0.0; segments];
            if part_area[c] > 0.0 {
                for (k, turn_k) in turn.iter_mut().enumerate() {
                    let mut sum = 0.0;
                    for (t, tri) in tris.iter().enumerate() {
                        if part[tri[0]] == Some(c) {
                            sum += area[t] * (theta[k + 1][t] - theta[k][t]);
                        }
                    }
                    *turn_k = sum / part_area[c];
                }
            }
            parts.push(Part {
                placement: place,
                centroid,
                turn,
            });
        }

        Ok(Interpolator {
            keyframes: keyframes.to_vec(),
            triangles: tris.clone(),
            area,
            grads,
            theta,
            stretch,
            free,
            solver,
            part,
            parts,
        })
    }

    /// Number of keyframes.
    pub fn keyframe_count(&self) -> usize {
        self.keyframes.len()
    }

    /// Number of segments (`keyframe_count() − 1`, at least 0).
    pub fn segment_count(&self) -> usize {
        self.keyframes.len().saturating_sub(1)
    }

    /// The unwrapped rotation angle of triangle `t` in keyframe `k` (radians,
    /// positive towards +y, i.e. clockwise on screen).
    pub fn angle(&self, k: usize, t: usize) -> Option<f64> {
        self.theta.get(k)?.get(t).copied()
    }

    /// The in-between at eased fraction `s` of segment `segment` (from
    /// keyframe `segment` at `s = 0` to keyframe `segment + 1` at `s = 1`).
    /// `segment` is clamped to the last segment and `s` to `[0, 1]` (NaN is
    /// 0); with one keyframe, that keyframe is returned. Vertices used by no
    /// triangle move linearly.
    pub fn at(&self, segment: usize, s: f64) -> Vec<Point> {
        if self.keyframes.len() < 2 {
            return self.keyframes.first().cloned().unwrap_or_default();
        }
        let k = segment.min(self.keyframes.len() - 2);
        let s = if s.is_nan() { 0.0 } else { s.clamp(0.0, 1.0) };
        let (key0, key1) = (&self.keyframes[k], &self.keyframes[k + 1]);

        // Right-hand sides for x (first column) and y (second column).
        let nfree = self.solver.size();
        let mut rhs = vec![0.0; 2 * nfree];
        for (t, tri) in self.triangles.iter().enumerate() {
            if self.area[t] == 0.0 {
                continue;
            }
            let th = (1.0 - s) * self.theta[k][t] + s * self.theta[k + 1][t];
            let st = self.stretch[k][t] * (1.0 - s) + self.stretch[k + 1][t] * s;
            let a = rotation(th) * st;
            // Rows of A: (a11, a12) and (a21, a22).
            let row_x = DVec2::new(a.x_axis.x, a.y_axis.x);
            let row_y = DVec2::new(a.x_axis.y, a.y_axis.y);
            for (i, &v) in tri.iter().enumerate() {
                if let Some(f) = self.free[v] {
                    let g = self.grads[t][i] * self.area[t];
                    rhs[f] += g.dot(row_x);
                    rhs[nfree + f] += g.dot(row_y);
                }
            }
        }
        self.solver.solve_in_place(&mut rhs, 2);
        let mut out: Vec<Point> = (0..key0.len())
            .map(|v| match (self.part[v], self.free[v]) {
                (Some(_), Some(f)) => Point::new(rhs[f], rhs[nfree + f]),
                (Some(_), None) => Point::ORIGIN,
                (None, _) => key0[v].lerp(key1[v], s),
            })
            .collect();

        // Placement of each part by the screw motion of its centroid.
        for (c, part) in self.parts.iter().enumerate() {
            let target = screw(part.centroid[k], part.centroid[k + 1], part.turn[k], s);
            let Some(now) = mean(part.placement.iter().map(|&v| out[v])) else {
                continue;
            };
            let shift: Vector = target - now;
            for (v, p) in out.iter_mut().enumerate() {
                if self.part[v] == Some(c) {
                    *p += shift;
                }
            }
        }
        out
    }
}

/// The point at fraction `s` of the screw (rigid) motion turning by `turn`
/// that takes `c0` to `c1`: `p + R(s·turn)(c0 − p)` with `p` the fixed point,
/// `(I − R(turn)) p = c1 − R(turn) c0`. When `turn` is (nearly) a multiple of
/// 2π the fixed point is undetermined and the centroid moves linearly.
fn screw(c0: Point, c1: Point, turn: f64, s: f64) -> Point {
    let h = (turn / 2.0).sin();
    if (2.0 * h).abs() <= 1e-9 {
        return c0.lerp(c1, s);
    }
    // I − R = [[1−c, s], [−s, 1−c]], with 1 − c = 2h² computed stably.
    let one_minus_c = 2.0 * h * h;
    let sn = turn.sin();
    let det = 4.0 * h * h;
    let rc0 = (c0 - Point::ORIGIN).rotate(turn);
    let b = Vector::new(c1.x - rc0.x, c1.y - rc0.y);
    // Inverse of [[m, sn], [−sn, m]] is [[m, −sn], [sn, m]] / det.
    let p = Point::new(
        (one_minus_c * b.x - sn * b.y) / det,
        (sn * b.x + one_minus_c * b.y) / det,
    );
    p + (c0 - p).rotate(s * turn)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn polar_of_rotation_and_stretch() {
        let s = DMat2::from_cols(DVec2::new(2.0, 0.5), DVec2::new(0.5, 1.0));
        for th in [0.0, 0.3, -2.0, 3.0] {
            let (t, st) = polar(rotation(th) * s, 0.0);
            assert!((t - th).abs() < 1e-12, "{t} vs {th}");
            assert!((st - s).abs_diff_eq(DMat2::ZERO, 1e-12));
        }
        // Zero matrix: angle follows the reference, no NaN.
        let (t, st) = polar(DMat2::ZERO, 1.5);
        assert_eq!(t, 1.5);
        assert!(st.is_finite());
        // Reflection: finite, and R S reproduces A.
        let refl = DMat2::from_cols(DVec2::new(1.0, 0.0), DVec2::new(0.0, -1.0));
        let (t, st) = polar(refl, 0.0);
        assert!((rotation(t) * st - refl).abs_diff_eq(DMat2::ZERO, 1e-12));
    }

    #[test]
    fn unwrap_picks_nearest_branch() {
        assert!((unwrap_near(-PI * 2.0 / 3.0, PI * 2.0 / 3.0) - PI * 4.0 / 3.0).abs() < 1e-12);
        assert!((unwrap_near(0.1, 6.0) - (0.1 + TAU)).abs() < 1e-12);
        assert_eq!(unwrap_near(0.5, 0.4), 0.5);
    }

    #[test]
    fn screw_is_rigid_rotation_about_centre() {
        let c = Point::new(3.0, -2.0);
        let c0 = Point::new(10.0, 1.0);
        for turn in [0.5, 2.0, -1.0, 3.5] {
            let c1 = c + (c0 - c).rotate(turn);
            for s in [0.0, 0.25, 0.5, 1.0] {
                let want = c + (c0 - c).rotate(s * turn);
                assert!(screw(c0, c1, turn, s).distance(want) < 1e-9);
            }
        }
        assert_eq!(
            screw(c0, Point::new(12.0, 1.0), 0.0, 0.5),
            Point::new(11.0, 1.0)
        );
    }
}
