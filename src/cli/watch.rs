//! `pixtween watch [ROOT]`: runs the folder-watch daemon (see
//! [`crate::daemon`] and `docs/protocol.md`) until SIGTERM or Ctrl-C; a
//! second signal exits at once. The limit options (`--max-side`, …,
//! `--time-budget-secs`) apply to every job; see `docs/limits.md`.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use crate::daemon::{self, Config, Daemon, PipelineRunner};
use crate::error::{Error, Result};

#[derive(clap::Args, Debug, Clone)]
pub struct WatchArgs {
    /// Job root (default: $PIXTWEEN_HOME, else the user data folder + pixtween).
    pub root: Option<PathBuf>,
    /// Jobs run at once (default: number of cores).
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// Log claims, events and rescans too.
    #[arg(long, short = 'v')]
    pub verbose: bool,
    /// Seconds between fallback rescans of the folders.
    #[arg(long, default_value_t = 2.0)]
    pub rescan: f64,
    #[command(flatten)]
    pub limits: super::tween::LimitArgs,
    /// Seconds before a job in cur/ without an owner record is re-queued
    /// (for tests; default 10).
    #[arg(long, hide = true)]
    pub orphan_grace: Option<f64>,
    /// Seconds between renewals of a running job's lease (default 1); a
    /// daemon of another machine takes a job over after 10 periods without
    /// one (for tests; see docs/protocol.md).
    #[arg(long, hide = true)]
    pub lease: Option<f64>,
}

/// Runs the daemon; returns the exit code (0 after a clean stop).
pub fn run(args: WatchArgs) -> Result<i32> {
    let root = match args.root.or_else(daemon::default_root) {
        Some(r) => r,
        None => {
            return Err(Error::Internal(
                "no ROOT given and no user data folder known".into(),
            ));
        }
    };
    let mut cfg = Config::new(root);
    if let Some(j) = args.jobs {
        cfg.jobs = j.max(1);
    }
    cfg.verbose = args.verbose;
    cfg.rescan = Duration::from_secs_f64(args.rescan.clamp(0.05, 3600.0));
    cfg.limits = args.limits.to_limits();
    if let Some(g) = args.orphan_grace {
        cfg.orphan_grace = Duration::from_secs_f64(g.clamp(0.0, 3600.0));
    }
    if let Some(l) = args.lease {
        cfg.lease_renew = Duration::from_secs_f64(l.clamp(0.01, 3600.0));
    }
    let runner = PipelineRunner { limits: cfg.limits };
    let d = Daemon::new(cfg, Arc::new(runner));
    let stop = d.stop_flag();
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        // A second signal while stopping exits at once (code 1).
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))
            .and_then(|_| signal_hook::flag::register(sig, Arc::clone(&stop)))
            .map_err(|e| Error::Internal(format!("cannot install signal handler: {e}")))?;
    }
    d.run()?;
    Ok(0)
}
