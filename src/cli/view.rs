//! `tourlabel view PATH...`: open PLY, LAS/LAZ and PCD files, COLMAP model folders and tour
//! folders (in the pipeline window) in the app.

use std::path::PathBuf;

use super::eval::MappingArg;

#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// PLY, LAS/LAZ or PCD files, COLMAP model folders and tour folders (none: the demo scene).
    pub paths: Vec<PathBuf>,
    /// Which layer a file's own labels (PLY/PCD `label`, LAS classification) open as; a
    /// painting sidecar beside the file is the ground truth when it exists. Without it: the
    /// answer remembered for the file, else the prediction.
    #[arg(long, value_enum)]
    pub labels_as: Option<LabelsAs>,
    /// What the files' label ids mean (final, nyu40, scannet20, asprs, names). Without it (or
    /// with auto) the app uses the answer remembered for each file, the ids when they leave no
    /// doubt, and asks otherwise.
    #[arg(long, value_enum)]
    pub label_mapping: Option<MappingArg>,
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
    use tourlabel::ui::loader::{set_file_labels, FileLabels, FileLabelsAs};
    set_file_labels(FileLabels {
        layer: args.labels_as.map(|l| match l {
            LabelsAs::Prediction => FileLabelsAs::Prediction,
            LabelsAs::GroundTruth => FileLabelsAs::GroundTruth,
        }),
        mapping: args
            .label_mapping
            .filter(|m| *m != MappingArg::Auto)
            .map(MappingArg::named_or_final),
        asprs_table: args.asprs_table.clone(),
    });
    tourlabel::ui::run_app(args.paths.clone())
}
