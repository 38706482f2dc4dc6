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
//! # Every darkness level too ([`Family`])
//! The detector's line colours miss lines: a dark wheel block, the dark
//! inner lines of black-outline art (`cr_elephant`'s dark blues), sel-out
//! shades of dark fills that no test took. So the repair keeps more sets
//! whole, in two nested families, each level from the smallest set up:
//! * **darkness**: for every darkness `max(R, G, B)` of the palette up to
//!   [`crate::lines::extract::AUTO_MAX_CHANNEL`], the colours at or below
//!   it (the paper's threshold, at every threshold a sprite could have);
//! * **relative darkness** ([`relative_levels`]): colours darker than most
//!   of what they border, by the share of lighter neighbours.
//!
//! The pieces of every level of a family are counted in one union-find
//! pass over the pixels in order of level ([`Family::pieces`]), and only a
//! level with more pieces than the source is repaired. Guards: a bridge in
//! a detector line colour must add no L corner to those lines (as
//! [`crate::quality::l_corners`] counts them; without it, black outlines
//! got +13 L corners on the turn) nor complete a 2×2 block of them (the
//! line two pixels wide: cr_butterfly's squash had one; with the guard the
//! squash's 2×2 outline blocks went 2 → 1 on the shared sprites and on the
//! variants, rigid turn unchanged), and no repair grows a small detail or
//! loses one ([`crate::fill::details::lost_of`]: without it, details lost
//! per frame on black outlines rose 2.43 → 2.69). The pipeline runs the
//! repair again after the steady fill ([`crate::fill::steady`]), which can
//! cut a line the repair had joined.
//!
//! **A bridge joins only what the source joined.** Given the frame's
//! inverse map, each frame piece has *origins*: the source pieces (of the
//! same colour set) within one pixel of the source points its pixels map
//! to. A bridge may touch only pieces that share an origin with the piece
//! it grows from (or a piece with no origin, a stray of the fill), and none
//! that does not. Without this the count alone decided, and the repair
//! bridged the smallest piece to whatever lay beside it: on the squash of
//! gk_mochi an eye was joined to the outline above it (regression test
//! `an_eye_beside_the_outline_is_not_bridged_to_it`). With it (turn): black
//! outlines flicker 2.64 → 2.62 per 100 px, shimmer 2.06 → 2.03, L 1933 →
//! 1932; broken coloured lines sel-out 1 → 1, unseen 25 → 26, "every colour
//! up to max channel 64" 4 → 11 (nod 4 → 9): those repairs had lowered the
//! count by merging pieces the source kept apart.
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
//! With the families, their guards and the second run (turn; nod in
//! brackets): sel-out 17 → 2 (4 → 3), unseen 50 → 23 (21 → 16), "every
//! colour up to max channel 64" 17 → 2 (10 → 2); on the variants not tuned
//! on (`/tmp/s5/variants`: mirrored, recoloured): 29 → 14 (19 → 9), 43 →
//! 30 (18 → 14), 24 → 1 (18 → 1). Darkness family alone: 17 → 15, 50 →
//! 48, 17 → 0; both families without the second run: 17 → 6, 50 → 28, 17
//! → 4. Black outlines stay at 0 broken; their L corners 1933 → 1934 (nod
//! 1993 → 1994, grow 1579 → 1582, squash 1515 = 1515), details lost 2.43
//! = 2.43, shimmer 2.21 → 2.27 (the repairs are not steady across frames).
//! Cost: `keep_lines_whole` on a frame with nothing to repair (the lined
//! demo creature, 12 optimized frames, its canvas) 0.21 ms, run twice per
//! `optimized` frame; `Connect::new` 0.37 ms per tween (timed under load
//! with an example loop of 200 runs).
//! What is left (`examples/selout_breaks.rs`): textured bodies
//! (`cr_butterfly`, `cr_jelly`) whose shades are neither among the
//! darkest colours nor darker than what they border.
//!
//! Every colour written is a colour of the frame (palette kept), drawn
//! lines are never touched, and a frame with no more pieces than the
//! source (the rest pose, an integer translation) is left as it is.

use crate::geom::{Pixel, Point};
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

