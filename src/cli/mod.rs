//! The command line: one file per subcommand, each a thin layer over the core.

pub mod frames;
pub mod keywords;
pub mod new;
pub mod reconstruct;
pub mod run;
pub mod subtitles;
