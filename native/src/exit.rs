//! The exit codes of `dipolar`, documented in its `--help`: 0 success, 1 bad input,
//! 2 a bad command line (clap's own), 3 some input lines failed. A module of its own so
//! that commands name them without importing the crate root.

/// Bad input: a file, a value or a line that cannot be used.
pub const INPUT: u8 = 1;
/// Some input lines failed and the rest were processed (`fit-profiles`).
pub const PARTIAL: u8 = 3;
