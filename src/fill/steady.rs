//! Steady fill: one-frame colour blinks between the lines are held still
//! (issue 15, method `optimized`).
//!
//! The fill of each frame is a nearest-neighbour sample of the deformed
//! source ([`super::sample`], paper §3), taken frame by frame. Where a
//! colour boundary, a dithered patch or a one-pixel detail moves across a
//! pixel, the nearest source pixel changes from frame to frame, and a pixel
//! may show colour `A`, then `B`, then `A` again: a one-frame *blink*, the
//! whole-sprite shimmer of [`crate::quality::shimmer`]. The paper asks for
//! temporal coherence of the lines (§4.1, the `E_tc` term); this stage
//! gives the fill the same care, after the frames are filled.
//!
//! [`steady_blinks`] walks the in-between frames in order, `n = 1 … N − 2`
//! (keyframes and locked frames are left alone), and for each pixel `i`
//! compares frame `n` with the already steadied frame `n − 1` and the
//! frame `n + 1`. When frames `n − 1` and `n + 1` agree on a colour `A`
//! and frame `n` shows another, the pixel takes `A` again, provided that
//!
//! 1. the pixel is fill in all three frames (on no drawn line of frame `n`,
//!    `n − 1` or `n + 1`; lines belong to the optimizer, whose own
//!    temporal term decides their motion);
//! 2. `A` is already beside the pixel in frame `n`, on its side of the
//!    lines: one of its 4-neighbours there is no line pixel and has colour
//!    `A` (a 4-connected step never crosses an 8-connected line, so no
//!    colour is carried across a line, and holding `A` only moves the edge
//!    between `A` and `B` back to where frames `n ± 1` have it);
//! 3. `A` is *plausible* at the pixel in frame `n`: its source point `p`
//!    (from [`crate::raster::warp::inverse_map`]) lies within
//!    [`Steady::tolerance`] of the centre of a non-line source pixel of
//!    colour `A` (outside the sprite counts as transparent; an unmapped
//!    pixel allows only transparency). So the held colour is one the
//!    sample could have taken had the boundary been a little further on:
//!    no colour the source lacks, and no colour from far away;
//! 4. `B` stays in the frame: another pixel among the 8 around it that is
//!    neither a line pixel nor itself held keeps `B`. A one-pixel detail
//!    that moves (an eye highlight, a cheek) shows up at a new pixel every
//!    frame, which is a blink at every pixel it visits; holding those
//!    would erase the detail from the frame.
//!
//! On the 23 shared sprites (30° turn, 7 frames) this took the shimmer of
//! `optimized` from 3.99 to 2.58 blinks per in-between frame per 100
//! pixels, and on the nod from 1.82 to 1.12. Rules 2 and 4 cost some of
//! that (without them: 2.17 and 0.93) and are kept: without rule 4 moving
//! one-pixel details vanished from whole frames of the demo. A stricter
//! rule 4 (the number of `B` pixels in the 5×5 window may not fall below
//! that of frames `n ± 1`) held fewer blinks (3.10 and 1.33).
//!
//! A tolerance below 1 leaves a frame whose source points are all pixel
//! centres (the rest pose, an integer translation) untouched: the only
//! source pixel within the tolerance of a centre is the pixel itself,
//! whose colour the frame already shows.
//!
//! The walk is sequential in frame order (frame `n` reads the steadied
//! frame `n − 1`), so the result is the same however the frames before it
//! were computed.

use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::raster::bresenham::RasterLine;
use crate::raster::{Rgba, Sprite, TRANSPARENT, is_opaque};

/// The settings of [`steady_blinks`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steady {
    /// How far (source pixels, from the sample point to a pixel centre) a
    /// held colour may be (module doc, rule 3). Below 1 (module doc); the
    /// default, 0.99, was chosen by measurement on the shared sprites (0.8
    /// and 0.9 hold fewer blinks; the whole-sprite shimmer of the 30° turn
    /// fell from 3.99 to 2.48, 2.33 and 2.17 per in-between frame per 100
    /// pixels at 0.8, 0.9 and 0.99).
    pub tolerance: f64,
}

impl Default for Steady {
    fn default() -> Self {
        Steady { tolerance: 0.99 }
    }
}

/// One frame as [`steady_blinks`] sees it.
#[derive(Clone, Copy, Debug)]
pub struct SteadyFrame<'a> {
    /// The frame's inverse map (canvas pixels, row-major).
    pub map: &'a [Option<Point>],
    /// The lines drawn into the frame (canvas coordinates).
    pub lines: &'a [RasterLine],
    /// False for a keyframe or a locked frame: never changed.
    pub free: bool,
}

/// The key of a frame's own colours: every fully transparent pixel is
/// [`TRANSPARENT`].
pub fn same_colour(c: Rgba) -> Rgba {
    if is_opaque(c) { c } else { TRANSPARENT }
}

