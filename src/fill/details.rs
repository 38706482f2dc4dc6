//! Small details carried as units (issue 16): eyes, highlights, buttons.
//!
//! The nearest-neighbour fill (paper §3, "Keyframe-based animation") samples
//! every pixel on its own, so a colour that covers only a pixel or two can
//! vanish, split or double when the mesh turns or stretches. A **detail**
//! ([`details`]) is an 8-connected region of one colour that the whole
//! source uses for at most [`MAX_PIXELS`] pixels, none of them a feature-line
//! or dark-area pixel, and not an outline colour (at or below the
//! threshold).
//!
//! # Carrying ([`carry_details`])
//! It runs on every frame of the line methods, after the lines are drawn
//! (and, with `optimized`, settled) and before the attachments.
//!
//! 1. **Only what the fill lost.** Per detail colour, the frame's
//!    8-connected regions of that colour are matched to the source's
//!    details of that colour, largest to largest; when each keeps at least
//!    half its pixels the colour is left exactly as the fill made it. Only
//!    the other colours are carried: a frame whose details all survived is
//!    unchanged, and so is every frame at the rest pose and under an
//!    integer translation.
//! 2. **Paint over.** Every non-line pixel of a carried colour takes the
//!    most common colour among its 8 neighbours that is no detail colour,
//!    no line colour (a colour of a source line or dark-area pixel, or at
//!    or below the threshold) and not on a drawn line, so the detail is
//!    never doubled and no line grows.
//! 3. **Placement.** Each detail of a carried colour moves rigidly with its
//!    **anchor** (its pixel nearest to the region's centroid): the anchor
//!    lands on the frame pixel whose inverse-mapped source point is nearest
//!    to the anchor's centre. A pixel of the stamp *fits* when it falls on
//!    an opaque pixel that is no drawn line pixel, not dark (a colour at or
//!    below the threshold or of a source dark area: a stamp never cuts a
//!    line or an attachment; in art without a threshold no line colour at
//!    all), not taken by another stamp and not touching a stamp of its own
//!    colour (that would merge two details into one). When fewer than half
//!    the pixels fit there, the eight one-pixel shifts are tried and the
//!    one where most fit is taken (the first on ties): a detail next to an
//!    outline that moved over it steps aside instead of vanishing. When
//!    still fewer than half fit, the sixteen shifts two pixels away are
//!    tried the same way (nearest first).
//!
//! # Figures (23 shared sprites, 30° turn in 7 frames, `quality --selout`)
//! Small details lost per frame, black outlines, `optimized`: 4.72 before
//! (nearest 1.88, bresenham 2.58); stamping every detail at its anchor's
//! landing pixel (no search, every colour): 3.70 but the whole-sprite
//! shimmer of `optimized` rose 2.98 → 3.06 and a black line broke in
//! `downsample` (a stamp over a dark-area pixel); with the one-pixel search
//! for every detail: 2.04, shimmer 3.10; search only for details that do
//! not fit: 2.27, shimmer 3.12; with only the lost colours carried (step
//! 1, kept): **2.58**, shimmer **3.02** (nod 1.24 → 1.26), `bresenham`
//! 2.58 → 1.53. Carrying after the steady fill ([`super::steady`]) instead
//! of before it: 2.49 but shimmer 3.13 (rejected). On the sel-out
//! variants: 5.51 → 3.81 (×0.45), 4.85 → 3.27 (unseen); L corners and
//! broken lines of the black-outline report unchanged.
//!
//! Shifts two pixels away when no one-pixel shift fits (kept; with the
//! sel-out ring of [`crate::lines::structure`]): black 2.57 → 2.45,
//! sel-out 3.80 → 3.57, unseen 3.55 → 3.39 (nod 2.24 → 2.19, 2.83 →
//! 2.69, 3.03 → 2.89); broken sel-out unseen 50 → 51.
//!
//! The remaining gap to `nearest` is mostly details under the optimized
//! lines (the optimizer moved a line over where the detail lands and no
//! shift fits) and detail colours the structure detector calls line
//! pixels, which the lines redraw.

