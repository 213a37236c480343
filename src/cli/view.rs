//! `tourlabel view PATH...`: open PLY files and COLMAP model folders in the app.

use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// PLY files and COLMAP model folders (none: the demo scene).
    pub paths: Vec<PathBuf>,
}

pub fn run(args: &ViewArgs) -> anyhow::Result<()> {
    crate::ui::run_app(args.paths.clone())
}