/// True when `colour` (a colour as `key` gives it) is plausible at source
/// point `p` (module doc, rule 3): a non-line source pixel whose key is
/// that colour has its centre within `tolerance` of `p`.
pub fn plausible(
    source: &Sprite,
    features: &FeatureSet,
    (p, colour): (Option<Point>, Rgba),
    tolerance: f64,
    key: &dyn Fn(Rgba) -> Rgba,
) -> bool {
    let Some(p) = p else {
        return colour == TRANSPARENT;
    };
    let c = p.to_pixel();
    let reach = tolerance.ceil() as i32;
    let t2 = tolerance * tolerance;
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            let q = c.offset(dx, dy);
            if features.is_feature(q) || key(source.get(q)) != colour {
                continue;
            }
            if (q.center() - p).length_squared() <= t2 {
                return true;
            }
        }
    }
    false
}

/// A mask of the canvas: the drawn line pixels of a frame.
fn line_mask(width: u32, height: u32, lines: &[RasterLine]) -> Vec<bool> {
    let (w, h) = (width as i32, height as i32);
    let mut mask = vec![false; (w * h) as usize];
    for l in lines {
        for p in &l.pixels {
            if p.x >= 0 && p.y >= 0 && p.x < w && p.y < h {
                mask[(p.y * w + p.x) as usize] = true;
            }
        }
    }
    mask
}

