//! (cli) not yet written.