use crate::geom::{NEIGHBOURS8, Pixel, Point};
use crate::lines::FeatureSet;
use crate::raster::bresenham::RasterLine;
use crate::raster::warp::Canvas;
use crate::raster::{Rgba, Sprite, is_opaque};

/// The most pixels a colour may cover in the source for its regions to be
/// details ("a colour used by at most a dozen pixels").
pub const MAX_PIXELS: usize = 12;

/// The sixteen shifts two pixels away (Chebyshev distance 2), nearest
/// first.
const TWO_AWAY: [(i32, i32); 16] = [
    (2, 0),
    (-2, 0),
    (0, 2),
    (0, -2),
    (2, 1),
    (2, -1),
    (-2, 1),
    (-2, -1),
    (1, 2),
    (-1, 2),
    (1, -2),
    (-1, -2),
    (2, 2),
    (2, -2),
    (-2, 2),
    (-2, -2),
];

/// One detail of the source (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Detail {
    pub colour: Rgba,
    /// Its pixels, row-major.
    pub pixels: Vec<Pixel>,
    /// Its pixel nearest to its centroid (first in row-major order on ties).
    pub anchor: Pixel,
}

/// The details of `source`: regions of colours used by at most
/// [`MAX_PIXELS`] pixels, none of which is a feature pixel or a dark-area
/// pixel of `features`, and not at or below its threshold.
pub fn details(source: &Sprite, features: &FeatureSet) -> Vec<Detail> {
    let mut counts: Vec<(Rgba, usize, bool)> = Vec::new();
    for p in source.positions() {
        let c = source.get(p);
        if !is_opaque(c) {
            continue;
        }
        // Line pixels and dark areas are the lines' (and attachments'),
        // and so is every colour at or below the outline threshold.
        let f = features.is_feature(p)
            || features.is_dark_area(p)
            || features
                .threshold
                .is_some_and(|t| crate::lines::extract::darkness(c) <= t);
        match counts.iter_mut().find(|e| e.0 == c) {
            Some(e) => {
                e.1 += 1;
                e.2 |= f;
            }
            None => counts.push((c, 1, f)),
        }
    }
    let small = |c: Rgba| counts.iter().any(|e| e.0 == c && e.1 <= MAX_PIXELS && !e.2);
    let mut seen = vec![false; source.pixels().len()];
    let mut out = Vec::new();
    for p in source.positions() {
        let c = source.get(p);
        if !is_opaque(c) || !small(c) {
            continue;
        }
        let mut pixels = source.region8(p, &mut seen, |j| source.pixels()[j] == c);
        if pixels.is_empty() {
            continue;
        }
        pixels.sort_by_key(|q| (q.y, q.x));
        let centres: Vec<Point> = pixels.iter().map(|q| q.center()).collect();
        let centroid = crate::geom::centroid(&centres).unwrap_or(p.center());
        let mut anchor = pixels[0];
        for q in &pixels {
            if (q.center() - centroid).length_squared()
                < (anchor.center() - centroid).length_squared()
            {
                anchor = *q;
            }
        }
        out.push(Detail {
            colour: c,
            pixels,
            anchor,
        });
    }
    out
}

