//! `E_sc`, coverage of the reference at 10× resolution (paper §4.1, eq. 2,
//! Figure 5).
//!
//! The reference polyline is drawn at ten times the resolution as a stroke
//! one original pixel wide, every covered sub-pixel is weighted by its
//! Manhattan distance to the stroke's boundary, and each pixel of the line
//! collects the weights of its own 10×10 block. Precisely:
//!
//! - **Sub-pixels.** Pixel `(x, y)` covers `[x − ½, x + ½] × [y − ½, y + ½]`
//!   and is split into 10×10 sub-pixels; sub-pixel `(i, j)` (`0 ≤ i, j < 10`)
//!   has its centre at `(x − 0.45 + i/10, y − 0.45 + j/10)`.
//! - **Stroke.** Each reference edge `a → b` is the rectangle of points whose
//!   distance across the edge is at most ½ and whose position along it lies in
//!   `[−½, |ab| + ½]` (a square cap of half a pixel at both ends, so a joint
//!   is filled and the stroke of a horizontal edge from pixel centre to pixel
//!   centre covers exactly those pixels). The stroke is the union of the
//!   rectangles; a sub-pixel belongs to it when its centre lies inside (with
//!   1e-9 tolerance, boundaries included). A reference with a single distinct
//!   point is the one-pixel square around it.
//! - **Weights** (Fig. 5b). A stroke sub-pixel's weight is its Manhattan
//!   (4-connected) distance to the nearest sub-pixel outside the stroke: 1 on
//!   the rim, growing inwards (1, 2, 3, 4, 5, 5, 4, 3, 2, 1 across a horizontal
//!   stroke). Computed by the exact two-pass city-block distance transform.
//! - **Normaliser** (Fig. 5c). "The sum of all weights corresponding to one
//!   pixel in the original resolution": the weight pattern of one isolated,
//!   fully covered pixel, i.e. a 10×10 block whose weights are the distance
//!   to the block's own boundary, `Σ min(i+1, 10−i, j+1, 10−j) = 220`
//!   ([`FULL_PIXEL_WEIGHT`]).
//! - **Coverage** `c_i = min(1, Σ block weights / 220)`. A pixel lying on the
//!   stroke (even at its end, or on a diagonal, where the inner weights are
//!   larger) reaches 1, so a horizontal line compared with its own
//!   centre line scores exactly 0.
//! - **The `c_i < 0.5` rule.** The paper: "we discard the pixels with
//!   `c_i < 0.5` to favor improvements over pixels with less coverage". We
//!   read it as discarding their *coverage*: such a pixel counts as uncovered,
//!   `c_i = 0`, and contributes a full 1 to the sum. The other reading, leaving
//!   them out of the sum, would make a pixel far from the reference free
//!   (cheaper than a half-covered one) and reward adding stray pixels, the
//!   opposite of favouring their improvement; with our reading, moving a
//!   poorly covered pixel onto the stroke gains the most.
//!
//! `E_sc = Σ_i (1 − c_i) / |l|` over all pixels of the line; 0 for an empty
//! line.
//!
//! [`CoverageRef`] does the 10× work once per reference and keeps the block
//! sums per pixel, so evaluating a candidate line is one lookup per pixel
//! (O(|l|), allocation-free). The grid is processed in tiles of 16×16
//! pixels with a 2-pixel margin, skipping tiles far from the reference, so
//! memory follows the line's length, not its bounding box. The margin makes
//! the weights exact whenever no sub-pixel lies deeper than 20 sub-pixels
//! inside the stroke, which holds for any one-pixel stroke unless the
//! reference folds back over itself many times.
//! Each edge rectangle is drawn a sub-pixel row at a time: along a row the
//! sub-pixels inside a rectangle form one run, whose two ends are found
//! exactly (`Rect::row_span`), so only the stroke's own sub-pixels are
//! visited.

use crate::geom::{Pixel, Point, Vector};

/// Sub-pixels per pixel along each axis.
pub const SCALE: i32 = 10;
/// The normaliser: sum of the weight pattern of one fully covered pixel.
pub const FULL_PIXEL_WEIGHT: u32 = 220;
/// Pixels with less coverage count as not covered at all (see module doc).
pub const MIN_COVERAGE: f64 = 0.5;

