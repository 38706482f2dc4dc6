//! `E_so`, shape similarity by turning functions (paper §4.1, eq. 1, Figure 4;
//! turning functions after Arkin et al. 1990 \[ACH*90\]).
//!
//! A polyline's *turning function* maps normalized arc length `s ∈ [0, 1]`
//! to the direction angle of the edge at `s`: a step function with one step
//! per edge. The metric is the area between the step functions of the line
//! and of its reference, `∫₀¹ |T_l(s) − T_ref(s)| ds`, computed exactly by
//! merging the two sets of breakpoints.
//!
//! Choices (the paper leaves them open):
//! - The pixel path becomes the polyline through its pixel centres, which is
//!   the same curve as the one through the first and last pixel of every span
//!   (see [`super::path_polyline`]). Consecutive repeated points are ignored.
//! - Angles are **absolute** (the paper uses absolute "dip angles"), so the
//!   metric is invariant to translation and scale but not to rotation: the
//!   first step is the first edge's angle `atan2(dy, dx)` (y down, so
//!   positive angles turn clockwise on screen); later steps add the turn at
//!   each vertex, wrapped to `(−π, π]`, so the function is unwrapped (a
//!   spiral keeps growing). The line's function is then shifted by the
//!   multiple of 2π that brings its first angle closest to the reference's
//!   first angle, so that, e.g., directions −179° and +179° count as 2°
//!   apart.
//! - A line or reference with fewer than two distinct points has no
//!   direction: the metric is 0.

use std::f64::consts::{PI, TAU};
use std::iter::Peekable;

use crate::geom::{Pixel, Point, Vector};

/// One step of a turning function: the angle of one edge, held until the
/// normalized arc length `end` (the previous step's `end`, or 0, is where
/// it starts).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TurningStep {
    pub end: f64,
    pub angle: f64,
}

/// Wraps an angle difference to `(−π, π]`.
fn wrap(a: f64) -> f64 {
    // `a % TAU` is `a` itself when `|a| < TAU` (always, for a difference of
    // two angles in (−π, π]); skipping the division changes no bit.
    let mut a = if a.abs() < TAU { a } else { a % TAU };
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

/// Turning steps of a sequence of points with total length `total`, angles
/// shifted by `shift`. Zero-length edges are skipped.
struct Steps<I: Iterator<Item = Point>> {
    points: I,
    prev: Option<Point>,
    last_dir: Option<f64>,
    theta: f64,
    acc: f64,
    total: f64,
    shift: f64,
}

impl<I: Iterator<Item = Point>> Steps<I> {
    fn new(mut points: I, total: f64, shift: f64) -> Self {
        let prev = points.next();
        Steps {
            points,
            prev,
            last_dir: None,
            theta: 0.0,
            acc: 0.0,
            total,
            shift,
        }
    }
}

impl<I: Iterator<Item = Point>> Iterator for Steps<I> {
    type Item = TurningStep;

    fn next(&mut self) -> Option<TurningStep> {
        let prev = self.prev?;
        for q in self.points.by_ref() {
            let e: Vector = q - prev;
            let len = unit_step_length(e).unwrap_or_else(|| e.length());
            if len <= 1e-12 {
                continue;
            }
            let dir = unit_step_angle(e).unwrap_or_else(|| e.angle());
            self.theta = match self.last_dir {
                None => dir,
                Some(d) => self.theta + wrap(dir - d),
            };
            self.last_dir = Some(dir);
            self.acc += len;
            self.prev = Some(q);
            return Some(TurningStep {
                end: self.acc / self.total,
                angle: self.theta + self.shift,
            });
        }
        self.prev = None;
        None
    }
}

/// `atan2` and length of the nine steps between 8-neighbouring pixel
/// centres (index `(dy + 1) * 3 + dx + 1`), computed once with the same
/// functions as [`Vector::angle`] and [`Vector::length`], so a pixel path
/// gives bit-identical results without a trigonometric call per edge.
fn unit_tables() -> &'static ([f64; 9], [f64; 9]) {
    static TABLES: std::sync::OnceLock<([f64; 9], [f64; 9])> = std::sync::OnceLock::new();
    TABLES.get_or_init(|| {
        let mut angle = [0.0; 9];
        let mut length = [0.0; 9];
        for k in 0..9 {
            let v = Vector::new(f64::from(k % 3 - 1), f64::from(k / 3 - 1));
            angle[k as usize] = v.angle();
            length[k as usize] = v.length();
        }
        (angle, length)
    })
}

