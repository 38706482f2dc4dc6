//! `pixtween watch`: the folder-watch daemon and its job protocol.
//!
//! The Aseprite extension and any automation talk to pixtween only through
//! files under one ROOT folder, Maildir-style (see `docs/protocol.md`): a
//! client writes `tmp/<id>/`, renames it to `new/<id>/`; the daemon claims it
//! by renaming it to `cur/<id>/`, runs it through the same pipeline as
//! `pixtween tween` (the paper's whole method, §3–§4) and publishes
//! `done/<id>/` or `failed/<id>/` by one rename.
//!
//! * [`layout`] — folders, ids, atomic writes, timestamps;
//! * [`debounce`] — the pure event debouncer;
//! * [`job`] — opening a job beneath its folder's handle and request
//!   preparation ([`crate::protocol::sealed`]);
//! * [`aseprite`] — Aseprite sheet jobs → `pixtween/1` requests;
//! * [`owner`] — who runs a claimed job, its pid realm and lease, and
//!   whether it is alive;
//! * [`server`] — the daemon itself; [`client`] — the `submit` client.

// The Aseprite converter lives with the protocol; it is registered here until
// `protocol/mod.rs` declares it (then this becomes `pub use`).
pub use crate::protocol::aseprite;

pub mod client;
pub mod debounce;
pub mod job;
pub mod layout;
pub mod owner;
pub mod server;

pub use layout::{Layout, default_root, valid_id};
pub use server::{Config, Daemon, PipelineRunner, Runner, error_json};