const TILE: i32 = 16;
const MARGIN: i32 = 2;
const EPS: f64 = 1e-9;

#[derive(Clone, Copy, Debug)]
struct Rect {
    a: Point,
    t: Vector,
    n: Vector,
    len: f64,
    min: Point,
    max: Point,
}

impl Rect {
    fn new(a: Point, b: Point) -> Rect {
        let d = b - a;
        let len = d.length();
        let t = if len > 1e-12 {
            d / len
        } else {
            Vector::new(1.0, 0.0)
        };
        let n = t.perp();
        let corners = [
            a - t * 0.5 + n * 0.5,
            a - t * 0.5 - n * 0.5,
            b + t * 0.5 + n * 0.5,
            b + t * 0.5 - n * 0.5,
        ];
        let mut min = corners[0];
        let mut max = corners[0];
        for c in corners {
            min = Point::new(min.x.min(c.x), min.y.min(c.y));
            max = Point::new(max.x.max(c.x), max.y.max(c.y));
        }
        Rect {
            a,
            t,
            n,
            len,
            min,
            max,
        }
    }

    #[cfg(test)]
    fn contains(&self, q: Point) -> bool {
        let v = q - self.a;
        let along = v.dot(self.t);
        let across = v.dot(self.n);
        along >= -0.5 - EPS && along <= self.len + 0.5 + EPS && across.abs() <= 0.5 + EPS
    }

    /// The sub-pixels `u` of `u0..=u1` of the row at `y` (sub-pixel `u`
    /// has its centre at `x(u) = lo_x + (u + ½) / 10`) whose centres the
    /// rectangle contains (`Rect::contains`, the stroke test), as an inclusive range
    /// (`None`: none). Along a row `x(u)` only grows, and each of the four
    /// comparisons of `contains` is of a value that, computed in floating
    /// point, is monotone in `x` (a difference, a product by a constant, a
    /// sum with a constant: every rounding step is monotone), so each holds
    /// on a prefix or a suffix of the row, and all four on one interval.
    /// Each end is found from the real-number crossing, then stepped to the
    /// exact boundary of the floating-point comparison (the same
    /// comparisons as `contains`, so the same sub-pixels).
    fn row_span(&self, y: f64, lo_x: f64, u0: usize, u1: usize) -> Option<(usize, usize)> {
        let scale = f64::from(SCALE);
        let x = |u: usize| lo_x + (u as f64 + 0.5) / scale;
        let dy = y - self.a.y;
        let (lo_along, hi_along) = (-0.5 - EPS, self.len + 0.5 + EPS);
        let k = 0.5 + EPS;
        let (mut lo, mut hi) = (u0, u1);
        for c in 0..4 {
            if lo > hi {
                return None;
            }
            // The comparison, the axis it measures along and its bound.
            let (axis, bound, at_least) = match c {
                0 => (self.t, lo_along, true),
                1 => (self.t, hi_along, false),
                2 => (self.n, k, false),
                _ => (self.n, -k, true),
            };
            let test = |u: usize| {
                let v = Point::new(x(u), y) - self.a;
                let d = v.dot(axis);
                if at_least { d >= bound } else { d <= bound }
            };
            if axis.x == 0.0 {
                // Constant along the row.
                if test(lo) {
                    continue;
                }
                return None;
            }
            // The comparison holds on a suffix of the row (else a prefix).
            let suffix = (axis.x > 0.0) == at_least;
            // Guess where `test` turns: the real crossing of the bound.
            let cross = self.a.x + (bound - dy * axis.y) / axis.x;
            let guess = ((cross - lo_x) * scale - 0.5).ceil();
            let mut g = if guess.is_finite() {
                guess.clamp(lo as f64, (hi + 1) as f64) as usize
            } else {
                lo
            };
            // The first u in lo..=hi + 1 with `test(u) == suffix`.
            if g <= hi && test(g) == suffix {
                while g > lo && test(g - 1) == suffix {
                    g -= 1;
                }
            } else {
                while g <= hi && test(g) != suffix {
                    g += 1;
                }
            }
            if suffix {
                lo = g;
            } else if g == lo {
                return None;
            } else {
                hi = g - 1;
            }
        }
        (lo <= hi).then_some((lo, hi))
    }
}

