//! The pixel refinement operators of paper §4.2 (Figure 10) and the rules
//! that keep a line a clean one-pixel path.
//!
//! A line is a path `p[0..n]` of pixels; `prev(i)`/`next(i)` are its path
//! neighbours (cyclic for a closed line). Fixed pixels (both ends of an open
//! line, every junction pixel) never move. The operators, at pixel level:
//!
//! - **delete** `i`: remove a free pixel whose neighbours `prev(i)` and
//!   `next(i)` are 8-adjacent (cuts an "L" corner or a spike tip);
//! - **add** `i, q`: insert a new pixel `q` between `p[i]` and `p[i+1]`,
//!   `q` 8-adjacent to both;
//! - **shift** `i, q`: move a free pixel to one of its 8 neighbours `q` that
//!   is 8-adjacent to `prev(i)` and `next(i)`;
//! - **merge** `i, q`: replace two consecutive free pixels `p[i], p[i+1]` by
//!   one new pixel `q` (8-adjacent or equal to each of them, not one of
//!   them: that would be a delete), 8-adjacent to `prev(i)` and
//!   `next(i+1)`;
//! - **split** `i, q1, q2`: replace a free pixel by two consecutive new
//!   pixels from its 8-neighbourhood, `q1` 8-adjacent to `prev(i)`, `q2` to
//!   `next(i)`, `q1` to `q2`.
//!
//! For a closed line every operator may act across the seam between the
//! last and the first pixel except merge (its two pixels are consecutive in
//! storage order); the seam itself stays where it is.
//!
//! By construction consecutive pixels stay 8-adjacent, so the line stays
//! one 8-connected path attached to its fixed pixels. Each *new* pixel `q`
//! (at position `k` of the new path) must also pass [`Ctx::new_pixel_ok`]:
//!
//! 1. it is inside the frame's working grid;
//! 2. it is not already a pixel of the line, and it touches (8-adjacency)
//!    no pixel of the line but its two path neighbours (cyclically for a
//!    closed line), unless both lie within one pixel (Chebyshev) of one of
//!    the line's junction pixels — the line does not fold onto itself, and
//!    no path neighbour of `q` becomes a staircase "L" corner;
//! 3. it is not a pixel of another line, and it touches no pixel of another
//!    line, except that near a junction (both pixels within one pixel of a
//!    junction pixel this line holds) lines may touch, as they do where they
//!    meet — lines do not touch or overlap in new ways;
//! 4. it completes no 2×2 block of line pixels, counting all lines — the
//!    lines stay one pixel wide;
//! 5. it is not itself redundant: its path neighbours do not touch each
//!    other (except near a junction);
//! 6. it lies on the line's leash ([`super::leash`]): within 1.5 px of the
//!    line's reference, or next to its initial rasterization — a line does
//!    not lag behind its reference over a slow tween.
//!
//! Rules 2 and 5 keep a line *thin*, as pixel artists draw it: no new pixel
//! could be deleted without breaking the line. This matters because eq. 2
//! divides by the pixel count, so a well-covered redundant corner pixel
//! lowers `E_sc`, and without the rule the optimizer would thicken
//! staircases into "L" corners. One consequence: *add* (whose new pixel is
//! always redundant, since `p[i]` and `p[i+1]` touch) only applies within a
//! pixel of a junction; elsewhere lengthening a line goes through *split*.
//!
//! "Other lines" are read from an occupancy grid ([`Grid`], a count of lines
//! per pixel) minus a *baseline* set of pixels of this line that the grid
//! already counts.

use crate::geom::{NEIGHBOURS8, Pixel};

/// Lines per pixel over a rectangle of the canvas.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    origin: Pixel,
    width: i32,
    height: i32,
    counts: Vec<u8>,
}

impl Grid {
    /// An empty grid over `min..=max`.
    pub fn new(min: Pixel, max: Pixel) -> Self {
        let width = (max.x - min.x + 1).max(1);
        let height = (max.y - min.y + 1).max(1);
        Grid {
            origin: min,
            width,
            height,
            counts: vec![0; (width * height) as usize],
        }
    }

    fn index(&self, p: Pixel) -> Option<usize> {
        let (dx, dy) = (p.x - self.origin.x, p.y - self.origin.y);
        (dx >= 0 && dy >= 0 && dx < self.width && dy < self.height)
            .then(|| (dy * self.width + dx) as usize)
    }

    pub fn contains(&self, p: Pixel) -> bool {
        self.index(p).is_some()
    }

