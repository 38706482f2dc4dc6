//! (daemon) not yet written.
