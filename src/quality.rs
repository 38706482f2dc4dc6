//! Line-artefact counts for comparing methods on the same frames.
//!
//! These are the numbers the paper's user study looks at by eye (§5.1,
//! Figure 15): broken outlines, staircase "L" corners, and temporal jitter.
//! They work on finished frames, so every method (including the peers,
//! which have no feature lines of their own) is measured the same way. An
//! outline pixel is one whose colour the caller calls dark (the source's
//! outline colours).

use crate::geom::Pixel;
use crate::raster::{Rgba, Sprite, is_opaque};

fn dark_mask(img: &Sprite, is_dark: &impl Fn(Rgba) -> bool) -> Vec<bool> {
    img.pixels()
        .iter()
        .map(|c| is_opaque(*c) && is_dark(*c))
        .collect()
}

fn at(mask: &[bool], img: &Sprite, p: Pixel) -> bool {
    img.index(p).is_some_and(|i| mask[i])
}

/// Number of 8-connected components of outline pixels. More components in a
/// frame than in the source means an outline broke.
pub fn dark_components(img: &Sprite, is_dark: impl Fn(Rgba) -> bool) -> usize {
    let mask = dark_mask(img, &is_dark);
    let mut seen = vec![false; mask.len()];
    let mut count = 0;
    let mut stack = Vec::new();
    for p in img.positions() {
        let Some(i) = img.index(p) else { continue };
        if !mask[i] || seen[i] {
            continue;
        }
        count += 1;
        seen[i] = true;
        stack.push(p);
        while let Some(q) = stack.pop() {
            for r in q.neighbours8() {
                if let Some(j) = img.index(r)
                    && mask[j]
                    && !seen[j]
                {
                    seen[j] = true;
                    stack.push(r);
                }
            }
        }
    }
    count
}

/// Number of staircase "L" corners: an outline pixel with an outline
/// neighbour beside it and one above or below it, while the pixel that would
/// close the 2×2 square is not outline. Such a pixel could be removed without
/// breaking the line: pixel artists avoid it, because it thickens the line.
pub fn l_corners(img: &Sprite, is_dark: impl Fn(Rgba) -> bool) -> usize {
    let mask = dark_mask(img, &is_dark);
    img.positions()
        .filter(|p| at(&mask, img, *p))
        .filter(|p| {
            [(1, 1), (1, -1), (-1, 1), (-1, -1)]
                .iter()
                .any(|&(dx, dy)| {
                    at(&mask, img, p.offset(dx, 0))
                        && at(&mask, img, p.offset(0, dy))
                        && !at(&mask, img, p.offset(dx, dy))
                })
        })
        .count()
}

/// Outline flicker over a sequence: pixels whose outline state differs from
/// both neighbouring frames while those two agree (a one-frame blink), summed
/// over every inner frame.
pub fn flicker(frames: &[Sprite], is_dark: impl Fn(Rgba) -> bool) -> usize {
    let masks: Vec<Vec<bool>> = frames.iter().map(|f| dark_mask(f, &is_dark)).collect();
    masks
        .windows(3)
        .map(|w| {
            (0..w[1].len().min(w[0].len()).min(w[2].len()))
                .filter(|&i| w[0][i] == w[2][i] && w[1][i] != w[0][i])
                .count()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Rgba = [0, 0, 0, 255];

    fn img(rows: &[&str]) -> Sprite {
        Sprite::from_ascii(rows, &[('#', K), ('o', [200, 100, 50, 255])])
    }

    fn dark(c: Rgba) -> bool {
        c == K
    }

    #[test]
    fn components_count_8_connected_outline_pieces() {
        assert_eq!(dark_components(&img(&["#..", ".#.", "..#"]), dark), 1);
        assert_eq!(dark_components(&img(&["#.#", "...", "#o#"]), dark), 4);
        assert_eq!(dark_components(&img(&["ooo"]), dark), 0);
    }

    #[test]
    fn l_corners_are_staircase_doubles_not_blocks() {
        assert_eq!(l_corners(&img(&["##.", ".##"]), dark), 2);
        assert_eq!(l_corners(&img(&["#..", ".#.", "..#"]), dark), 0);
        assert_eq!(l_corners(&img(&["##", "##"]), dark), 0);
    }

    #[test]
    fn flicker_counts_one_frame_blinks() {
        let a = img(&["#.."]);
        let b = img(&[".#."]);
        assert_eq!(flicker(&[a.clone(), b.clone(), a.clone()], dark), 2);
        assert_eq!(flicker(&[a.clone(), a.clone(), b.clone()], dark), 0);
        assert_eq!(flicker(&[a], dark), 0);
    }
}