    /// Number of lines holding `p` (0 outside the grid).
    pub fn count(&self, p: Pixel) -> u8 {
        self.index(p).map_or(0, |i| self.counts[i])
    }

    /// Adds (or with `remove`, takes away) one line's pixels; a pixel the
    /// path repeats counts once.
    pub fn apply(&mut self, path: &[Pixel], remove: bool) {
        let step = |c: &mut u8| {
            *c = if remove {
                c.saturating_sub(1)
            } else {
                c.saturating_add(1)
            };
        };
        if path.len() <= 24 {
            for (k, &p) in path.iter().enumerate() {
                if path[..k].contains(&p) {
                    continue;
                }
                if let Some(i) = self.index(p) {
                    step(&mut self.counts[i]);
                }
            }
            return;
        }
        // Long paths: the distinct cells by sorting (each distinct pixel
        // still counts once; distinct pixels are distinct cells, so the
        // order does not matter).
        let mut cells: Vec<usize> = path.iter().filter_map(|&p| self.index(p)).collect();
        cells.sort_unstable();
        cells.dedup();
        for i in cells {
            step(&mut self.counts[i]);
        }
    }
}

/// Where a line's own pixels are: the path positions of each pixel over
/// the rectangle of a [`Grid`], so the rule-2 and rule-4 checks of a new
/// pixel look at its nine cells instead of walking the path. Valid for a
/// path that holds each pixel at most twice (a line that loops back to its
/// junction holds that pixel twice; else [`OwnIndex::unique`] is false and
/// the walk is used).
#[derive(Clone, Debug)]
pub struct OwnIndex {
    origin: Pixel,
    width: i32,
    height: i32,
    /// Path positions + 1 of the pixel at each cell, 0 for none.
    cells: Vec<[u32; 2]>,
    /// The pixels set in `cells`, to clear them.
    set: Vec<usize>,
    unique: bool,
}

impl OwnIndex {
    /// An empty index over `grid`'s rectangle.
    pub fn new(grid: &Grid) -> Self {
        OwnIndex {
            origin: grid.origin,
            width: grid.width,
            height: grid.height,
            cells: vec![[0; 2]; grid.counts.len()],
            set: Vec::new(),
            unique: true,
        }
    }

    fn index(&self, p: Pixel) -> Option<usize> {
        let (dx, dy) = (p.x - self.origin.x, p.y - self.origin.y);
        (dx >= 0 && dy >= 0 && dx < self.width && dy < self.height)
            .then(|| (dy * self.width + dx) as usize)
    }

    /// Indexes `path` (the line as it is now).
    pub fn set_path(&mut self, path: &[Pixel]) {
        for &c in &self.set {
            self.cells[c] = [0; 2];
        }
        self.set.clear();
        self.unique = true;
        for (j, &p) in path.iter().enumerate() {
            let Some(c) = self.index(p) else {
                self.unique = false;
                continue;
            };
            let cell = &mut self.cells[c];
            if cell[0] == 0 {
                cell[0] = j as u32 + 1;
                self.set.push(c);
            } else if cell[1] == 0 {
                cell[1] = j as u32 + 1;
            } else {
                self.unique = false;
            }
        }
    }

    /// Whether every position of the indexed path is in `cells`.
    pub fn unique(&self) -> bool {
        self.unique
    }

    /// The path positions of the pixel at `p` (`usize::MAX` for none).
    fn at(&self, p: Pixel) -> [usize; 2] {
        let cell = self.index(p).map_or([0; 2], |c| self.cells[c]);
        cell.map(|j| j.checked_sub(1).map_or(usize::MAX, |j| j as usize))
    }
}

/// One refinement operator (module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Op {
    Delete(usize),
    Shift(usize, Pixel),
    Add(usize, Pixel),
    Merge(usize, Pixel),
    Split(usize, Pixel, Pixel),
}

impl Op {
    /// The path position the operator acts at.
    pub fn index(&self) -> usize {
        match *self {
            Op::Delete(i)
            | Op::Shift(i, _)
            | Op::Add(i, _)
            | Op::Merge(i, _)
            | Op::Split(i, ..) => i,
        }
    }

