//! Inverse mapping through a deformed mesh.
//!
//! Every output pixel centre that falls inside a deformed triangle is mapped
//! back to the rest pose with that triangle's barycentric coordinates (the
//! mesh is piecewise affine, so this is exact). Both baseline rasterizers use
//! it: `nearest` samples the source at the mapped point (what editors do),
//! and `bresenham` colours the pixels between feature lines from it (paper
//! §3: "we also generate a deformed image of the input pixel art image, which
//! will be used for mapping colors to the pixels in-between feature lines").

use crate::geom::{Pixel, Point, Vector};
use crate::mesh::Mesh;

/// The output canvas: its size, and where the sprite's pixel (0, 0) lands on
/// it in the rest pose.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Canvas {
    pub width: u32,
    pub height: u32,
    /// Canvas pixel = deformed source coordinate + offset.
    pub offset_x: i32,
    pub offset_y: i32,
}

impl Canvas {
    /// The default canvas: the sprite's own size, no offset.
    pub fn of_source(width: u32, height: u32) -> Canvas {
        Canvas {
            width,
            height,
            offset_x: 0,
            offset_y: 0,
        }
    }

    pub fn offset(&self) -> Vector {
        Vector::new(f64::from(self.offset_x), f64::from(self.offset_y))
    }
}

/// For every canvas pixel (row-major), the rest-pose source point that maps
/// onto its centre, or `None` when the centre lies outside the deformed mesh.
/// Where the deformed mesh folds over itself the lowest-numbered triangle
/// wins, so the result does not depend on anything but the input.
pub fn inverse_map(mesh: &Mesh, deformed: &[Point], canvas: &Canvas) -> Vec<Option<Point>> {
    let (w, h) = (canvas.width as i32, canvas.height as i32);
    let mut out: Vec<Option<Point>> = vec![None; w as usize * h as usize];
    let off = canvas.offset();
    const EPS: f64 = 1e-9;
    for tri in &mesh.triangles {
        let [a, b, c] = tri.map(|i| deformed[i] + off);
        let det = (b - a).cross(c - a);
        if det.abs() < 1e-12 {
            continue;
        }
        let min_x = a.x.min(b.x).min(c.x).ceil().max(0.0) as i32;
        let max_x = (a.x.max(b.x).max(c.x).floor() as i32).min(w - 1);
        let min_y = a.y.min(b.y).min(c.y).ceil().max(0.0) as i32;
        let max_y = (a.y.max(b.y).max(c.y).floor() as i32).min(h - 1);
        let [ra, rb, rc] = tri.map(|i| mesh.vertices[i]);
        for y in min_y..=max_y {
            for x in min_x..=max_x {
                let idx = y as usize * w as usize + x as usize;
                if out[idx].is_some() {
                    continue;
                }
                let p = Pixel::new(x, y).center();
                let v = (b - p).cross(c - p) / det;
                let wgt = (c - p).cross(a - p) / det;
                let u = 1.0 - v - wgt;
                if v >= -EPS && wgt >= -EPS && u >= -EPS {
                    out[idx] = Some(Point::new(
                        v * ra.x + wgt * rb.x + u * rc.x,
                        v * ra.y + wgt * rb.y + u * rc.y,
                    ));
                }
            }
        }
    }
    out
}

#[cfg(test)]
#[allow(clippy::expect_used)]
mod tests {
    use super::*;

    fn square() -> Mesh {
        Mesh {
            vertices: vec![
                Point::new(-0.5, -0.5),
                Point::new(3.5, -0.5),
                Point::new(3.5, 3.5),
                Point::new(-0.5, 3.5),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    #[test]
    fn identity_maps_centres_to_themselves() {
        let m = square();
        let canvas = Canvas {
            width: 5,
            height: 5,
            offset_x: 0,
            offset_y: 0,
        };
        let map = inverse_map(&m, &m.vertices, &canvas);
        for y in 0..5 {
            for x in 0..5 {
                let got = map[y * 5 + x];
                if x < 4 && y < 4 {
                    let p = got.expect("inside");
                    assert!((p.x - x as f64).abs() < 1e-12 && (p.y - y as f64).abs() < 1e-12);
                } else {
                    assert_eq!(got, None);
                }
            }
        }
    }

    #[test]
    fn translation_and_offset() {
        let m = square();
        let moved: Vec<Point> = m
            .vertices
            .iter()
            .map(|p| *p + Vector::new(1.0, 0.0))
            .collect();
        let canvas = Canvas {
            width: 6,
            height: 4,
            offset_x: 1,
            offset_y: 0,
        };
        let map = inverse_map(&m, &moved, &canvas);
        assert_eq!(map[0], None);
        assert_eq!(map[1], None);
        let p = map[2].expect("inside");
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12);
    }
}
