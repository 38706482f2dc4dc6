//! Point location in a triangle mesh, at rest or deformed.
//!
//! The paper encodes every feature-line vertex in barycentric coordinates of
//! the mesh triangle containing it, and reconstructs the polylines of each
//! frame from the deformed mesh (§3, "The polylines of individual frames are
//! reconstructed using the encoded barycentric coordinates"). [`Locator`]
//! answers "which triangle contains `p`, with which weights" for any vertex
//! positions (rest or deformed) using a uniform grid over the triangles'
//! bounding boxes, built once in O(#triangles).
//!
//! Determinism: a point on a shared edge or vertex belongs to the **lowest
//! triangle index** whose weights are all `>= -1e-9`.

use super::{Bary, Mesh};
use crate::geom::Point;

/// Weights down to this value count as inside (points on edges).
pub const WEIGHT_TOLERANCE: f64 = -1e-9;

/// A uniform-grid point locator over one set of vertex positions.
#[derive(Clone, Debug)]
pub struct Locator {
    positions: Vec<Point>,
    triangles: Vec<[usize; 3]>,
    origin: Point,
    cell: f64,
    nx: usize,
    ny: usize,
    /// CSR layout: the triangles of cell `c` are
    /// `items[starts[c]..starts[c + 1]]`, in increasing index order.
    starts: Vec<usize>,
    items: Vec<usize>,
}

/// Barycentric weights of `p` in triangle `(a, b, c)`; `None` when the
/// triangle is degenerate.
pub fn barycentric(a: Point, b: Point, c: Point, p: Point) -> Option<[f64; 3]> {
    let det = (b - a).cross(c - a);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let ap = p - a;
    let v = ap.cross(c - a) / det;
    let w = (b - a).cross(ap) / det;
    Some([1.0 - v - w, v, w])
}

