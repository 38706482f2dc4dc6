//! (optimize) not yet written.
