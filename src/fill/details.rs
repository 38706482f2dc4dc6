//! Small details carried as units (issue 16): eyes, highlights, buttons.
//!
//! The nearest-neighbour fill (paper §3, "Keyframe-based animation") samples
//! every pixel on its own, so a colour that covers only a pixel or two can
//! vanish, split or double when the mesh turns or stretches. A **detail**
//! ([`details`]) is an 8-connected region of one colour that the whole
//! source uses for at most [`MAX_PIXELS`] pixels, none of them a feature-line
//! or dark-area pixel, and not an outline colour (at or below the threshold). [`carry_details`] moves each detail rigidly with the deformation
//! of its **anchor** (its pixel nearest to the region's centroid): the frame
//! pixel whose inverse-mapped source point is nearest to the anchor's centre
//! is where the anchor lands, and every pixel of the detail is stamped at
//! the same offset. Before stamping, whatever the fill made of the detail
//! colours elsewhere is painted over with the most common other colour
//! around it, so a detail is never split, doubled or merged with another of
//! its colour. A stamp never covers a line pixel of the frame nor a
//! transparent pixel (the silhouette is the fill's). At the rest pose and
//! under an integer translation every anchor lands on its own image, so the
//! frame is unchanged there.
//!
//! Status: not called by [`super::Fill::frame`] yet. Hooked in after the
//! settling step, on the 23 shared sprites' 30° turn (black outlines) it
//! changed the details lost per frame (`quality --selout`) from 5.00 to 4.44
//! for `optimized` but from 2.64 to 2.88 for `bresenham`, and added L
//! corners on the squash (2052 → 2063, `optimized`); it stays unhooked until
//! that is understood.

use crate::geom::{NEIGHBOURS8, Pixel, Point};
use crate::lines::FeatureSet;
use crate::raster::bresenham::RasterLine;
use crate::raster::warp::Canvas;
use crate::raster::{Rgba, Sprite, is_opaque};

/// The most pixels a colour may cover in the source for its regions to be
/// details ("a colour used by at most a dozen pixels").
pub const MAX_PIXELS: usize = 12;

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
        let Some(i) = source.index(p) else { continue };
        let c = source.get(p);
        if seen[i] || !is_opaque(c) || !small(c) {
            continue;
        }
        seen[i] = true;
        let mut pixels = vec![p];
        let mut stack = vec![p];
        while let Some(q) = stack.pop() {
            for r in q.neighbours8() {
                if let Some(j) = source.index(r)
                    && !seen[j]
                    && source.get(r) == c
                {
                    seen[j] = true;
                    pixels.push(r);
                    stack.push(r);
                }
            }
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
pub fn carry_details(
    img: &mut Sprite,
    features: &FeatureSet,
    list: &[Detail],
    map: &[Option<Point>],
    canvas: &Canvas,
    lines: &[RasterLine],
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
    // Paint over what the fill made of the detail colours.
    let before = img.clone();
    for p in before.positions() {
        let c = before.get(p);
        if !is_opaque(c) || !is_detail(c) || img.index(p).is_some_and(|i| line_px[i]) {
            continue;
        }
        let mut votes: Vec<(Rgba, usize)> = Vec::new();
        for (dx, dy) in NEIGHBOURS8 {
            let r = p.offset(dx, dy);
            let q = before.get(r);
            let outline = features
                .threshold
                .is_some_and(|t| crate::lines::extract::darkness(q) <= t);
            if is_opaque(q)
                && !is_detail(q)
                && !outline
                && img.index(r).is_some_and(|j| !line_px[j])
            {
                match votes.iter_mut().find(|v| v.0 == q) {
                    Some(v) => v.1 += 1,
                    None => votes.push((q, 1)),
                }
            }
        }
        if let Some(v) = votes
            .iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
        {
            img.set(p, v.0);
        }
    }
    for (d, b) in list.iter().zip(&best) {
        let Some((_, target)) = b else { continue };
        let (dx, dy) = (target.x - d.anchor.x, target.y - d.anchor.y);
        for q in &d.pixels {
            let t = q.offset(dx, dy);
            let Some(i) = img.index(t) else { continue };
            if line_px[i] || !is_opaque(before.pixels()[i]) {
                continue;
            }
            img.set(t, d.colour);
        }
    }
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
        let s = face();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let d = details(&s, &f);
        // A frame as the fill might make it: the left eye doubled, the
        // right one gone; the map is a translation by (+1, 0).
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
        frame.set(Pixel::new(4, 2), E);
        frame.set(Pixel::new(6, 2), S);
        let map: Vec<Option<Point>> = frame
            .positions()
            .map(|p| Some(p.offset(-1, 0).center()))
            .collect();
        carry_details(&mut frame, &f, &d, &map, &canvas, &[]);
        let eyes: Vec<Pixel> = frame.positions().filter(|p| frame.get(*p) == E).collect();
        assert_eq!(eyes, vec![Pixel::new(3, 2), Pixel::new(6, 2)]);
        assert_eq!(frame.get(Pixel::new(4, 2)), S);
    }
}
