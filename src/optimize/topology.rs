//! What the optimizer must preserve about each feature line (paper §4.2:
//! "In order to preserve the topology of feature lines, the operators are
//! firstly performed on individual feature lines and then on the junctions"),
//! and the checker that says whether an optimized frame still has it.
//!
//! [`Topology`] is read once from the source's [`FeatureSet`]: per line,
//! whether it is closed, which junctions it starts at, ends at and passes
//! through, and its source pixels (to recognise a line whose raster is an
//! exact translation of the artist's drawing). [`LineState`] is one line of
//! one frame under optimization: its pixel path, which path positions are
//! fixed, and the junction pixels it holds.
//!
//! [`check_invariants`] states the guarantees of an optimized frame: every
//! line is one 8-connected path (consecutive pixels are 8-neighbours, the
//! last touches the first for a closed line) that repeats no pixel except
//! its own junction pixels (a loop back to a junction); it starts / ends / passes through exactly
//! the junctions it does in the source, at that frame's junction pixels, and
//! holds no other junction's pixel; and the lines of the frame are one pixel
//! wide: no 2×2 block of line pixels, counting all lines together.

use std::collections::BTreeSet;

use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::raster::FrameLines;

/// The fixed structure of one feature line.
#[derive(Clone, Debug, PartialEq)]
pub struct LineTopology {
    pub closed: bool,
    pub start_junction: Option<usize>,
    pub end_junction: Option<usize>,
    /// Junctions passed through, in path order.
    pub through_junctions: Vec<usize>,
    /// The line's pixels in the source, in path order.
    pub source_pixels: Vec<Pixel>,
}

impl LineTopology {
    /// Every junction the line holds, in path order (start, through, end).
    pub fn junctions(&self) -> impl Iterator<Item = usize> + '_ {
        self.start_junction
            .into_iter()
            .chain(self.through_junctions.iter().copied())
            .chain(self.end_junction)
    }
}

/// The fixed structure of all lines of a sprite.
#[derive(Clone, Debug, PartialEq)]
pub struct Topology {
    pub lines: Vec<LineTopology>,
    pub junction_count: usize,
}

impl Topology {
    pub fn new(features: &FeatureSet) -> Self {
        Topology {
            lines: features
                .lines
                .iter()
                .map(|l| LineTopology {
                    closed: l.closed,
                    start_junction: l.start_junction,
                    end_junction: l.end_junction,
                    through_junctions: l.through_junctions.iter().map(|t| t.1).collect(),
                    source_pixels: l.pixels.clone(),
                })
                .collect(),
            junction_count: features.junctions.len(),
        }
    }

    /// Lines that hold junction `j` (each once, in line order).
    pub fn lines_at(&self, j: usize) -> Vec<usize> {
        (0..self.lines.len())
            .filter(|&m| self.lines[m].junctions().any(|k| k == j))
            .collect()
    }
}

/// One line of one frame under optimization.
#[derive(Clone, Debug, PartialEq)]
pub struct LineState {
    pub pixels: Vec<Pixel>,
    /// Same length as `pixels`: true where the pixel may not move (both
    /// ends of an open line, and every junction pixel).
    pub fixed: Vec<bool>,
    pub closed: bool,
    /// The junction pixels this line holds (start, through, end), for the
    /// junction-neighbourhood contact rule.
    pub junction_pixels: Vec<Pixel>,
    /// True when the line must not change at all: its initial raster is an
    /// exact integer translation of the source line (see the module doc of
    /// [`super`]), or its junctions could not be found on it.
    pub frozen: bool,
}

impl LineState {
    /// The state of line `topo` with initial pixels `pixels` in a frame
    /// whose junction pixels are `junctions`.
    pub fn new(topo: &LineTopology, pixels: &[Pixel], junctions: &[Pixel]) -> Self {
        let n = pixels.len();
        let mut fixed = vec![false; n];
        let mut frozen = false;
        if !topo.closed && n > 0 {
            fixed[0] = true;
            fixed[n - 1] = true;
        }
        let mut from = usize::from(!topo.closed);
        for &j in &topo.through_junctions {
            let Some(&jp) = junctions.get(j) else {
                frozen = true;
                continue;
            };
            match pixels[from.min(n)..].iter().position(|&p| p == jp) {
                Some(k) => {
                    fixed[from + k] = true;
                    from += k + 1;
                }
                None => frozen = true,
            }
        }
        let junction_pixels: Vec<Pixel> = topo
            .junctions()
            .filter_map(|j| junctions.get(j).copied())
            .collect();
        // The artist's own drawing, moved by a whole number of pixels.
        let src = &topo.source_pixels;
        if !src.is_empty() && src.len() == n {
            let (dx, dy) = (pixels[0].x - src[0].x, pixels[0].y - src[0].y);
            if src.iter().zip(pixels).all(|(s, p)| s.offset(dx, dy) == *p) {
                frozen = true;
            }
        }
        if n < 2 {
            frozen = true;
        }
        LineState {
            pixels: pixels.to_vec(),
            fixed,
            closed: topo.closed,
            junction_pixels,
            frozen,
        }
    }
}

