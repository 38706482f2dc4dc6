//! The leash: how far a step that copies pixels from a neighbouring frame
//! may pull a line away from its reference.
//!
//! The stillness step ([`super::stillness`]) takes a line's stretch from a
//! neighbouring frame when that removes blinks. Its reach rule let a pixel
//! in when it lay nearer this frame's reference than the neighbours' own
//! references, a relative test only. Over a slow tween a lag could then
//! pass on from frame to frame: on tx_nut turned 30° in 12 frames, the
//! knob's outline kept the pixels of frame 3 through frame 6 while its
//! reference moved 4 px on, and then jumped. The fill follows the mesh, so
//! in frame 6 the outline was drawn round a hole. Regression test:
//! `an_agreed_stretch_far_from_this_frames_reference_is_refused` in
//! `stillness.rs`.
//!
//! A [`Leash`] is the set of pixels a new pixel of the line may take:
//!
//! - those whose centre lies within [`LEASH`] pixels (Euclidean) of the
//!   reference polyline;
//! - those next to (Chebyshev 1) a pixel of the line's initial
//!   rasterization. This covers a closed line's closing stretch and the
//!   pixels a junction was snapped to.
//!
//! It is rule 6 of the pixel operators' legality ([`super::operators::Ctx`]).
//! It only refuses candidates, so the objective's guarantees stand. Only the
//! stillness step sets it:
//!
//! - The line and junction passes choose by the objective, and their moves
//!   stay near the reference. Leashing them as well changed the 23 shared
//!   sprites' 7-frame turn by L corners 1933 → 1930 and jaggies 414 → 420,
//!   so it was left off.
//! - The transplants have their own one-pixel reach.
//!
//! Bresenham's pixels lie within √2/2 of the reference, and a one-pixel shift
//! of a staircase within 1.5. So 2 px leaves every move the optimizer
//! wants, but not a lag.
//!
//! Measured (`pixtween quality /work/shared/sprites`, optimized, turn):
//!
//! | | L corners | jaggies | flicker /100 px | shimmer |
//! |---|---|---|---|---|
//! | before | 1932 | 413 | 2.62 | 2.03 |
//! | leash 2.0 on the stillness step | 1933 | 414 | 2.64 | 2.03 |
//! | leash 1.5 | 1933 | 415 | 2.70 | 2.02 |
//!
//! Nod flicker 0.66 → 0.68. Grow and squash are unchanged in L corners and
//! shimmer.
//!
//! Line pixels more than 2 px from their reference, over the four motions'
//! 7-frame runs (turn / nod / grow / squash): 13 / 6 / 3 / 4 before, 4 / 1 /
//! 0 / 0 after. Those left are next to the initial raster or come from
//! steps the leash does not bind.

use crate::geom::{Pixel, Point, distance_to_segment};

/// How far (pixels, Euclidean, from the pixel centre) a new line pixel may
/// lie from the line's reference polyline.
pub const LEASH: f64 = 2.0;

/// The pixels one line may take in one frame (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Leash {
    min: Pixel,
    width: usize,
    height: usize,
    inside: Vec<bool>,
}