/// Moves every detail of `list` as a unit into `img` (module doc). `map` is
/// the frame's inverse map on `canvas`, `lines` the frame's drawn lines.
/// `shown` gives the colour a pixel value of `source` and `img` stands for
/// (the identity, except in a layered run, whose source holds provenance
/// colours, [`crate::pipeline::layers`]); `list` is in shown colours, and a
/// stamp copies each detail pixel's own `source` value.
pub fn carry_details(
    img: &mut Sprite,
    (source, features): (&Sprite, &FeatureSet),
    list: &[Detail],
    (map, canvas): (&[Option<Point>], &Canvas),
    lines: &[RasterLine],
    shown: &dyn Fn(Rgba) -> Rgba,
) {
    if list.is_empty() {
        return;
    }
    let w = canvas.width as i32;
    let at = |i: usize| Pixel::new(i as i32 % w, i as i32 / w);
    let mut line_px = vec![false; img.pixels().len()];
    for l in lines {
        for p in &l.pixels {
            if let Some(i) = img.index(*p) {
                line_px[i] = true;
            }
        }
    }
    // Where each anchor lands: the frame pixel mapped nearest to it.
    let mut best: Vec<Option<(f64, Pixel)>> = vec![None; list.len()];
    for (i, m) in map.iter().enumerate() {
        let Some(p) = m else { continue };
        for (k, d) in list.iter().enumerate() {
            let e = (*p - d.anchor.center()).length_squared();
            if best[k].is_none_or(|(b, _)| e < b) {
                best[k] = Some((e, at(i)));
            }
        }
    }
    let mut colours: Vec<Rgba> = list.iter().map(|d| d.colour).collect();
    colours.sort_unstable();
    colours.dedup();
    let is_detail = |c: Rgba| colours.binary_search(&c).is_ok();
    // Line colours: what a line or a dark area of the source is drawn in,
    // and every colour at or below the threshold. A repaint never spreads
    // them (no line grows); a stamp never covers the dark ones (no line is
    // cut), nor, in art without a threshold, any line colour.
    let colours_of = |pick: &dyn Fn(Pixel) -> bool| {
        let mut v: Vec<Rgba> = source
            .positions()
            .filter(|p| pick(*p))
            .map(|p| shown(source.get(p)))
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    };
    let feature_colours = colours_of(&|p| features.is_feature(p));
    let area_colours = colours_of(&|p| features.is_dark_area(p));
    let dark = |c: Rgba| {
        area_colours.binary_search(&c).is_ok()
            || features
                .threshold
                .is_some_and(|t| crate::lines::extract::darkness(c) <= t)
    };
    let is_line_colour = |c: Rgba| dark(c) || feature_colours.binary_search(&c).is_ok();
    let covers_line = |c: Rgba| {
        dark(c) || (features.threshold.is_none() && feature_colours.binary_search(&c).is_ok())
    };
    // Colours whose details the fill kept (each detail, largest to
    // largest, has a region of at least half its size) are left alone.
    let mut carried: Vec<Rgba> = colours
        .iter()
        .copied()
        .filter(|&c| {
            let mut want: Vec<usize> = list
                .iter()
                .filter(|d| d.colour == c)
                .map(|d| d.pixels.len())
                .collect();
            want.sort_unstable_by(|a, b| b.cmp(a));
            lost_of(&want, &region_sizes(img, c, shown)) > 0
        })
        .collect();
    carried.sort_unstable();
    if carried.is_empty() {
        return;
    }
    let is_carried = |c: Rgba| carried.binary_search(&c).is_ok();
    // Paint over what the fill made of the carried colours.
    let before = img.clone();
    for p in before.positions() {
        let c = shown(before.get(p));
        if !is_opaque(c) || !is_carried(c) || img.index(p).is_some_and(|i| line_px[i]) {
            continue;
        }
        let around = super::majority_neighbour(&before, p, shown, |r, q| {
            is_opaque(q)
                && !is_detail(q)
                && !is_line_colour(q)
                && img.index(r).is_some_and(|j| !line_px[j])
        });
        if let Some(v) = around {
            img.set(p, v);
        }
    }
    // Stamp each detail where most of it fits (module doc, "Placement").
    let mut stamped: Vec<Option<Rgba>> = vec![None; img.pixels().len()];
    for (d, b) in list.iter().zip(&best) {
        let Some((_, target)) = b.filter(|_| is_carried(d.colour)) else {
            continue;
        };
        let (bx, by) = (target.x - d.anchor.x, target.y - d.anchor.y);
        let fits = |dx: i32, dy: i32| {
            let mut n = 0;
            for q in &d.pixels {
                let t = q.offset(dx, dy);
                let Some(i) = img.index(t) else { continue };
                let under = shown(before.pixels()[i]);
                if line_px[i] || !is_opaque(under) || covers_line(under) || stamped[i].is_some() {
                    continue;
                }
                // Touching another stamp of its colour would merge them.
                let merges = t
                    .neighbours8()
                    .iter()
                    .any(|r| img.index(*r).is_some_and(|j| stamped[j] == Some(d.colour)));
                if !merges {
                    n += 1;
                }
            }
            n
        };
        let mut choice = (fits(bx, by), 0, bx, by);
        let keep = 2 * choice.0 >= d.pixels.len();
        for (ox, oy) in NEIGHBOURS8.into_iter().filter(|_| !keep) {
            let n = fits(bx + ox, by + oy);
            if n > choice.0 {
                choice = (n, 1, bx + ox, by + oy);
            }
        }
        // Still less than half: two pixels away.
        if 2 * choice.0 < d.pixels.len() {
            for (ox, oy) in TWO_AWAY {
                let n = fits(bx + ox, by + oy);
                if n > choice.0 {
                    choice = (n, 2, bx + ox, by + oy);
                }
            }
        }
        let (_, _, dx, dy) = choice;
        for q in &d.pixels {
            let t = q.offset(dx, dy);
            let Some(i) = img.index(t) else { continue };
            let under = shown(before.pixels()[i]);
            if line_px[i] || !is_opaque(under) || covers_line(under) || stamped[i].is_some() {
                continue;
            }
            img.set(t, source.get(*q));
            stamped[i] = Some(d.colour);
        }
    }
}