/// True when making `g` a pixel of the colours `of` (sorted) adds an L
/// corner (an `of` pixel with `of` pixels beside and above or below it and
/// the pixel closing the square not `of`, as [`crate::quality::l_corners`]
/// counts them) among the pixels around it.
fn adds_l_corner(img: &Sprite, g: Pixel, of: &[Rgba], shown: &dyn Fn(Rgba) -> Rgba) -> bool {
    let base = |q: Pixel| {
        img.index(q).is_some_and(|i| {
            let c = shown(img.pixels()[i]);
            is_opaque(c) && of.binary_search(&c).is_ok()
        })
    };
    let corners = |on: &dyn Fn(Pixel) -> bool| {
        crate::quality::l_corners_of(std::iter::once(g).chain(g.neighbours8()), on)
    };
    let before = corners(&base);
    corners(&|q: Pixel| q == g || base(q)) > before
}

/// True when making `g` a pixel of the colours `of` (sorted) completes a
/// 2×2 block of `of` pixels: the line would be two pixels wide there.
fn completes_block(img: &Sprite, g: Pixel, of: &[Rgba], shown: &dyn Fn(Rgba) -> Rgba) -> bool {
    let on = |q: Pixel| {
        img.index(q).is_some_and(|i| {
            let c = shown(img.pixels()[i]);
            is_opaque(c) && of.binary_search(&c).is_ok()
        })
    };
    [(-1, -1), (0, -1), (-1, 0), (0, 0)].iter().any(|&(x, y)| {
        let c = g.offset(x, y);
        [(0, 0), (1, 0), (0, 1), (1, 1)]
            .iter()
            .map(|&(dx, dy)| c.offset(dx, dy))
            .all(|q| q == g || on(q))
    })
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
    /// For each of [`Connect::detail_colours`], the sizes of its source
    /// regions, largest first: a repair never loses a detail
    /// ([`crate::fill::details::lost_of`]).
    pub detail_sizes: Vec<Vec<usize>>,
    /// Nested families of line-colour sets ([`Family`]): the darkness
    /// levels and the levels of relative darkness.
    pub families: Vec<Family>,
    /// The source as its colours are shown: where a frame's pieces came
    /// from (a bridge joins only pieces of one source piece).
    pub shown_source: Option<Sprite>,
}

/// The highest darkness level whose pieces are kept ([`Family`]).
const MAX_LEVEL: u8 = crate::lines::extract::AUTO_MAX_CHANNEL;

/// One nested family of line-colour sets: each colour of the source has a
/// level (lower = more like a line), and for every level `t` the colours
/// at or below it are one set whose pieces are kept. Colours without a
/// level are in no set.
#[derive(Clone, Debug, Default)]
pub struct Family {
    /// (shown colour, level), sorted by colour.
    pub level: Vec<(Rgba, u8)>,
    /// The levels that occur, increasing, each with the source's pieces of
    /// its set.
    pub source: Vec<(u8, usize)>,
}

impl Family {
    /// The family of `levels` (colour → level) on the source `shown_src`.
    fn new(shown_src: &Sprite, mut level: Vec<(Rgba, u8)>) -> Family {
        level.sort_unstable();
        level.dedup_by_key(|e| e.0);
        let mut f = Family {
            level,
            source: Vec::new(),
        };
        let counts = f.pieces(shown_src, &|c| c);
        let mut present: Vec<u8> = f.level.iter().map(|e| e.1).collect();
        present.sort_unstable();
        present.dedup();
        f.source = present
            .into_iter()
            .map(|t| (t, counts[usize::from(t)]))
            .collect();
        f
    }

    fn level_of(&self, c: Rgba) -> Option<u8> {
        self.level
            .binary_search_by(|e| e.0.cmp(&c))
            .ok()
            .map(|i| self.level[i].1)
    }

    /// The colours of the set of level `t`, sorted.
    fn colours(&self, t: u8) -> Vec<Rgba> {
        self.level
            .iter()
            .filter(|e| e.1 <= t)
            .map(|e| e.0)
            .collect()
    }

