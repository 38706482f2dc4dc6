//! The triangle mesh the sprite is embedded in (paper §3, "Keyframe-based
//! animation": Delaunay triangulation of the smoothed boundary).
//!
//! OWNER: mesh helper. Public API below is the contract the rest of the crate
//! codes against; extend it, do not break it.

use crate::error::Result;
use crate::geom::Point;
use crate::raster::Sprite;

/// A triangle mesh in source pixel coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Point>,
    /// Vertex indices, counter-clockwise **on screen** (y down), i.e.
    /// `(b - a).cross(c - a) > 0`.
    pub triangles: Vec<[usize; 3]>,
}

/// A point expressed in one triangle of a mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bary {
    pub triangle: usize,
    pub weights: [f64; 3],
}

impl Mesh {
    /// The position of `b` when the vertices are at `positions`.
    pub fn eval(&self, positions: &[Point], b: &Bary) -> Point {
        let [i, j, k] = self.triangles[b.triangle];
        let [u, v, w] = b.weights;
        Point::new(
            u * positions[i].x + v * positions[j].x + w * positions[k].x,
            u * positions[i].y + v * positions[j].y + w * positions[k].y,
        )
    }
}
