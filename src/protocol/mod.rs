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
//! with an [`Error`](crate::error::Error) naming the file and the JSON path
//! of the offending field (`keyframes[1].anchors.hed`), so a typo is never
//! silently ignored. The user-facing description of the format is
//! `docs/request-format.md`.

pub mod aseprite;
mod json;
mod request;
mod result;

pub use request::{
    Canvas, Easing, FeatureSpec, Keyframe, Method, REQUEST_FORMAT, Request, Weights, parse_request,
    parse_request_str,
};
pub use result::{FeatureStats, RESULT_FORMAT, ResultFile, ResultFrame, Timings, frame_file_name};

/// Every size limit of the file interfaces, in one place. The request
/// parser and the PNG reader ([`crate::raster::io::read_png`]) both take
/// one, so a daemon can tighten them for untrusted input.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Largest width or height of a sprite, a mask or the output canvas.
    pub max_side: u32,
    /// Largest `width × height` of a sprite, a mask or the output canvas.
    pub max_pixels: u64,
    /// Largest number of output frames (last keyframe's frame + 1).
    pub max_frames: u32,
    /// Largest number of anchors in a request.
    pub max_anchors: usize,
    /// Largest request file, in bytes.
    pub max_json_bytes: u64,
    /// Anchor coordinates must lie in `[-max_coord, max_coord]`; keeps the
    /// deformation far away from floating-point trouble.
    pub max_coord: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_side: 4096,
            max_pixels: 4096 * 4096,
            max_frames: 10_000,
            max_anchors: 256,
            max_json_bytes: 4 * 1024 * 1024,
            max_coord: 65_536.0,
        }
    }
}

/// Longest anchor name, in characters.
pub const MAX_ANCHOR_NAME_CHARS: usize = 64;
