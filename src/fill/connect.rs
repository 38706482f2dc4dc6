//! Lines kept in one piece: a last, cheap connectivity repair of each frame
//! (issue 16).
//!
//! The paper (§3) draws every feature line as a connected pixel chain, so a
//! line cannot break while all its pixels are found. Coloured line art
//! breaks anyway: a stretch of outline the detector
//! ([`crate::lines::structure`]) did not take is filled by nearest
//! sampling, which thins a one-pixel band into pieces under a rotation, and
//! a fill pixel of a line colour (a dark-area pixel, a missed line pixel)
//! can land away from every line. Both show as *more 8-connected pieces of
//! the line colours than the source has*.
//!
//! # Line colours ([`line_colours`])
//! A colour is a line colour when at least half of the source pixels of
//! that colour are feature-line or dark-area pixels, or when it is at or
//! below the outline threshold. (The half keeps a shading colour that the
//! detector took for a line at a few pixels from counting: its shading
//! regions split and merge freely.)
//!
//! # The repair ([`keep_lines_whole`])
//! Count the 8-connected components of line-colour pixels in the source
//! and in the frame. While the frame has more, take its pieces smallest
//! first and repair the first one that can be repaired:
//! 1. **Bridge**: an opaque pixel of no line colour, no small-detail colour
//!    (used by at most [`crate::fill::details::MAX_PIXELS`] source pixels)
//!    and no drawn line pixel, that touches (8-neighbours) both this piece
//!    and another piece, takes the colour of the piece's pixel it touches
//!    first: the two pieces are one (a gap of one pixel closed).
//! 2. **Erase**: a piece of at most [`ERASE_MAX`] pixels that holds no
//!    drawn line pixel is painted over, each pixel with the most common
//!    colour among its 8-neighbours that is no line colour (a stray).
//!
//! # Figures (23 shared sprites, `quality --selout`, 30° turn, `optimized`)
//! Broken lines with the ring of [`crate::lines::structure`] and this
//! repair: sel-out 48 → 16, unseen 133 → 50 (nod 21 → 4, 60 → 22); the
//! repair alone, before the ring: 48 → 44, 133 → 117. Rejected: bridges
//! of up to three pixels when no one-pixel bridge exists (unseen 50 →
//! 51: what is left breaks in colours the detector never took, so the
//! repair does not see them); a line colour needing three quarters of its
//! pixels on lines instead of half (unseen 50 → 56).
//!
//! Every colour written is a colour of the frame (palette kept), drawn
//! lines are never touched, and a frame with no more pieces than the
//! source (the rest pose, an integer translation) is left as it is.

use crate::geom::Pixel;
use crate::lines::FeatureSet;
use crate::raster::bresenham::RasterLine;
use crate::raster::{Rgba, Sprite, is_opaque};

/// The largest stray piece painted over when no bridge closes it.
pub const ERASE_MAX: usize = 12;
/// The most repairs per frame (each removes one extra piece).
const MAX_REPAIRS: usize = 64;

/// The line colours of `source` (module doc), sorted, distinct, in the
/// colours `shown`.
pub fn line_colours(
    source: &Sprite,
    features: &FeatureSet,
    shown: &dyn Fn(Rgba) -> Rgba,
) -> Vec<Rgba> {
    // (colour, pixels, line or dark-area pixels)
    let mut counts: std::collections::HashMap<Rgba, (usize, usize)> =
        std::collections::HashMap::new();
    for p in source.positions() {
        let c = shown(source.get(p));
        if !is_opaque(c) {
            continue;
        }
        let e = counts.entry(c).or_default();
        e.0 += 1;
        e.1 += usize::from(features.is_feature(p) || features.is_dark_area(p));
    }
    let mut out: Vec<Rgba> = counts
        .into_iter()
        .filter(|&(c, (n, l))| {
            (l > 0 && 2 * l >= n)
                || features
                    .threshold
                    .is_some_and(|t| crate::lines::extract::darkness(c) <= t)
        })
        .map(|(c, _)| c)
        .collect();
    out.sort_unstable();
    out
}

