//! Choosing feature pixels (paper §3, "Preprocessing").
//!
//! The paper focuses on the popular style where "the pixelated feature lines
//! are composed of nearly black pixels" and keeps pixels whose R, G and B are
//! below a threshold (20 in the paper), then "filter\[s\] out the outliers with
//! only a single pixel". This module does that in three steps:
//!
//! 1. **Dark pixels** ([`dark_mask`]): opaque pixels with `max(R, G, B) <= t`
//!    for [`FeatureSource::Threshold`]; any opaque mask pixel for
//!    [`FeatureSource::Mask`]; for [`FeatureSource::Auto`] see "Automatic
//!    choice" below ([`auto_mask`]).
//! 2. **Non-line dark areas** ([`clean`]): every pixel of a 2×2 block of dark
//!    pixels belongs to a solid dark area, not to a one-pixel line, and is
//!    dropped (it is coloured like the interior later). A line attached to a
//!    blob keeps the pixels that are in no such block.
//! 3. **Isolated pixels**: a pixel with no dark 8-neighbour left is dropped.
//!
//! # Automatic choice (issue 16)
//! [`auto_mask`] first finds the dark cluster ([`auto_threshold`], below).
//! When its threshold is near-black (at most [`NEAR_BLACK`], the max channel
//! of `#211f30`) and its most common colour alone covers at least half of
//! the silhouette's boundary ([`boundary_cover_by_one_colour`]), the sprite
//! is near-black outline art: the dark cluster's pixels
//! are kept exactly as before, and line art found by structure
//! ([`crate::lines::structure`]: thin runs darker than both sides) adds
//! lines of other colours, such as dark-blue inner lines, where they do not
//! touch the dark pixels. Otherwise (a sel-out outline, coloured lines) the
//! structure alone chooses the pixels and the threshold reported is `None`.
//! One colour, not the whole cluster: in the 23 shared sprites the dark
//! cluster's pixels on the boundary are one colour (80 % to 100 % of the
//! boundary), while the sel-out recolouring of `na_ninja_green` (two
//! shades, 25 of 48 boundary pixels) and of `tx_car_side` (three shades,
//! 94 of 120) passed the cluster test and were taken for black outlines,
//! so the structure added nothing next to the dark shades and the ring
//! had gaps.
//!
//! # Automatic threshold
//! Real packs draw outlines in one (rarely a few) near-black colours such as
//! `#000000`, `#020202`, `#140c1c`, `#1b141e` or `#211f30`, and use dark but
//! distinctly lighter colours for shading. [`auto_threshold`] sorts the
//! palette by `max(R, G, B)` ("darkness"), keeps colours up to
//! [`AUTO_MAX_CHANNEL`], and cuts them into clusters wherever the darkness of
//! the next colour jumps by more than [`AUTO_GAP`]. The darkest cluster that
//! forms lines (at least [`AUTO_MIN_LINE_PIXELS`] line pixels survive the
//! cleaning above at that threshold) wins; when none does, the darkest
//! cluster is used. The threshold is the darkness of the cluster's lightest
//! colour. A sprite without colours up to [`AUTO_MAX_CHANNEL`] has no feature
//! pixels.

use std::path::PathBuf;

use crate::error::{Error, Result};
use crate::geom::Pixel;
use crate::lines::FeatureSource;
use crate::lines::structure::{StructureStats, Style, with_structure};
use crate::raster::{Rgba, Sprite, is_opaque};

/// Colours darker than or equal to this (max channel) can be outline colours.
pub const AUTO_MAX_CHANNEL: u8 = 96;
/// A colour joins the current cluster when its max channel is at most this
/// much above the previous (darker) colour's.
pub const AUTO_GAP: u8 = 10;
/// A dark cluster is a near-black outline (the paper's style) when its
/// threshold is at most this and it covers at least half of the
/// silhouette's boundary.
pub const NEAR_BLACK: u8 = 48;
/// A cluster "forms lines" when at least this many line pixels survive.
pub const AUTO_MIN_LINE_PIXELS: usize = 8;

/// `max(R, G, B)`, the darkness measure used by thresholds.
pub fn darkness(c: Rgba) -> u8 {
    c[0].max(c[1]).max(c[2])
}