/// A vertex of a line's reference where the polyline turns by more than
/// this (radians) is a *tip*: a wing's point, a tail's end, the corner of an
/// ear. See [`LineState::pin_tips`].
pub const TIP_TURN: f64 = 100.0 * std::f64::consts::PI / 180.0;

/// The box `(left, top, right, bottom)` of every vertex of a frame's
/// references: how far the lines reach. `None` without vertices.
pub fn reach(references: &[Vec<Point>]) -> Option<(f64, f64, f64, f64)> {
    references.iter().flatten().fold(None, |b, p| {
        let (l, t, r, bo) = b.unwrap_or((p.x, p.y, p.x, p.y));
        Some((l.min(p.x), t.min(p.y), r.max(p.x), bo.max(p.y)))
    })
}

impl LineState {
    /// Fixes the pixel of every *tip* of `reference` (a vertex where the
    /// deformed polyline turns by more than [`TIP_TURN`]) that the path
    /// holds, as a free line end is fixed. The metrics of eq. 6 read a sharp
    /// point as a spike to cut (`E_qs`) or a pixel that covers little of the
    /// line (`E_sc` divides by the pixel count), and trimming it one pixel at
    /// a time shortens a wing or a tail: the sprite comes out smaller than
    /// its anchors say (issue 17: up to 2.7 px under a squash).
    pub fn pin_tips(&mut self, reference: &[Point], reach: Option<(f64, f64, f64, f64)>) {
        if self.frozen {
            return;
        }
        let n = reference.len();
        if n < 3 {
            return;
        }
        let closed = self.closed && n >= 4 && reference[0] == reference[n - 1];
        let (first, last) = if closed { (0, n - 1) } else { (1, n - 1) };
        for i in first..last {
            let prev = if i == 0 {
                reference[n - 2]
            } else {
                reference[i - 1]
            };
            let next = reference[i + 1];
            let (a, b) = (reference[i] - prev, next - reference[i]);
            if a.length() < 1e-9 || b.length() < 1e-9 {
                continue;
            }
            let turn = a.cross(b).atan2(a.dot(b)).abs();
            let v = reference[i];
            let outermost = reach.is_some_and(|(l, t, r, b)| {
                v.x - l < 0.5 || r - v.x < 0.5 || v.y - t < 0.5 || b - v.y < 0.5
            });
            if turn <= TIP_TURN && !outermost {
                continue;
            }
            let tip = v.to_pixel();
            if let Some(k) = self.pixels.iter().position(|&p| p == tip) {
                self.fixed[k] = true;
            }
        }
    }
}

