//! `pixtween tween REQUEST.json --out DIR [--method M]`.

use std::path::PathBuf;

use crate::error::Result;
use crate::pipeline::{no_progress, run_request_file};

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
}

pub fn run(args: &TweenArgs) -> Result<i32> {
    let summary = run_request_file(
        &args.request,
        &args.out,
        args.method.as_deref(),
        &no_progress,
    )?;
    println!(
        "pixtween: {} frames ({}) -> {}",
        summary.frames,
        summary.method,
        args.out.display()
    );
    Ok(0)
}
