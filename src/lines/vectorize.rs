//! Feature line vectorization (paper Appendix A).
//!
//! "First, we divide each feature line composed by pixels into a set of
//! horizontal/vertical segments, each of which is called a *span*. Second, we
//! extract all the points connecting neighboring spans and link these points
//! within each span using a straight line segment [...]. Finally, we insert
//! additional points into the polyline at each extremum span by creating a
//! new point at the center of each pixel. [...] we further connect each
//! vectorized feature line to its associated junction pixels."
//!
//! Here the polyline points are the centres of these path pixels, in path
//! order: the first and last pixel of every span ([`crate::lines::spans`]),
//! the centre pixel ([`crate::lines::spans::Span::middle`]) of every
//! *extremum span* (a horizontal span whose two neighbouring pixels are both
//! above or both below it, or a vertical span whose neighbours are both left
//! or both right of it; closed lines wrap around), and every junction pixel
//! the line passes through. An open line starts and ends at its terminal
//! pixels, so it is joined to its junctions' centres.
//!
//! Consecutive points are then either on one span (a horizontal or vertical
//! run) or on two neighbouring pixels, so rasterizing consecutive points with
//! [`crate::lines::bresenham::bresenham`] reproduces the line's pixels
//! exactly ([`rasterize_polyline`]).

use crate::geom::{Pixel, Point};
use crate::lines::bresenham::bresenham;
use crate::lines::spans::{SpanDir, spans};

/// The polyline of a pixel path. `through` lists path indices that must be
/// points (junctions passed through). A closed path's polyline does not
/// repeat its first point.
pub fn polyline(pixels: &[Pixel], closed: bool, through: &[usize]) -> Vec<Point> {
    let n = pixels.len();
    if n == 0 {
        return Vec::new();
    }
    let sp = spans(pixels);
    let mut keys: Vec<usize> = Vec::with_capacity(sp.len() * 2 + through.len() + 2);
    keys.push(0);
    keys.push(n - 1);
    keys.extend(through.iter().copied().filter(|&i| i < n));
    for s in &sp {
        keys.push(s.start);
        keys.push(s.end());
        let prev = if s.start > 0 {
            Some(pixels[s.start - 1])
        } else if closed {
            Some(pixels[n - 1])
        } else {
            None
        };
        let next = if s.end() + 1 < n {
            Some(pixels[s.end() + 1])
        } else if closed {
            Some(pixels[0])
        } else {
            None
        };
        let (Some(a), Some(b)) = (prev, next) else {
            continue;
        };
        let here = pixels[s.start];
        let extremum = match s.dir {
            SpanDir::Horizontal => (a.y - here.y).signum() * (b.y - here.y).signum() > 0,
            SpanDir::Vertical => (a.x - here.x).signum() * (b.x - here.x).signum() > 0,
            SpanDir::Single => false,
        };
        if extremum {
            keys.push(s.middle());
        }
    }
    keys.sort_unstable();
    keys.dedup();
    let mut out: Vec<Point> = Vec::with_capacity(keys.len());
    for i in keys {
        let p = pixels[i].center();
        if out.last() != Some(&p) {
            out.push(p);
        }
    }
    if closed && out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
    out
}

/// Bresenham-rasterizes consecutive polyline points (rounded to pixels) and
/// concatenates the pieces without repeating shared points; a closed
/// polyline also draws its closing segment and does not repeat its first
/// pixel. For an undeformed line this is exactly its pixel path.
pub fn rasterize_polyline(points: &[Point], closed: bool) -> Vec<Pixel> {
    let px: Vec<Pixel> = points.iter().map(|p| p.to_pixel()).collect();
    let Some(&first) = px.first() else {
        return Vec::new();
    };
    let mut out = vec![first];
    let draw =
        |a: Pixel, b: Pixel, out: &mut Vec<Pixel>| out.extend(bresenham(a, b).into_iter().skip(1));
    for w in px.windows(2) {
        draw(w[0], w[1], &mut out);
    }
    if let (true, Some(&last)) = (closed && px.len() > 1, px.last()) {
        draw(last, first, &mut out);
        out.pop();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn px(v: &[(i32, i32)]) -> Vec<Pixel> {
        v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
    }

    fn pts(v: &[(i32, i32)]) -> Vec<Point> {
        v.iter().map(|&(x, y)| Pixel::new(x, y).center()).collect()
    }

    #[test]
    fn staircase_points_are_span_ends() {
        let p = px(&[(0, 0), (1, 0), (2, 0), (3, 1), (4, 1), (5, 1), (6, 2)]);
        let poly = polyline(&p, false, &[]);
        assert_eq!(poly, pts(&[(0, 0), (2, 0), (3, 1), (5, 1), (6, 2)]));
        assert_eq!(rasterize_polyline(&poly, false), p);
    }

    #[test]
    fn extremum_span_gets_its_centre() {
        // A cap: up a diagonal, a flat top of 5, down a diagonal.
        let p = px(&[
            (0, 2),
            (1, 1),
            (2, 0),
            (3, 0),
            (4, 0),
            (5, 0),
            (6, 0),
            (7, 1),
            (8, 2),
        ]);
        let poly = polyline(&p, false, &[]);
        assert_eq!(
            poly,
            pts(&[(0, 2), (1, 1), (2, 0), (4, 0), (6, 0), (7, 1), (8, 2)])
        );
        assert_eq!(rasterize_polyline(&poly, false), p);
    }

    #[test]
    fn closed_ring_does_not_repeat_and_reproduces() {
        let p = px(&[
            (1, 0),
            (2, 0),
            (3, 1),
            (3, 2),
            (2, 3),
            (1, 3),
            (0, 2),
            (0, 1),
        ]);
        let poly = polyline(&p, true, &[]);
        assert_ne!(poly.first(), poly.last());
        assert_eq!(rasterize_polyline(&poly, true), p);
    }
}