impl Leash {
    /// The leash of a line with deformed polyline `reference` whose initial
    /// rasterization is `initial`.
    pub fn new(reference: &[Point], initial: &[Pixel]) -> Self {
        let limit = LEASH;
        let reach = limit.ceil() as i32 + 1;
        let finite: Vec<Point> = reference
            .iter()
            .copied()
            .filter(|p| p.is_finite())
            .collect();
        let corners = finite
            .iter()
            .map(|p| p.to_pixel())
            .chain(initial.iter().copied());
        let Some((lo, hi)) = corners.fold(None, |b: Option<(Pixel, Pixel)>, p| {
            let (lo, hi) = b.unwrap_or((p, p));
            Some((
                Pixel::new(lo.x.min(p.x), lo.y.min(p.y)),
                Pixel::new(hi.x.max(p.x), hi.y.max(p.y)),
            ))
        }) else {
            return Leash {
                min: Pixel::new(0, 0),
                width: 0,
                height: 0,
                inside: Vec::new(),
            };
        };
        let min = lo.offset(-reach, -reach);
        let max = hi.offset(reach, reach);
        let width = (max.x - min.x + 1) as usize;
        let height = (max.y - min.y + 1) as usize;
        let mut leash = Leash {
            min,
            width,
            height,
            inside: vec![false; width * height],
        };
        let segments: Vec<(Point, Point)> = match finite.as_slice() {
            [] => Vec::new(),
            [a] => vec![(*a, *a)],
            pts => pts.windows(2).map(|w| (w[0], w[1])).collect(),
        };
        for (a, b) in segments {
            let x0 = (a.x.min(b.x) - limit).floor() as i32;
            let x1 = (a.x.max(b.x) + limit).ceil() as i32;
            let y0 = (a.y.min(b.y) - limit).floor() as i32;
            let y1 = (a.y.max(b.y) + limit).ceil() as i32;
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let p = Pixel::new(x, y);
                    if distance_to_segment(p.center(), a, b) <= limit + 1e-9 {
                        leash.mark(p);
                    }
                }
            }
        }
        for p in initial {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    leash.mark(p.offset(dx, dy));
                }
            }
        }
        leash
    }

    fn index(&self, p: Pixel) -> Option<usize> {
        let (x, y) = (p.x - self.min.x, p.y - self.min.y);
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    fn mark(&mut self, p: Pixel) {
        if let Some(i) = self.index(p) {
            self.inside[i] = true;
        }
    }

    /// Whether the line may take pixel `p`.
    #[inline]
    pub fn allows(&self, p: Pixel) -> bool {
        self.index(p).is_some_and(|i| self.inside[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_horizontal_reference_allows_two_rows_each_side() {
        let r = [Point::new(0.0, 0.0), Point::new(10.0, 0.0)];
        let leash = Leash::new(&r, &[Pixel::new(0, 0)]);
        // Within 2 px of the segment: |y| ≤ 2 over x ∈ [0, 10], and the
        // round caps beyond its ends.
        for x in 0..=10 {
            for y in -2..=2 {
                assert!(leash.allows(Pixel::new(x, y)), "({x}, {y})");
            }
            assert!(!leash.allows(Pixel::new(x, 3)), "({x}, 3)");
            assert!(!leash.allows(Pixel::new(x, -3)), "({x}, -3)");
        }
        assert!(leash.allows(Pixel::new(12, 0)));
        assert!(!leash.allows(Pixel::new(12, 1)));
        assert!(!leash.allows(Pixel::new(13, 0)));
        assert!(!leash.allows(Pixel::new(-3, 0)));
    }

    #[test]
    fn pixels_next_to_the_initial_line_are_allowed_even_far_from_the_reference() {
        // A closed square whose reference lacks the closing edge.
        let r = [
            Point::new(0.0, 0.0),
            Point::new(6.0, 0.0),
            Point::new(6.0, 6.0),
            Point::new(0.0, 6.0),
        ];
        let initial: Vec<Pixel> = (0..=6)
            .map(|x| Pixel::new(x, 0))
            .chain((1..=6).map(|y| Pixel::new(6, y)))
            .chain((0..6).rev().map(|x| Pixel::new(x, 6)))
            .chain((1..6).rev().map(|y| Pixel::new(0, y)))
            .collect();
        let leash = Leash::new(&r, &initial);
        assert!(leash.allows(Pixel::new(1, 3)), "next to the closing edge");
        assert!(leash.allows(Pixel::new(-1, 3)));
        assert!(!leash.allows(Pixel::new(3, 3)), "the square's middle");
    }

    #[test]
    fn an_empty_line_allows_nothing() {
        let leash = Leash::new(&[], &[]);
        assert!(!leash.allows(Pixel::new(0, 0)));
    }
}
