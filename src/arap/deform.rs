//! Keyframe deformation: as-rigid-as-possible shape manipulation
//! (Igarashi, Moscovich, Hughes 2005, §4), as used by the paper (§3,
//! "Keyframe-based animation") to turn dragged anchors into a keyframe.
//!
//! **Step 1 (scale-free construction, §4.1).** In the rest triangle
//! `(v0, v1, v2)`, `v0 = v1 + x·(v2 − v1) + y·R90(v2 − v1)` for fixed local
//! coordinates `(x, y)`; likewise for `v1` and `v2`. The error
//! `Σ‖v0' − v1' − x(v2' − v1') − y R90(v2' − v1')‖²` over the three corners of
//! every triangle is zero for any rotation + uniform scale + translation of
//! each triangle, so minimising it (a quadratic `vᵀGv` in the `2N` coupled
//! coordinates) gives a shape that is as-similar-as-possible. Anchors are
//! eliminated as hard constraints: `G_ff u = −G_fq q`.
//!
//! **Step 2 (scale adjustment, §4.2).** Each triangle of the step-1 shape is
//! fitted by a *rotated* copy of its rest triangle (least squares over
//! rotation and translation; in 2-D the optimal rotation of the similarity fit
//! of §4.2.1 is the same as the rigid one). Then the edge-vector error
//! `Σ‖(v_j' − v_i') − e_ij‖²` (§4.2.2), with `e_ij` the fitted edges, is
//! minimised for x and y separately with one shared `N'×N'` matrix `H`.
//!
//! `G_ff` and `H_ff` depend only on the mesh and the anchor set, so both are
//! factored once in [`Deformer::new`]; [`Deformer::deform`] is two
//! back-substitutions. The systems are solved for the displacement from the
//! rest mesh moved by the first anchor's displacement, so the rest pose and
//! any uniform translation are reproduced exactly, and a rigid motion of the
//! anchors reproduces the rigid motion of every vertex (both energies are then
//! zero at the rigid pose, which is their unique minimiser).
//!
//! Mesh parts (vertex-connected components) are handled separately: a part
//! with two or more anchors is solved; a part with one anchor moves by that
//! anchor's displacement; a part with no anchor, and any vertex used by no
//! triangle, moves by the first anchor's displacement.

use super::sparse::SpdSolver;
use super::{dedupe_anchors, request_error, validate_mesh, vertex_components};
use crate::error::Result;
use crate::geom::{Point, Vector};
use crate::mesh::Mesh;

/// How a vertex is moved by [`Deformer::deform`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    /// Unique anchor number `j`: placed exactly at its target.
    Anchor(usize),
    /// Free vertex number `f` of the solved systems.
    Free(usize),
    /// Moved rigidly by the displacement of unique anchor `j`.
    Follow(usize),
}

/// A factored as-rigid-as-possible deformation for one mesh and anchor set.
///
/// Duplicate anchor indices are accepted and merged: the first occurrence
/// wins and later duplicates' targets are ignored.
#[derive(Clone, Debug)]
pub struct Deformer {
    rest: Vec<Point>,
    /// Unique anchors (first occurrence order).
    anchors: Vec<usize>,
    /// For each unique anchor, its position in the anchor list given to `new`.
    slots: Vec<usize>,
    /// Length of the anchor list given to `new`.
    input_len: usize,
    roles: Vec<Role>,
    /// Free vertex number → vertex index.
    free: Vec<usize>,
    /// Step 1: `G_ff` (size `2F`, x/y interleaved) and `G_fq` entries
    /// `(free row, anchor col, value)`, both interleaved.
    step1: SpdSolver,
    g_fq: Vec<(usize, usize, f64)>,
    /// Step 2: triangles of solved parts, `H_ff` (size `F`), `H_fq`.
    solved_triangles: Vec<[usize; 3]>,
    step2: SpdSolver,
    h_fq: Vec<(usize, usize, f64)>,
}

/// The x/y unknown of vertex dof `d` (free or anchor) in an interleaved system.
#[derive(Clone, Copy)]
enum Dof {
    Free(usize),
    Anchor(usize),
    None,
}

