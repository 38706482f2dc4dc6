//! Geometry types shared by the whole pipeline.
//!
//! # Coordinates (the one place they are defined)
//! pixtween works in **pixel coordinates**: `x` grows to the right, `y` grows
//! **down**, and an integer coordinate is the **centre** of a pixel. The pixel
//! at column 3, row 5 covers the square `[2.5, 3.5] × [4.5, 5.5]` and its centre
//! is `Point::new(3.0, 5.0)`. Integer pixel positions are [`Pixel`]; continuous
//! positions are [`Point`]; differences between points are [`Vector`]. Keeping
//! points and vectors apart (as kurbo does) makes the affine algebra of the
//! deformation (paper §3, "Keyframe-based animation") hard to get wrong:
//! `Point - Point = Vector`, `Point + Vector = Point`, and two points cannot be
//! added.

use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};

use serde::{Deserialize, Serialize};

/// A position in pixel coordinates (integer = pixel centre, y down).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

/// A displacement between two [`Point`]s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector {
    pub x: f64,
    pub y: f64,
}

/// An integer pixel position (column `x`, row `y`); its centre is
/// [`Pixel::center`].
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
pub struct Pixel {
    pub x: i32,
    pub y: i32,
}

impl Point {
    pub const ORIGIN: Point = Point { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Self {
        Point { x, y }
    }

    /// The vector from the origin to this point.
    pub fn to_vec(self) -> Vector {
        Vector::new(self.x, self.y)
    }

    pub fn distance(self, other: Point) -> f64 {
        (self - other).length()
    }

    /// Linear interpolation: `self` at `t = 0`, `other` at `t = 1`.
    pub fn lerp(self, other: Point, t: f64) -> Point {
        self + (other - self) * t
    }

    /// The pixel whose square contains this point. Ties (exactly half-way
    /// between two centres) go to the larger coordinate, so the rule is the
    /// same everywhere: `floor(v + 0.5)`.
    pub fn to_pixel(self) -> Pixel {
        Pixel::new((self.x + 0.5).floor() as i32, (self.y + 0.5).floor() as i32)
    }

    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    pub fn to_dvec2(self) -> glam::DVec2 {
        glam::DVec2::new(self.x, self.y)
    }

    pub fn from_dvec2(v: glam::DVec2) -> Self {
        Point::new(v.x, v.y)
    }
}

impl Vector {
    pub const ZERO: Vector = Vector { x: 0.0, y: 0.0 };

    pub const fn new(x: f64, y: f64) -> Self {
        Vector { x, y }
    }

    pub fn dot(self, other: Vector) -> f64 {
        self.x * other.x + self.y * other.y
    }

    /// The z component of the 3D cross product. With y down, a positive value
    /// means `other` is turned **clockwise on screen** from `self`.
    pub fn cross(self, other: Vector) -> f64 {
        self.x * other.y - self.y * other.x
    }

    pub fn length(self) -> f64 {
        self.x.hypot(self.y)
    }

    pub fn length_squared(self) -> f64 {
        self.dot(self)
    }

    /// The angle of this vector from the +x axis, in radians, in `(-π, π]`
    /// (positive turns towards +y, i.e. clockwise on screen).
    pub fn angle(self) -> f64 {
        self.y.atan2(self.x)
    }

    /// This vector turned by `angle` radians (positive towards +y).
    pub fn rotate(self, angle: f64) -> Vector {
        let (s, c) = angle.sin_cos();
        Vector::new(c * self.x - s * self.y, s * self.x + c * self.y)
    }

    /// The vector turned by +90° (towards +y).
    pub fn perp(self) -> Vector {
        Vector::new(-self.y, self.x)
    }

    pub fn to_point(self) -> Point {
        Point::new(self.x, self.y)
    }

    pub fn to_dvec2(self) -> glam::DVec2 {
        glam::DVec2::new(self.x, self.y)
    }

    pub fn from_dvec2(v: glam::DVec2) -> Self {
        Vector::new(v.x, v.y)
    }
}

impl Pixel {
    pub const fn new(x: i32, y: i32) -> Self {
        Pixel { x, y }
    }

    /// The centre of this pixel.
    pub fn center(self) -> Point {
        Point::new(f64::from(self.x), f64::from(self.y))
    }

    pub fn offset(self, dx: i32, dy: i32) -> Pixel {
        Pixel::new(self.x + dx, self.y + dy)
    }

    /// True when the two pixels are different and touch by an edge or a
    /// corner (8-neighbourhood).
    pub fn is_8_neighbour(self, other: Pixel) -> bool {
        self != other && (self.x - other.x).abs() <= 1 && (self.y - other.y).abs() <= 1
    }

    /// True when the two pixels share an edge (4-neighbourhood).
    pub fn is_4_neighbour(self, other: Pixel) -> bool {
        (self.x - other.x).abs() + (self.y - other.y).abs() == 1
    }

    /// Chebyshev (chessboard) distance.
    pub fn chebyshev(self, other: Pixel) -> i32 {
        (self.x - other.x).abs().max((self.y - other.y).abs())
    }

    /// The 8 neighbours in a fixed order: E, SE, S, SW, W, NW, N, NE
    /// (clockwise on screen, starting east).
    pub fn neighbours8(self) -> [Pixel; 8] {
        NEIGHBOURS8.map(|(dx, dy)| self.offset(dx, dy))
    }

