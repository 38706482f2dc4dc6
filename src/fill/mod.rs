//! The colour fill: how every method colours the pixels between the
//! feature lines (paper §3, "Keyframe-based animation": "we also generate a
//! deformed image of the input pixel art image, which will be used for
//! mapping colors to the pixels in-between feature lines", by "a simple
//! nearest neighbor color interpolation based on the warped pixel art
//! image").
//!
//! The pipeline ([`crate::pipeline`]) runs this stage once, after the
//! rasterizers ([`crate::raster`]) and the optimizer ([`crate::optimize`]):
//! it gets each frame's inverse map (every canvas pixel centre mapped back
//! to a rest-pose source point, [`crate::raster::warp::inverse_map`]) and,
//! for the line methods, the frame's rasterized lines. No colour is ever
//! blended: every pixel of a frame is a copy of a source pixel, so the
//! palette of the result is the source's.
//!
//! Per method:
//!
//! * **`nearest`** and **`rotsprite`** have no lines of their own: their
//!   rasterizer ([`crate::raster::nearest`], [`crate::raster::rotsprite`])
//!   samples every pixel, outline and interior alike, through the inverse
//!   map (the nearest source pixel; the nearest pixel of the Scale2x×3
//!   enlargement). That sampling *is* their fill, and this stage passes
//!   their frames through unchanged.
//! * **`bresenham`**, the paper's initial sequence ([`Fill::frame`]):
//!   1. **Nearest non-line sample** ([`sample::fill_without_lines`]): each
//!      mapped pixel takes the colour of the nearest source pixel within the
//!      5×5 block around its source point that is *not* a feature-line
//!      pixel (ties to the first in row-major order; transparent where the
//!      pixel is unmapped or no such pixel is near). The old outline thus
//!      never leaks into the fill: outside the outline the fill is
//!      transparent, inside it is the interior colour.
//!   2. **Lines over it** ([`sample::draw_lines`]): the frame's rasterized
//!      lines, each pixel in the colour of the source line pixel it came
//!      from.
//!   3. **Small details** ([`details`], issue 16): a colour used by at most
//!      a dozen source pixels (an eye, a highlight) whose regions the fill
//!      lost (fewer than half their pixels left, or merged) is carried as
//!      units: moved with its anchor, stepped aside when a line covers it.
//!   4. **Attachments** ([`attach`]): an open line end that touches a dark
//!      area in the source (an eye, a visor) is joined again to that area's
//!      moved pixel by a Bresenham segment in the area's colour, since the
//!      fill moves the area and the rasterizer the line (under
//!      `"deformation": "stretch"` only as far as the two must be joined,
//!      [`attach::draw_attachments`], and then the 2×2 blocks a line makes
//!      beside a grown dark area thinned, [`attach::thin_beside_areas`]).
//! * **`downsample`** (§5.1 (ii)): the same steps with the thinned
//!   lines of [`crate::raster::downsample`].
//! * **`optimized`** (§4): the same steps with the optimized lines,
//!   and between steps 2 and 3 the pixels that the optimizer moved a line
//!   off (or across) are **settled** ([`settle::settle_vacated`]): the
//!   fill's sample there was taken on the *initial* outline, where the
//!   nearest non-line source pixel may lie on either side, so each such
//!   pixel takes the colour of the nearest pixel on its own side of the
//!   optimized lines. When every frame is filled, the fill's one-frame
//!   colour blinks are held still ([`steady::steady_blinks`], issue 15): a
//!   fill pixel that shows colour `A`, then `B` for one frame, then `A`
//!   again keeps `A` where its sample point is within 0.99 source pixels
//!   of an `A` pixel and `A` is on its side of the lines; keyframes and
//!   locked frames are left as they are. The connectivity repair
//!   ([`connect`]) then runs once more on the frames the steady fill may
//!   have changed, since it can cut a line the repair had joined. A locked frame is filled with its initial lines
//!   (nothing to settle); its image is replaced by the artist's afterwards.

pub mod attach;
/// Lines kept in one piece: the last repair of a frame (issue 16).
pub mod connect;
/// Small details carried as units (issue 16).
pub mod details;
pub mod sample;
pub mod settle;
pub mod steady;

pub use attach::{Attachment, attachments, draw_attachments};
pub use sample::{draw_lines, fill_without_lines};
pub use settle::settle_vacated;
pub use steady::{Steady, SteadyFrame, same_colour, steady_blinks};

use crate::geom::{Pixel, Point};
use crate::lines::FeatureSet;
use crate::raster::Sprite;
use crate::raster::bresenham::RasterLine;
use crate::raster::warp::Canvas;