/// The reference's 10× weight grid reduced to one weight sum per pixel.
#[derive(Clone, Debug, Default)]
pub struct CoverageRef {
    /// Pixel at the corner of tile (0, 0).
    origin: Pixel,
    tiles_x: i32,
    tiles_y: i32,
    /// Row-major tiles; `None` = no weight anywhere in the tile. A tile holds
    /// `TILE × TILE` block sums, row-major.
    tiles: Vec<Option<Box<[u32]>>>,
    /// The same tiles holding each pixel's term of eq. 2, `1 − c_i` (1 for
    /// `c_i < 0.5`), so [`Self::evaluate`] is one lookup and one addition
    /// per pixel.
    terms: Vec<Option<Box<[f64]>>>,
}

/// A pixel's term of eq. 2 from its block weight (module doc).
fn term(weight: u32) -> f64 {
    let c = (f64::from(weight) / f64::from(FULL_PIXEL_WEIGHT)).min(1.0);
    if c < MIN_COVERAGE { 1.0 } else { 1.0 - c }
}

impl CoverageRef {
    /// Rasterizes `reference` at 10× and accumulates the weights per pixel.
    /// Non-finite points are ignored.
    pub fn new(reference: &[Point]) -> Self {
        let pts: Vec<Point> = reference
            .iter()
            .copied()
            .filter(|p| p.is_finite())
            .collect();
        let Some(&first) = pts.first() else {
            return CoverageRef::default();
        };
        let mut rects: Vec<Rect> = pts
            .windows(2)
            .filter(|w| (w[1] - w[0]).length() > 1e-12)
            .map(|w| Rect::new(w[0], w[1]))
            .collect();
        if rects.is_empty() {
            rects.push(Rect::new(first, first));
        }
        let mut min = rects[0].min;
        let mut max = rects[0].max;
        for r in &rects {
            min = Point::new(min.x.min(r.min.x), min.y.min(r.min.y));
            max = Point::new(max.x.max(r.max.x), max.y.max(r.max.y));
        }
        let p0 = min.to_pixel();
        let p1 = max.to_pixel();
        let tiles_x = (p1.x - p0.x) / TILE + 1;
        let tiles_y = (p1.y - p0.y) / TILE + 1;
        let mut out = CoverageRef {
            origin: p0,
            tiles_x,
            tiles_y,
            tiles: Vec::with_capacity((tiles_x * tiles_y) as usize),
            terms: Vec::new(),
        };
        // The sub-pixel window is all zeros between tiles (each tile clears
        // what it set), so one per thread serves every reference.
        thread_local! {
            static SCRATCH: std::cell::RefCell<Vec<u16>> = const { std::cell::RefCell::new(Vec::new()) };
        }
        let mut near: Vec<usize> = Vec::new();
        SCRATCH.with(|cell| {
            let mut fresh = Vec::new();
            let mut held = cell.try_borrow_mut();
            let scratch = match held.as_deref_mut() {
                Ok(s) => s,
                Err(_) => &mut fresh,
            };
            for ty in 0..tiles_y {
                for tx in 0..tiles_x {
                    let tile_px = Pixel::new(p0.x + tx * TILE, p0.y + ty * TILE);
                    out.tiles
                        .push(tile_sums(tile_px, &rects, scratch, &mut near));
                }
            }
        });
        out.terms = out
            .tiles
            .iter()
            .map(|t| t.as_ref().map(|t| t.iter().map(|&w| term(w)).collect()))
            .collect();
        out
    }

    /// The tile and the index in it of pixel `p` (`None` outside the grid).
    fn locate(&self, p: Pixel) -> Option<(usize, usize)> {
        let (dx, dy) = (p.x - self.origin.x, p.y - self.origin.y);
        if dx < 0 || dy < 0 {
            return None;
        }
        let (dx, dy) = (dx as u32, dy as u32);
        let t = TILE as u32;
        let (tx, ty) = (dx / t, dy / t);
        if tx >= self.tiles_x as u32 || ty >= self.tiles_y as u32 {
            return None;
        }
        Some((
            (ty * self.tiles_x as u32 + tx) as usize,
            ((dy % t) * t + dx % t) as usize,
        ))
    }

    /// Sum of the stroke weights inside the 10×10 block of pixel `p`.
    pub fn block_weight(&self, p: Pixel) -> u32 {
        match self.locate(p) {
            Some((t, k)) => self.tiles[t].as_ref().map_or(0, |t| t[k]),
            None => 0,
        }
    }

