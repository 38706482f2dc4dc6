//! Method `downsample`: the "simple down-sampling approach" the paper
//! compares against in its user study (§5.1, alternative (ii)).
//!
//! The paper: "first groups pixels in the original resolution that are
//! covered by `L_m^n'` at high resolution (10×), and then sorts pixels in
//! the descending order based on its coverage ratio. The final result is
//! obtained by iteratively removing pixels with the least coverage ratio
//! while keeping feature lines connected." Each line of each frame is
//! handled on its own, with nothing shared between frames. Precisely:
//!
//! 1. **Coverage.** The line's reference (its deformed polyline in this
//!    frame) is drawn at 10× as a stroke one pixel wide with the Manhattan
//!    weights of the paper's Figure 5, exactly as the coverage metric `E_sc`
//!    does ([`CoverageRef`]); a pixel's coverage is the weight sum of its
//!    10×10 block.
//! 2. **Start set.** Every pixel with coverage > 0, plus the pixels of the
//!    line's Bresenham rasterization (which is 8-connected and attached to
//!    its junctions, so the start set is too). Pixels enclosed by the
//!    Bresenham line (the inside of a closed loop, or of a loop through a
//!    junction) are taken out and must stay enclosed: the loop keeps its
//!    hole even where its stroke covers its own inside. A closed loop too
//!    small to enclose any pixel is kept as Bresenham drew it.
//! 3. **Fixed pixels**, never removed: the line's junction pixels (shared
//!    with the other lines meeting there) and, for an open line, its two
//!    terminal pixels (the rounded ends of the reference).
//! 4. **Removal.** Repeatedly remove the removable pixel with the least
//!    coverage, until none is removable. A pixel is removable when it is not
//!    fixed and either is a *simple point* of the set ([`is_simple`]:
//!    removing it changes neither the 8-connected pieces of the line nor
//!    the 4-connected background), or its removal still leaves the set one
//!    8-connected piece and the enclosed pixels of step 2 enclosed (checked
//!    by flood fill). So the line stays one 8-connected piece through its
//!    terminals and junctions, and ends one pixel wide: staircase "L"
//!    corners are simple points, so they go too. A spurious ring that the
//!    stroke's corners close around a sharp bend is opened at its least
//!    covered pixel. Ties in coverage are broken, in order, by: pixels off
//!    the Bresenham line go first, then the pixel farther from the
//!    reference, then the later pixel in row-major order (larger `y`, then
//!    larger `x`). Each removal only changes the removability of its eight
//!    neighbours, so the scan resumes at the earliest of them: the result is
//!    exactly the "least coverage first" greedy order.
//! 5. **Colours.** Each remaining pixel takes the colour of the nearest
//!    pixel of the line's Bresenham rasterization (ties: earliest in path
//!    order), which took its colour from the source line: the palette stays
//!    the source's.
//!
//! Pixels are returned in a depth-first walk from the line's first terminal
//! (for the usual result, a simple path, that is path order). The frame is
//! then filled and drawn exactly as method `bresenham` does
//! (the fill stage, [`crate::fill`]).
//!
//! **Exactness.** Coverage, fixed pixels and tie rules move with an integer
//! translation, so a translated frame is the rest frame translated. The rest
//! pose itself is *not* the source in general, by the nature of the method:
//! it thins every line to one pixel wide, so a source line drawn with
//! staircase "L" corners loses those corner pixels (and nothing else, on
//! the demo and the test sprites; `tests/peers.rs`).

use std::cmp::Reverse;
use std::collections::BTreeMap;

use super::bresenham::RasterLine;
use super::image::TRANSPARENT;
use crate::geom::{Pixel, Point, distance_to_polyline};
use crate::lines::FeatureSet;
use crate::optimize::metrics::CoverageRef;

/// A local grid of pixel states around one line.
struct Grid {
    origin: Pixel,
    width: i32,
    height: i32,
    cells: Vec<u8>,
}