impl Deformer {
    /// Factors the step-1 and step-2 systems for `mesh` with `anchors` as
    /// hard constraints.
    ///
    /// Errors: no anchor or an anchor out of range (`Error::Request`, field
    /// `anchors`); a degenerate mesh whose systems are singular
    /// (`Error::Internal`).
    pub fn new(mesh: &Mesh, anchors: &[usize]) -> Result<Deformer> {
        validate_mesh(mesh)?;
        let (unique, slots) = dedupe_anchors(mesh, anchors)?;
        let n = mesh.vertices.len();
        let (comp, ncomp) = vertex_components(mesh);

        // Anchors per component.
        let mut comp_anchors: Vec<Vec<usize>> = vec![Vec::new(); ncomp];
        let mut anchor_of = vec![None; n];
        for (j, &a) in unique.iter().enumerate() {
            anchor_of[a] = Some(j);
            if let Some(c) = comp[a] {
                comp_anchors[c].push(j);
            }
        }
        let mut roles = Vec::with_capacity(n);
        let mut free = Vec::new();
        for v in 0..n {
            let role = if let Some(j) = anchor_of[v] {
                Role::Anchor(j)
            } else {
                match comp[v].map(|c| comp_anchors[c].as_slice()) {
                    Some(list) if list.len() >= 2 => {
                        free.push(v);
                        Role::Free(free.len() - 1)
                    }
                    Some([j]) => Role::Follow(*j),
                    _ => Role::Follow(0),
                }
            };
            roles.push(role);
        }
        let solved_part = |v: usize| comp[v].is_some_and(|c| comp_anchors[c].len() >= 2);
        let solved_triangles: Vec<[usize; 3]> = mesh
            .triangles
            .iter()
            .copied()
            .filter(|t| solved_part(t[0]))
            .collect();

        let dof = |v: usize| match roles[v] {
            Role::Free(f) => Dof::Free(f),
            Role::Anchor(j) => Dof::Anchor(j),
            Role::Follow(_) => Dof::None,
        };

        // Step 1: the similarity-invariant error, 6 rows per triangle,
        // accumulated into one local 6×6 block (corner c, axis a → 2c + a).
        let mut g_ff = Vec::new();
        let mut g_fq = Vec::new();
        let p = &mesh.vertices;
        for tri in &solved_triangles {
            let mut local = [[0.0f64; 6]; 6];
            for corner in 0..3 {
                let (c0, c1, c2) = (corner, (corner + 1) % 3, (corner + 2) % 3);
                let w = p[tri[c2]] - p[tri[c1]];
                let len2 = w.length_squared();
                if len2 <= f64::MIN_POSITIVE {
                    continue;
                }
                let d = p[tri[c0]] - p[tri[c1]];
                let x = d.dot(w) / len2;
                let y = d.dot(w.perp()) / len2;
                // err_x and err_y as (local unknown, coefficient).
                let rows = [
                    [
                        (2 * c0, 1.0),
                        (2 * c1, x - 1.0),
                        (2 * c1 + 1, -y),
                        (2 * c2, -x),
                        (2 * c2 + 1, y),
                    ],
                    [
                        (2 * c0 + 1, 1.0),
                        (2 * c1 + 1, x - 1.0),
                        (2 * c1, y),
                        (2 * c2 + 1, -x),
                        (2 * c2, -y),
                    ],
                ];
                for row in &rows {
                    for &(a, ca) in row {
                        for &(b, cb) in row {
                            local[a][b] += ca * cb;
                        }
                    }
                }
            }
            for (a, local_row) in local.iter().enumerate() {
                let Dof::Free(fa) = dof(tri[a / 2]) else {
                    continue;
                };
                let ra = 2 * fa + a % 2;
                for (b, &val) in local_row.iter().enumerate() {
                    match dof(tri[b / 2]) {
                        Dof::Free(fb) => g_ff.push((ra, 2 * fb + b % 2, val)),
                        Dof::Anchor(jb) => g_fq.push((ra, 2 * jb + b % 2, val)),
                        Dof::None => {}
                    }
                }
            }
        }
        let step1 = SpdSolver::new(2 * free.len(), &g_ff, "ARAP step 1 (similarity)")?;

        // Step 2: edge Laplacian, each triangle edge counted once per triangle.
        let mut h_ff = Vec::new();
        let mut h_fq = Vec::new();
        for tri in &solved_triangles {
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                for (u, v) in [(a, b), (b, a)] {
                    if let Dof::Free(fu) = dof(u) {
                        h_ff.push((fu, fu, 1.0));
                        match dof(v) {
                            Dof::Free(fv) => h_ff.push((fu, fv, -1.0)),
                            Dof::Anchor(jv) => h_fq.push((fu, jv, -1.0)),
                            Dof::None => {}
                        }
                    }
                }
            }
        }
        let step2 = SpdSolver::new(free.len(), &h_ff, "ARAP step 2 (scale adjustment)")?;

