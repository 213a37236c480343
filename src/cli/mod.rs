//! The command line: one file per subcommand, each a thin layer over the core.

#[cfg(feature = "render")]
pub mod render;
