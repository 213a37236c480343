//! `tourlabel view PATH...`: open PLY files, COLMAP model folders and tour folders (in the
//! pipeline window) in the app.

use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// PLY files, COLMAP model folders and tour folders (none: the demo scene).
    pub paths: Vec<PathBuf>,
}

pub fn run(args: &ViewArgs) -> anyhow::Result<()> {
    crate::ui::run_app(args.paths.clone())
}