/// The colour most of `p`'s 8 neighbours in `img` show, among those that
/// `accept(neighbour, shown colour)`: the value (as stored in `img`) of the
/// first neighbour, in [`crate::geom::NEIGHBOURS8`] order, showing the
/// winning colour; ties go to the smaller shown colour. `None` when no
/// neighbour is accepted. How [`details`] paints over a carried colour's
/// leftovers and [`connect`] over a stray piece of line colour.
pub(crate) fn majority_neighbour(
    img: &Sprite,
    p: Pixel,
    shown: &dyn Fn(crate::raster::Rgba) -> crate::raster::Rgba,
    accept: impl Fn(Pixel, crate::raster::Rgba) -> bool,
) -> Option<crate::raster::Rgba> {
    // (shown colour, votes, the first neighbour's value)
    let mut votes: Vec<(crate::raster::Rgba, usize, crate::raster::Rgba)> = Vec::new();
    for r in p.neighbours8() {
        let value = img.get(r);
        let q = shown(value);
        if accept(r, q) {
            match votes.iter_mut().find(|v| v.0 == q) {
                Some(v) => v.1 += 1,
                None => votes.push((q, 1, value)),
            }
        }
    }
    votes
        .iter()
        .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|v| v.2)
}

/// What the fill of every frame of one tween shares: the source, its
/// feature lines, the canvas and the attachments of the source's lines.
#[derive(Clone, Copy, Debug)]
pub struct Fill<'a> {
    pub source: &'a Sprite,
    pub features: &'a FeatureSet,
    pub canvas: &'a Canvas,
    /// From [`attachments`] of `features`.
    pub attachments: &'a [Attachment],
    /// From [`details::details`] of the colours shown and `features`.
    pub details: &'a [details::Detail],
    /// In a layered run ([`crate::pipeline::layers`]), whose `source` holds
    /// provenance colours: the composite those colours stand for (the
    /// details are judged on it).
    pub shown: Option<&'a Sprite>,
    /// From [`connect::Connect::new`]: the frame's last repair.
    pub connect: Option<&'a connect::Connect>,
    /// Under `"deformation": "stretch"`: the attachments are drawn only as
    /// far as they must ([`draw_attachments`]).
    pub shortest_attachments: bool,
}

/// One frame to fill (canvas coordinates).
#[derive(Clone, Copy, Debug)]
pub struct FrameFill<'a> {
    /// The frame's inverse map ([`crate::raster::warp::inverse_map`]).
    pub map: &'a [Option<Point>],
    /// The frame's lines as they are drawn.
    pub lines: &'a [RasterLine],
    /// Method `optimized`: the frame's lines before optimization, whose
    /// vacated pixels are settled ([`settle_vacated`]).
    pub initial: Option<&'a [RasterLine]>,
    /// Where each attachment's dark-area pixel lands in this frame, in the
    /// order of [`Fill::attachments`].
    pub attachment_targets: &'a [Pixel],
}

impl Fill<'_> {
    /// The filled frame of a line method (module doc): the nearest
    /// non-line sample, the lines over it, the vacated pixels settled (with
    /// `initial` lines), the attachments drawn.
    pub fn frame(&self, f: &FrameFill<'_>) -> Sprite {
        let mut img = fill_without_lines(self.source, self.features, f.map, self.canvas);
        // Under stretch the line-free fill is kept for the thinning.
        let sample = self.shortest_attachments.then(|| img.clone());
        draw_lines(&mut img, f.lines);
        if let Some(initial) = f.initial {
            settle_vacated(&mut img, initial, f.lines);
        }
        self.carry_details(&mut img, f.map, f.lines);
        draw_attachments(
            &mut img,
            self.source,
            f.lines,
            self.attachments,
            f.attachment_targets,
            self.shortest_attachments,
        );
        if let Some(sample) = &sample {
            attach::thin_beside_areas(
                &mut img,
                sample,
                (self.source, self.features),
                f.lines,
                f.map,
                &|v| self.shown_colour(v),
            );
        }
        if let Some(c) = self.connect {
            c.keep_lines_whole(&mut img, f.lines, Some(f.map), &|v| self.shown_colour(v));
        }
        img
    }

    /// The colour a pixel value of the source stands for (module doc of
    /// [`details::carry_details`]: the identity except in a layered run).
    pub fn shown_colour(&self, c: crate::raster::Rgba) -> crate::raster::Rgba {
        match self.shown {
            None => c,
            Some(real) => crate::pipeline::layers::decode(c)
                .and_then(|i| real.pixels().get(i).copied())
                .unwrap_or(crate::raster::TRANSPARENT),
        }
    }

    /// The small details the fill lost in `img`, carried back as units
    /// ([`details::carry_details`]), after the settling and before the
    /// attachments.
    pub fn carry_details(&self, img: &mut Sprite, map: &[Option<Point>], lines: &[RasterLine]) {
        let shown = |c: crate::raster::Rgba| match self.shown {
            None => c,
            Some(real) => crate::pipeline::layers::decode(c)
                .and_then(|i| real.pixels().get(i).copied())
                .unwrap_or(crate::raster::TRANSPARENT),
        };
        details::carry_details(
            img,
            (self.source, self.features),
            self.details,
            (map, self.canvas),
            lines,
            &shown,
        );
    }
}
