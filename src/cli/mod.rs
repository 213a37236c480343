//! The command line: one file per subcommand, each a thin layer over the core.

pub mod segment;
pub mod setup;
