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
pub fn draw_attachments(
    frame: &mut Sprite,
    source: &Sprite,
    lines: &[RasterLine],
    attachments: &[Attachment],
    targets: &[Pixel],
) {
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
        for p in bresenham_segment(end, *target).into_iter().skip(1) {
            frame.set(p, colour);
        }
    }
}