/// [`unit_tables`] plus `wrap(angle[k] − angle[l])` at `l * 9 + k`.
fn pixel_tables() -> (&'static [f64; 9], &'static [f64; 9], &'static [f64; 81]) {
    static TURN: std::sync::OnceLock<[f64; 81]> = std::sync::OnceLock::new();
    let (angle, length) = unit_tables();
    let turn = TURN.get_or_init(|| {
        let mut t = [0.0; 81];
        for l in 0..9 {
            for k in 0..9 {
                t[l * 9 + k] = wrap(angle[k] - angle[l]);
            }
        }
        t
    });
    (angle, length, turn)
}

fn unit_index(e: Vector) -> Option<usize> {
    let (dx, dy) = (e.x, e.y);
    let unit = |c: f64| c == -1.0 || c == 0.0 || c == 1.0;
    (unit(dx) && unit(dy)).then(|| ((dy as i32 + 1) * 3 + dx as i32 + 1) as usize)
}

fn unit_step_angle(e: Vector) -> Option<f64> {
    unit_index(e).map(|k| unit_tables().0[k])
}

fn unit_step_length(e: Vector) -> Option<f64> {
    unit_index(e).map(|k| unit_tables().1[k])
}

/// Total length and first edge angle of a point sequence (`None` when it
/// has fewer than two distinct points).
fn length_and_first_angle(points: impl Iterator<Item = Point>) -> Option<(f64, f64)> {
    let mut prev: Option<Point> = None;
    let mut total = 0.0;
    let mut first = None;
    for q in points {
        if let Some(p) = prev {
            let e = q - p;
            let len = unit_step_length(e).unwrap_or_else(|| e.length());
            if len > 1e-12 {
                total += len;
                first.get_or_insert_with(|| unit_step_angle(e).unwrap_or_else(|| e.angle()));
            }
        }
        prev = Some(q);
    }
    first.map(|a| (total, a))
}

/// The turning function of a polyline (absolute angles, see the module
/// doc). Empty when the polyline has fewer than two distinct points.
pub fn turning_function(points: &[Point]) -> Vec<TurningStep> {
    match length_and_first_angle(points.iter().copied()) {
        Some((total, _)) => Steps::new(points.iter().copied(), total, 0.0).collect(),
        None => Vec::new(),
    }
}

/// Exact area between two step functions on `[0, 1]`. The last step of
/// each is taken to end at exactly 1. Zero when either is empty.
fn area_between<A, B>(mut a: Peekable<A>, mut b: Peekable<B>) -> f64
where
    A: Iterator<Item = TurningStep>,
    B: Iterator<Item = TurningStep>,
{
    let (Some(mut sa), Some(mut sb)) = (a.next(), b.next()) else {
        return 0.0;
    };
    let (mut a_done, mut b_done) = (false, false);
    let mut s = 0.0;
    let mut area = 0.0;
    while !(a_done && b_done) {
        let ea = if a_done || a.peek().is_none() {
            1.0
        } else {
            sa.end.min(1.0)
        };
        let eb = if b_done || b.peek().is_none() {
            1.0
        } else {
            sb.end.min(1.0)
        };
        let e = ea.min(eb);
        if e > s {
            area += (e - s) * (sa.angle - sb.angle).abs();
            s = e;
        }
        if ea <= eb {
            match a.next() {
                Some(n) => sa = n,
                None => a_done = true,
            }
        }
        if eb <= ea {
            match b.next() {
                Some(n) => sb = n,
                None => b_done = true,
            }
        }
    }
    area
}

