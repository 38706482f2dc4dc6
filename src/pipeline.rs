//! The whole pipeline: a validated request in, frames out.
//!
//! OWNER: lead. This stub fixes the signatures the daemon and CLI code
//! against; the body arrives with the engine.

use std::path::Path;

use crate::error::{Error, Result};

/// Where a running job is, reported to a [`Progress`] callback.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProgressReport {
    /// `"extract"`, `"mesh"`, `"deform"`, `"raster"`, `"optimize"`, `"write"`.
    pub stage: &'static str,
    pub frames_done: usize,
    pub frames_total: usize,
}

/// Called between stages and frames. Returning `false` cancels the run,
/// which then ends with [`Error::Cancelled`] and writes nothing.
pub type Progress<'a> = &'a (dyn Fn(&ProgressReport) -> bool + Sync);

/// What a finished run wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    /// Number of frames written.
    pub frames: usize,
}

/// Runs a `pixtween/1` request file and writes `frame_NNNN.png`,
/// `result.json` and `preview.gif` into `out_dir`, which must not exist yet:
/// it is created complete by one rename (a temporary sibling folder is
/// filled first). `method` overrides the request's method when given.
pub fn run_request_file(
    request: &Path,
    out_dir: &Path,
    method: Option<&str>,
    progress: Progress<'_>,
) -> Result<RunSummary> {
    let _ = (request, out_dir, method, progress);
    Err(Error::Internal("pipeline not implemented yet".into()))
}
