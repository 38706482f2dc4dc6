//! As-rigid-as-possible keyframes (Igarashi et al. 2005) and in-betweens
//! (Alexa et al. 2000).
//!
//! The paper (§3, "Keyframe-based animation") embeds the sprite in a triangle
//! mesh; the user pins a few *anchors* (mesh vertices) and drags them to make
//! a keyframe, which is solved with the two-step as-rigid-as-possible shape
//! manipulation of Igarashi, Moscovich and Hughes 2005 ([`Deformer`]). The
//! frames between keyframes are made with the as-rigid-as-possible shape
//! interpolation of Alexa, Cohen-Or and Levin 2000 ([`Interpolator`]), timed
//! by an [`Easing`] curve.
//!
//! * [`deform`]: step 1 (similarity-invariant error, rotation + uniform scale
//!   freedom per triangle) and step 2 (rotation-only fit per triangle, then
//!   edge-vector least squares for x and y). Both systems are factored once
//!   per mesh and anchor set; each keyframe is back-substitution only.
//! * [`interpolate`]: per-triangle polar decomposition `A = R(θ)S`,
//!   unwrapped angles, `A(t) = R(tθ)((1−t)I + tS)` generalised to any pair of
//!   keyframes, then a vertex least squares with a once-factored matrix, and
//!   placement by a screw motion of the anchors' centroid.
//! * [`easing`]: the timing curves.
//! * [`stretch`]: `"deformation": "stretch"` (issue 17): the global affine
//!   map the anchors ask for (scale, squash) around the rigid solve, and
//!   its in-betweens with the stretch interpolated in log space.
//! * `sparse`: the factor-once sparse Cholesky (faer).
//!
//! Coordinates are pixels, y down (see [`crate::geom`]); triangles are
//! counter-clockwise on screen.

pub mod deform;
pub mod easing;
pub mod interpolate;
mod sparse;
pub mod stretch;

pub use deform::Deformer;
pub use easing::Easing;
pub use interpolate::Interpolator;
pub use stretch::{Affine, AffinePath, Deformation};

use std::path::Path;

use crate::error::{Error, Result};
use crate::geom::Point;
use crate::mesh::Mesh;

/// A request error about `field`. The file is left empty: these checks run
/// deep inside the pipeline, which knows the request file and may re-wrap.
fn request_error(field: &str, message: impl Into<String>) -> Error {
    Error::request(Path::new(""), Some(field.to_string()), message)
}

/// Checks that the mesh is usable: finite vertices, triangle indices in
/// range, no triangle repeating a vertex.
fn validate_mesh(mesh: &Mesh) -> Result<()> {
    if let Some(i) = mesh.vertices.iter().position(|p| !p.is_finite()) {
        return Err(Error::Internal(format!("mesh vertex {i} is not finite")));
    }
    let n = mesh.vertices.len();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if tri.iter().any(|&v| v >= n) {
            return Err(Error::Internal(format!(
                "mesh triangle {t} {tri:?} refers to a vertex out of range ({n} vertices)"
            )));
        }
        if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
            return Err(Error::Internal(format!(
                "mesh triangle {t} {tri:?} repeats a vertex"
            )));
        }
    }
    Ok(())
}

/// Checks anchor indices, and returns them deduplicated (first occurrence
/// kept) together with, for each kept anchor, its position in `anchors`.
fn dedupe_anchors(mesh: &Mesh, anchors: &[usize]) -> Result<(Vec<usize>, Vec<usize>)> {
    if anchors.is_empty() {
        return Err(request_error(
            "anchors",
            "at least one anchor vertex is needed",
        ));
    }
    let n = mesh.vertices.len();
    let mut seen = vec![false; n];
    let mut unique = Vec::new();
    let mut slot = Vec::new();
    for (k, &a) in anchors.iter().enumerate() {
        if a >= n {
            return Err(request_error(
                "anchors",
                format!("anchor {a} is not a mesh vertex (the mesh has {n} vertices)"),
            ));
        }
        if !seen[a] {
            seen[a] = true;
            unique.push(a);
            slot.push(k);
        }
    }
    Ok((unique, slot))
}

/// Connected components of the vertex graph of the triangles. Returns, for
/// each vertex, its component id (`None` for vertices used by no triangle),
/// and the number of components. Ids are assigned in order of the smallest
/// vertex, so the result is deterministic.
fn vertex_components(mesh: &Mesh) -> (Vec<Option<usize>>, usize) {
    let n = mesh.vertices.len();
    let mut parent: Vec<usize> = (0..n).collect();
    let mut used = vec![false; n];
    for tri in &mesh.triangles {
        for &v in tri {
            used[v] = true;
        }
        for e in 0..2 {
            let a = crate::geom::union_root(&mut parent, tri[e]);
            let b = crate::geom::union_root(&mut parent, tri[e + 1]);
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut id_of_root = vec![usize::MAX; n];
    let mut comp = vec![None; n];
    let mut count = 0;
    for v in 0..n {
        if !used[v] {
            continue;
        }
        let r = crate::geom::union_root(&mut parent, v);
        if id_of_root[r] == usize::MAX {
            id_of_root[r] = count;
            count += 1;
        }
        comp[v] = Some(id_of_root[r]);
    }
    (comp, count)
}

/// Mean of points (`None` when empty).
fn mean(points: impl Iterator<Item = Point>) -> Option<Point> {
    let mut sx = 0.0;
    let mut sy = 0.0;
    let mut k = 0usize;
    for p in points {
        sx += p.x;
        sy += p.y;
        k += 1;
    }
    (k > 0).then(|| Point::new(sx / k as f64, sy / k as f64))
}