    /// Writes the new path into `out` and returns the new pixels with their
    /// positions in it (at most two).
    pub fn apply(&self, path: &[Pixel], out: &mut Vec<Pixel>) -> [Option<(usize, Pixel)>; 2] {
        out.clear();
        let n = path.len();
        match *self {
            Op::Delete(i) => {
                out.extend_from_slice(&path[..i]);
                out.extend_from_slice(&path[i + 1..]);
                [None, None]
            }
            Op::Shift(i, q) => {
                out.extend_from_slice(path);
                out[i] = q;
                [Some((i, q)), None]
            }
            Op::Add(i, q) => {
                out.extend_from_slice(&path[..=i]);
                out.push(q);
                out.extend_from_slice(&path[i + 1..]);
                [Some((i + 1, q)), None]
            }
            Op::Merge(i, q) => {
                out.extend_from_slice(&path[..i]);
                out.push(q);
                out.extend_from_slice(&path[(i + 2).min(n)..]);
                [Some((i, q)), None]
            }
            Op::Split(i, q1, q2) => {
                out.extend_from_slice(&path[..i]);
                out.push(q1);
                out.push(q2);
                out.extend_from_slice(&path[i + 1..]);
                [Some((i, q1)), Some((i + 1, q2))]
            }
        }
    }

    /// Where its new pixels go on a path of `n` pixels; `None` for a
    /// delete, which adds none.
    #[inline]
    fn insertion(&self, n: usize) -> Option<Insertion> {
        let (at, removed, pixels) = match *self {
            Op::Delete(_) => return None,
            Op::Shift(i, q) => (i, 1, [Some(q), None]),
            Op::Add(i, q) => (i + 1, 0, [Some(q), None]),
            Op::Merge(i, q) => (i, 2, [Some(q), None]),
            Op::Split(i, q1, q2) => (i, 1, [Some(q1), Some(q2)]),
        };
        let count = pixels.iter().flatten().count();
        let removed = removed.min(n - at.min(n));
        Some(Insertion {
            at,
            removed,
            pixels,
            count,
            new_len: n + count - removed,
        })
    }

    /// How many pixels the operator adds to the path (negative: removes).
    pub fn len_change(&self) -> isize {
        match self {
            Op::Delete(_) | Op::Merge(..) => -1,
            Op::Shift(..) => 0,
            Op::Add(..) | Op::Split(..) => 1,
        }
    }

    /// This operator after another one acted at path position `at` and
    /// changed the length by `delta`: the same pixels at the shifted
    /// position when it acts well away from `at` (`None` when it is within
    /// three positions, where the path changed around it).
    pub fn moved(&self, at: usize, delta: isize) -> Option<Op> {
        let i = self.index();
        let j = if i + 3 < at {
            i
        } else if i > at + 3 {
            i.checked_add_signed(delta)?
        } else {
            return None;
        };
        Some(match *self {
            Op::Delete(_) => Op::Delete(j),
            Op::Shift(_, q) => Op::Shift(j, q),
            Op::Add(_, q) => Op::Add(j, q),
            Op::Merge(_, q) => Op::Merge(j, q),
            Op::Split(_, q1, q2) => Op::Split(j, q1, q2),
        })
    }

    /// The same change applied to the `fixed` flags of the path (new pixels
    /// are free).
    pub fn apply_fixed(&self, fixed: &mut Vec<bool>) {
        match *self {
            Op::Delete(i) => {
                fixed.remove(i);
            }
            Op::Shift(..) => {}
            Op::Add(i, _) => fixed.insert(i + 1, false),
            Op::Merge(i, _) => {
                fixed.remove(i + 1);
                fixed[i] = false;
            }
            Op::Split(i, ..) => {
                fixed[i] = false;
                fixed.insert(i + 1, false);
            }
        }
    }
}

/// All operators applicable to the path by the adjacency rules alone (not
/// yet checked against [`Ctx::new_pixel_ok`]), in a fixed order: by path
/// position, then delete, shift, add, merge, split, neighbours in
/// [`Pixel::neighbours8`] order.
pub fn candidates(path: &[Pixel], fixed: &[bool], closed: bool, out: &mut Vec<Op>) {
    out.clear();
    push_candidates(path, fixed, closed, 0..path.len(), out);
}

/// The operators of [`candidates`] at the path positions `indices` only
/// (increasing, each `< path.len()`), in the same order: the operators at
/// a position depend on that position's neighbourhood alone.
pub fn candidates_at(
    path: &[Pixel],
    fixed: &[bool],
    closed: bool,
    indices: &[usize],
    out: &mut Vec<Op>,
) {
    out.clear();
    push_candidates(path, fixed, closed, indices.iter().copied(), out);
}