/// Checks an optimized frame against the source's line structure (module
/// doc). Returns the first violation.
pub fn check_invariants(frame: &FrameLines, topology: &Topology) -> Result<(), String> {
    if frame.lines.len() != topology.lines.len() {
        return Err(format!(
            "{} lines, the source has {}",
            frame.lines.len(),
            topology.lines.len()
        ));
    }
    if frame.junctions.len() != topology.junction_count {
        return Err(format!(
            "{} junctions, the source has {}",
            frame.junctions.len(),
            topology.junction_count
        ));
    }
    let mut all: BTreeSet<Pixel> = BTreeSet::new();
    for (m, (line, topo)) in frame.lines.iter().zip(&topology.lines).enumerate() {
        let p = &line.pixels;
        if line.colours.len() != p.len() {
            return Err(format!(
                "line {m}: {} colours for {} pixels",
                line.colours.len(),
                p.len()
            ));
        }
        let min_len = if topo.closed { 3 } else { 2 };
        if p.len() < min_len {
            return Err(format!("line {m} has {} pixels", p.len()));
        }
        for (i, w) in p.windows(2).enumerate() {
            if !w[0].is_8_neighbour(w[1]) {
                return Err(format!("line {m} breaks between pixels {i} and {}", i + 1));
            }
        }
        if topo.closed && !p[p.len() - 1].is_8_neighbour(p[0]) {
            return Err(format!("closed line {m} does not close"));
        }
        let jp = |j: usize| frame.junctions.get(j).copied();
        let own_pixels: Vec<Pixel> = topo.junctions().filter_map(jp).collect();
        let mut seen: BTreeSet<Pixel> = BTreeSet::new();
        for q in p {
            if !seen.insert(*q) && !own_pixels.contains(q) {
                return Err(format!("line {m} repeats pixel {q:?}"));
            }
        }
        if let Some(j) = topo.start_junction
            && jp(j) != Some(p[0])
        {
            return Err(format!("line {m} does not start at junction {j}"));
        }
        if let Some(j) = topo.end_junction
            && jp(j) != Some(p[p.len() - 1])
        {
            return Err(format!("line {m} does not end at junction {j}"));
        }
        let mut from = usize::from(!topo.closed);
        for &j in &topo.through_junctions {
            let Some(q) = jp(j) else {
                return Err(format!("line {m}: junction {j} missing"));
            };
            match p[from.min(p.len())..].iter().position(|&r| r == q) {
                Some(k) => from += k + 1,
                None => return Err(format!("line {m} does not pass through junction {j}")),
            }
        }
        let own: BTreeSet<usize> = topo.junctions().collect();
        for (j, q) in frame.junctions.iter().enumerate() {
            if !own.contains(&j) && seen.contains(q) {
                return Err(format!(
                    "line {m} holds junction {j}, which it does not in the source"
                ));
            }
        }
        all.extend(seen);
    }
    for q in &all {
        if all.contains(&q.offset(1, 0))
            && all.contains(&q.offset(0, 1))
            && all.contains(&q.offset(1, 1))
        {
            return Err(format!("2×2 block of line pixels at {q:?}"));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An open, free line along `pixels`: only its two ends fixed.
    fn open_line(pixels: Vec<Pixel>) -> LineState {
        let n = pixels.len();
        let mut fixed = vec![false; n];
        fixed[0] = true;
        fixed[n - 1] = true;
        LineState {
            pixels,
            fixed,
            closed: false,
            junction_pixels: Vec::new(),
            frozen: false,
        }
    }

    /// An open line along a "V": down-right from (0, 0) to the tip (4, 4),
    /// then up-right to (8, 0), rasterized on the diagonals.
    fn vee() -> (LineState, Vec<Point>) {
        let pixels = (0..=8)
            .map(|x| Pixel::new(x, if x <= 4 { x } else { 8 - x }))
            .collect();
        let reference = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 2.1),
            Point::new(4.0, 4.0),
            Point::new(8.0, 0.0),
        ];
        (open_line(pixels), reference)
    }

    /// A narrow "V" whose reference turns by about 127° at (2, 4).
    fn sharp_vee() -> (LineState, Vec<Point>) {
        let pixels = [
            (0, 0),
            (1, 1),
            (1, 2),
            (2, 3),
            (2, 4),
            (3, 3),
            (3, 2),
            (4, 1),
            (4, 0),
        ]
        .iter()
        .map(|&(x, y)| Pixel::new(x, y))
        .collect();
        let reference = vec![
            Point::new(0.0, 0.0),
            Point::new(2.0, 4.0),
            Point::new(4.0, 0.0),
        ];
        (open_line(pixels), reference)
    }

    fn pinned(state: &LineState) -> Vec<usize> {
        (0..state.fixed.len()).filter(|&i| state.fixed[i]).collect()
    }

    #[test]
    fn a_sharp_turn_of_the_reference_pins_its_pixel_and_a_gentle_one_does_not() {
        let (mut state, reference) = sharp_vee();
        state.pin_tips(&reference, None);
        assert_eq!(pinned(&state), vec![0, 4, 8]);
        // the wide V turns by 90°, under TIP_TURN: only its ends are fixed
        let (mut state, reference) = vee();
        state.pin_tips(&reference, None);
        assert_eq!(pinned(&state), vec![0, 8]);
    }

    #[test]
    fn with_a_reach_the_outermost_vertex_is_pinned_too() {
        let (mut state, reference) = vee();
        // the box of all lines of the frame: this line's tip is its bottom
        state.pin_tips(&reference, Some((-3.0, -2.0, 12.0, 4.2)));
        assert_eq!(pinned(&state), vec![0, 4, 8]);
        // a box that reaches further: nothing of this line is outermost
        let (mut state, reference) = vee();
        state.pin_tips(&reference, Some((-3.0, -2.0, 12.0, 6.0)));
        assert_eq!(state.fixed.iter().filter(|f| **f).count(), 2);
    }

    #[test]
    fn a_frozen_line_is_left_alone() {
        let (mut state, reference) = sharp_vee();
        state.frozen = true;
        state.pin_tips(&reference, Some((0.0, 0.0, 8.0, 4.0)));
        assert_eq!(state.fixed.iter().filter(|f| **f).count(), 2);
    }

    #[test]
    fn the_reach_is_the_box_of_every_vertex() {
        let refs = vec![
            vec![Point::new(1.0, 2.0), Point::new(-1.5, 3.0)],
            vec![],
            vec![Point::new(4.0, -2.0)],
        ];
        assert_eq!(reach(&refs), Some((-1.5, -2.0, 4.0, 3.0)));
        assert_eq!(reach(&[]), None);
    }
}
