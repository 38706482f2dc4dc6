//! Colours between the optimized lines (paper §3: "a simple nearest
//! neighbor color interpolation based on the warped pixel art image").
//!
//! The fill of a frame ([`crate::raster::bresenham::fill_without_lines`])
//! samples the deformed image, and on its own it is consistent with the
//! *initial* lines: the pixels under an initial line sit on the deformed
//! outline itself, where the nearest non-outline source pixel may lie on
//! either side. When the optimizer moves a line pixel, the pixel it leaves
//! (a *vacated* pixel: on an initial line, on no optimized line) shows
//! that ambiguous sample, so a line moved inwards could leave interior
//! colour outside the outline, and one moved outwards a transparent hole
//! inside.
//!
//! A line moved by two pixels also puts a pixel that was never on a line on
//! the other side of it. So [`settle_vacated`] recolours the *unsettled*
//! pixels: the vacated ones and every non-line pixel within one pixel
//! (Chebyshev) of a changed pixel (vacated, or newly on a line). Each takes
//! the colour of the nearest *settled* pixel (every other non-line pixel)
//! that it reaches by 4-connected steps through non-line pixels of the
//! optimized frame: the optimized lines are 8-connected, so such steps
//! never cross a line, and the colour comes from the pixel's own side. One
//! breadth-first search runs from all settled pixels at once (sources in
//! row-major order, neighbours east, south, west, north), so ties are
//! broken the same way on every run. An unsettled pixel that reaches no
//! settled pixel keeps its sample. Away from moved lines nothing changes.

use std::collections::VecDeque;

use crate::raster::Sprite;
use crate::raster::bresenham::RasterLine;

/// Recolours the unsettled pixels of `image` (module doc). `initial` and
/// `optimized` are the frame's lines before and after optimization, in
/// canvas coordinates; `image` is the fill with the optimized lines drawn.
pub fn settle_vacated(image: &mut Sprite, initial: &[RasterLine], optimized: &[RasterLine]) {
    let (w, h) = (image.width() as usize, image.height() as usize);
    // 0 = settled, 1 = unsettled (not yet reached), 2 = optimized line.
    let mut on_initial = vec![false; w * h];
    let mut state = vec![0u8; w * h];
    for l in initial {
        for p in &l.pixels {
            if let Some(i) = image.index(*p) {
                on_initial[i] = true;
            }
        }
    }
    for l in optimized {
        for p in &l.pixels {
            if let Some(i) = image.index(*p) {
                state[i] = 2;
            }
        }
    }
    let mut any_vacated = false;
    for p in image.positions() {
        let Some(i) = image.index(p) else { continue };
        let changed = on_initial[i] != (state[i] == 2);
        if !changed {
            continue;
        }
        any_vacated = true;
        for q in std::iter::once(p).chain(p.neighbours8()) {
            if let Some(j) = image.index(q)
                && state[j] == 0
            {
                state[j] = 1;
            }
        }
    }
    let mut queue: VecDeque<usize> = VecDeque::new();
    for (i, s) in state.iter().enumerate() {
        if *s == 0 {
            queue.push_back(i);
        }
    }
    if !any_vacated {
        return;
    }
    let pixels = image.pixels_mut();
    while let Some(i) = queue.pop_front() {
        let (x, y) = (i % w, i / w);
        let mut visit = |j: usize| {
            if state[j] == 1 {
                state[j] = 0;
                pixels[j] = pixels[i];
                queue.push_back(j);
            }
        };
        if x + 1 < w {
            visit(i + 1);
        }
        if y + 1 < h {
            visit(i + w);
        }
        if x > 0 {
            visit(i - 1);
        }
        if y > 0 {
            visit(i - w);
        }
    }
}