fn push_candidates(
    path: &[Pixel],
    fixed: &[bool],
    closed: bool,
    indices: impl Iterator<Item = usize>,
    out: &mut Vec<Op>,
) {
    let n = path.len();
    if n < 2 {
        return;
    }
    let prev = |i: usize| -> Option<Pixel> {
        if i > 0 {
            Some(path[i - 1])
        } else if closed {
            Some(path[n - 1])
        } else {
            None
        }
    };
    let next = |i: usize| -> Option<Pixel> {
        if i + 1 < n {
            Some(path[i + 1])
        } else if closed {
            Some(path[0])
        } else {
            None
        }
    };
    let adj = |a: Pixel, b: Pixel| a.is_8_neighbour(b);
    let min_len = if closed { 4 } else { 2 };
    for i in indices {
        let p = path[i];
        let free = !fixed[i];
        let (a, b) = (prev(i), next(i));
        if free && let (Some(a), Some(b)) = (a, b) {
            if n > min_len && adj(a, b) {
                out.push(Op::Delete(i));
            }
            for q in p.neighbours8() {
                if q != a && q != b && adj(q, a) && adj(q, b) {
                    out.push(Op::Shift(i, q));
                }
            }
        }
        if let Some(b) = next(i) {
            for q in p.neighbours8() {
                if q != b && adj(q, b) {
                    out.push(Op::Add(i, q));
                }
            }
        }
        if free
            && i + 1 < n
            && !fixed[i + 1]
            && let (Some(a), Some(b)) = (prev(i), next(i + 1))
            && n > min_len
        {
            let r = path[i + 1];
            for q in p.neighbours8() {
                if q != r && q.chebyshev(r) <= 1 && q != a && q != b && adj(q, a) && adj(q, b) {
                    out.push(Op::Merge(i, q));
                }
            }
        }
        if free && let (Some(a), Some(b)) = (a, b) {
            for q1 in p.neighbours8() {
                if q1 == a || !adj(q1, a) {
                    continue;
                }
                for q2 in p.neighbours8() {
                    if q2 != b && q2 != q1 && adj(q2, b) && adj(q1, q2) && q2 != a && q1 != b {
                        out.push(Op::Split(i, q1, q2));
                    }
                }
            }
        }
    }
}

/// The bit of the neighbour at `(dx, dy)` in [`Pixel::neighbours8`] order:
/// E, SE, S, SW, W, NW, N, NE.
fn ring_bit(dx: i32, dy: i32) -> u8 {
    match (dx, dy) {
        (1, 0) => 0,
        (1, 1) => 1,
        (0, 1) => 2,
        (-1, 1) => 3,
        (-1, 0) => 4,
        (-1, -1) => 5,
        (0, -1) => 6,
        _ => 7,
    }
}

/// Rule 4: whether the ring bits `taken` (line pixels around a pixel, in
/// [`Pixel::neighbours8`] order) complete a 2×2 block with it: E,SE,S /
/// S,SW,W / W,NW,N / N,NE,E.
#[inline]
fn completes_block(taken: u8) -> bool {
    let full = |m: u8| taken & m == m;
    full(0b0000_0111) || full(0b0001_1100) || full(0b0111_0000) || full(0b1100_0001)
}

/// Where an operator's new pixels go in the new path (see
/// [`Op::insertion`]).
#[derive(Clone, Copy, Debug)]
struct Insertion {
    /// Position of the first new pixel (and of the first removed one).
    at: usize,
    /// How many pixels of the old path it replaces.
    removed: usize,
    /// The new pixels, in path order, and how many there are.
    pixels: [Option<Pixel>; 2],
    count: usize,
    /// Length of the new path.
    new_len: usize,
}

/// What the legality rules need to know besides the new path.
#[derive(Clone, Copy, Debug)]
pub struct Ctx<'a> {
    /// Lines per pixel, including `baseline`.
    pub grid: &'a Grid,
    /// Pixels of this line that `grid` counts (sorted, deduplicated).
    pub baseline: &'a [Pixel],
    /// Junction pixels this line holds.
    pub junctions: &'a [Pixel],
    pub closed: bool,
    /// A junction pixel being moved by the junction pass: it is shared by
    /// the lines that meet there, so rule 2 and the overlap half of rule 3
    /// do not apply to it (the caller checks it separately).
    pub shared: Option<Pixel>,
    /// Rule 6: the pixels this line may take ([`super::leash`]); `None`
    /// leaves the line unleashed.
    pub leash: Option<&'a super::leash::Leash>,
}