/// How many details of one colour are lost: its details' sizes `want` and
/// the sizes of that colour's regions in a frame `have`, both largest
/// first, are matched largest to largest, and a detail is lost when its
/// region is missing or holds fewer than half its pixels. The rule of the
/// quality report's "details lost" ([`crate::quality::selout`]) too.
pub fn lost_of(want: &[usize], have: &[usize]) -> usize {
    want.iter()
        .enumerate()
        .filter(|&(k, w)| have.get(k).is_none_or(|h| 2 * h < *w))
        .count()
}

/// Sizes of the 8-connected regions of colour `c` in `img`, largest first.
pub(crate) fn region_sizes(img: &Sprite, c: Rgba, shown: &dyn Fn(Rgba) -> Rgba) -> Vec<usize> {
    let mut seen = vec![false; img.pixels().len()];
    let mut out: Vec<usize> = img
        .positions()
        .map(|p| {
            img.region8(p, &mut seen, |i| shown(img.pixels()[i]) == c)
                .len()
        })
        .filter(|&n| n > 0)
        .collect();
    out.sort_unstable_by(|a, b| b.cmp(a));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::{FeatureSource, extract};

    const K: Rgba = [0, 0, 0, 255];
    const S: Rgba = [200, 150, 120, 255];
    const E: Rgba = [250, 250, 250, 255];

    fn face() -> Sprite {
        Sprite::from_ascii(
            &[
                "########", "#ssssss#", "#sesses#", "#ssssss#", "#ssssss#", "########",
            ],
            &[('#', K), ('s', S), ('e', E)],
        )
    }

    #[test]
    fn one_pixel_eyes_are_details_and_outline_pixels_are_not() {
        let s = face();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let d = details(&s, &f);
        assert_eq!(d.len(), 2);
        assert_eq!(d[0].pixels, vec![Pixel::new(2, 2)]);
        assert_eq!(d[1].anchor, Pixel::new(5, 2));
        assert!(d.iter().all(|d| d.colour == E));
    }

    #[test]
    fn details_move_with_their_anchor_and_strays_are_painted_over() {
        // A frame as the fill might make it: the left eye doubled, the
        // right one gone; the map is a translation by (+1, 0).
        let (s, mut frame, map, canvas) = translated_face();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let d = details(&s, &f);
        frame.set(Pixel::new(4, 2), E);
        frame.set(Pixel::new(6, 2), S);
        carry_details(&mut frame, (&s, &f), &d, (&map, &canvas), &[], &|c| c);
        let eyes: Vec<Pixel> = frame.positions().filter(|p| frame.get(*p) == E).collect();
        assert_eq!(eyes, vec![Pixel::new(3, 2), Pixel::new(6, 2)]);
        assert_eq!(frame.get(Pixel::new(4, 2)), S);
    }

    fn translated_face() -> (Sprite, Sprite, Vec<Option<Point>>, Canvas) {
        let s = face();
        let canvas = Canvas {
            width: 10,
            height: 6,
            offset_x: 0,
            offset_y: 0,
        };
        let mut frame = Sprite::new(10, 6);
        for p in s.positions() {
            frame.set(p.offset(1, 0), s.get(p));
        }
        let map: Vec<Option<Point>> = frame
            .positions()
            .map(|p| Some(p.offset(-1, 0).center()))
            .collect();
        (s, frame, map, canvas)
    }

    #[test]
    fn a_frame_that_kept_its_details_is_left_alone() {
        let (s, mut frame, map, canvas) = translated_face();
        // The fill moved one eye by a pixel: both are still whole.
        frame.set(Pixel::new(3, 2), S);
        frame.set(Pixel::new(3, 3), E);
        let expected = frame.clone();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        carry_details(
            &mut frame,
            (&s, &f),
            &details(&s, &f),
            (&map, &canvas),
            &[],
            &|c| c,
        );
        assert_eq!(frame, expected);
    }

    #[test]
    fn a_detail_under_a_drawn_line_steps_aside() {
        let (s, mut frame, map, canvas) = translated_face();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        // A line drawn over the right eye's landing pixel (6, 2).
        let line = RasterLine {
            pixels: vec![Pixel::new(6, 1), Pixel::new(6, 2), Pixel::new(6, 3)],
            colours: vec![K; 3],
        };
        for p in &line.pixels {
            frame.set(*p, K);
        }
        carry_details(
            &mut frame,
            (&s, &f),
            &details(&s, &f),
            (&map, &canvas),
            &[line],
            &|c| c,
        );
        let eyes: Vec<Pixel> = frame.positions().filter(|p| frame.get(*p) == E).collect();
        assert_eq!(eyes.len(), 2, "{eyes:?}");
        assert_eq!(eyes[0], Pixel::new(3, 2));
        let right = eyes[1];
        assert!((right.x - 6).abs() <= 1 && (right.y - 2).abs() <= 1 && right.x != 6);
        assert_eq!(frame.get(Pixel::new(6, 2)), K);
    }

    #[test]
    fn a_detail_under_a_thick_line_steps_two_pixels_aside() {
        let (s, mut frame, map, canvas) = translated_face();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        // A line over the right eye's landing pixel (6, 2) and all eight
        // pixels around it: no one-pixel shift fits.
        let pixels: Vec<Pixel> = (1..4)
            .flat_map(|y| (5..8).map(move |x| Pixel::new(x, y)))
            .collect();
        for p in &pixels {
            frame.set(*p, K);
        }
        let line = RasterLine {
            colours: vec![K; pixels.len()],
            pixels,
        };
        carry_details(
            &mut frame,
            (&s, &f),
            &details(&s, &f),
            (&map, &canvas),
            &[line],
            &|c| c,
        );
        let eyes: Vec<Pixel> = frame.positions().filter(|p| frame.get(*p) == E).collect();
        // (8, 2) is the outline, (4, 2) touches the left eye: (6, 4).
        assert_eq!(eyes, vec![Pixel::new(3, 2), Pixel::new(6, 4)]);
    }
}
