//! Bresenham line rasterization between two pixel centres.
//!
//! The paper rasterizes the reconstructed polylines of every frame "using
//! Bresenham's line drawing algorithm \[Bre65\]" (§3, "Keyframe-based
//! animation"), and the vectorization of Appendix A is built so that this
//! rasterization reproduces an undeformed feature line exactly (see
//! [`crate::lines::vectorize`]).
//!
//! [`bresenham`] steps one pixel at a time along the major axis (the axis with
//! the larger extent; `x` when both are equal) and picks, on the minor axis,
//! the pixel nearest to the exact line. This is the pixel set of the classic
//! integer algorithm, computed with exact integer arithmetic so no error term
//! accumulates. **Tie rule:** when the exact line passes half-way between two
//! pixels, the one with the larger minor coordinate is taken, i.e.
//! `floor(v + 1/2)`, the same rule as [`crate::geom::Point::to_pixel`]. The
//! rule depends only on the exact line, not on the drawing direction, so the
//! result is symmetric: `bresenham(b, a)` is `bresenham(a, b)` reversed.

use crate::geom::Pixel;

/// The pixels of the digital line from `a` to `b`, both included, in order
/// from `a`. Consecutive pixels are 8-neighbours; `bresenham(a, a)` is `[a]`.
pub fn bresenham(a: Pixel, b: Pixel) -> Vec<Pixel> {
    let dx = i64::from(b.x) - i64::from(a.x);
    let dy = i64::from(b.y) - i64::from(a.y);
    let n = dx.abs().max(dy.abs());
    if n == 0 {
        return vec![a];
    }
    let x_major = dx.abs() >= dy.abs();
    let mut out = Vec::with_capacity(n as usize + 1);
    for i in 0..=n {
        // Exact minor offset is i·d_minor/n; round half up: floor((2·i·d + n) / 2n).
        let (major_step, minor_delta) = if x_major {
            (dx.signum() * i, dy)
        } else {
            (dy.signum() * i, dx)
        };
        let minor = (2 * i * minor_delta + n).div_euclid(2 * n);
        let (ox, oy) = if x_major {
            (major_step, minor)
        } else {
            (minor, major_step)
        };
        out.push(Pixel::new(
            (i64::from(a.x) + ox) as i32,
            (i64::from(a.y) + oy) as i32,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: i32, y: i32) -> Pixel {
        Pixel::new(x, y)
    }

    #[test]
    fn axis_aligned_and_diagonal() {
        assert_eq!(
            bresenham(p(0, 0), p(3, 0)),
            vec![p(0, 0), p(1, 0), p(2, 0), p(3, 0)]
        );
        assert_eq!(bresenham(p(2, 5), p(2, 3)), vec![p(2, 5), p(2, 4), p(2, 3)]);
        assert_eq!(
            bresenham(p(0, 0), p(-2, 2)),
            vec![p(0, 0), p(-1, 1), p(-2, 2)]
        );
        assert_eq!(bresenham(p(4, 4), p(4, 4)), vec![p(4, 4)]);
    }

    #[test]
    fn ties_go_to_the_larger_minor_coordinate_in_both_directions() {
        // Exact line passes y = 0.5 at x = 1.
        assert_eq!(bresenham(p(0, 0), p(2, 1)), vec![p(0, 0), p(1, 1), p(2, 1)]);
        assert_eq!(bresenham(p(2, 1), p(0, 0)), vec![p(2, 1), p(1, 1), p(0, 0)]);
        // Steep: x = 0.5 at y = 1 → x = 1.
        assert_eq!(bresenham(p(0, 0), p(1, 2)), vec![p(0, 0), p(1, 1), p(1, 2)]);
    }

    #[test]
    fn symmetric_connected_and_near_the_line() {
        for (ax, ay, bx, by) in [
            (0, 0, 7, 3),
            (-3, 2, 5, -4),
            (1, 1, -6, 9),
            (0, 0, 5, 5),
            (2, 9, 3, -7),
        ] {
            let (a, b) = (p(ax, ay), p(bx, by));
            let f = bresenham(a, b);
            let mut r = bresenham(b, a);
            r.reverse();
            assert_eq!(f, r);
            assert_eq!(f.first(), Some(&a));
            assert_eq!(f.last(), Some(&b));
            assert!(f.windows(2).all(|w| w[0].is_8_neighbour(w[1])));
            let (dx, dy) = (f64::from(bx - ax), f64::from(by - ay));
            for q in &f {
                // Distance along the minor axis to the exact line is at most 1/2.
                let (qx, qy) = (f64::from(q.x - ax), f64::from(q.y - ay));
                let off = if dx.abs() >= dy.abs() {
                    qy - dy * qx / dx
                } else {
                    qx - dx * qy / dy
                };
                assert!(off.abs() <= 0.5 + 1e-12, "{q:?} off {off}");
            }
        }
    }
}
