//! Progress of long commands on the terminal: `tween`, `quality` and
//! `compare` draw a bar on **stderr** while they run, when stderr is a
//! terminal, and nothing at all when it is not (CI, pipes, files); stdout
//! keeps only the results.
//!
//! The bar is fed by the pipeline's own progress reports
//! ([`ProgressReport`], the ones the daemon writes to `progress.json`):
//! the stage (`extract`, `mesh`, `deform`, `raster`, `optimize`, `write`)
//! as its message and frames done of frames total as its position. A
//! command that runs many tweens (`quality`, `compare`) names each one in
//! the bar's prefix (`[3/230] sprite.png optimized`). The bar is cleared
//! when the command ends, so a finished terminal shows only the results.

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::pipeline::ProgressReport;

/// A progress bar on stderr, or nothing ([`Bar::hidden`]).
#[derive(Debug)]
pub struct Bar {
    bar: Option<ProgressBar>,
}

impl Bar {
    /// A bar on stderr when stderr is a terminal, else [`Bar::hidden`].
    pub fn stderr() -> Bar {
        if std::io::stderr().is_terminal() {
            Bar::on(ProgressDrawTarget::stderr())
        } else {
            Bar::hidden()
        }
    }

    /// Draws nothing.
    pub fn hidden() -> Bar {
        Bar { bar: None }
    }

    fn on(target: ProgressDrawTarget) -> Bar {
        let style = ProgressStyle::with_template(
            "{prefix}{msg:>8} [{wide_bar}] {pos}/{len} frames {elapsed}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
        Bar {
            bar: Some(ProgressBar::with_draw_target(None, target).with_style(style)),
        }
    }

    /// Names the tween that runs next (`[k/n] what`), for commands that
    /// run many.
    pub fn tween(&self, k: usize, n: usize, what: &str) {
        if let Some(b) = &self.bar {
            b.set_prefix(format!("[{k}/{n}] {what} "));
            b.set_message("");
            b.set_length(0);
            b.set_position(0);
        }
    }

    /// Shows one progress report; never cancels (always `true`), so it
    /// can be the pipeline's [`crate::pipeline::Progress`] callback.
    pub fn report(&self, r: &ProgressReport) -> bool {
        if let Some(b) = &self.bar {
            b.set_length(r.frames_total as u64);
            b.set_position(r.frames_done as u64);
            b.set_message(r.stage);
        }
        true
    }
}

impl Drop for Bar {
    fn drop(&mut self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