impl Ctx<'_> {
    /// Lines other than this one at `p`.
    pub fn others(&self, p: Pixel) -> u8 {
        let c = self.grid.count(p);
        if c == 0 {
            return 0;
        }
        c - u8::from(self.baseline.binary_search(&p).is_ok())
    }

    fn near_junction(&self, a: Pixel, b: Pixel) -> bool {
        self.junctions
            .iter()
            .any(|j| a.chebyshev(*j) <= 1 && b.chebyshev(*j) <= 1)
    }

    /// Rules 1–5 of the module doc for the new pixel `q` at position `k` of
    /// the new path `path`.
    pub fn new_pixel_ok(&self, path: &[Pixel], k: usize, q: Pixel) -> bool {
        self.new_pixel_ok_with(path, k, q, None)
    }

    /// [`Ctx::new_pixel_ok`] reading rule 3's rings from `rings` where it
    /// holds them (the same answer).
    fn new_pixel_ok_with(
        &self,
        path: &[Pixel],
        k: usize,
        q: Pixel,
        rings: Option<&RingCache>,
    ) -> bool {
        if !self.grid.contains(q) {
            return false;
        }
        let shared = self.shared == Some(q);
        // Rule 6: the line stays on its leash.
        if !shared && self.leash.is_some_and(|l| !l.allows(q)) {
            return false;
        }
        // Rule 5: q itself is not redundant (its path neighbours touch).
        if !shared {
            let at = |i: isize| -> Option<Pixel> {
                let n = path.len() as isize;
                if self.closed {
                    Some(path[i.rem_euclid(n) as usize])
                } else if (0..n).contains(&i) {
                    Some(path[i as usize])
                } else {
                    None
                }
            };
            let k = k as isize;
            if self.redundant(at(k - 1), at(k + 1)) {
                return false;
            }
        }
        // Rule 3 (grid lookups only).
        if !shared && self.others(q) > 0 {
            return false;
        }
        let Some(other_ring) = self.ring(q, rings) else {
            return false;
        };
        // Rule 2, and which ring pixels the line holds, in one pass.
        let n = path.len();
        let mut own_ring = 0u8;
        for (j, &r) in path.iter().enumerate() {
            if j == k || r.chebyshev(q) > 1 {
                continue;
            }
            match self.own_neighbour(q, k, j, r, n, shared) {
                Some(bit) => own_ring |= bit,
                None => return false,
            }
        }
        !completes_block(own_ring | other_ring)
    }

    /// Rule 5 for a new pixel whose path neighbours are `a` and `b`: they
    /// touch each other away from a junction.
    #[inline]
    fn redundant(&self, a: Option<Pixel>, b: Option<Pixel>) -> bool {
        matches!((a, b), (Some(a), Some(b)) if a.is_8_neighbour(b) && !self.near_junction(a, b))
    }

    /// [`Ctx::other_ring`], from `rings` when it holds `q`.
    #[inline]
    fn ring(&self, q: Pixel, rings: Option<&RingCache>) -> Option<u8> {
        match rings.and_then(|r| r.get(q)) {
            Some(v) => v,
            None => self.other_ring(q),
        }
    }

    /// Rule 3's ring around `q`: the neighbours that hold other lines, as
    /// bits in [`Pixel::neighbours8`] order; `None` when one of them is not
    /// near a junction this line holds.
    #[inline]
    fn other_ring(&self, q: Pixel) -> Option<u8> {
        let mut ring = 0u8;
        for (b, &(dx, dy)) in NEIGHBOURS8.iter().enumerate() {
            let r = q.offset(dx, dy);
            if self.others(r) > 0 {
                if !self.near_junction(q, r) {
                    return None;
                }
                ring |= 1 << b;
            }
        }
        Some(ring)
    }

    /// Rule 2 for the line's pixel `r` at position `j` of the new path
    /// (length `len`), within one pixel of the new pixel `q` at position
    /// `k ≠ j`: `None` when it makes `q` illegal, else its ring bit (0 for
    /// `q` itself when `q` is the shared junction pixel).
    #[inline]
    fn own_neighbour(
        &self,
        q: Pixel,
        k: usize,
        j: usize,
        r: Pixel,
        len: usize,
        shared: bool,
    ) -> Option<u8> {
        let (dx, dy) = (r.x - q.x, r.y - q.y);
        if dx == 0 && dy == 0 {
            return shared.then_some(0);
        }
        if !shared {
            let d = j.abs_diff(k);
            let d = if self.closed { d.min(len - d) } else { d };
            if d > 1 && !self.near_junction(q, r) {
                return None;
            }
        }
        Some(1 << ring_bit(dx, dy))
    }

    /// `false` when `op` on `path` certainly fails [`Ctx::op_ok`]: rules 1,
    /// 3 and 5 for each new pixel, read from `path` and the operator
    /// without building the new path (rules 2 and 4 are left to
    /// [`Ctx::op_ok`]). The same tests as [`Ctx::new_pixel_ok`], so
    /// `op_ok` never accepts an operator this rejects.
    pub fn may_be_ok(&self, path: &[Pixel], op: &Op) -> bool {
        self.may_be_ok_with(path, op, None)
    }

    /// [`Ctx::may_be_ok`] reading rule 3's rings from `rings` where it holds
    /// them (the same answer).
    pub fn may_be_ok_with(&self, path: &[Pixel], op: &Op, rings: Option<&RingCache>) -> bool {
        let Some(ins) = op.insertion(path.len()) else {
            return true;
        };
        // Pixel `t` of the new path.
        let new_at = |t: usize| -> Option<Pixel> {
            if t < ins.at {
                path.get(t).copied()
            } else if t < ins.at + ins.count {
                ins.pixels[t - ins.at]
            } else {
                path.get(t - ins.count + ins.removed).copied()
            }
        };
        let neighbour = |k: usize, d: isize| -> Option<Pixel> {
            let t = k as isize + d;
            let len = ins.new_len as isize;
            if self.closed {
                new_at(t.rem_euclid(len) as usize)
            } else if (0..len).contains(&t) {
                new_at(t as usize)
            } else {
                None
            }
        };
        for (off, q) in ins.pixels.iter().enumerate() {
            let Some(q) = *q else { continue };
            let k = ins.at + off;
            if !self.grid.contains(q) {
                return false;
            }
            if self.shared == Some(q) {
                continue;
            }
            if self.redundant(neighbour(k, -1), neighbour(k, 1))
                || self.others(q) > 0
                || self.ring(q, rings).is_none()
            {
                return false;
            }
        }
        true
    }

    /// [`Ctx::op_ok`] of `op` on `path` for an operator that passed
    /// [`Ctx::may_be_ok`], without building the new path: rules 2 and 4
    /// read the line's own pixels from `own`, the index of `path` (which
    /// must be [`OwnIndex::unique`]). The same answer as `op_ok` on the new
    /// path.
    pub fn op_ok_indexed(&self, path: &[Pixel], op: &Op, own: &OwnIndex) -> bool {
        self.op_ok_indexed_with(path, op, own, None)
    }

    /// [`Ctx::op_ok_indexed`] reading rule 3's rings from `rings` where it
    /// holds them (the same answer).
    pub fn op_ok_indexed_with(
        &self,
        path: &[Pixel],
        op: &Op,
        own: &OwnIndex,
        rings: Option<&RingCache>,
    ) -> bool {
        let Some(ins) = op.insertion(path.len()) else {
            return true;
        };
        for (off, q) in ins.pixels.iter().enumerate() {
            let Some(q) = *q else { continue };
            let k = ins.at + off;
            let shared = self.shared == Some(q);
            // The new path's pixels next to q: the old ones that stay (at
            // their new positions) and the other inserted pixel.
            let mut near: [(usize, Pixel); 20] = [(0, q); 20];
            let mut count = 0;
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let r = q.offset(dx, dy);
                    for j in own.at(r) {
                        if j == usize::MAX || (j >= ins.at && j < ins.at + ins.removed) {
                            continue;
                        }
                        let j = if j < ins.at {
                            j
                        } else {
                            j - ins.removed + ins.count
                        };
                        near[count] = (j, r);
                        count += 1;
                    }
                }
            }
            for (o, p) in ins.pixels.iter().enumerate() {
                if let Some(p) = *p
                    && o != off
                    && p.chebyshev(q) <= 1
                {
                    near[count] = (ins.at + o, p);
                    count += 1;
                }
            }
            let mut own_ring = 0u8;
            for &(j, r) in &near[..count] {
                if j == k {
                    continue;
                }
                match self.own_neighbour(q, k, j, r, ins.new_len, shared) {
                    Some(bit) => own_ring |= bit,
                    None => return false,
                }
            }
            // Rule 3's ring (for a shared pixel `may_be_ok` left it out).
            match self.ring(q, rings) {
                Some(other_ring) if !completes_block(own_ring | other_ring) => {}
                _ => return false,
            }
        }
        true
    }

    /// Whether every new pixel of an operator is legal.
    pub fn op_ok(&self, path: &[Pixel], new: &[Option<(usize, Pixel)>; 2]) -> bool {
        self.op_ok_with(path, new, None)
    }

    /// [`Ctx::op_ok`] reading rule 3's rings from `rings` where it holds
    /// them (the same answer).
    pub fn op_ok_with(
        &self,
        path: &[Pixel],
        new: &[Option<(usize, Pixel)>; 2],
        rings: Option<&RingCache>,
    ) -> bool {
        new.iter()
            .flatten()
            .all(|&(k, q)| self.new_pixel_ok_with(path, k, q, rings))
    }
}