    /// `c_i` of a pixel: its block weight over [`FULL_PIXEL_WEIGHT`], clamped
    /// to `[0, 1]` (before the `c_i < 0.5` rule).
    pub fn pixel_coverage(&self, p: Pixel) -> f64 {
        (f64::from(self.block_weight(p)) / f64::from(FULL_PIXEL_WEIGHT)).min(1.0)
    }

    /// A pixel's term of eq. 2: `1 − c_i`, or 1 when `c_i < 0.5`.
    pub fn term(&self, p: Pixel) -> f64 {
        match self.locate(p) {
            Some((t, k)) => self.terms[t].as_ref().map_or(1.0, |t| t[k]),
            None => 1.0,
        }
    }

    /// `E_sc` of one line (eq. 2): `Σ (1 − c_i) / |l|`, with `c_i < 0.5`
    /// counted as 0 (module doc). 0 for an empty line.
    pub fn evaluate(&self, pixels: &[Pixel]) -> f64 {
        if pixels.is_empty() {
            return 0.0;
        }
        let sum: f64 = pixels.iter().map(|&p| self.term(p)).sum();
        sum / pixels.len() as f64
    }
}

/// `E_sc` of one line against `reference`; builds the grid each call, use
/// [`CoverageRef`] for repeated evaluation.
pub fn coverage_energy(pixels: &[Pixel], reference: &[Point]) -> f64 {
    CoverageRef::new(reference).evaluate(pixels)
}

/// Block sums of one tile, computed on a window of the tile plus a margin.
fn tile_sums(
    tile: Pixel,
    rects: &[Rect],
    grid: &mut Vec<u16>,
    near: &mut Vec<usize>,
) -> Option<Box<[u32]>> {
    let w0 = tile.offset(-MARGIN, -MARGIN);
    let wpx = TILE + 2 * MARGIN;
    let (lo_x, lo_y) = (f64::from(w0.x) - 0.5, f64::from(w0.y) - 0.5);
    let (hi_x, hi_y) = (lo_x + f64::from(wpx), lo_y + f64::from(wpx));
    near.clear();
    near.extend(rects.iter().enumerate().filter_map(|(k, r)| {
        (r.max.x >= lo_x && r.min.x <= hi_x && r.max.y >= lo_y && r.min.y <= hi_y).then_some(k)
    }));
    if near.is_empty() {
        return None;
    }
    let n = (wpx * SCALE) as usize;
    // `grid` is all zeros between calls: the cells set below are cleared
    // again before returning, so only the stroke's cells are ever touched.
    if grid.len() != n * n {
        grid.clear();
        grid.resize(n * n, 0);
    }
    // Columns of each row that hold stroke sub-pixels (`lo > hi`: none).
    // Only those cells change below, so the passes skip the rest.
    let mut extent = vec![(usize::MAX, 0usize); n];
    // Sub-pixel u has its centre at lo_x + (u + 0.5) / SCALE.
    let sub = |c: f64, lo: f64| (c - lo) * f64::from(SCALE) - 0.5;
    for &k in near.iter() {
        let r = &rects[k];
        // One sub-pixel of slack on each side; `contains` decides.
        let u0 = (sub(r.min.x, lo_x).ceil() - 1.0).max(0.0) as usize;
        let u1 = (sub(r.max.x, lo_x).floor() + 1.0).min(n as f64 - 1.0);
        let v0 = (sub(r.min.y, lo_y).ceil() - 1.0).max(0.0) as usize;
        let v1 = (sub(r.max.y, lo_y).floor() + 1.0).min(n as f64 - 1.0);
        if u1 < 0.0 || v1 < 0.0 {
            continue;
        }
        let (u1, v1) = (u1 as usize, v1 as usize);
        for v in v0..=v1 {
            let y = lo_y + (v as f64 + 0.5) / f64::from(SCALE);
            // The sub-pixels of the row that `r.contains` (an interval).
            let Some((a, b)) = r.row_span(y, lo_x, u0, u1) else {
                continue;
            };
            for u in a..=b {
                if grid[v * n + u] == 0 {
                    grid[v * n + u] = u16::MAX;
                    let e = &mut extent[v];
                    *e = (e.0.min(u), e.1.max(u));
                }
            }
        }
    }
    // City-block distance to the nearest outside sub-pixel; outside the
    // window counts as outside.
    for (v, &(lo, hi)) in extent.iter().enumerate() {
        if lo > hi {
            continue;
        }
        for u in lo..=hi {
            let i = v * n + u;
            if grid[i] != 0 {
                let up = if v > 0 { grid[i - n] } else { 0 };
                let left = if u > 0 { grid[i - 1] } else { 0 };
                grid[i] = grid[i]
                    .min(up.saturating_add(1))
                    .min(left.saturating_add(1));
            }
        }
    }
    for v in (0..n).rev() {
        let (lo, hi) = extent[v];
        if lo > hi {
            continue;
        }
        for u in (lo..=hi).rev() {
            let i = v * n + u;
            if grid[i] != 0 {
                let down = if v + 1 < n { grid[i + n] } else { 0 };
                let right = if u + 1 < n { grid[i + 1] } else { 0 };
                grid[i] = grid[i]
                    .min(down.saturating_add(1))
                    .min(right.saturating_add(1));
            }
        }
    }
    let s = SCALE as usize;
    let m = (MARGIN * SCALE) as usize;
    let t = TILE as usize;
    let mut sums = vec![0u32; t * t].into_boxed_slice();
    let mut any = false;
    for py in 0..t {
        let rows = m + py * s..m + (py + 1) * s;
        // The columns this pixel row's sub-rows use.
        let (lo, hi) = extent[rows.clone()]
            .iter()
            .fold((usize::MAX, 0), |(a, b), &(lo, hi)| {
                if lo > hi {
                    (a, b)
                } else {
                    (a.min(lo), b.max(hi))
                }
            });
        if lo > hi {
            continue;
        }
        let first = lo.saturating_sub(m) / s;
        let last = ((hi.saturating_sub(m)) / s).min(t - 1);
        for px in first..=last {
            let mut acc = 0u32;
            for j in 0..s {
                let row = (rows.start + j) * n + m + px * s;
                acc += grid[row..row + s]
                    .iter()
                    .map(|&w| u32::from(w))
                    .sum::<u32>();
            }
            any |= acc > 0;
            sums[py * t + px] = acc;
        }
    }
    for (v, &(lo, hi)) in extent.iter().enumerate() {
        if lo <= hi {
            grid[v * n + lo..=v * n + hi].fill(0);
        }
    }
    any.then_some(sums)
}

