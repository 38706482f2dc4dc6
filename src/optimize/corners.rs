//! Staircase "L" corners cut from the optimized lines of a scaled frame
//! (issue 17, `"deformation": "stretch"`).
//!
//! An *L corner* is a line pixel `p` with a line pixel beside it and one
//! above or below it while the pixel that would close the 2×2 square is no
//! line pixel: `p` could be removed and the line would stay 8-connected
//! through the diagonal step. Pixel artists avoid such pixels (they thicken
//! a line, paper §5.1 counts them), and the optimizer never *makes* one
//! inside a line ([`super::operators`], rule 2), but the objective of eq. 6
//! has no term for them: a corner already in the initial Bresenham raster
//! (where a deformed polyline turns at a vertex), at a pinned tip
//! ([`super::LineState::pin_tips`]), or where squashed lines meet near a
//! junction stays whenever deleting it does not lower `E(s_n)`. Under a
//! squash these are many more than in the source (lines 0.7× apart bunch
//! up), so after the optimization of a stretch tween each frame's lines
//! get one deterministic clean-up, [`trim_corners`]:
//!
//! - a line pixel `p` that is an L corner of the frame's line pixels (all
//!   lines together) is deleted from its line when it is *free* (not a line
//!   end, not a junction pixel), held by that line only, its path
//!   neighbours touch each other (so the line stays one 8-connected path:
//!   the paper's *delete* operator, Fig. 10), and the line is not *frozen*
//!   (its raster is the artist's own drawing moved by whole pixels, see
//!   [`super`]): rest poses and integer translations are untouched;
//! - deleting a pixel never moves a line's box (the two pixels beside it
//!   hold its row and column), so the reach the pins keep is kept.
//!
//! The pass repeats until nothing is cut (a cut can expose another corner)
//! and scans in line and path order, so the result depends on the input
//! only. Deleting pixels never makes a 2×2 block, never makes lines touch
//! in new ways and keeps every junction where it is: the frame still passes
//! [`super::check_invariants`]. The pipeline runs it after the refinement
//! sweep, under `"deformation": "stretch"` only (rigid requests are
//! unchanged byte for byte).
//!
//! Measured (`pixtween quality /work/shared/sprites`, 23 sprites, 7
//! frames; L corners Σ of `optimized`, nearest in brackets): squash 1.3×
//! 0.7× 2170 → 1529 (1769), grow 1.5× 2248 → 1586 (2384); broken outlines
//! stay 0, the final size error is unchanged (1.4 / 1.0 px), outline
//! flicker of the squash 3272 → 3343 (a corner is cut frame by frame).
//! Rejected: keeping a corner whose source point lies within one source
//! pixel of an L corner of the source (the artist's own, e.g. a
//! 4-connected staircase): squash 2037, grow 2159; within the same source
//! pixel only: 1922 and 2130. Most corners of a scaled frame land near one
//! of the source's, so such a rule keeps nearly all of them; the source's
//! 4-connected staircases are drawn 8-connected once the art is scaled
//! (the rest pose keeps them: its lines are frozen).

use std::collections::HashMap;

use crate::geom::Pixel;
use crate::raster::FrameLines;

use super::topology::{LineState, Topology};

/// The four diagonal directions of an L corner's closing pixel.
const DIAGONALS: [(i32, i32); 4] = [(1, 1), (1, -1), (-1, 1), (-1, -1)];

/// True when `p` is an L corner of the pixels `on` says are set.
pub fn is_l_corner(p: Pixel, on: &impl Fn(Pixel) -> bool) -> bool {
    on(p)
        && DIAGONALS
            .iter()
            .any(|&(dx, dy)| on(p.offset(dx, 0)) && on(p.offset(0, dy)) && !on(p.offset(dx, dy)))
}

