//! Measuring coloured line art: sel-out variants of a sprite made by our own
//! recolouring, line metrics that know the line colours from that
//! recolouring, and the "small details lost" count (issue 16).
//!
//! # Sel-out variants
//! Pixel artists often draw a *selective outline* ("sel-out"): each stretch
//! of the outline is a darker shade of the colour it borders instead of one
//! near-black. [`selout`] turns a black-outline sprite into such a sprite:
//! every outline pixel (the caller says which colours are outline, normally
//! the sprite's dark feature colours, [`super::Outline::is_dark`]) is
//! recoloured to a darker shade of the non-outline colour it borders most —
//! its 4-neighbours count twice, its diagonal neighbours once; a pixel with
//! no such neighbour looks two pixels away (5×5). The shade multiplies each
//! channel by [`Shade::factor`]; a shade that collides with a colour of the
//! sprite that is not recoloured is nudged darker until it does not. One
//! outline thus gets as many colours as it borders, and
//! [`Recoloured::line_colours`] lists them all.
//!
//! # Metrics that do not depend on the detector
//! The line pixels of a frame of a recoloured sprite are simply the pixels
//! whose colour is one of its line colours ([`Recoloured::outline`]); with
//! that [`super::Outline`], [`super::count_sequence`] counts broken lines
//! (extra 8-connected components against the source) and L corners exactly
//! as for black outlines, whatever the feature detector under test found.
//!
//! # Small details
//! A *detail* ([`small_details`]) is an 8-connected region of one colour
//! that the whole source uses for at most [`DETAIL_MAX_PIXELS`] pixels (an
//! eye, a highlight, a button); outline colours are not details.
//! [`details_lost`] counts, in one frame, the details of which fewer than
//! half the pixels are left: per colour, the frame's 8-connected regions of
//! that colour are matched to the source's details of that colour, largest
//! to largest, and a detail is kept when its region has at least half its
//! pixel count (a detail with no region left, or split into pieces smaller
//! than half, or merged with another of its colour so that one region is
//! missing, is lost). The position is not checked: a detail is only lost when
//! its colour is missing, thinned out or merged away.

use crate::geom::Pixel;
use crate::quality::Outline;
use crate::raster::{Rgba, Sprite, is_opaque};

/// The most pixels a colour may cover in the whole source for its regions
/// to be small details (issue 16: "a colour used by at most a dozen pixels").
pub const DETAIL_MAX_PIXELS: usize = 12;

/// How the outline shade is made from the colour it borders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shade {
    /// Each channel of the bordered colour times this (0 < factor < 1).
    pub factor: f64,
}

impl Default for Shade {
    fn default() -> Self {
        Shade { factor: 0.45 }
    }
}

/// A recoloured sprite and the colours its lines now have.
#[derive(Clone, Debug, PartialEq)]
pub struct Recoloured {
    pub sprite: Sprite,
    /// Every colour an outline pixel was given, sorted, distinct.
    pub line_colours: Vec<Rgba>,
}

impl Recoloured {
    /// The outline for [`super::count_sequence`]: exactly the line colours.
    pub fn outline(&self) -> Outline {
        Outline {
            threshold: None,
            colours: self.line_colours.clone(),
        }
    }
}

