//! `tourlabel view PATH...`: open PLY, LAS/LAZ and PCD files, COLMAP model folders and tour
//! folders (in the pipeline window) in the app.

use std::path::PathBuf;

use super::eval::MappingArg;

#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// PLY, LAS/LAZ or PCD files, COLMAP model folders and tour folders (none: the demo scene).
    pub paths: Vec<PathBuf>,
    /// Which layer a file's own labels (PLY/PCD `label`, LAS classification) open as; a
    /// painting sidecar beside the file is the ground truth when it exists.
    #[arg(long, value_enum, default_value_t = LabelsAs::Prediction)]
    pub labels_as: LabelsAs,
    /// What the files' label ids mean: final ids, NYU40 ids or ASPRS classes.
    #[arg(long, value_enum, default_value_t = MappingArg::Final)]
    pub label_mapping: MappingArg,
    /// ASPRS table for `--label-mapping asprs` (default: the built-in assets/asprs.toml).
    #[arg(long)]
    pub asprs_table: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LabelsAs {
    Prediction,
    GroundTruth,
}

pub fn run(args: &ViewArgs) -> anyhow::Result<()> {
    use crate::io::cloud::LabelMapper;
    use crate::ui::loader::{set_file_labels, FileLabels, FileLabelsAs};
    let mapper = LabelMapper::new(
        args.label_mapping.into(),
        crate::labels::LabelTable::builtin(),
        args.asprs_table.as_deref(),
    )?;
    set_file_labels(FileLabels {
        layer: match args.labels_as {
            LabelsAs::Prediction => FileLabelsAs::Prediction,
            LabelsAs::GroundTruth => FileLabelsAs::GroundTruth,
        },
        mapper,
    });
    crate::ui::run_app(args.paths.clone())
}