const OUT: u8 = 0;
const IN: u8 = 1;

impl Grid {
    fn around(pixels: impl Iterator<Item = Pixel> + Clone) -> Grid {
        let (mut x0, mut y0, mut x1, mut y1) = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
        for p in pixels {
            x0 = x0.min(p.x);
            y0 = y0.min(p.y);
            x1 = x1.max(p.x);
            y1 = y1.max(p.y);
        }
        if x0 > x1 {
            return Grid {
                origin: Pixel::new(0, 0),
                width: 0,
                height: 0,
                cells: Vec::new(),
            };
        }
        // A margin of two: one for neighbourhoods, one so the border of the
        // grid is background all round (for the enclosed-pixel flood fill).
        let origin = Pixel::new(x0 - 2, y0 - 2);
        let width = x1 - x0 + 5;
        let height = y1 - y0 + 5;
        Grid {
            origin,
            width,
            height,
            cells: vec![OUT; (width * height) as usize],
        }
    }

    fn index(&self, p: Pixel) -> Option<usize> {
        let (x, y) = (p.x - self.origin.x, p.y - self.origin.y);
        (x >= 0 && y >= 0 && x < self.width && y < self.height)
            .then(|| (y * self.width + x) as usize)
    }

    fn get(&self, p: Pixel) -> u8 {
        self.index(p).map_or(OUT, |i| self.cells[i])
    }

    fn set(&mut self, p: Pixel, v: u8) {
        if let Some(i) = self.index(p) {
            self.cells[i] = v;
        }
    }

    fn pixel(&self, i: usize) -> Pixel {
        let i = i as i32;
        Pixel::new(
            self.origin.x + i % self.width,
            self.origin.y + i / self.width,
        )
    }
}

/// The 8 neighbours in ring order (clockwise from the top-left), so that
/// consecutive entries are 4-adjacent to each other.
const RING: [(i32, i32); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (1, 0),
    (1, 1),
    (0, 1),
    (-1, 1),
    (-1, 0),
];

/// True when `p` is a simple point of the set `in_set` (Rosenfeld's
/// topological numbers for 8-connected foreground, 4-connected background):
/// the set pixels among its 8 neighbours form exactly one 8-connected
/// group, and the background pixels 4-adjacent to it are joined through
/// its neighbourhood into exactly one 4-connected group. Removing a simple
/// point changes no connected piece and opens no hole.
pub fn is_simple(in_set: impl Fn(Pixel) -> bool, p: Pixel) -> bool {
    let n: [bool; 8] = RING.map(|(dx, dy)| in_set(p.offset(dx, dy)));
    // Groups among the 8 neighbours by a tiny union-find: set cells join
    // when 8-adjacent, background cells when 4-adjacent; only background
    // groups holding an edge cell (4-adjacent to p) count.
    let mut parent = [0usize, 1, 2, 3, 4, 5, 6, 7];
    let cells: [(i32, i32); 8] = RING;
    for a in 0..8 {
        for b in a + 1..8 {
            let (da, db) = (cells[a], cells[b]);
            let cheb = (da.0 - db.0).abs().max((da.1 - db.1).abs());
            let manh = (da.0 - db.0).abs() + (da.1 - db.1).abs();
            let fg_adj = n[a] && n[b] && cheb == 1;
            let bg_adj = !n[a] && !n[b] && manh == 1;
            if fg_adj || bg_adj {
                let (ra, rb) = (
                    crate::geom::union_root(&mut parent, a),
                    crate::geom::union_root(&mut parent, b),
                );
                parent[ra] = rb;
            }
        }
    }
    let mut fg_roots = [false; 8];
    let mut bg_roots = [false; 8];
    for (i, &set) in n.iter().enumerate() {
        let r = crate::geom::union_root(&mut parent, i);
        if set {
            fg_roots[r] = true;
        } else if i % 2 == 1 {
            // Only background cells 4-adjacent to p (the edge cells) count.
            bg_roots[r] = true;
        }
    }
    let fg = fg_roots.iter().filter(|b| **b).count();
    let bg = bg_roots.iter().filter(|b| **b).count();
    fg == 1 && bg == 1
}

