//! `pixtween submit JOB_DIR_OR_REQUEST [--root ROOT] [--wait]`: the reference
//! client of the job protocol (see [`crate::daemon::client`]). Prints the id,
//! or with `--wait` the result folder (exit 0) or the error (exit 1), saying
//! when the machine is to blame rather than the request (kind `io`) and
//! whether a retry may succeed (`retry` in `error.json`).

use std::path::PathBuf;
use std::time::Duration;

use crate::daemon::{self, client};
use crate::error::{Error, Result};

#[derive(clap::Args, Debug, Clone)]
pub struct SubmitArgs {
    /// A job folder holding job.json, or a request / Aseprite job file.
    pub input: PathBuf,
    /// Job root (default: $PIXTWEEN_HOME, else the user data folder + pixtween).
    #[arg(long)]
    pub root: Option<PathBuf>,
    /// Wait for the job to end; print the result folder or the error.
    #[arg(long)]
    pub wait: bool,
    /// Job id (default: made from the input's name and the time).
    #[arg(long)]
    pub id: Option<String>,
    /// With --wait: give up after this many seconds (exit 2).
    #[arg(long)]
    pub timeout: Option<f64>,
}

pub fn run(args: SubmitArgs) -> Result<i32> {
    let root = match args.root.or_else(daemon::default_root) {
        Some(r) => r,
        None => {
            return Err(Error::Internal(
                "no --root given and no user data folder known".into(),
            ));
        }
    };
    let id = client::submit(&args.input, &root, args.id.as_deref())?;
    if !args.wait {
        outln!("{id}");
        return Ok(0);
    }
    let timeout = args.timeout.map(|t| Duration::from_secs_f64(t.max(0.0)));
    let stale_root = root.clone();
    let outcome = client::wait(&root, &id, timeout, || {
        eprintln!(
            "pixtween submit: no daemon is serving {} (daemon.json beat older than 5 s); start `pixtween watch {}`",
            stale_root.display(),
            stale_root.display()
        )
    });
    match outcome {
        client::Outcome::Done(dir) => {
            outln!("{}", dir.display());
            Ok(0)
        }
        client::Outcome::Failed(dir, err) => {
            let kind = err
                .get("kind")
                .and_then(|k| k.as_str())
                .unwrap_or("internal");
            let msg = err
                .get("message")
                .and_then(|k| k.as_str())
                .unwrap_or("(no error.json)");
            let retry = err.get("retry").and_then(|r| r.as_bool()) == Some(true);
            eprintln!(
                "pixtween submit: job {id} failed ({kind}): {msg}{}",
                failure_hint(kind, retry)
            );
            eprintln!("pixtween submit: see {}", dir.display());
            Ok(1)
        }
        client::Outcome::TimedOut => {
            eprintln!("pixtween submit: job {id} did not end in time");
            Ok(2)
        }
    }
}

/// What `--wait` adds after an error's message: who is to blame and, for a
/// transient machine failure (`"retry": true`), that a retry may succeed.
pub fn failure_hint(kind: &str, retry: bool) -> &'static str {
    match (kind, retry) {
        (_, true) => " (the machine's fault, not the request's: retry later)",
        ("io", false) => {
            " (the machine's fault, not the request's: fix the machine, e.g. its disk or folder permissions, then submit again)"
        }
        _ => "",
    }
}