/// The raw feature pixels (row-major) and the threshold used.
pub fn dark_mask(sprite: &Sprite, source: &FeatureSource) -> Result<(Vec<bool>, Option<u8>)> {
    match source {
        FeatureSource::Threshold(t) => Ok((threshold_mask(sprite, *t), Some(*t))),
        FeatureSource::Mask(m) => {
            if m.width() != sprite.width() || m.height() != sprite.height() {
                return Err(Error::Image {
                    file: PathBuf::from("<mask>"),
                    message: format!(
                        "feature mask is {}×{} but the sprite is {}×{}",
                        m.width(),
                        m.height(),
                        sprite.width(),
                        sprite.height()
                    ),
                });
            }
            // Only the sprite's opaque pixels can be features: a mask pixel
            // over a transparent one would make a line outside the sprite
            // (and outside its mesh). Regression: tests/props.rs
            // `regression_mask_over_transparent_pixels_is_ignored_there`.
            Ok((
                m.pixels()
                    .iter()
                    .zip(sprite.pixels())
                    .map(|(c, s)| is_opaque(*c) && is_opaque(*s))
                    .collect(),
                None,
            ))
        }
        FeatureSource::Auto => {
            let (t, mask, _) = auto_mask(sprite);
            Ok((mask, t))
        }
    }
}

/// The raw feature pixels of [`FeatureSource::Auto`] (module doc,
/// "Automatic choice"): the threshold used (the dark cluster's, `None` for
/// coloured line art), the raw pixels, and what the structure pass found.
pub fn auto_mask(sprite: &Sprite) -> (Option<u8>, Vec<bool>, StructureStats) {
    let n = sprite.pixels().len();
    let t = auto_threshold(sprite);
    let dark = t.map_or_else(|| vec![false; n], |t| threshold_mask(sprite, t));
    let outlined = t.is_some_and(|t| t <= NEAR_BLACK) && {
        let (boundary, covered) = boundary_cover_by_one_colour(sprite, &dark);
        boundary > 0 && covered * 2 >= boundary
    };
    if outlined {
        let (mask, stats) = with_structure(sprite, dark, Style::DarkOutline);
        (t, mask, stats)
    } else {
        let (mask, stats) = with_structure(sprite, vec![false; n], Style::Coloured);
        (None, mask, stats)
    }
}

/// The silhouette's boundary pixels (opaque with a transparent side
/// neighbour) and how many of them `mask` holds.
pub fn boundary_cover(sprite: &Sprite, mask: &[bool]) -> (usize, usize) {
    let (mut boundary, mut covered) = (0, 0);
    for (i, _) in boundary_pixels(sprite) {
        boundary += 1;
        covered += usize::from(mask[i]);
    }
    (boundary, covered)
}

/// The silhouette's boundary pixels, opaque with a transparent side
/// neighbour, with their row-major index.
fn boundary_pixels(sprite: &Sprite) -> impl Iterator<Item = (usize, Pixel)> + '_ {
    sprite.positions().enumerate().filter(|&(_, p)| {
        sprite.is_opaque_at(p)
            && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .any(|&(dx, dy)| !sprite.is_opaque_at(p.offset(dx, dy)))
    })
}

/// The silhouette's boundary pixels and how many of them the most common
/// colour among the `mask` pixels there covers: a near-black outline is
/// drawn in one colour, a sel-out outline's darkest shades are several
/// (module doc, "Automatic choice").
pub fn boundary_cover_by_one_colour(sprite: &Sprite, mask: &[bool]) -> (usize, usize) {
    let mut boundary = 0;
    let mut counts: std::collections::HashMap<Rgba, usize> = std::collections::HashMap::new();
    for (i, p) in boundary_pixels(sprite) {
        boundary += 1;
        if mask[i] {
            *counts.entry(sprite.get(p)).or_default() += 1;
        }
    }
    (boundary, counts.values().copied().max().unwrap_or(0))
}

/// Opaque pixels with `max(R, G, B) <= t`.
pub fn threshold_mask(sprite: &Sprite, t: u8) -> Vec<bool> {
    sprite
        .pixels()
        .iter()
        .map(|c| is_opaque(*c) && darkness(*c) <= t)
        .collect()
}

