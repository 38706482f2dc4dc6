//! (cli) not yet written.

// ---- daemon helper: `watch` and `submit` subcommands (lead reconciles at merge) ----
pub mod submit;
pub mod watch;
// ---- end daemon helper ----