/// The 8-connected pieces of pixels of `img` whose colour (as `shown`) is
/// one of `colours` (sorted).
fn pieces(img: &Sprite, colours: &[Rgba], shown: &dyn Fn(Rgba) -> Rgba) -> Vec<Vec<Pixel>> {
    let on: Vec<bool> = img
        .pixels()
        .iter()
        .map(|c| {
            let c = shown(*c);
            is_opaque(c) && colours.binary_search(&c).is_ok()
        })
        .collect();
    let mut seen = vec![false; on.len()];
    img.positions()
        .map(|p| img.region8(p, &mut seen, |i| on[i]))
        .filter(|r| !r.is_empty())
        .collect()
}

/// Source-side data of the repair, computed once per tween.
#[derive(Clone, Debug, Default)]
pub struct Connect {
    /// [`line_colours`].
    pub colours: Vec<Rgba>,
    /// Pieces of line colours in the source.
    pub source_pieces: usize,
    /// Colours of small details (never used as a bridge), sorted.
    pub detail_colours: Vec<Rgba>,
}

impl Connect {
    pub fn new(source: &Sprite, features: &FeatureSet, shown: &dyn Fn(Rgba) -> Rgba) -> Connect {
        let colours = line_colours(source, features, shown);
        let shown_src = {
            let mut s = source.clone();
            for c in s.pixels_mut() {
                *c = shown(*c);
            }
            s
        };
        let source_pieces = pieces(&shown_src, &colours, &|c| c).len();
        let mut counts: std::collections::HashMap<Rgba, usize> = std::collections::HashMap::new();
        for c in shown_src.pixels() {
            if is_opaque(*c) {
                *counts.entry(*c).or_default() += 1;
            }
        }
        let mut detail_colours: Vec<Rgba> = counts
            .into_iter()
            .filter(|&(_, n)| n <= crate::fill::details::MAX_PIXELS)
            .map(|(c, _)| c)
            .collect();
        detail_colours.sort_unstable();
        Connect {
            colours,
            source_pieces,
            detail_colours,
        }
    }

    /// The repair of the module doc on one frame; `lines` are the frame's
    /// drawn lines. Returns how many pieces were joined or erased.
    pub fn keep_lines_whole(
        &self,
        img: &mut Sprite,
        lines: &[RasterLine],
        shown: &dyn Fn(Rgba) -> Rgba,
    ) -> usize {
        if self.colours.is_empty() {
            return 0;
        }
        let mut drawn = vec![false; img.pixels().len()];
        for l in lines {
            for p in &l.pixels {
                if let Some(i) = img.index(*p) {
                    drawn[i] = true;
                }
            }
        }
        let is_line = |c: Rgba| is_opaque(c) && self.colours.binary_search(&c).is_ok();
        let mut done = 0;
        while done < MAX_REPAIRS {
            let mut ps = pieces(img, &self.colours, shown);
            if ps.len() <= self.source_pieces {
                break;
            }
            ps.sort_by_key(Vec::len);
            let mut owner = vec![usize::MAX; img.pixels().len()];
            for (k, piece) in ps.iter().enumerate() {
                for p in piece {
                    if let Some(i) = img.index(*p) {
                        owner[i] = k;
                    }
                }
            }
            let (w, h) = (img.width() as i32, img.height() as i32);
            let owner_at = |p: Pixel| {
                if p.x < 0 || p.y < 0 || p.x >= w || p.y >= h {
                    usize::MAX
                } else {
                    owner[(p.y * w + p.x) as usize]
                }
            };
            let mut repaired = false;
            for (k, piece) in ps.iter().enumerate() {
                // 1. A bridge pixel: opaque first, then transparent.
                let mut bridge: Option<(bool, Pixel, Rgba)> = None;
                'search: for p in piece {
                    for g in p.neighbours8() {
                        let Some(gi) = img.index(g) else { continue };
                        let gc = shown(img.pixels()[gi]);
                        let opaque = is_opaque(gc);
                        if bridge.is_some() && !opaque
                            || opaque
                                && (is_line(gc) || self.detail_colours.binary_search(&gc).is_ok())
                            || drawn[gi]
                        {
                            continue;
                        }
                        if g.neighbours8()
                            .iter()
                            .any(|r| owner_at(*r) != usize::MAX && owner_at(*r) != k)
                        {
                            bridge = Some((opaque, g, img.get(*p)));
                            if opaque {
                                break 'search;
                            }
                        }
                    }
                }
                if let Some((_, g, c)) = bridge {
                    img.set(g, c);
                    repaired = true;
                    break;
                }
                // 2. Erase a stray.
                if piece.len() <= ERASE_MAX
                    && piece
                        .iter()
                        .all(|p| img.index(*p).is_none_or(|i| !drawn[i]))
                {
                    let before = img.clone();
                    let mut painted = 0;
                    for p in piece {
                        let around = super::majority_neighbour(&before, *p, shown, |_, q| {
                            is_opaque(q) && !is_line(q)
                        });
                        if let Some(v) = around {
                            img.set(*p, v);
                            painted += 1;
                        }
                    }
                    if painted == piece.len() {
                        repaired = true;
                        break;
                    }
                    // Not a stray of the fill (no colour around it to
                    // take): left as it was.
                    *img = before;
                }
            }
            if !repaired {
                break;
            }
            done += 1;
        }
        done
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::{FeatureSource, extract};