/// The sel-out variant of `sprite` (module doc): every opaque pixel whose
/// colour `is_outline` is recoloured to a darker shade of the non-outline
/// colour it borders most.
pub fn selout(sprite: &Sprite, is_outline: impl Fn(Rgba) -> bool, shade: Shade) -> Recoloured {
    let outline_px = |p: Pixel| sprite.is_opaque_at(p) && is_outline(sprite.get(p));
    let kept: Vec<Rgba> = sprite
        .palette()
        .into_iter()
        .filter(|c| !is_outline(*c))
        .collect();
    let mut out = sprite.clone();
    let mut line_colours = Vec::new();
    for p in sprite.positions() {
        if !outline_px(p) {
            continue;
        }
        let mut votes: Vec<(Rgba, u32)> = Vec::new();
        let vote = |votes: &mut Vec<(Rgba, u32)>, q: Pixel, w: u32| {
            if sprite.is_opaque_at(q) && !outline_px(q) {
                let c = sprite.get(q);
                match votes.iter_mut().find(|(v, _)| *v == c) {
                    Some(e) => e.1 += w,
                    None => votes.push((c, w)),
                }
            }
        };
        for (dx, dy) in crate::geom::NEIGHBOURS8 {
            vote(
                &mut votes,
                p.offset(dx, dy),
                if dx == 0 || dy == 0 { 2 } else { 1 },
            );
        }
        if votes.is_empty() {
            for dy in -2i32..=2 {
                for dx in -2i32..=2 {
                    if dx.abs() == 2 || dy.abs() == 2 {
                        vote(&mut votes, p.offset(dx, dy), 1);
                    }
                }
            }
        }
        let Some(bordered) = votes
            .iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
            .map(|v| v.0)
        else {
            line_colours.push(sprite.get(p));
            continue;
        };
        let c = darker(bordered, shade.factor, &kept);
        out.set(p, c);
        line_colours.push(c);
    }
    line_colours.sort_unstable();
    line_colours.dedup();
    Recoloured {
        sprite: out,
        line_colours,
    }
}

/// `c` times `factor` per channel, nudged darker (largest channel first)
/// until it is not one of `avoid`.
fn darker(c: Rgba, factor: f64, avoid: &[Rgba]) -> Rgba {
    let f = |v: u8| (f64::from(v) * factor).round().clamp(0.0, 255.0) as u8;
    let mut s = [f(c[0]), f(c[1]), f(c[2]), 255];
    while avoid.binary_search(&s).is_ok() {
        let k = (0..3).max_by_key(|&k| s[k]).unwrap_or(0);
        if s[k] == 0 {
            s[0] = 1;
            break;
        }
        s[k] -= 1;
    }
    s
}

/// `sprite` mirrored left to right.
pub fn mirrored(sprite: &Sprite) -> Sprite {
    let mut out = Sprite::new(sprite.width(), sprite.height());
    let w = sprite.width() as i32;
    for p in sprite.positions() {
        out.set(Pixel::new(w - 1 - p.x, p.y), sprite.get(p));
    }
    out
}

/// `sprite` with its channels rotated (R, G, B → G, B, R): the same art in
/// other hues, for variants the detector was not tuned on.
pub fn channels_rotated(sprite: &Sprite) -> Sprite {
    let mut out = sprite.clone();
    for c in out.pixels_mut() {
        if is_opaque(*c) {
            *c = [c[1], c[2], c[0], c[3]];
        }
    }
    out
}

/// One small detail of a source (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Detail {
    pub colour: Rgba,
    pub pixels: Vec<Pixel>,
}

/// The 8-connected regions of `img` of colour `c`, each as its pixels.
fn regions_of(img: &Sprite, c: Rgba) -> Vec<Vec<Pixel>> {
    let mut seen = vec![false; img.pixels().len()];
    if !is_opaque(c) {
        return Vec::new();
    }
    img.positions()
        .map(|p| img.region8(p, &mut seen, |i| img.pixels()[i] == c))
        .filter(|r| !r.is_empty())
        .collect()
}

/// The small details of `source` (module doc), colours that `excluded`
/// (outline colours) skipped; in palette order, then row-major.
pub fn small_details(source: &Sprite, excluded: impl Fn(Rgba) -> bool) -> Vec<Detail> {
    let mut out = Vec::new();
    for c in source.palette() {
        if excluded(c) {
            continue;
        }
        let n = source.pixels().iter().filter(|q| **q == c).count();
        if n > DETAIL_MAX_PIXELS {
            continue;
        }
        for pixels in regions_of(source, c) {
            out.push(Detail { colour: c, pixels });
        }
    }
    out
}