/// Number of 8-connected runs of set pixels among the 8 neighbours of `p`.
fn neighbour_runs(in_set: impl Fn(Pixel) -> bool, p: Pixel) -> usize {
    let n: [bool; 8] = RING.map(|(dx, dy)| in_set(p.offset(dx, dy)));
    // Going round the ring, a run starts at a set cell whose predecessor is
    // unset, except that an unset corner (even index) between two set edge
    // cells does not separate them (the edge cells touch diagonally).
    let linked = |a: usize, b: usize| n[a] && n[b];
    let mut runs = 0;
    for i in 0..8 {
        if !n[i] {
            continue;
        }
        let prev = (i + 7) % 8;
        let prev2 = (i + 6) % 8;
        let joined = linked(prev, i) || (i % 2 == 1 && !n[prev] && linked(prev2, i));
        if !joined {
            runs += 1;
        }
    }
    // Every set cell joined to its predecessor: one run all the way round.
    if runs == 0 && n.iter().any(|b| *b) {
        1
    } else {
        runs
    }
}

/// True when removing `p` leaves the set 8-connected. Decided locally when
/// the neighbours form one run, else by a flood fill of the whole set.
fn stays_connected(grid: &mut Grid, p: Pixel) -> bool {
    let runs = neighbour_runs(|q| grid.get(q) == IN, p);
    if runs == 0 {
        return false;
    }
    if runs == 1 {
        return true;
    }
    grid.set(p, OUT);
    let total = grid.cells.iter().filter(|c| **c == IN).count();
    let start = p.neighbours8().into_iter().find(|q| grid.get(*q) == IN);
    let mut reached = 0;
    if let Some(s) = start {
        let mut seen = vec![false; grid.cells.len()];
        let mut stack = vec![s];
        if let Some(i) = grid.index(s) {
            seen[i] = true;
        }
        while let Some(q) = stack.pop() {
            reached += 1;
            for r in q.neighbours8() {
                if let Some(j) = grid.index(r)
                    && grid.cells[j] == IN
                    && !seen[j]
                {
                    seen[j] = true;
                    stack.push(r);
                }
            }
        }
    }
    grid.set(p, IN);
    reached == total
}

/// True when removing `p` leaves every pixel of `holes` cut off from the
/// grid border by the set (4-connected background).
fn keeps_holes(grid: &mut Grid, holes: &[usize], p: Pixel) -> bool {
    if holes.is_empty() {
        return true;
    }
    grid.set(p, OUT);
    let outside = outside_of(grid);
    grid.set(p, IN);
    holes.iter().all(|&i| !outside[i])
}

/// For every cell of `grid`: not in the set and 4-connected to the grid
/// border through cells not in the set.
fn outside_of(grid: &Grid) -> Vec<bool> {
    let mut outside = vec![false; grid.cells.len()];
    let mut stack: Vec<usize> = Vec::new();
    for (i, &cell) in grid.cells.iter().enumerate() {
        let p = grid.pixel(i);
        let (x, y) = (p.x - grid.origin.x, p.y - grid.origin.y);
        if (x == 0 || y == 0 || x == grid.width - 1 || y == grid.height - 1) && cell == OUT {
            outside[i] = true;
            stack.push(i);
        }
    }
    while let Some(i) = stack.pop() {
        for q in grid.pixel(i).neighbours4() {
            if let Some(j) = grid.index(q)
                && grid.cells[j] == OUT
                && !outside[j]
            {
                outside[j] = true;
                stack.push(j);
            }
        }
    }
    outside
}

