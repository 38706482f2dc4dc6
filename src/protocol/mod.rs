//! The `pixtween/1` file formats: the request a user writes and the
//! `result.json` a run leaves behind.
//!
//! A request names a sprite, its **anchors** (the handles of the
//! as-rigid-as-possible deformation, paper §3 "Keyframe-based animation":
//! "the user simply picks few anchors on mesh vertices and then performs
//! intuitive drag and drop actions") and a list of **keyframes** that move
//! some anchors. The intermediate frames are interpolated between
//! consecutive keyframes (Alexa 2000) with a per-segment easing. The
//! rasterization `method` and the optimizer `weights` (w_so, w_sc, w_qs,
//! w_qj, w_tc of Eq. 6, §4.2) are optional.
//!
//! Everything is validated on the way in: unknown fields, duplicate keys,
//! wrong types, out-of-range numbers and exceeded [`Limits`] are refused
//! with an [`Error`] naming the file and the JSON path
//! of the offending field (`keyframes[1].anchors.hed`), so a typo is never
//! silently ignored. The user-facing description of the format is
//! `docs/request-format.md`.

use std::path::Path;
use std::time::Duration;

use crate::error::{Error, Result};

pub mod aseprite;
mod json;
mod request;
mod result;
pub mod sealed;

pub use request::{
    Canvas, Easing, FeatureSpec, Keyframe, LayerRole, LayerSpec, LockSpec, MAX_LAYER_NAME_CHARS,
    Method, REQUEST_FORMAT, Request, Weights, parse_request, parse_request_in, parse_request_str,
};
pub use result::{
    FeatureStats, RESULT_FORMAT, ResultFile, ResultFrame, ResultLayer, ResultLocked, Timings,
    frame_file_name,
};

/// Every limit of the file interfaces and of a job, in one place
/// (documented in `docs/limits.md`). The request parser, the PNG reader
/// ([`crate::raster::io::read_png`]), the Aseprite sheet reader, the
/// daemon's job checks and the run's time budget all take one, and
/// `pixtween tween` / `pixtween watch` can override each on the command
/// line (`--max-side`, `--max-frames`, …).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest width or height of a sprite, a mask or the output canvas.
    pub max_side: u32,
    /// Largest `width × height` of a sprite, a mask or the output canvas.
    pub max_pixels: u64,
    /// Frame numbers stay below this, so it also bounds the output frames.
    pub max_frames: u32,
    /// Largest `frames × canvas width × canvas height` of one run: every
    /// frame is held in memory (with its inverse map) until it is written.
    pub max_output_pixels: u64,
    /// Largest number of anchors in a request.
    pub max_anchors: usize,
    /// Largest request file, `job.json` or Aseprite sheet JSON, in bytes.
    pub max_json_bytes: u64,
    /// Anchor coordinates must lie in `[-max_coord, max_coord]`; keeps the
    /// deformation far away from floating-point trouble.
    pub max_coord: f64,
    /// Largest Aseprite sheet PNG (`width × height`; a sheet holds many
    /// frames, each within `max_side`).
    pub max_sheet_pixels: u64,
    /// Largest job folder the daemon accepts: the sum of its files' sizes,
    /// in bytes (nothing is followed: symlinks count as themselves).
    pub max_job_bytes: u64,
    /// Largest number of entries (files and folders) in a job folder.
    pub max_job_entries: usize,
    /// Wall-clock budget of one run (extraction to the last frame written);
    /// a run over it is stopped and reported as `too_large`.
    pub time_budget: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_side: 4096,
            max_pixels: 4096 * 4096,
            max_frames: 10_000,
            max_output_pixels: 1 << 26,
            max_anchors: 256,
            max_json_bytes: 4 * 1024 * 1024,
            max_coord: 65_536.0,
            max_sheet_pixels: 1 << 26,
            max_job_bytes: 256 * 1024 * 1024,
            max_job_entries: 10_000,
            time_budget: Duration::from_secs(60),
        }
    }
}

impl Limits {
    /// The output-size check of one run ([`Limits::max_output_pixels`]):
    /// `frames` frames of a `width × height` canvas, `images` images per
    /// frame — 1 for a single sprite, the layers + 1 (the composite) for a
    /// layered run, since every layer's frames are held too. `file` and
    /// `field` name the request in the error (`too_large`).
    pub fn check_output_pixels(
        &self,
        file: &Path,
        field: &str,
        frames: u32,
        width: u32,
        height: u32,
        images: usize,
    ) -> Result<()> {
        let per_frame = u64::from(width) * u64::from(height);
        let total = u64::from(frames)
            .saturating_mul(per_frame)
            .saturating_mul(images as u64);
        if total <= self.max_output_pixels {
            return Ok(());
        }
        let what = if images > 1 {
            format!(
                "{frames} frames × {images} images ({} layers + the composite) of {width}×{height}",
                images - 1
            )
        } else {
            format!("{frames} frames of {width}×{height}")
        };
        Err(Error::too_large(
            file,
            Some(field.to_string()),
            format!(
                "{what} are {total} output pixels; at most {} are allowed in one run (fewer frames, layers or a smaller canvas, or raise --max-output-pixels)",
                self.max_output_pixels
            ),
        ))
    }
}

/// Longest anchor name, in characters.
pub const MAX_ANCHOR_NAME_CHARS: usize = 64;