    /// For every level `t` up to the highest, the number of 8-connected
    /// pieces of the pixels of `img` whose colour (as `shown`) has a level
    /// at or below `t`: one union-find pass over the pixels taken in order
    /// of level (each level's pieces are the previous level's joined by
    /// the pixels added).
    fn pieces(&self, img: &Sprite, shown: &dyn Fn(Rgba) -> Rgba) -> Vec<usize> {
        let top = self
            .level
            .iter()
            .map(|e| usize::from(e.1))
            .max()
            .unwrap_or(0);
        let n = img.pixels().len();
        let mut buckets: Vec<Vec<usize>> = vec![Vec::new(); top + 1];
        let mut level = vec![usize::MAX; n];
        for (i, v) in img.pixels().iter().enumerate() {
            let c = shown(*v);
            if let Some(t) = is_opaque(c).then(|| self.level_of(c)).flatten() {
                level[i] = usize::from(t);
                buckets[usize::from(t)].push(i);
            }
        }
        let mut parent: Vec<usize> = (0..n).collect();
        let (w, h) = (img.width() as i32, img.height() as i32);
        let mut count = 0usize;
        let mut out = Vec::with_capacity(top + 1);
        for (t, bucket) in buckets.iter().enumerate() {
            for &i in bucket {
                count += 1;
                let (x, y) = ((i as i32) % w, (i as i32) / w);
                for (dx, dy) in crate::geom::NEIGHBOURS8 {
                    let (qx, qy) = (x + dx, y + dy);
                    if qx < 0 || qy < 0 || qx >= w || qy >= h {
                        continue;
                    }
                    let j = (qy * w + qx) as usize;
                    if level[j] > t {
                        continue;
                    }
                    let (a, b) = (
                        crate::geom::union_root(&mut parent, i),
                        crate::geom::union_root(&mut parent, j),
                    );
                    if a != b {
                        parent[a] = b;
                        count -= 1;
                    }
                }
            }
            out.push(count);
        }
        out
    }
}

/// The levels of relative darkness: per colour, the share of its source
/// pixels' opaque 8-neighbours of another colour that are lighter (luma
/// above and at least 1 / [`crate::lines::structure::RING_RATIO`] times
/// its own); a colour with at least half lighter gets level
/// `round(20 × (1 − share))` (0 when all are lighter).
fn relative_levels(src: &Sprite) -> Vec<(Rgba, u8)> {
    use crate::lines::structure::{RING_RATIO, luma};
    let mut counts: std::collections::HashMap<Rgba, (usize, usize)> =
        std::collections::HashMap::new();
    for p in src.positions() {
        let c = src.get(p);
        if !is_opaque(c) {
            continue;
        }
        let lc = f64::from(luma(c));
        let e = counts.entry(c).or_default();
        for q in p.neighbours8() {
            let d = src.get(q);
            if !is_opaque(d) || d == c {
                continue;
            }
            let ld = f64::from(luma(d));
            e.0 += 1;
            e.1 += usize::from(lc < ld && lc <= RING_RATIO * ld);
        }
    }
    counts
        .into_iter()
        .filter(|&(_, (n, l))| n > 0 && 2 * l >= n)
        .map(|(c, (n, l))| (c, (20.0 * (1.0 - l as f64 / n as f64)).round() as u8))
        .collect()
}

/// The 8-connected pieces of the pixels of `src` whose colour is one of
/// `colours` (sorted), as a label per pixel (`usize::MAX`: none).
fn source_labels(src: &Sprite, colours: &[Rgba]) -> Vec<usize> {
    let mut label = vec![usize::MAX; src.pixels().len()];
    for (k, piece) in pieces(src, colours, &|c| c).iter().enumerate() {
        for p in piece {
            if let Some(i) = src.index(*p) {
                label[i] = k;
            }
        }
    }
    label
}