    /// The 4 edge neighbours in a fixed order: E, S, W, N.
    pub fn neighbours4(self) -> [Pixel; 4] {
        [
            self.offset(1, 0),
            self.offset(0, 1),
            self.offset(-1, 0),
            self.offset(0, -1),
        ]
    }
}

/// Offsets of the 8-neighbourhood, E, SE, S, SW, W, NW, N, NE.
pub const NEIGHBOURS8: [(i32, i32); 8] = [
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
    (-1, -1),
    (0, -1),
    (1, -1),
];

impl Sub for Point {
    type Output = Vector;
    fn sub(self, rhs: Point) -> Vector {
        Vector::new(self.x - rhs.x, self.y - rhs.y)
    }
}

impl Add<Vector> for Point {
    type Output = Point;
    fn add(self, rhs: Vector) -> Point {
        Point::new(self.x + rhs.x, self.y + rhs.y)
    }
}

impl AddAssign<Vector> for Point {
    fn add_assign(&mut self, rhs: Vector) {
        self.x += rhs.x;
        self.y += rhs.y;
    }
}

impl Sub<Vector> for Point {
    type Output = Point;
    fn sub(self, rhs: Vector) -> Point {
        Point::new(self.x - rhs.x, self.y - rhs.y)
    }
}

impl SubAssign<Vector> for Point {
    fn sub_assign(&mut self, rhs: Vector) {
        self.x -= rhs.x;
        self.y -= rhs.y;
    }
}

impl Add for Vector {
    type Output = Vector;
    fn add(self, rhs: Vector) -> Vector {
        Vector::new(self.x + rhs.x, self.y + rhs.y)
    }
}

impl AddAssign for Vector {
    fn add_assign(&mut self, rhs: Vector) {
        self.x += rhs.x;
        self.y += rhs.y;
    }
}

impl Sub for Vector {
    type Output = Vector;
    fn sub(self, rhs: Vector) -> Vector {
        Vector::new(self.x - rhs.x, self.y - rhs.y)
    }
}

impl Neg for Vector {
    type Output = Vector;
    fn neg(self) -> Vector {
        Vector::new(-self.x, -self.y)
    }
}

impl Mul<f64> for Vector {
    type Output = Vector;
    fn mul(self, rhs: f64) -> Vector {
        Vector::new(self.x * rhs, self.y * rhs)
    }
}

impl Div<f64> for Vector {
    type Output = Vector;
    fn div(self, rhs: f64) -> Vector {
        Vector::new(self.x / rhs, self.y / rhs)
    }
}

/// Distance from `q` to the segment `a`–`b` (a point when `a == b`).
pub fn distance_to_segment(q: Point, a: Point, b: Point) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((q - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    q.distance(a + ab * t)
}

/// Distance from `q` to the polyline `poly` (open; a single point is that
/// point; `f64::INFINITY` for an empty polyline).
pub fn distance_to_polyline(q: Point, poly: &[Point]) -> f64 {
    match poly {
        [] => f64::INFINITY,
        [a] => q.distance(*a),
        _ => poly
            .windows(2)
            .map(|w| distance_to_segment(q, w[0], w[1]))
            .fold(f64::INFINITY, f64::min),
    }
}

/// Centroid (plain mean) of a set of points; `None` when empty.
pub fn centroid(points: &[Point]) -> Option<Point> {
    if points.is_empty() {
        return None;
    }
    let mut sum = Vector::ZERO;
    for p in points {
        sum += p.to_vec();
    }
    Some((sum / points.len() as f64).to_point())
}

/// The root of `i` in a union-find forest (`parent[k] == k` at a root),
/// halving the path on the way: every union-find of the crate (mesh
/// components, line graphs, pieces of line colours, junction groups) uses
/// this one.
pub fn union_root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_vector_algebra() {
        let a = Point::new(1.0, 2.0);
        let b = Point::new(4.0, 6.0);
        assert_eq!(b - a, Vector::new(3.0, 4.0));
        assert_eq!((b - a).length(), 5.0);
        assert_eq!(a + (b - a), b);
        assert_eq!(a.lerp(b, 0.5), Point::new(2.5, 4.0));
    }

    #[test]
    fn rounding_to_pixels_is_floor_half_up() {
        assert_eq!(Point::new(2.49, 3.5).to_pixel(), Pixel::new(2, 4));
        assert_eq!(Point::new(-0.5, -0.51).to_pixel(), Pixel::new(0, -1));
    }

    #[test]
    fn rotation_is_towards_plus_y() {
        let v = Vector::new(1.0, 0.0).rotate(std::f64::consts::FRAC_PI_2);
        assert!((v.x).abs() < 1e-12 && (v.y - 1.0).abs() < 1e-12);
        assert_eq!(Vector::new(1.0, 0.0).perp(), Vector::new(0.0, 1.0));
    }

    #[test]
    fn neighbourhoods() {
        let p = Pixel::new(0, 0);
        assert!(p.is_8_neighbour(Pixel::new(1, 1)));
        assert!(!p.is_4_neighbour(Pixel::new(1, 1)));
        assert!(!p.is_8_neighbour(p));
        assert_eq!(p.neighbours8()[1], Pixel::new(1, 1));
    }
}
