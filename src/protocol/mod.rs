//! (protocol) not yet written.