/// Rule 3's ring ([`Ctx`]'s `other_ring`: which neighbours of a pixel hold
/// other lines, or `None` when one is not near a junction of this line) of
/// pixels, kept for one greedy run: the other lines, this line's junctions
/// and the grid do not change during it, so a pixel's ring does not either,
/// while the candidates of every step ask again for the same few pixels.
/// [`RingCache::fill`] computes the missing rings before a step's
/// candidates are scored (so scoring, possibly on several threads, only
/// reads it).
#[derive(Clone, Debug)]
pub struct RingCache {
    origin: Pixel,
    width: i32,
    height: i32,
    /// 0: not computed; 1: `None`; `2 + ring`: `Some(ring)`.
    cells: Vec<u16>,
}

impl RingCache {
    /// An empty cache over `grid`'s rectangle.
    pub fn new(grid: &Grid) -> Self {
        RingCache {
            origin: grid.origin,
            width: grid.width,
            height: grid.height,
            cells: vec![0; grid.counts.len()],
        }
    }

    fn index(&self, p: Pixel) -> Option<usize> {
        let (dx, dy) = (p.x - self.origin.x, p.y - self.origin.y);
        (dx >= 0 && dy >= 0 && dx < self.width && dy < self.height)
            .then(|| (dy * self.width + dx) as usize)
    }