        Ok(Deformer {
            rest: mesh.vertices.clone(),
            anchors: unique,
            slots,
            input_len: anchors.len(),
            roles,
            free,
            step1,
            g_fq,
            solved_triangles,
            step2,
            h_fq,
        })
    }

    /// The anchor vertices after removing duplicates (first occurrence kept).
    pub fn anchors(&self) -> &[usize] {
        &self.anchors
    }

    /// The rest vertex positions.
    pub fn rest(&self) -> &[Point] {
        &self.rest
    }

    /// Like [`Deformer::deform`], but refuses a target list whose length
    /// differs from the anchor list given to [`Deformer::new`], or a target
    /// that is not finite (`Error::Request`, field `targets`).
    pub fn try_deform(&self, targets: &[Point]) -> Result<Vec<Point>> {
        if targets.len() != self.input_len {
            return Err(request_error(
                "targets",
                format!(
                    "{} targets given for {} anchors",
                    targets.len(),
                    self.input_len
                ),
            ));
        }
        if let Some(k) = targets.iter().position(|p| !p.is_finite()) {
            return Err(request_error(
                "targets",
                format!("target {k} is not finite"),
            ));
        }
        Ok(self.deform(targets))
    }

    /// The deformed vertex positions with the anchors at `targets` (in the
    /// order of the anchor list given to [`Deformer::new`], duplicates
    /// included). A missing target leaves its anchor at rest; extra targets
    /// are ignored. Anchors land exactly on their targets.
    pub fn deform(&self, targets: &[Point]) -> Vec<Point> {
        let rest = &self.rest;
        let target: Vec<Point> = self
            .anchors
            .iter()
            .zip(&self.slots)
            .map(|(&a, &k)| targets.get(k).copied().unwrap_or(rest[a]))
            .collect();
        let disp: Vec<Vector> = self
            .anchors
            .iter()
            .zip(&target)
            .map(|(&a, &t)| t - rest[a])
            .collect();
        // Everything is solved relative to the rest mesh moved by the first
        // anchor's displacement (translations are in both null spaces).
        let base = disp[0];
        let dq: Vec<f64> = disp
            .iter()
            .flat_map(|d| [d.x - base.x, d.y - base.y])
            .collect();

        let mut out: Vec<Point> = self
            .roles
            .iter()
            .enumerate()
            .map(|(v, role)| match *role {
                Role::Anchor(j) => target[j],
                Role::Follow(j) => rest[v] + disp[j],
                Role::Free(_) => rest[v] + base,
            })
            .collect();
        if self.free.is_empty() || dq.iter().all(|&d| d == 0.0) {
            // No solved part, or a uniform translation: exact as it is.
            return out;
        }

        // Step 1: G_ff du = −G_fq dq.
        let f = self.free.len();
        let mut rhs1 = vec![0.0; 2 * f];
        for &(r, c, v) in &self.g_fq {
            rhs1[r] -= v * dq[c];
        }
        self.step1.solve_in_place(&mut rhs1, 1);
        let mut step1_pos = out.clone();
        for (fi, &v) in self.free.iter().enumerate() {
            step1_pos[v] = rest[v] + base + Vector::new(rhs1[2 * fi], rhs1[2 * fi + 1]);
        }

        // Step 2a: rotation-only fit of each rest triangle to its step-1
        // shape; step 2b: edge least squares, x and y as two columns, for the
        // displacement from `rest + base`: target edge change (R − I)·r_ij.
        let mut rhs2 = vec![0.0; 2 * f];
        let dof_free = |v: usize| match self.roles[v] {
            Role::Free(fi) => Some(fi),
            _ => None,
        };
        for tri in &self.solved_triangles {
            let (c, s) = fit_rotation(
                [rest[tri[0]], rest[tri[1]], rest[tri[2]]],
                [step1_pos[tri[0]], step1_pos[tri[1]], step1_pos[tri[2]]],
            );
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                let r = rest[b] - rest[a];
                let d = Vector::new((c - 1.0) * r.x - s * r.y, s * r.x + (c - 1.0) * r.y);
                if let Some(fb) = dof_free(b) {
                    rhs2[fb] += d.x;
                    rhs2[f + fb] += d.y;
                }
                if let Some(fa) = dof_free(a) {
                    rhs2[fa] -= d.x;
                    rhs2[f + fa] -= d.y;
                }
            }
        }
        for &(r, j, v) in &self.h_fq {
            rhs2[r] -= v * dq[2 * j];
            rhs2[f + r] -= v * dq[2 * j + 1];
        }
        self.step2.solve_in_place(&mut rhs2, 2);
        for (fi, &v) in self.free.iter().enumerate() {
            out[v] = rest[v] + base + Vector::new(rhs2[fi], rhs2[f + fi]);
        }
        out
    }

    /// Number of unknowns of the step-1 and step-2 systems.
    pub fn system_sizes(&self) -> (usize, usize) {
        (self.step1.size(), self.step2.size())
    }
}