/// Holds the one-frame blinks of the fill still (module doc). `frames`
/// and `info` are in frame order and of the same length; every frame has
/// the same size. Colours are compared as `key` maps them (the frame's own
/// colour, normalised, for [`same_colour`]; a layered run tweens a sprite
/// of provenance colours and compares the colours they stand for), and a
/// held pixel takes frame `n − 1`'s value as it is.
pub fn steady_blinks(
    frames: &mut [Sprite],
    info: &[SteadyFrame<'_>],
    (source, features): (&Sprite, &FeatureSet),
    settings: &Steady,
    key: &dyn Fn(Rgba) -> Rgba,
) {
    let n_frames = frames.len().min(info.len());
    if n_frames < 3 {
        return;
    }
    let (w, h) = (frames[0].width(), frames[0].height());
    if frames.iter().any(|f| f.width() != w || f.height() != h) {
        return;
    }
    let masks: Vec<Vec<bool>> = info.iter().map(|f| line_mask(w, h, f.lines)).collect();
    for n in 1..n_frames - 1 {
        if !info[n].free {
            continue;
        }
        let (before, rest) = frames.split_at_mut(n);
        let (current, after) = rest.split_at_mut(1);
        let (prev, cur, next) = (&before[n - 1], &mut current[0], &after[0]);
        let mut changes: Vec<(Pixel, Rgba)> = Vec::new();
        for p in cur.positions() {
            let Some(i) = cur.index(p) else { continue };
            let a = key(prev.pixels()[i]);
            if a != key(next.pixels()[i]) || a == key(cur.pixels()[i]) {
                continue;
            }
            if masks[n - 1][i] || masks[n][i] || masks[n + 1][i] {
                continue;
            }
            // Rule 2: `A` beside the pixel, in a 4-neighbour that is no line
            // pixel (4-connected steps never cross an 8-connected line).
            let beside = [(1, 0), (0, 1), (-1, 0), (0, -1)].iter().any(|&(dx, dy)| {
                cur.index(p.offset(dx, dy))
                    .is_some_and(|j| !masks[n][j] && key(cur.pixels()[j]) == a)
            });
            if !beside {
                continue;
            }
            let sample = info[n].map.get(i).copied().flatten();
            if plausible(source, features, (sample, a), settings.tolerance, key) {
                changes.push((p, prev.pixels()[i]));
            }
        }
        // Rule 4: a pixel keeps its blink colour `B` when no other pixel
        // around it (8-neighbours) keeps `B`: the blink is then a small
        // detail that moved, and holding it would erase it from the frame.
        let changing: Vec<bool> = {
            let mut m = vec![false; cur.pixels().len()];
            for (p, _) in &changes {
                if let Some(i) = cur.index(*p) {
                    m[i] = true;
                }
            }
            m
        };
        let accepted: Vec<(Pixel, Rgba)> = changes
            .into_iter()
            .filter(|(p, _)| {
                let b = key(cur.get(*p));
                p.neighbours8().into_iter().any(|q| {
                    cur.index(q)
                        .is_some_and(|j| !changing[j] && !masks[n][j] && key(cur.pixels()[j]) == b)
                })
            })
            .collect();
        for (p, a) in accepted {
            cur.set(p, a);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lines::{FeatureSource, extract};

    const A: Rgba = [200, 40, 40, 255];
    const B: Rgba = [40, 200, 40, 255];
    const K: Rgba = [0, 0, 0, 255];

    /// A 4×1 source `A A B B` (no dark pixels, so no lines).
    fn source() -> (Sprite, FeatureSet) {
        let s = Sprite::from_ascii(&["aabb"], &[('a', A), ('b', B)]);
        let f = extract(&s, &FeatureSource::Threshold(20)).unwrap_or_else(|e| panic!("{e}"));
        (s, f)
    }

    fn row(colours: &[Rgba]) -> Sprite {
        Sprite::from_pixels(colours.len() as u32, 1, colours.to_vec())
            .unwrap_or_else(|| panic!("size"))
    }

    /// A map where canvas pixel 1 samples `(x, 0)` and the others nothing.
    fn map(x: f64, len: usize) -> Vec<Option<Point>> {
        let mut m = vec![None; len];
        m[1] = Some(Point::new(x, 0.0));
        m
    }

    fn frame<'a>(map: &'a [Option<Point>], lines: &'a [RasterLine], free: bool) -> SteadyFrame<'a> {
        SteadyFrame { map, lines, free }
    }

    fn run(frames: &mut [Sprite], info: &[SteadyFrame<'_>]) {
        let (s, f) = source();
        steady_blinks(frames, info, (&s, &f), &Steady::default(), &same_colour);
    }

    /// The A|B edge one pixel to the left in frame 1 only.
    fn hop() -> Vec<Sprite> {
        vec![row(&[A, A, B, B]), row(&[A, B, B, B]), row(&[A, A, B, B])]
    }

    #[test]
    fn an_edge_that_hops_for_one_frame_is_held() {
        // Canvas pixel 1 samples 1.6 in frame 1: nearest is B (pixel 2),
        // but A's pixel 1 is 0.6 away.
        let (m0, m1) = (map(1.0, 4), map(1.6, 4));
        let mut frames = hop();
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&m1, &[], true),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, A, B, B]));
    }

    #[test]
    fn far_colours_fixed_frames_lasting_changes_and_lone_details_are_kept() {
        let (m0, near, far) = (map(1.0, 4), map(1.6, 4), map(2.6, 4));
        // A is 1.6 away from 2.6: not plausible.
        let mut frames = hop();
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&far, &[], true),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, B, B, B]));
        // A keyframe (not free) is never changed.
        let mut frames = hop();
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&near, &[], false),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, B, B, B]));
        // A → B → B is a change, not a blink.
        let mut frames = vec![row(&[A, A, B, B]), row(&[A, B, B, B]), row(&[A, B, B, B])];
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&near, &[], true),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, B, B, B]));
        // A lone B pixel is a detail passing by (rule 4): kept.
        let mut frames = vec![row(&[A, A, A, A]), row(&[A, B, A, A]), row(&[A, A, A, A])];
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&near, &[], true),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, B, A, A]));
    }

    #[test]
    fn a_sample_on_a_pixel_centre_only_ever_shows_that_pixel() {
        // At an integer position the only colour within 0.99 is the
        // pixel's own, so a frame of an integer translation is kept.
        let (s, f) = source();
        let (m0, centre) = (map(1.0, 4), map(2.0, 4));
        let mut frames = hop();
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&centre, &[], true),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, B, B, B]));
        assert!(plausible(
            &s,
            &f,
            (Some(Point::new(2.0, 0.0)), B),
            0.99,
            &same_colour
        ));
        assert!(!plausible(
            &s,
            &f,
            (Some(Point::new(2.0, 0.0)), A),
            0.99,
            &same_colour
        ));
        assert!(plausible(
            &s,
            &f,
            (Some(Point::new(2.0, 0.0)), A),
            1.0,
            &same_colour
        ));
        assert!(plausible(&s, &f, (None, TRANSPARENT), 0.99, &same_colour));
        assert!(!plausible(&s, &f, (None, A), 0.99, &same_colour));
        // Beyond the sprite is transparent.
        assert!(plausible(
            &s,
            &f,
            (Some(Point::new(3.4, 0.0)), TRANSPARENT),
            0.99,
            &same_colour
        ));
        assert!(!plausible(
            &s,
            &f,
            (Some(Point::new(2.4, 0.0)), TRANSPARENT),
            0.99,
            &same_colour
        ));
    }

    #[test]
    fn no_colour_is_carried_across_a_line_and_line_pixels_are_the_lines() {
        let line = |x: i32| RasterLine {
            pixels: vec![Pixel::new(x, 0)],
            colours: vec![K],
        };
        let (m0, near) = (map(1.0, 5), map(1.6, 5));
        let at3 = [line(3)];
        // A line at x = 3 in frame 1, away from pixel 1: held.
        let mut frames = vec![
            row(&[A, A, B, B, B]),
            row(&[A, B, B, K, B]),
            row(&[A, A, B, B, B]),
        ];
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&near, &at3, true),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, A, B, K, B]));
        // Pixel 2 blinks B while A is only across the line at x = 1: kept.
        let at1 = [line(1)];
        let m2 = {
            let mut m = vec![None; 5];
            m[2] = Some(Point::new(1.6, 0.0));
            m
        };
        let mut frames = vec![
            row(&[A, A, A, B, B]),
            row(&[A, K, B, B, B]),
            row(&[A, A, A, B, B]),
        ];
        run(
            &mut frames,
            &[
                frame(&m0, &[], false),
                frame(&m2, &at1, true),
                frame(&m0, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, K, B, B, B]));
        // A pixel on a line in a neighbouring frame is the line's.
        let mut frames = hop();
        let m4 = map(1.6, 4);
        run(
            &mut frames,
            &[
                frame(&m4, &at1, false),
                frame(&m4, &[], true),
                frame(&m4, &[], false),
            ],
        );
        assert_eq!(frames[1], row(&[A, B, B, B]));
    }
}