    /// The ring of `p` when computed (`Some(None)`: no legal ring).
    #[inline]
    fn get(&self, p: Pixel) -> Option<Option<u8>> {
        match self.cells[self.index(p)?] {
            0 => None,
            1 => Some(None),
            v => Some(Some((v - 2) as u8)),
        }
    }

    /// Computes, with `ctx` (the context of the whole greedy run), the
    /// rings of the new pixels of `ops` on `path` that are not held yet.
    pub fn fill(&mut self, ctx: &Ctx<'_>, path: &[Pixel], ops: &[Op]) {
        for op in ops {
            let Some(ins) = op.insertion(path.len()) else {
                continue;
            };
            for q in ins.pixels.iter().flatten() {
                if let Some(i) = self.index(*q)
                    && self.cells[i] == 0
                {
                    self.cells[i] = ctx.other_ring(*q).map_or(1, |r| u16::from(r) + 2);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random 8-connected walk (it may touch or cross itself).
    fn walk(n: usize, next: &mut impl FnMut(u64) -> u64) -> Vec<Pixel> {
        let mut p = vec![Pixel::new(8, 8)];
        for _ in 1..n {
            let l = p[p.len() - 1];
            let d = [(1, 0), (1, 1), (0, 1), (1, -1), (-1, 1), (0, -1)][next(6) as usize];
            p.push(l.offset(d.0, d.1));
        }
        p
    }

    #[test]
    fn the_pre_check_never_refuses_a_legal_operator() {
        let mut next = crate::optimize::test_rng(11);
        let (mut checked, mut refused) = (0, 0);
        for case in 0..300 {
            let path = walk(3 + next(20) as usize, &mut next);
            let closed = case % 7 == 0 && path.len() > 4;
            let mut fixed = vec![false; path.len()];
            fixed[0] = true;
            let last = path.len() - 1;
            fixed[last] = true;
            let mut grid = Grid::new(Pixel::new(0, 0), Pixel::new(30, 30));
            grid.apply(&path, false);
            let other = walk(2 + next(8) as usize, &mut next);
            grid.apply(&other, false);
            let junctions = if case % 3 == 0 { vec![path[0]] } else { vec![] };
            let mut base = path.clone();
            base.sort_unstable();
            base.dedup();
            let shared = (case % 5 == 0).then_some(path[0]);
            let ctx = Ctx {
                grid: &grid,
                baseline: &base,
                junctions: &junctions,
                closed,
                shared,
                leash: None,
            };
            let mut ops = Vec::new();
            candidates(&path, &fixed, closed, &mut ops);
            let mut buf = Vec::new();
            for op in &ops {
                let new = op.apply(&path, &mut buf);
                let ok = ctx.op_ok(&buf, &new);
                let may = ctx.may_be_ok(&path, op);
                assert!(!ok || may, "{op:?} on {path:?} refused but legal");
                checked += 1;
                refused += usize::from(!may);
            }
        }
        // The check is not vacuous: it refuses a good share.
        assert!(refused * 4 > checked, "{refused} of {checked}");
    }

    #[test]
    fn the_indexed_check_agrees_with_the_path_walk() {
        let mut next = crate::optimize::test_rng(23);
        let (mut agreed, mut legal) = (0, 0);
        for case in 0..400 {
            let path = walk(3 + next(24) as usize, &mut next);
            let closed = case % 6 == 0 && path.len() > 4;
            let mut fixed = vec![false; path.len()];
            fixed[0] = true;
            let last = path.len() - 1;
            fixed[last] = true;
            let mut grid = Grid::new(Pixel::new(-2, -2), Pixel::new(34, 34));
            let other = walk(2 + next(8) as usize, &mut next);
            grid.apply(&other, false);
            let junctions = if case % 3 == 0 { vec![path[0]] } else { vec![] };
            let shared = (case % 5 == 0).then_some(path[0]);
            let ctx = Ctx {
                grid: &grid,
                baseline: &[],
                junctions: &junctions,
                closed,
                shared,
                leash: None,
            };
            let mut own = OwnIndex::new(&grid);
            own.set_path(&path);
            if !own.unique() {
                continue;
            }
            let mut ops = Vec::new();
            candidates(&path, &fixed, closed, &mut ops);
            let mut buf = Vec::new();
            for op in &ops {
                if !ctx.may_be_ok(&path, op) {
                    continue;
                }
                let new = op.apply(&path, &mut buf);
                let walked = ctx.op_ok(&buf, &new);
                assert_eq!(
                    ctx.op_ok_indexed(&path, op, &own),
                    walked,
                    "{op:?} on {path:?} (closed {closed})"
                );
                agreed += 1;
                legal += usize::from(walked);
            }
        }
        assert!(
            agreed > 1000 && legal > 200 && legal < agreed,
            "{legal} of {agreed}"
        );
    }

    #[test]
    fn windowed_candidates_are_the_filtered_full_list() {
        let mut next = crate::optimize::test_rng(5);
        for case in 0..100 {
            let path = walk(2 + next(16) as usize, &mut next);
            let closed = case % 4 == 0 && path.len() > 4;
            let fixed: Vec<bool> = (0..path.len()).map(|_| next(5) == 0).collect();
            let mut all = Vec::new();
            candidates(&path, &fixed, closed, &mut all);
            let indices: Vec<usize> = (0..path.len()).filter(|_| next(2) == 0).collect();
            let mut some = Vec::new();
            candidates_at(&path, &fixed, closed, &indices, &mut some);
            all.retain(|op| indices.contains(&op.index()));
            assert_eq!(some, all);
        }
    }

    #[test]
    fn a_moved_operator_acts_on_the_same_pixels_after_a_change_elsewhere() {
        let mut next = crate::optimize::test_rng(9);
        for _ in 0..200 {
            let path = walk(12 + next(12) as usize, &mut next);
            let fixed = vec![false; path.len()];
            let mut ops = Vec::new();
            candidates(&path, &fixed, false, &mut ops);
            if ops.len() < 2 {
                continue;
            }
            let first = ops[next(ops.len() as u64) as usize];
            let second = ops[next(ops.len() as u64) as usize];
            let mut after = Vec::new();
            first.apply(&path, &mut after);
            let delta = after.len() as isize - path.len() as isize;
            assert_eq!(delta, first.len_change());
            match second.moved(first.index(), delta) {
                Some(m) => {
                    assert!(second.index().abs_diff(first.index()) > 3);
                    assert_eq!(after[m.index()], path[second.index()]);
                    assert_eq!(std::mem::discriminant(&m), std::mem::discriminant(&second));
                }
                None => assert!(second.index().abs_diff(first.index()) <= 3),
            }
        }
    }
}