/// How many of `details` are lost in `frame` (module doc).
pub fn details_lost(details: &[Detail], frame: &Sprite) -> usize {
    let mut colours: Vec<Rgba> = details.iter().map(|d| d.colour).collect();
    colours.dedup();
    let mut lost = 0;
    for c in colours {
        let mut want: Vec<usize> = details
            .iter()
            .filter(|d| d.colour == c)
            .map(|d| d.pixels.len())
            .collect();
        want.sort_unstable_by(|a, b| b.cmp(a));
        let mut have: Vec<usize> = regions_of(frame, c).iter().map(Vec::len).collect();
        have.sort_unstable_by(|a, b| b.cmp(a));
        lost += crate::fill::details::lost_of(&want, &have);
    }
    lost
}

/// Details lost per frame, averaged over `frames` (0 for no frames).
pub fn details_lost_per_frame(details: &[Detail], frames: &[Sprite]) -> f64 {
    if frames.is_empty() {
        return 0.0;
    }
    let total: usize = frames.iter().map(|f| details_lost(details, f)).sum();
    total as f64 / frames.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Rgba = [0, 0, 0, 255];
    const G: Rgba = [40, 200, 40, 255];
    const R: Rgba = [200, 40, 40, 255];
    const W: Rgba = [255, 255, 255, 255];

    fn pal() -> Vec<(char, Rgba)> {
        vec![('#', K), ('g', G), ('r', R), ('w', W)]
    }

    #[test]
    fn selout_shades_each_outline_pixel_after_its_neighbour() {
        let s = Sprite::from_ascii(&["######", "#gggr#", "######"], &pal());
        let r = selout(&s, |c| c == K, Shade { factor: 0.5 });
        let dg = [20, 100, 20, 255];
        let dr = [100, 20, 20, 255];
        assert_eq!(r.line_colours, vec![dg, dr]);
        assert_eq!(r.sprite.get(Pixel::new(1, 0)), dg);
        assert_eq!(r.sprite.get(Pixel::new(0, 1)), dg);
        assert_eq!(r.sprite.get(Pixel::new(4, 2)), dr);
        assert_eq!(r.sprite.get(Pixel::new(5, 1)), dr);
        assert_eq!(r.sprite.get(Pixel::new(2, 1)), G);
        // A shade that is already a fill colour is nudged darker.
        assert_eq!(
            darker(W, 0.5, &[[128, 128, 128, 255]]),
            [128, 128, 127, 255]
        );
    }

    #[test]
    fn two_details_merged_into_one_lose_one() {
        let s = Sprite::from_ascii(&["rrrrrrrrrrrrr", "rwrrrrrrrrrwr"], &pal());
        let d = small_details(&s, |c| c == K);
        assert_eq!(d.len(), 2);
        assert!(d.iter().all(|d| d.colour == W && d.pixels.len() == 1));
        let merged = Sprite::from_ascii(&["rrrrrrrrrrrrr", "rrrrrwwrrrrrr"], &pal());
        assert_eq!(details_lost(&d, &merged), 1);
    }

    #[test]
    fn details_lost_counts_per_colour_largest_to_largest() {
        let s = Sprite::from_ascii(&["wwggggggggggggw"], &pal());
        let d = small_details(&s, |c| c == K);
        // Green covers 12 pixels: still a detail colour; white has two regions.
        assert_eq!(d.iter().filter(|d| d.colour == W).count(), 2);
        assert_eq!(details_lost(&d, &s), 0);
        let thinned = Sprite::from_ascii(&["wgggggggggggggg"], &pal());
        // The 2-pixel white keeps 1 (half), the lone white is gone.
        assert_eq!(details_lost(&d, &thinned), 1);
        let gone = Sprite::from_ascii(&["ggggggggggggggg"], &pal());
        assert_eq!(details_lost(&d, &gone), 2);
        assert_eq!(details_lost_per_frame(&d, &[s, gone]), 1.0);
    }
}