    const D: Rgba = [20, 90, 20, 255];
    const G: Rgba = [60, 200, 60, 255];

    /// A dark-green ring around 15 green pixels (too many for a detail).
    fn ring() -> Sprite {
        Sprite::from_ascii(
            &["ddddddd", "dgggggd", "dgggggd", "dgggggd", "ddddddd"],
            &[('d', D), ('g', G)],
        )
    }

    fn rows(s: &Sprite) -> Vec<String> {
        (0..s.height() as i32)
            .map(|y| {
                (0..s.width() as i32)
                    .map(|x| {
                        if s.get(Pixel::new(x, y)) == D {
                            'd'
                        } else {
                            'g'
                        }
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_ring_cut_twice_is_bridged_once() {
        let s = ring();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let c = Connect::new(&s, &f, &|c| c);
        assert_eq!(c.colours, vec![D]);
        assert_eq!(c.source_pieces, 1);
        // Cut on both sides: a top and a bottom piece.
        let mut frame = Sprite::from_ascii(
            &["ddddddd", "dgggggd", "ggggggg", "dgggggd", "ddddddd"],
            &[('d', D), ('g', G)],
        );
        assert_eq!(pieces(&frame, &c.colours, &|c| c).len(), 2);
        assert_eq!(c.keep_lines_whole(&mut frame, &[], &|c| c), 1);
        assert_eq!(pieces(&frame, &c.colours, &|c| c).len(), 1);
        let changed: Vec<Pixel> = frame
            .positions()
            .filter(|p| frame.get(*p) == D && !matches!(p.y, 0 | 1 | 3 | 4))
            .collect();
        assert_eq!(changed.len(), 1, "{:?}", rows(&frame));
        assert_eq!(changed[0].y, 2);
        assert!(matches!(changed[0].x, 0 | 1 | 5 | 6), "{changed:?}");
    }

    #[test]
    fn a_stray_far_from_the_line_is_painted_over() {
        let pal = [('d', D), ('g', G)];
        let s = Sprite::from_ascii(
            &[
                "ddddddddd",
                "dgggggggd",
                "dgggggggd",
                "dgggggggd",
                "dgggggggd",
                "dgggggggd",
                "ddddddddd",
            ],
            &pal,
        );
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let c = Connect::new(&s, &f, &|c| c);
        let mut frame = s.clone();
        frame.set(Pixel::new(4, 3), D);
        assert_eq!(c.keep_lines_whole(&mut frame, &[], &|c| c), 1);
        assert_eq!(rows(&frame), rows(&s));
        // A stray on a drawn line is the line's: kept.
        let mut frame = s.clone();
        frame.set(Pixel::new(4, 3), D);
        let line = RasterLine {
            pixels: vec![Pixel::new(4, 3)],
            colours: vec![D],
        };
        assert_eq!(c.keep_lines_whole(&mut frame, &[line], &|c| c), 0);
        assert_eq!(frame.get(Pixel::new(4, 3)), D);
    }

    #[test]
    fn a_whole_frame_is_left_alone() {
        let s = ring();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let c = Connect::new(&s, &f, &|c| c);
        let mut frame = s.clone();
        assert_eq!(c.keep_lines_whole(&mut frame, &[], &|c| c), 0);
        assert_eq!(frame, s);
    }
}