impl Locator {
    /// Builds a locator for `mesh` with its vertices at `positions` (e.g.
    /// `&mesh.vertices`, or a deformed frame). Triangles with an index past
    /// `positions`, a non-finite corner or zero area are never returned.
    pub fn new(mesh: &Mesh, positions: &[Point]) -> Locator {
        let valid = |t: &[usize; 3]| {
            t.iter()
                .all(|&i| i < positions.len() && positions[i].is_finite())
                && barycentric(
                    positions[t[0]],
                    positions[t[1]],
                    positions[t[2]],
                    positions[t[0]],
                )
                .is_some()
        };
        let mut min = Point::new(f64::INFINITY, f64::INFINITY);
        let mut max = Point::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut n_valid = 0usize;
        for t in mesh.triangles.iter().filter(|t| valid(t)) {
            n_valid += 1;
            for &i in t {
                let p = positions[i];
                min = Point::new(min.x.min(p.x), min.y.min(p.y));
                max = Point::new(max.x.max(p.x), max.y.max(p.y));
            }
        }
        let mut loc = Locator {
            positions: positions.to_vec(),
            triangles: mesh.triangles.clone(),
            origin: Point::ORIGIN,
            cell: 1.0,
            nx: 0,
            ny: 0,
            starts: vec![0],
            items: Vec::new(),
        };
        if n_valid == 0 {
            return loc;
        }
        // Inflate the box so points on its border (and within the weight
        // tolerance) fall into a cell.
        let extent = (max.x - min.x).max(max.y - min.y).max(1e-12);
        let pad = extent * 1e-7;
        let origin = Point::new(min.x - pad, min.y - pad);
        let (w, h) = (max.x - min.x + 2.0 * pad, max.y - min.y + 2.0 * pad);
        // About one triangle per cell.
        let cell = ((w * h) / n_valid as f64).sqrt().max(extent * 1e-6);
        let nx = ((w / cell).ceil() as usize).clamp(1, 4096);
        let ny = ((h / cell).ceil() as usize).clamp(1, 4096);
        let cell = (w / nx as f64).max(h / ny as f64);
        let range = |lo: f64, hi: f64, o: f64, n: usize| {
            let a = (((lo - o) / cell).floor().max(0.0) as usize).min(n - 1);
            let b = (((hi - o) / cell).floor().max(0.0) as usize).min(n - 1);
            (a, b)
        };
        let boxes: Vec<Option<[(usize, usize); 2]>> = mesh
            .triangles
            .iter()
            .map(|t| {
                valid(t).then(|| {
                    let ps = t.map(|i| positions[i]);
                    let lo = Point::new(
                        ps.iter().map(|p| p.x).fold(f64::INFINITY, f64::min),
                        ps.iter().map(|p| p.y).fold(f64::INFINITY, f64::min),
                    );
                    let hi = Point::new(
                        ps.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max),
                        ps.iter().map(|p| p.y).fold(f64::NEG_INFINITY, f64::max),
                    );
                    [
                        range(lo.x - pad, hi.x + pad, origin.x, nx),
                        range(lo.y - pad, hi.y + pad, origin.y, ny),
                    ]
                })
            })
            .collect();
        let mut counts = vec![0usize; nx * ny + 1];
        for [(x0, x1), (y0, y1)] in boxes.iter().flatten() {
            for y in *y0..=*y1 {
                for x in *x0..=*x1 {
                    counts[y * nx + x + 1] += 1;
                }
            }
        }
        for c in 1..counts.len() {
            counts[c] += counts[c - 1];
        }
        let mut fill = counts.clone();
        let mut items = vec![0usize; counts[nx * ny]];
        for (t, b) in boxes.iter().enumerate() {
            if let Some([(x0, x1), (y0, y1)]) = b {
                for y in *y0..=*y1 {
                    for x in *x0..=*x1 {
                        items[fill[y * nx + x]] = t;
                        fill[y * nx + x] += 1;
                    }
                }
            }
        }
        loc.origin = origin;
        loc.cell = cell;
        loc.nx = nx;
        loc.ny = ny;
        loc.starts = counts;
        loc.items = items;
        loc
    }

    /// The vertex positions this locator was built for.
    pub fn positions(&self) -> &[Point] {
        &self.positions
    }

    /// The lowest-index triangle containing `p` (weights `>= -1e-9`) and the
    /// barycentric weights of `p` in it, for this locator's positions.
    pub fn locate(&self, p: Point) -> Option<Bary> {
        if !p.is_finite() || self.nx == 0 {
            return None;
        }
        let fx = ((p.x - self.origin.x) / self.cell).floor();
        let fy = ((p.y - self.origin.y) / self.cell).floor();
        if fx < 0.0 || fy < 0.0 {
            return None;
        }
        let (cx, cy) = (fx as usize, fy as usize);
        if cx >= self.nx || cy >= self.ny {
            return None;
        }
        let c = cy * self.nx + cx;
        for &t in &self.items[self.starts[c]..self.starts[c + 1]] {
            let [i, j, k] = self.triangles[t];
            let (a, b, cc) = (self.positions[i], self.positions[j], self.positions[k]);
            if let Some(w) = barycentric(a, b, cc, p)
                && w.iter().all(|&x| x >= WEIGHT_TOLERANCE)
            {
                return Some(Bary {
                    triangle: t,
                    weights: w,
                });
            }
        }
        None
    }

    /// Locates every point; `None` if any is outside.
    pub fn locate_all(&self, points: &[Point]) -> Option<Vec<Bary>> {
        points.iter().map(|&p| self.locate(p)).collect()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn square() -> Mesh {
        Mesh {
            vertices: vec![
                Point::new(0.0, 0.0),
                Point::new(1.0, 0.0),
                Point::new(1.0, 1.0),
                Point::new(0.0, 1.0),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    #[test]
    fn shared_edge_goes_to_lowest_triangle() {
        let m = square();
        let loc = Locator::new(&m, &m.vertices);
        assert_eq!(
            loc.locate(Point::new(0.5, 0.5)).map(|b| b.triangle),
            Some(0)
        );
        assert_eq!(
            loc.locate(Point::new(0.0, 0.0)).map(|b| b.triangle),
            Some(0)
        );
        assert_eq!(
            loc.locate(Point::new(0.2, 0.7)).map(|b| b.triangle),
            Some(1)
        );
        assert_eq!(
            loc.locate(Point::new(1.0, 1.0)).map(|b| b.triangle),
            Some(0)
        );
        assert_eq!(
            loc.locate(Point::new(0.0, 1.0)).map(|b| b.triangle),
            Some(1)
        );
        assert!(loc.locate(Point::new(1.0 + 1e-6, 0.5)).is_none());
        assert!(loc.locate(Point::new(f64::NAN, 0.5)).is_none());
    }

    #[test]
    fn locates_in_deformed_positions() {
        let m = square();
        let moved: Vec<Point> = m
            .vertices
            .iter()
            .map(|p| Point::new(2.0 * p.x + 5.0, p.y - 3.0))
            .collect();
        let loc = Locator::new(&m, &moved);
        let q = Point::new(6.5, -2.8);
        let b = loc.locate(q).unwrap();
        let back = m.eval(&moved, &b);
        assert!(back.distance(q) < 1e-12);
        assert!(loc.locate(Point::new(0.5, 0.5)).is_none());
    }
}
