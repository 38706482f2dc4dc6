//! Method `optimized`: the pixels a moved line left take the colour of
//! their own side (paper §3: "a simple nearest neighbor color interpolation
//! based on the warped pixel art image", applied after the §4 optimization).
//!
//! The fill of a frame ([`super::sample::fill_without_lines`])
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
//! the other side of it. So [`settle_vacated`] looks again at the
//! *unsettled* pixels: the vacated ones and every non-line pixel within one
//! pixel (Chebyshev) of a changed pixel (vacated, or newly on a line); all
//! other non-line pixels are *settled*. It works in two steps:
//!
//! 1. **Keep.** An unsettled pixel on neither line (not vacated) that
//!    reaches a settled pixel by 4-connected steps through pixels on
//!    neither the initial nor the optimized lines is on the same side of
//!    both (8-connected lines stop 4-connected steps), so its sample is
//!    right and is kept; it becomes settled. Without this step a pixel next
//!    to a moved line would take the colour of whatever settled pixel is
//!    nearest, and a dark area (a visor, an eye) one pixel from a line that
//!    moved would grow into the gap between them and merge with the line.
//! 2. **Recolour.** Every pixel still unsettled (vacated, or enclosed
//!    between the initial and the optimized line: it changed sides) takes
//!    the colour of the nearest settled pixel that it reaches by
//!    4-connected steps through non-line pixels of the optimized frame:
//!    the optimized lines are 8-connected, so such steps never cross a
//!    line, and the colour comes from the pixel's own side.
//!
//! 3. **Closed regions.** A region closed off by lines in which every pixel
//!    is unsettled (a narrow part, such as an ear, whose outline moved) has
//!    no settled pixel to learn from: there its opaque samples on neither
//!    line colour its vacated and transparent pixels the same way, so an
//!    outline moved outwards leaves no transparent hole inside it.
//!
//! All steps are breadth-first searches from all settled pixels at once
//! (sources in row-major order, neighbours east, south, west, north), so
//! ties are broken the same way on every run. An unsettled pixel that
//! reaches no settled pixel keeps its sample. Away from moved lines nothing
//! changes.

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
    if !any_vacated {
        return;
    }
    let neighbours = |i: usize| {
        let (x, y) = (i % w, i / w);
        [
            (x + 1 < w).then(|| i + 1),
            (y + 1 < h).then(|| i + w),
            (x > 0).then(|| i - 1),
            (y > 0).then(|| i - w),
        ]
        .into_iter()
        .flatten()
    };
    // Step 1: unsettled pixels on neither line that reach a settled pixel
    // without crossing either line keep their sample.
    let mut queue: VecDeque<usize> = (0..w * h).filter(|&i| state[i] == 0).collect();
    while let Some(i) = queue.pop_front() {
        for j in neighbours(i) {
            if state[j] == 1 && !on_initial[j] {
                state[j] = 0;
                queue.push_back(j);
            }
        }
    }
    // Step 2: the rest take the colour of the nearest settled pixel.
    let queue: VecDeque<usize> = (0..w * h).filter(|&i| state[i] == 0).collect();
    let pixels = image.pixels_mut();
    spread_colours(queue, &mut state, pixels, neighbours);
    // Step 3: a region closed off by lines that holds no settled pixel (a
    // narrow part, such as an ear, whose outline moved): its opaque samples
    // on neither line colour its vacated and transparent pixels.
    let queue: VecDeque<usize> = (0..w * h)
        .filter(|&i| state[i] == 1 && !on_initial[i] && crate::raster::is_opaque(pixels[i]))
        .collect();
    for &i in &queue {
        state[i] = 0;
    }
    spread_colours(queue, &mut state, pixels, neighbours);
}

/// Breadth-first from the settled pixels in `queue`: every unsettled
/// neighbour (`state` 1) is settled (0) with the colour of the pixel it was
/// reached from, so each takes the colour of its nearest source.
fn spread_colours<I: Iterator<Item = usize>>(
    mut queue: VecDeque<usize>,
    state: &mut [u8],
    pixels: &mut [crate::raster::Rgba],
    neighbours: impl Fn(usize) -> I,
) {
    while let Some(i) = queue.pop_front() {
        for j in neighbours(i) {
            if state[j] == 1 {
                state[j] = 0;
                pixels[j] = pixels[i];
                queue.push_back(j);
            }
        }
    }
}