#[cfg(test)]
mod row_tests {
    use super::*;

    #[test]
    fn a_row_span_is_exactly_the_sub_pixels_the_rectangle_contains() {
        let mut next = crate::optimize::test_rng(5);
        let mut coord = |k: u64| (next(4000) as f64 - 2000.0) / 100.0 * (k as f64) / 10.0;
        let mut nonempty = 0;
        for case in 0..400u64 {
            let a = Point::new(coord(10), coord(10));
            // Axis-aligned, diagonal and free directions, and a point.
            let b = match case % 4 {
                0 => Point::new(a.x + coord(10), a.y),
                1 => {
                    let d = coord(10);
                    Point::new(a.x + d, a.y - d)
                }
                2 => a,
                _ => Point::new(coord(10), coord(10)),
            };
            let r = Rect::new(a, b);
            let lo_x = r.min.x.floor() - 1.05;
            let x = |u: usize| lo_x + (u as f64 + 0.5) / f64::from(SCALE);
            let width = ((r.max.x - r.min.x) * 10.0) as usize + 30;
            for v in 0..((r.max.y - r.min.y) * 10.0) as usize + 30 {
                let y = r.min.y.floor() - 1.05 + (v as f64 + 0.5) / f64::from(SCALE);
                let (u0, u1) = (case as usize % 7, width);
                let brute: Vec<usize> = (u0..=u1)
                    .filter(|&u| r.contains(Point::new(x(u), y)))
                    .collect();
                let want = brute.first().map(|&f| (f, brute[brute.len() - 1]));
                if let Some((f, l)) = want {
                    assert_eq!(brute.len(), l - f + 1, "not an interval");
                    nonempty += 1;
                }
                assert_eq!(r.row_span(y, lo_x, u0, u1), want, "{a:?} {b:?} row {v}");
            }
        }
        assert!(nonempty > 2000, "{nonempty}");
    }
}
