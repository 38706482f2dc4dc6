//! Outline ends that run into a dark area (an eye, a visor, a filled
//! shadow) stay joined to it.
//!
//! A dark area that is not a feature line is moved by the fill
//! ([`super::sample`]), the line by its rasterizer, so in a deformed frame
//! the two can part by a pixel. [`attachments`] finds, once per tween, each
//! open line end that touches such an area in the source; every frame then
//! [`draw_attachments`]: a Bresenham segment from the line's end in that
//! frame to the area pixel moved into that frame, in the area's colour.

use crate::geom::Pixel;
use crate::lines::FeatureSet;
use crate::lines::bresenham::bresenham as bresenham_segment;
use crate::raster::Sprite;
use crate::raster::bresenham::RasterLine;

/// Where an open line end touches a non-line dark area in the source: the
/// line (index), which end (`false` = first pixel, `true` = last) and the
/// dark-area pixel it touches. Dark areas are moved by the fill, lines by
/// the rasterizer; [`draw_attachments`] joins them again in every frame so
/// an outline that runs into a dark area does not break away from it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    pub line: usize,
    pub at_end: bool,
    pub area_pixel: Pixel,
}

/// Every attachment of `features`, in line order (first end, then last).
pub fn attachments(features: &FeatureSet) -> Vec<Attachment> {
    let mut out = Vec::new();
    for (m, line) in features.lines.iter().enumerate() {
        if line.closed || line.pixels.is_empty() {
            continue;
        }
        let ends = [
            (false, line.pixels[0], line.start_junction),
            (true, line.pixels[line.pixels.len() - 1], line.end_junction),
        ];
        for (at_end, p, junction) in ends {
            if junction.is_some() || (at_end && line.pixels.len() == 1) {
                continue;
            }
            if let Some(q) = p
                .neighbours8()
                .into_iter()
                .find(|q| features.is_dark_area(*q))
            {
                out.push(Attachment {
                    line: m,
                    at_end,
                    area_pixel: q,
                });
            }
        }
    }
    out
}

/// Draws, for each attachment, a Bresenham segment from the line's end pixel
/// in this frame to `targets[i]` (the attachment's dark-area pixel moved into
/// this frame, canvas coordinates), in that pixel's source colour. When the
/// two already touch this only repaints the area pixel itself.
///
/// With `shortest` (under `"deformation": "stretch"`, issue 17) the join
/// is only as long as it must be: nothing is drawn when the line's end
/// already touches a pixel of the area's colour that is no line's, and the
/// segment stops at the first pixel that touches one. A grown or squashed
/// area is larger or smaller than the source's, and its moved pixel lies
/// inside it rather than at its edge: the whole segment ran along the
/// area's edge beside it, a two-pixel-thick band. Measured (the scale
/// sections of `pixtween quality /work/shared/sprites`, method
/// `optimized`, 2×2 outline blocks in the worst frame, Σ over the 23
/// sprites): grow 20 → 11, squash 26 → 13, broken outlines 0 → 0.
pub fn draw_attachments(
    frame: &mut Sprite,
    source: &Sprite,
    lines: &[RasterLine],
    attachments: &[Attachment],
    targets: &[Pixel],
    shortest: bool,
) {
    let line_pixels: std::collections::HashSet<Pixel> = lines
        .iter()
        .flat_map(|l| l.pixels.iter().copied())
        .collect();
    let on_line = |q: Pixel| line_pixels.contains(&q);
    for (a, target) in attachments.iter().zip(targets) {
        let Some(line) = lines.get(a.line) else {
            continue;
        };
        let end = if a.at_end {
            line.pixels.last()
        } else {
            line.pixels.first()
        };
        let Some(&end) = end else { continue };
        let colour = source.get(a.area_pixel);
        // A pixel of the area: its colour, and no line's pixel.
        let area_at =
            |frame: &Sprite, q: Pixel| frame.contains(q) && frame.get(q) == colour && !on_line(q);
        let touches =
            |frame: &Sprite, p: Pixel| p.neighbours8().into_iter().any(|q| area_at(frame, q));
        if shortest && touches(frame, end) {
            continue;
        }
        for p in bresenham_segment(end, *target).into_iter().skip(1) {
            if shortest && area_at(frame, p) {
                break;
            }
            frame.set(p, colour);
            if shortest && touches(frame, p) {
                break;
            }
        }
    }
}