/// Pixels of `grid` not in the set and not 4-connected to the grid border:
/// the inside of a ring.
fn enclosed(grid: &Grid) -> Vec<usize> {
    let outside = outside_of(grid);
    (0..grid.cells.len())
        .filter(|&i| grid.cells[i] == OUT && !outside[i])
        .collect()
}

/// Down-samples one line (module doc, steps 1–5). `reference` is the
/// line's deformed polyline, `bresenham` its Bresenham rasterization in the
/// same frame, `fixed` its junction pixels in this frame; `closed` says
/// whether it is a closed loop (then its terminals are not fixed).
pub fn downsample_line(
    reference: &[Point],
    bresenham: &RasterLine,
    fixed_junctions: &[Pixel],
    closed: bool,
) -> RasterLine {
    if bresenham.pixels.is_empty() {
        return bresenham.clone();
    }
    let coverage = CoverageRef::new(reference);
    let mut fixed: Vec<Pixel> = fixed_junctions.to_vec();
    if !closed {
        fixed.extend(bresenham.pixels.first());
        fixed.extend(bresenham.pixels.last());
    }
    // Candidate pixels: covered ones, found around the Bresenham line and
    // the reference (the stroke is at most half a pixel from the reference).
    let mut seeds: Vec<Pixel> = bresenham.pixels.clone();
    seeds.extend(fixed.iter().copied());
    for w in reference.windows(2) {
        let steps = (w[1].distance(w[0]) * 2.0).ceil().max(1.0) as usize;
        for k in 0..=steps {
            seeds.push(w[0].lerp(w[1], k as f64 / steps as f64).to_pixel());
        }
    }
    seeds.extend(reference.iter().map(|p| p.to_pixel()));
    let mut grid = Grid::around(seeds.iter().copied());
    if grid.cells.is_empty() {
        return bresenham.clone();
    }
    let mut candidates: Vec<Pixel> = Vec::new();
    for s in &seeds {
        for dy in -1..=1 {
            for dx in -1..=1 {
                let q = s.offset(dx, dy);
                if grid.get(q) == OUT && coverage.block_weight(q) > 0 {
                    grid.set(q, IN);
                    candidates.push(q);
                }
            }
        }
    }
    for &p in bresenham.pixels.iter().chain(&fixed) {
        if grid.get(p) == OUT {
            grid.set(p, IN);
            candidates.push(p);
        }
    }
    // Keep the inside of the Bresenham line empty (a closed loop, or a loop
    // through a junction, encloses pixels): these must stay enclosed.
    let mut ring = Grid {
        origin: grid.origin,
        width: grid.width,
        height: grid.height,
        cells: vec![OUT; grid.cells.len()],
    };
    for &p in &bresenham.pixels {
        ring.set(p, IN);
    }
    let holes = enclosed(&ring);
    for &i in &holes {
        grid.cells[i] = OUT;
    }
    if closed && holes.is_empty() {
        // A loop too small to enclose a pixel: nothing could keep it
        // closed, so it is kept as drawn.
        return bresenham.clone();
    }
    let on_bresenham = |p: Pixel| bresenham.pixels.contains(&p);
    let is_fixed = |p: Pixel| fixed.contains(&p);
    // Removal order: least coverage first, then the tie rules (module doc).
    type Key = (u32, bool, Reverse<u64>, Reverse<(i32, i32)>);
    let mut order: Vec<(Key, Pixel)> = candidates
        .iter()
        .filter(|p| grid.get(**p) == IN && !is_fixed(**p))
        .map(|&p| {
            let d = distance_to_polyline(p.center(), reference);
            // Distances compared at a fixed precision so the order does not
            // hinge on the last bits of a float.
            let dq = (d * 1e9).round().max(0.0) as u64;
            let key = (
                coverage.block_weight(p),
                on_bresenham(p),
                Reverse(dq),
                Reverse((p.y, p.x)),
            );
            (key, p)
        })
        .collect();
    order.sort();
    let rank: BTreeMap<Pixel, usize> = order
        .iter()
        .enumerate()
        .map(|(i, (_, p))| (*p, i))
        .collect();
    let mut i = 0;
    while i < order.len() {
        let p = order[i].1;
        let removable = grid.get(p) == IN
            && (is_simple(|q| grid.get(q) == IN, p)
                || (stays_connected(&mut grid, p) && keeps_holes(&mut grid, &holes, p)));
        if removable {
            grid.set(p, OUT);
            // Only the neighbours' simplicity changed: resume at the
            // earliest of them (all earlier pixels stay non-removable).
            let back = p
                .neighbours8()
                .iter()
                .filter(|q| grid.get(**q) == IN)
                .filter_map(|q| rank.get(q).copied())
                .min()
                .unwrap_or(i);
            i = back.min(i + 1);
        } else {
            i += 1;
        }
    }
    // Walk the result depth-first from the first terminal.
    let mut kept: Vec<Pixel> = Vec::new();
    let start = bresenham
        .pixels
        .iter()
        .copied()
        .find(|p| grid.get(*p) == IN)
        .or_else(|| {
            (0..grid.cells.len())
                .find(|&i| grid.cells[i] == IN)
                .map(|i| grid.pixel(i))
        });
    let mut visited = vec![false; grid.cells.len()];
    let mut roots: Vec<Pixel> = start.into_iter().collect();
    roots.extend(
        (0..grid.cells.len())
            .filter(|&i| grid.cells[i] == IN)
            .map(|i| grid.pixel(i)),
    );
    for root in roots {
        let Some(ri) = grid.index(root) else { continue };
        if visited[ri] || grid.cells[ri] != IN {
            continue;
        }
        visited[ri] = true;
        let mut stack = vec![root];
        while let Some(p) = stack.pop() {
            kept.push(p);
            // Push diagonal neighbours first so edge neighbours are walked
            // first (a staircase is walked along its steps).
            for &(dx, dy) in RING
                .iter()
                .rev()
                .filter(|(dx, dy)| dx * dy != 0)
                .chain(RING.iter().rev().filter(|(dx, dy)| dx * dy == 0))
            {
                let q = p.offset(dx, dy);
                if let Some(j) = grid.index(q)
                    && grid.cells[j] == IN
                    && !visited[j]
                {
                    visited[j] = true;
                    stack.push(q);
                }
            }
        }
    }
    let colours = kept
        .iter()
        .map(|p| {
            let mut best: Option<(i64, usize)> = None;
            for (k, q) in bresenham.pixels.iter().enumerate() {
                let d = i64::from(p.x - q.x).pow(2) + i64::from(p.y - q.y).pow(2);
                if best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, k));
                }
            }
            best.map_or(TRANSPARENT, |(_, k)| bresenham.colours[k])
        })
        .collect();
    RasterLine {
        pixels: kept,
        colours,
    }
}

/// Down-samples every line of a frame. `references[m]` and `bresenham[m]`
/// are line `m`'s deformed polyline and Bresenham rasterization in this
/// frame (canvas coordinates), `junctions[j]` junction `j`'s pixel in this
/// frame.
pub fn downsample_lines(
    features: &FeatureSet,
    references: &[Vec<Point>],
    bresenham: &[RasterLine],
    junctions: &[Pixel],
) -> Vec<RasterLine> {
    features
        .lines
        .iter()
        .zip(references.iter().zip(bresenham))
        .map(|(line, (reference, raster))| {
            let fixed: Vec<Pixel> = line
                .start_junction
                .iter()
                .chain(line.end_junction.iter())
                .chain(line.through_junctions.iter().map(|(_, j)| j))
                .filter_map(|&j| junctions.get(j).copied())
                .collect();
            downsample_line(reference, raster, &fixed, line.closed)
        })
        .collect()
}