/// Drops pixels of 2×2 dark blocks, then isolated pixels (module docs).
pub fn clean(mask: &[bool], width: u32, height: u32) -> Vec<bool> {
    let (w, h) = (width as usize, height as usize);
    let mut blob = vec![false; mask.len()];
    for y in 0..h.saturating_sub(1) {
        for x in 0..w.saturating_sub(1) {
            let i = y * w + x;
            if mask[i] && mask[i + 1] && mask[i + w] && mask[i + w + 1] {
                for j in [i, i + 1, i + w, i + w + 1] {
                    blob[j] = true;
                }
            }
        }
    }
    let kept: Vec<bool> = mask.iter().zip(&blob).map(|(m, b)| *m && !*b).collect();
    let mut out = kept.clone();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !kept[i] {
                continue;
            }
            let mut has_neighbour = false;
            for (dx, dy) in crate::geom::NEIGHBOURS8 {
                let (nx, ny) = (x as i64 + i64::from(dx), y as i64 + i64::from(dy));
                if nx >= 0
                    && ny >= 0
                    && (nx as usize) < w
                    && (ny as usize) < h
                    && kept[ny as usize * w + nx as usize]
                {
                    has_neighbour = true;
                    break;
                }
            }
            out[i] = has_neighbour;
        }
    }
    out
}

/// The automatic threshold (module docs); `None` without dark colours.
pub fn auto_threshold(sprite: &Sprite) -> Option<u8> {
    let mut levels: Vec<u8> = sprite
        .palette()
        .into_iter()
        .map(darkness)
        .filter(|d| *d <= AUTO_MAX_CHANNEL)
        .collect();
    levels.sort_unstable();
    levels.dedup();
    // The threshold of each cluster: its lightest darkness level.
    let mut cluster_tops: Vec<u8> = Vec::new();
    for (i, &d) in levels.iter().enumerate() {
        match levels.get(i + 1) {
            Some(&next) if next - d <= AUTO_GAP => {}
            _ => cluster_tops.push(d),
        }
    }
    let first = *cluster_tops.first()?;
    for &t in &cluster_tops {
        let lines = clean(&threshold_mask(sprite, t), sprite.width(), sprite.height());
        if lines.iter().filter(|b| **b).count() >= AUTO_MIN_LINE_PIXELS {
            return Some(t);
        }
    }
    Some(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clusters_split_at_gaps() {
        // #000000 outline ring, a lone #0e0e0e pixel inside (gap 14 > 10), shading #202020.
        let s = Sprite::from_ascii(
            &["######", "#abbb#", "#bbbb#", "######"],
            &[
                ('#', [0, 0, 0, 255]),
                ('a', [14, 14, 14, 255]),
                ('b', [32, 32, 32, 255]),
            ],
        );
        assert_eq!(auto_threshold(&s), Some(0));
        let none = Sprite::from_ascii(
            &["ab"],
            &[('a', [200, 10, 10, 255]), ('b', [97, 97, 97, 255])],
        );
        assert_eq!(auto_threshold(&none), None);
    }

    #[test]
    fn clean_drops_blobs_and_isolated_pixels() {
        let s = Sprite::from_ascii(&["##...#", "##....", "......"], &[('#', [0, 0, 0, 255])]);
        let m = clean(&threshold_mask(&s, 0), 6, 3);
        assert!(m.iter().all(|b| !b));
    }

    #[test]
    fn three_dark_shades_around_a_sprite_are_not_a_black_outline() {
        // A ring of three dark shades (a sel-out outline in very dark
        // colours) around a light fill: the cluster covers the whole
        // boundary, no single colour half of it.
        let pal = [
            ('a', [30, 40, 20, 255]),
            ('b', [40, 30, 20, 255]),
            ('c', [35, 35, 20, 255]),
            ('k', [0, 0, 0, 255]),
            ('g', [120, 200, 120, 255]),
        ];
        let ring = Sprite::from_ascii(&["aacbb", "agggb", "cgggc", "aacbb"], &pal);
        let dark = threshold_mask(&ring, 40);
        assert_eq!(boundary_cover(&ring, &dark), (14, 14));
        assert_eq!(boundary_cover_by_one_colour(&ring, &dark), (14, 5));
        let (t, _, _) = auto_mask(&ring);
        assert_eq!(t, None, "chosen by structure");
        let black = Sprite::from_ascii(&["kkkkk", "kgggk", "kgggk", "kkkkk"], &pal);
        assert_eq!(auto_mask(&black).0, Some(0));
    }
}