/// Cuts the L corners of one frame's lines (module doc). Returns the
/// number of pixels cut.
pub fn trim_corners(frame: &mut FrameLines, topology: &Topology) -> usize {
    let frozen: Vec<bool> = (frame.lines.iter().zip(&topology.lines))
        .map(|(l, t)| LineState::new(t, &l.pixels, &frame.junctions).frozen)
        .collect();
    let mut cut = 0;
    loop {
        let mut count: HashMap<Pixel, u32> = HashMap::new();
        for l in &frame.lines {
            for p in &l.pixels {
                *count.entry(*p).or_default() += 1;
            }
        }
        let on = |p: Pixel| count.contains_key(&p);
        let mut found = None;
        'lines: for (m, (line, topo)) in frame.lines.iter().zip(&topology.lines).enumerate() {
            if frozen[m] {
                continue;
            }
            let n = line.pixels.len();
            if n < if topo.closed { 5 } else { 3 } {
                continue;
            }
            for i in 0..n {
                let p = line.pixels[i];
                let (prev, next) = match (i, topo.closed) {
                    (0, false) => continue,
                    (k, false) if k + 1 == n => continue,
                    (0, true) => (line.pixels[n - 1], line.pixels[1]),
                    (k, true) if k + 1 == n => (line.pixels[k - 1], line.pixels[0]),
                    (k, _) => (line.pixels[k - 1], line.pixels[k + 1]),
                };
                if frame.junctions.contains(&p)
                    || count.get(&p) != Some(&1)
                    || !prev.is_8_neighbour(next)
                    || !is_l_corner(p, &on)
                {
                    continue;
                }
                found = Some((m, i));
                break 'lines;
            }
        }
        let Some((m, i)) = found else {
            return cut;
        };
        frame.lines[m].pixels.remove(i);
        frame.lines[m].colours.remove(i);
        cut += 1;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::raster::bresenham::RasterLine;

    #[test]
    fn l_corner_needs_both_arms_and_an_open_diagonal() {
        let set = [Pixel::new(0, 0), Pixel::new(1, 0), Pixel::new(1, 1)];
        let on = |p: Pixel| set.contains(&p);
        assert!(is_l_corner(Pixel::new(1, 0), &on));
        assert!(!is_l_corner(Pixel::new(0, 0), &on));
        assert!(!is_l_corner(Pixel::new(1, 1), &on));
        let block = [
            Pixel::new(0, 0),
            Pixel::new(1, 0),
            Pixel::new(0, 1),
            Pixel::new(1, 1),
        ];
        let on = |p: Pixel| block.contains(&p);
        assert!(!is_l_corner(Pixel::new(0, 0), &on));
    }

    fn px(v: &[(i32, i32)]) -> Vec<Pixel> {
        v.iter().map(|&(x, y)| Pixel::new(x, y)).collect()
    }

    fn topo(source: Vec<Pixel>) -> super::super::topology::LineTopology {
        super::super::topology::LineTopology {
            closed: false,
            start_junction: None,
            end_junction: None,
            through_junctions: Vec::new(),
            source_pixels: source,
        }
    }

    #[test]
    fn cuts_the_corners_of_a_redrawn_line_not_of_the_artists_own() {
        let stair = px(&[(0, 0), (1, 0), (2, 0), (2, 1), (3, 2), (4, 2), (4, 3)]);
        // Line 0 is a redrawn line (its source has another length); line 1
        // is the artist's drawing moved by (0, 6): frozen.
        let moved: Vec<Pixel> = stair.iter().map(|p| p.offset(0, 6)).collect();
        let topology = Topology {
            lines: vec![topo(px(&[(0, 0), (5, 5)])), topo(stair.clone())],
            junction_count: 0,
        };
        let line = |p: &[Pixel]| RasterLine {
            pixels: p.to_vec(),
            colours: vec![[0, 0, 0, 255]; p.len()],
        };
        let mut frame = FrameLines {
            lines: vec![line(&stair), line(&moved)],
            references: vec![Vec::new(), Vec::new()],
            junctions: Vec::new(),
        };
        // (2, 0) and (4, 2) are L corners; the ends stay.
        assert_eq!(trim_corners(&mut frame, &topology), 2);
        assert_eq!(
            frame.lines[0].pixels,
            px(&[(0, 0), (1, 0), (2, 1), (3, 2), (4, 3)])
        );
        assert_eq!(frame.lines[0].colours.len(), 5);
        assert_eq!(frame.lines[1].pixels, moved);
        super::super::check_invariants(&frame, &topology).expect("still a clean line");
    }
}