/// [`area_between`] over two slices (the same arithmetic, in the same
/// order).
#[cfg(test)]
fn area_between_slices(a: &[TurningStep], b: &[TurningStep]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return 0.0;
    }
    let (mut ia, mut ib) = (0, 0);
    let (mut a_done, mut b_done) = (false, false);
    let mut s = 0.0;
    let mut area = 0.0;
    while !(a_done && b_done) {
        let ea = if a_done || ia + 1 == a.len() {
            1.0
        } else {
            a[ia].end.min(1.0)
        };
        let eb = if b_done || ib + 1 == b.len() {
            1.0
        } else {
            b[ib].end.min(1.0)
        };
        let e = ea.min(eb);
        if e > s {
            area += (e - s) * (a[ia].angle - b[ib].angle).abs();
            s = e;
        }
        if ea <= eb {
            if ia + 1 < a.len() {
                ia += 1;
            } else {
                a_done = true;
            }
        }
        if eb <= ea {
            if ib + 1 < b.len() {
                ib += 1;
            } else {
                b_done = true;
            }
        }
    }
    area
}

/// Clamps step ends as [`area_between_slices`] reads them: each end to at
/// most 1, the last to exactly 1.
fn clamp_ends(steps: &mut [TurningStep]) {
    for t in steps.iter_mut() {
        t.end = t.end.min(1.0);
    }
    if let Some(last) = steps.last_mut() {
        last.end = 1.0;
    }
}

/// [`area_between_slices`] of steps already passed through [`clamp_ends`]:
/// the same breakpoints, terms and order of additions, so the same bits,
/// without the per-step clamping and end-of-slice tests (a step at its
/// slice's last index ends at 1, where the other slice's ends stop too).
/// (`ShapeRef::evaluate_with` runs this merge with the path's steps made on
/// the fly; kept here, on slices, for the tests.)
#[cfg(test)]
fn area_between_clamped(a: &[TurningStep], b: &[TurningStep]) -> f64 {
    if a.is_empty() || b.is_empty() {
        return 0.0;
    }
    let (la, lb) = (a.len() - 1, b.len() - 1);
    let (mut ia, mut ib) = (0, 0);
    let mut s = 0.0;
    let mut area = 0.0;
    loop {
        let (x, y) = (a[ia], b[ib]);
        let e = x.end.min(y.end);
        if e > s {
            area += (e - s) * (x.angle - y.angle).abs();
            s = e;
        }
        if ia == la && ib == lb {
            return area;
        }
        if x.end <= y.end && ia < la {
            ia += 1;
        }
        if y.end <= x.end && ib < lb {
            ib += 1;
        }
    }
}

/// Area between two turning functions given as steps (as returned by
/// [`turning_function`]), without any angle shift.
pub fn turning_area(a: &[TurningStep], b: &[TurningStep]) -> f64 {
    area_between(a.iter().copied().peekable(), b.iter().copied().peekable())
}

/// The multiple of 2π to add to `angle` to bring it closest to `target`.
fn align_shift(angle: f64, target: f64) -> f64 {
    TAU * ((target - angle) / TAU).round()
}

/// Area between the turning functions of two polylines, the second's
/// aligned to the first's start by a multiple of 2π (module doc).
pub fn polyline_shape_distance(reference: &[Point], line: &[Point]) -> f64 {
    ShapeRef::new(reference).evaluate_points(line.iter().copied())
}

/// `E_so` of one line (eq. 1): the turning-function area between the
/// pixel path and its reference polyline. Builds the reference each call;
/// use [`ShapeRef`] for repeated evaluation.
pub fn shape_energy(pixels: &[Pixel], reference: &[Point]) -> f64 {
    ShapeRef::new(reference).evaluate(pixels)
}

/// The reference's turning function, cached for evaluating many
/// candidate lines. Evaluation allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct ShapeRef {
    steps: Vec<TurningStep>,
    /// `steps` with every end clamped to 1 and the last end set to 1, as
    /// [`area_between_slices`] reads them (`area_between_clamped`).
    clamped: Vec<TurningStep>,
}

impl ShapeRef {
    pub fn new(reference: &[Point]) -> Self {
        let steps = turning_function(reference);
        let mut clamped = steps.clone();
        clamp_ends(&mut clamped);
        ShapeRef { steps, clamped }
    }

    /// The cached turning function (empty for a degenerate reference).
    pub fn steps(&self) -> &[TurningStep] {
        &self.steps
    }

    /// `E_so` of a pixel path against this reference.
    pub fn evaluate(&self, pixels: &[Pixel]) -> f64 {
        self.evaluate_points(pixels.iter().map(|p| p.center()))
    }

