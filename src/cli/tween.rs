//! `pixtween tween REQUEST.json --out DIR [--method M] [limits]` (a
//! progress bar on stderr when it is a terminal: [`super::progress`]), and the
//! limit options shared with `pixtween watch` ([`LimitArgs`]; every limit is
//! described in `docs/limits.md`).

use std::path::PathBuf;
use std::time::Duration;

use crate::cli::progress::Bar;
use crate::error::Result;
use crate::pipeline::run_request_file_limited;
use crate::protocol::Limits;

#[derive(Debug, clap::Args)]
pub struct TweenArgs {
    /// The `pixtween/1` request file.
    pub request: PathBuf,
    /// Output folder; must not exist (it appears complete or not at all).
    #[arg(long)]
    pub out: PathBuf,
    /// Override the request's method (nearest, bresenham, ...).
    #[arg(long)]
    pub method: Option<String>,
    #[command(flatten)]
    pub limits: LimitArgs,
}

/// Overrides of [`Limits`] (unset: the default). See `docs/limits.md`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct LimitArgs {
    /// Largest sprite, mask or canvas side, in pixels [default: 4096].
    #[arg(long, value_name = "PIXELS", value_parser = clap::value_parser!(u32).range(1..))]
    pub max_side: Option<u32>,
    /// Largest sprite, mask or canvas area, in pixels [default: 16777216].
    #[arg(long, value_name = "PIXELS", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_pixels: Option<u64>,
    /// Largest number of output frames [default: 10000].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub max_frames: Option<u32>,
    /// Largest frames × canvas area of one run, in pixels [default: 67108864].
    #[arg(long, value_name = "PIXELS", value_parser = clap::value_parser!(u64).range(1..))]
    pub max_output_pixels: Option<u64>,
    /// Largest number of anchors [default: 256].
    #[arg(long, value_name = "N")]
    pub max_anchors: Option<usize>,
    /// Largest request, job or sheet JSON file, in bytes [default: 4194304].
    #[arg(long, value_name = "BYTES")]
    pub max_json_bytes: Option<u64>,
    /// Largest Aseprite sheet PNG area, in pixels [default: 67108864].
    #[arg(long, value_name = "PIXELS")]
    pub max_sheet_pixels: Option<u64>,
    /// Largest job folder (daemon), in bytes [default: 268435456].
    #[arg(long, value_name = "BYTES")]
    pub max_job_bytes: Option<u64>,
    /// Most files and folders in a job folder (daemon) [default: 10000].
    #[arg(long, value_name = "N")]
    pub max_job_entries: Option<usize>,
    /// Wall-clock budget of one run, in seconds; over it the run stops as
    /// `too_large` [default: 60].
    #[arg(long, value_name = "SECS", value_parser = parse_secs)]
    pub time_budget_secs: Option<f64>,
}

fn parse_secs(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 && v <= 1e9 {
        Ok(v)
    } else {
        Err("expected a number of seconds above 0".into())
    }
}

impl LimitArgs {
    /// The default limits with these overrides applied.
    pub fn to_limits(&self) -> Limits {
        let mut l = Limits::default();
        if let Some(v) = self.max_side {
            l.max_side = v;
        }
        if let Some(v) = self.max_pixels {
            l.max_pixels = v;
        }
        if let Some(v) = self.max_frames {
            l.max_frames = v;
        }
        if let Some(v) = self.max_output_pixels {
            l.max_output_pixels = v;
        }
        if let Some(v) = self.max_anchors {
            l.max_anchors = v;
        }
        if let Some(v) = self.max_json_bytes {
            l.max_json_bytes = v;
        }
        if let Some(v) = self.max_sheet_pixels {
            l.max_sheet_pixels = v;
        }
        if let Some(v) = self.max_job_bytes {
            l.max_job_bytes = v;
        }
        if let Some(v) = self.max_job_entries {
            l.max_job_entries = v;
        }
        if let Some(v) = self.time_budget_secs {
            l.time_budget = Duration::from_secs_f64(v);
        }
        l
    }
}

pub fn run(args: &TweenArgs) -> Result<i32> {
    let limits = args.limits.to_limits();
    let bar = Bar::stderr();
    let summary = run_request_file_limited(
        &args.request,
        &args.out,
        args.method.as_deref(),
        &limits,
        &|r| bar.report(r),
    )?;
    drop(bar);
    outln!(
        "pixtween: {} frames ({}) -> {}",
        summary.frames,
        summary.method,
        args.out.display()
    );
    Ok(0)
}