/// The source pieces (`labels` of [`source_labels`]) a frame piece came
/// from: for each of its pixels, the labelled source pixels within one
/// pixel of the source point it maps to; sorted, distinct.
fn origins_of(
    piece: &[Pixel],
    img: &Sprite,
    map: &[Option<Point>],
    src: &Sprite,
    labels: &[usize],
) -> Vec<usize> {
    let mut out = Vec::new();
    for p in piece {
        let Some(Some(q)) = img.index(*p).and_then(|i| map.get(i)) else {
            continue;
        };
        let c = q.to_pixel();
        for dy in -1..=1 {
            for dx in -1..=1 {
                if let Some(i) = src.index(Pixel::new(c.x + dx, c.y + dy))
                    && labels[i] != usize::MAX
                {
                    out.push(labels[i]);
                }
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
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
        let detail_sizes = detail_colours
            .iter()
            .map(|c| crate::fill::details::region_sizes(&shown_src, *c, &|v| v))
            .collect();
        let darkness: Vec<(Rgba, u8)> = shown_src
            .palette()
            .into_iter()
            .map(|c| (c, crate::lines::extract::darkness(c)))
            .filter(|e| e.1 <= MAX_LEVEL)
            .collect();
        let families = vec![
            Family::new(&shown_src, darkness),
            Family::new(&shown_src, relative_levels(&shown_src)),
        ];
        Connect {
            colours,
            source_pieces,
            detail_colours,
            detail_sizes,
            families,
            shown_source: Some(shown_src),
        }
    }

    /// The repair of the module doc on one frame; `lines` are the frame's
    /// drawn lines. Returns how many pieces were joined or erased.
    pub fn keep_lines_whole(
        &self,
        img: &mut Sprite,
        lines: &[RasterLine],
        map: Option<&[Option<Point>]>,
        shown: &dyn Fn(Rgba) -> Rgba,
    ) -> usize {
        if self.colours.is_empty() && self.families.is_empty() {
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
        let mut done = self.repair(
            img,
            (&self.colours, self.source_pieces),
            &[],
            (&drawn, map),
            shown,
        );
        for f in &self.families {
            let mut counts = f.pieces(img, shown);
            for &(t, source) in &f.source {
                if counts[usize::from(t)] <= source {
                    continue;
                }
                let n = self.repair(
                    img,
                    (&f.colours(t), source),
                    &self.colours,
                    (&drawn, map),
                    shown,
                );
                if n > 0 {
                    done += n;
                    counts = f.pieces(img, shown);
                }
            }
        }
        done
    }

    /// Details lost in `img` among the detail colours `of`.
    fn details_lost(&self, img: &Sprite, of: &[Rgba], shown: &dyn Fn(Rgba) -> Rgba) -> usize {
        of.iter()
            .filter_map(|c| self.detail_colours.binary_search(c).ok())
            .map(|k| {
                let have = crate::fill::details::region_sizes(img, self.detail_colours[k], shown);
                crate::fill::details::lost_of(&self.detail_sizes[k], &have)
            })
            .sum()
    }

    /// The repair of the module doc for one set of line colours (sorted)
    /// whose source has `source_pieces` pieces.
    fn repair(
        &self,
        img: &mut Sprite,
        (colours, source_pieces): (&[Rgba], usize),
        avoid: &[Rgba],
        (drawn, map): (&[bool], Option<&[Option<Point>]>),
        shown: &dyn Fn(Rgba) -> Rgba,
    ) -> usize {
        let is_line = |c: Rgba| is_opaque(c) && colours.binary_search(&c).is_ok();
        // The source's pieces, labelled only once a repair is needed (most
        // calls find the frame whole and return at the first count).
        let mut labels: Option<Option<Vec<usize>>> = None;
        let is_detail = |c: Rgba| self.detail_colours.binary_search(&c).is_ok();
        let mut done = 0;
        while done < MAX_REPAIRS {
            let mut ps = pieces(img, colours, shown);
            if ps.len() <= source_pieces {
                break;
            }
            ps.sort_by_key(Vec::len);
            let labels = labels.get_or_insert_with(|| {
                self.shown_source
                    .as_ref()
                    .map(|src| source_labels(src, colours))
            });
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
            let origins: Vec<Vec<usize>> = match (map, &*labels, &self.shown_source) {
                (Some(m), Some(l), Some(src)) => ps
                    .iter()
                    .map(|piece| origins_of(piece, img, m, src, l))
                    .collect(),
                _ => vec![Vec::new(); ps.len()],
            };
            // Pieces `a` and `b` may be joined: they came from one source
            // piece, or one of them comes from none (a stray of the fill).
            let joinable = |a: usize, b: usize| {
                let (oa, ob) = (&origins[a], &origins[b]);
                oa.is_empty() || ob.is_empty() || oa.iter().any(|o| ob.binary_search(o).is_ok())
            };
            let mut repaired = false;
            for (k, piece) in ps.iter().enumerate() {
                // 1. A bridge pixel: opaque first, then transparent.
                let mut bridge: Option<(bool, Pixel, Rgba)> = None;
                'search: for p in piece {
                    // A bridge in a detail's colour would grow it.
                    let pc = shown(img.get(*p));
                    if is_detail(pc) {
                        continue;
                    }
                    let guarded = avoid.binary_search(&pc).is_ok();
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
                        if g.neighbours8().iter().any(|r| {
                            let o = owner_at(*r);
                            o != usize::MAX && o != k && joinable(k, o)
                        }) && !g.neighbours8().iter().any(|r| {
                            let o = owner_at(*r);
                            o != usize::MAX && o != k && !joinable(k, o)
                        }) && !(guarded
                            && (adds_l_corner(img, g, avoid, shown)
                                || completes_block(img, g, avoid, shown)))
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
                    let mut of: Vec<Rgba> = piece
                        .iter()
                        .map(|p| shown(img.get(*p)))
                        .filter(|c| is_detail(*c))
                        .collect();
                    of.sort_unstable();
                    of.dedup();
                    let lost = self.details_lost(img, &of, shown);
                    let mut painted = 0;
                    for p in piece {
                        let around = super::majority_neighbour(&before, *p, shown, |_, q| {
                            is_opaque(q) && !is_line(q) && !is_detail(q)
                        });
                        if let Some(v) = around {
                            img.set(*p, v);
                            painted += 1;
                        }
                    }
                    if painted == piece.len() && self.details_lost(img, &of, shown) <= lost {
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
        assert_eq!(c.keep_lines_whole(&mut frame, &[], None, &|c| c), 1);
        assert_eq!(pieces(&frame, &c.colours, &|c| c).len(), 1);
        let changed: Vec<Pixel> = frame
            .positions()
            .filter(|p| frame.get(*p) == D && !matches!(p.y, 0 | 1 | 3 | 4))
            .collect();
        assert_eq!(changed.len(), 1, "{:?}", rows(&frame));
        assert_eq!(changed[0].y, 2);
        assert!(matches!(changed[0].x, 0 | 1 | 5 | 6), "{changed:?}");
    }

    /// Regression (found by eye on the squash of gk_mochi, frame 6): with
    /// a line cut elsewhere, the repair bridged the smallest piece, an eye,
    /// to the outline above it. A bridge joins only pieces that came from
    /// one source piece.
    #[test]
    fn an_eye_beside_the_outline_is_not_bridged_to_it() {
        let pal = [('d', D), ('g', G)];
        let s = Sprite::from_ascii(
            &[
                "ddddddddd",
                "dgggggggd",
                "dgggggggd",
                "dgggdgggd",
                "dgggdgggd",
                "dgggggggd",
                "ddddddddd",
            ],
            &pal,
        );
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let c = Connect::new(&s, &f, &|c| c);
        assert_eq!(c.source_pieces, 2);
        // The eye moved up a row (one green pixel from the outline), and
        // the outline is cut on both sides.
        let mut frame = Sprite::from_ascii(
            &[
                "ddddddddd",
                "dgggggggd",
                "ggggdgggg",
                "dgggdgggd",
                "dgggggggd",
                "dgggggggd",
                "ddddddddd",
            ],
            &pal,
        );
        // The eye's pixels map to the source eye, the rest to themselves.
        let map: Vec<Option<Point>> = frame
            .positions()
            .map(|p| {
                let y = if p.x == 4 && matches!(p.y, 2 | 3) {
                    p.y + 1
                } else {
                    p.y
                };
                Some(Point::new(f64::from(p.x), f64::from(y)))
            })
            .collect();
        assert_eq!(pieces(&frame, &c.colours, &|c| c).len(), 3);
        let mut without = frame.clone();
        c.keep_lines_whole(&mut without, &[], None, &|c| c);
        // Without the map the eye is bridged to the outline above it.
        assert_ne!(rows(&without)[1], "dgggggggd", "{:?}", rows(&without));
        c.keep_lines_whole(&mut frame, &[], Some(&map), &|c| c);
        assert_eq!(rows(&frame)[1], "dgggggggd", "{:?}", rows(&frame));
        assert_eq!(
            pieces(&frame, &c.colours, &|c| c).len(),
            2,
            "{:?}",
            rows(&frame)
        );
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
        assert_eq!(c.keep_lines_whole(&mut frame, &[], None, &|c| c), 1);
        assert_eq!(rows(&frame), rows(&s));
        // A stray on a drawn line is the line's: kept.
        let mut frame = s.clone();
        frame.set(Pixel::new(4, 3), D);
        let line = RasterLine {
            pixels: vec![Pixel::new(4, 3)],
            colours: vec![D],
        };
        assert_eq!(c.keep_lines_whole(&mut frame, &[line], None, &|c| c), 0);
        assert_eq!(frame.get(Pixel::new(4, 3)), D);
    }

    #[test]
    fn every_darkness_level_is_counted() {
        // Darkness 10 at the ends, 50 in the middle: two pieces at level
        // 10, one at 50.
        let s = Sprite::from_ascii(
            &["a.a", "aba"],
            &[('a', [10, 0, 0, 255]), ('b', [50, 50, 50, 255])],
        );
        let f = Family::new(&s, vec![([10, 0, 0, 255], 10), ([50, 50, 50, 255], 50)]);
        assert_eq!(f.source, vec![(10, 2), (50, 1)]);
        let counts = f.pieces(&s, &|c| c);
        assert_eq!(
            (counts[9], counts[10], counts[49], counts[50]),
            (0, 2, 2, 1)
        );
    }

    #[test]
    fn a_dark_band_the_detector_did_not_take_is_joined() {
        // A two-pixel band of dark blue: no thin run, no line colour.
        const B: Rgba = [20, 20, 60, 255];
        let pal = [('b', B), ('g', G)];
        let s = Sprite::from_ascii(
            &[
                "ggggggggg",
                "ggggggggg",
                "bbbbbbbbb",
                "bbbbbbbbb",
                "ggggggggg",
            ],
            &pal,
        );
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let c = Connect::new(&s, &f, &|c| c);
        assert!(c.colours.is_empty(), "{:?}", c.colours);
        // Cut through at x = 4.
        let mut frame = Sprite::from_ascii(
            &[
                "ggggggggg",
                "ggggggggg",
                "bbbbgbbbb",
                "bbbbgbbbb",
                "ggggggggg",
            ],
            &pal,
        );
        assert_eq!(pieces(&frame, &[B], &|c| c).len(), 2);
        assert_eq!(c.keep_lines_whole(&mut frame, &[], None, &|c| c), 1);
        assert_eq!(pieces(&frame, &[B], &|c| c).len(), 1);
        let changed = frame
            .positions()
            .filter(|p| frame.get(*p) == B && p.x == 4)
            .count();
        assert_eq!(changed, 1);
    }

    #[test]
    fn a_bridge_that_makes_an_l_corner_is_seen() {
        let s = Sprite::from_ascii(&["kk..", "....", "...."], &[('k', [0, 0, 0, 255])]);
        let k = [[0, 0, 0, 255]];
        // (1, 1) under the right end: (1, 0) becomes an L corner.
        assert!(adds_l_corner(&s, Pixel::new(1, 1), &k, &|c| c));
        // (2, 1) continues the line diagonally.
        assert!(!adds_l_corner(&s, Pixel::new(2, 1), &k, &|c| c));
    }

    #[test]
    fn a_bridge_that_makes_a_two_pixel_wide_line_is_seen() {
        let k = [[0, 0, 0, 255]];
        let mut s = Sprite::new(3, 3);
        for p in [(0, 0), (1, 0), (0, 1)] {
            s.set(Pixel::new(p.0, p.1), k[0]);
        }
        // (1, 1) closes the square of (0, 0), (1, 0), (0, 1).
        assert!(completes_block(&s, Pixel::new(1, 1), &k, &|c| c));
        assert!(!completes_block(&s, Pixel::new(2, 1), &k, &|c| c));
        assert!(!completes_block(&s, Pixel::new(2, 2), &k, &|c| c));
    }

    #[test]
    fn a_whole_frame_is_left_alone() {
        let s = ring();
        let f = extract(&s, &FeatureSource::Auto).unwrap_or_else(|e| panic!("{e}"));
        let c = Connect::new(&s, &f, &|c| c);
        let mut frame = s.clone();
        assert_eq!(c.keep_lines_whole(&mut frame, &[], None, &|c| c), 0);
        assert_eq!(frame, s);
    }
}