    /// The same value as [`ShapeRef::evaluate`], bit for bit, faster: the
    /// path's 8-neighbour steps are coded once into `codes` (no per-edge
    /// trigonometry, from tables), and its turning steps are generated
    /// while they are merged with the reference's (the same breakpoints,
    /// terms and order of additions as `area_between_clamped`).
    pub fn evaluate_with(&self, pixels: &[Pixel], codes: &mut Vec<u8>) -> f64 {
        let Some(first_ref) = self.steps.first() else {
            return 0.0;
        };
        let (angle, length, turn) = pixel_tables();
        codes.clear();
        let mut total = 0.0;
        for w in pixels.windows(2) {
            let (dx, dy) = (w[1].x - w[0].x, w[1].y - w[0].y);
            if dx.abs() > 1 || dy.abs() > 1 {
                // Not a pixel path: the general iterator gives the value.
                return self.evaluate(pixels);
            }
            let k = ((dy + 1) * 3 + dx + 1) as usize;
            if k != 4 {
                total += length[k];
                codes.push(k as u8);
            }
        }
        let Some(&first) = codes.first() else {
            return 0.0;
        };
        let shift = align_shift(angle[usize::from(first)], first_ref.angle);
        let r = &self.clamped;
        let (lr, lp) = (r.len() - 1, codes.len() - 1);
        let (mut ir, mut ip) = (0, 0);
        // The path's current step: its angle and end (the last ends at 1).
        let mut theta = angle[usize::from(first)];
        let mut acc = length[usize::from(first)];
        let end_at = |ip: usize, acc: f64| {
            if ip == lp {
                1.0
            } else {
                (acc / total).min(1.0)
            }
        };
        let mut p_end = end_at(0, acc);
        let mut p_angle = theta + shift;
        let mut s = 0.0;
        let mut area = 0.0;
        loop {
            let x = r[ir];
            let e = x.end.min(p_end);
            if e > s {
                area += (e - s) * (x.angle - p_angle).abs();
                s = e;
            }
            if ir == lr && ip == lp {
                return area;
            }
            let step_ref = x.end <= p_end && ir < lr;
            let step_path = p_end <= x.end && ip < lp;
            if step_ref {
                ir += 1;
            }
            if step_path {
                let (l, k) = (usize::from(codes[ip]), usize::from(codes[ip + 1]));
                ip += 1;
                theta += turn[l * 9 + k];
                acc += length[k];
                p_end = end_at(ip, acc);
                p_angle = theta + shift;
            }
        }
    }

    /// The same for any point sequence (e.g. a polyline).
    pub fn evaluate_points<I>(&self, points: I) -> f64
    where
        I: Iterator<Item = Point> + Clone,
    {
        let Some(first_ref) = self.steps.first() else {
            return 0.0;
        };
        let Some((total, first)) = length_and_first_angle(points.clone()) else {
            return 0.0;
        };
        let shift = align_shift(first, first_ref.angle);
        area_between(
            self.steps.iter().copied().peekable(),
            Steps::new(points, total, shift).peekable(),
        )
    }
}

#[cfg(test)]
mod clamped_tests {
    use super::*;

    #[test]
    fn the_clamped_merge_gives_the_same_bits_as_the_slice_merge() {
        let mut seed = 7u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 33) as f64 / f64::from(1u32 << 31)
        };
        let steps = |n: usize, next: &mut dyn FnMut() -> f64| {
            let mut ends: Vec<f64> = (0..n).map(|_| next() * 1.2).collect();
            ends.sort_by(f64::total_cmp);
            // Shared breakpoints and ends past 1, as rounding gives them.
            if n > 2 {
                ends[1] = 0.5;
            }
            ends.iter()
                .map(|&end| TurningStep {
                    end,
                    angle: next() * 6.0 - 3.0,
                })
                .collect::<Vec<_>>()
        };
        for k in 0..300 {
            let a = steps(1 + k % 9, &mut next);
            let mut b = steps(1 + k % 5, &mut next);
            if k % 3 == 0 && b.len() > 1 {
                b[0].end = 0.5;
            }
            let (mut ca, mut cb) = (a.clone(), b.clone());
            clamp_ends(&mut ca);
            clamp_ends(&mut cb);
            assert_eq!(
                area_between_clamped(&ca, &cb).to_bits(),
                area_between_slices(&a, &b).to_bits(),
                "{a:?} {b:?}"
            );
        }
    }
}