/// The rotation `(cos, sin)` that best maps the rest triangle `p` onto `q`
/// after both are centred (2-D Procrustes). Falls back to the identity when
/// the fit is undetermined (e.g. `q` collapsed to a point).
fn fit_rotation(p: [Point; 3], q: [Point; 3]) -> (f64, f64) {
    let cp = super::mean(p.into_iter()).unwrap_or(Point::ORIGIN);
    let cq = super::mean(q.into_iter()).unwrap_or(Point::ORIGIN);
    let mut dot = 0.0;
    let mut cross = 0.0;
    for i in 0..3 {
        let a = p[i] - cp;
        let b = q[i] - cq;
        dot += a.dot(b);
        cross += a.cross(b);
    }
    let h = dot.hypot(cross);
    if h > 0.0 && h.is_finite() {
        (dot / h, cross / h)
    } else {
        (1.0, 0.0)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn square_grid(w: usize, h: usize) -> Mesh {
        let mut vertices = Vec::new();
        for y in 0..=h {
            for x in 0..=w {
                vertices.push(Point::new(x as f64 * 2.0, y as f64 * 2.0));
            }
        }
        let id = |x: usize, y: usize| y * (w + 1) + x;
        let mut triangles = Vec::new();
        for y in 0..h {
            for x in 0..w {
                // CCW on screen (y down): cross > 0.
                triangles.push([id(x, y), id(x + 1, y), id(x + 1, y + 1)]);
                triangles.push([id(x, y), id(x + 1, y + 1), id(x, y + 1)]);
            }
        }
        Mesh {
            vertices,
            triangles,
        }
    }

    #[test]
    fn rotation_fit_is_exact_for_rotated_triangle() {
        let p = [
            Point::new(0.0, 0.0),
            Point::new(3.0, 0.0),
            Point::new(1.0, 2.0),
        ];
        let ang: f64 = 2.0;
        let q = p.map(|v| Point::new(5.0, 1.0) + (v - Point::ORIGIN).rotate(ang) * 1.0);
        let (c, s) = fit_rotation(p, q);
        assert!((c - ang.cos()).abs() < 1e-12 && (s - ang.sin()).abs() < 1e-12);
        // Scaled copies fit the same rotation.
        let q2 = p.map(|v| Point::new(5.0, 1.0) + (v - Point::ORIGIN).rotate(ang) * 3.0);
        let (c2, s2) = fit_rotation(p, q2);
        assert!((c2 - ang.cos()).abs() < 1e-12 && (s2 - ang.sin()).abs() < 1e-12);
    }

    #[test]
    fn rest_pose_is_bit_exact_and_sizes_count_free_vertices() {
        let mesh = square_grid(3, 2);
        let d = Deformer::new(&mesh, &[0, 11]).unwrap();
        assert_eq!(d.system_sizes(), (2 * 10, 10));
        let pos = d.deform(&[mesh.vertices[0], mesh.vertices[11]]);
        assert_eq!(pos, mesh.vertices);
    }

    #[test]
    fn disconnected_parts_follow_their_anchors() {
        let mut mesh = square_grid(1, 1);
        let off = mesh.vertices.len();
        let other = square_grid(1, 1);
        mesh.vertices
            .extend(other.vertices.iter().map(|p| Point::new(p.x + 10.0, p.y)));
        mesh.triangles
            .extend(other.triangles.iter().map(|t| t.map(|v| v + off)));
        mesh.vertices.push(Point::new(-5.0, -5.0)); // unused vertex
        // Part 1: two anchors (solved); part 2: one anchor (follows it).
        let d = Deformer::new(&mesh, &[0, 3, off + 1]).unwrap();
        let shift = Vector::new(1.0, 2.0);
        let pos = d.deform(&[
            mesh.vertices[0] + shift,
            mesh.vertices[3] + shift,
            mesh.vertices[off + 1] + Vector::new(0.0, -3.0),
        ]);
        for (p, &r) in pos.iter().zip(&mesh.vertices).take(off) {
            assert!((*p - (r + shift)).length() < 1e-12);
        }
        for (p, &r) in pos.iter().zip(&mesh.vertices).take(2 * off).skip(off) {
            assert_eq!(*p, r + Vector::new(0.0, -3.0));
        }
        assert_eq!(pos[2 * off], mesh.vertices[2 * off] + shift);
    }
}
