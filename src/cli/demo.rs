//! `pixtween demo`: the main job on the sprite embedded in the binary.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::pipeline::{Method, no_progress, tween, write_tween};
use crate::protocol::RESULT_FORMAT;

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder. An earlier demo output there is replaced; any other
    /// existing folder is left alone and the demo refuses to run.
    #[arg(long, default_value = "pixtween-demo")]
    pub out: PathBuf,
    /// Rasterization method.
    #[arg(long, default_value = "optimized")]
    pub method: String,
}

/// True when `dir` holds a finished pixtween result (so replacing it loses
/// nothing the user made).
fn is_our_output(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("result.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v.get("format").and_then(|f| f.as_str()) == Some(RESULT_FORMAT))
}

pub fn run(args: &DemoArgs) -> Result<i32> {
    let method = Method::parse(&args.method)
        .filter(|m| crate::pipeline::IMPLEMENTED_METHODS.contains(m))
        .ok_or_else(|| {
            Error::request(
                Path::new("--method"),
                None,
                format!("unknown or unavailable method `{}`", args.method),
            )
        })?;
    let input = crate::demo::input(method);
    let result = tween(&input, &no_progress)?;
    // Move an earlier demo output aside, write the new one, then drop the old.
    let mut old = None;
    if args.out.exists() {
        if !is_our_output(&args.out) {
            return Err(Error::io(
                &args.out,
                std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "exists and is not a pixtween demo output; choose another --out",
                ),
            ));
        }
        let aside = args.out.with_file_name(format!(
            ".{}.old-{}",
            file_name(&args.out),
            std::process::id()
        ));
        std::fs::rename(&args.out, &aside).map_err(|e| Error::output(&args.out, e))?;
        old = Some(aside);
    }
    if let Err(e) = write_tween(&args.out, &input, &result, &no_progress) {
        if let Some(aside) = &old {
            let _ = std::fs::rename(aside, &args.out);
        }
        return Err(e);
    }
    if let Some(aside) = old {
        let _ = std::fs::remove_dir_all(aside);
    }
    let f = &result.features;
    outln!(
        "pixtween demo: {} frames ({}), {} feature lines, {} junctions, threshold {} -> {}",
        result.frames.len(),
        method,
        f.lines.len(),
        f.junctions.len(),
        f.threshold.map_or("mask".to_string(), |t| t.to_string()),
        args.out.display()
    );
    outln!("open {}/preview.gif to watch it", args.out.display());
    Ok(0)
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map_or_else(|| "out".to_string(), |n| n.to_string_lossy().into_owned())
}
