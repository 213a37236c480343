//! `tourlabel export-labels CLOUD OUT`: labels painted in tourlabel (the sidecar beside CLOUD by
//! default) written into CLOUD's own points, so LAS/LAZ and PCD files go back to their tools.

use std::path::PathBuf;

use anyhow::bail;

use tourlabel::eval::tour::load_labelled_cloud;
use tourlabel::io::cloud::write_labels_into;
use tourlabel::io::label_files::sidecar_path;
use tourlabel::io::label_meaning::LabelMapper;
use tourlabel::labels::LabelTable;

use super::eval::MappingArg;

#[derive(Debug, clap::Args)]
pub struct ExportLabelsArgs {
    /// The cloud whose points get the labels (.las, .laz, .pcd or .ply).
    pub cloud: PathBuf,
    /// Where to write: CLOUD itself (replaced atomically) or a new file of its format (LAS and
    /// LAZ convert by extension).
    pub output: PathBuf,
    /// The final labels: a painting sidecar, a KITTI .label, text or CSV label file, or a
    /// labelled cloud (default: CLOUD's sidecar, CLOUD.labels).
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// What the ids written should mean: final label ids, or ASPRS classes (LAS 1.4 formats 6-10
    /// hold the user classes 64-255; older formats only 0-31).
    #[arg(long, value_enum, default_value_t = MappingArg::Final)]
    pub label_mapping: MappingArg,
    /// ASPRS table for `--label-mapping asprs` (default: the built-in assets/asprs.toml).
    #[arg(long)]
    pub asprs_table: Option<PathBuf>,
}

pub fn run(args: &ExportLabelsArgs) -> anyhow::Result<()> {
    let source = args
        .labels
        .clone()
        .unwrap_or_else(|| sidecar_path(&args.cloud));
    if !source.exists() {
        bail!(
            "{}: no labels to export (paint the cloud and save, or give --labels FILE)",
            source.display()
        );
    }
    let Some(labels) = load_labelled_cloud(&source)?.labels else {
        bail!("{}: holds no labels", source.display());
    };
    let mapper = LabelMapper::new(
        args.label_mapping.named_or_final(),
        LabelTable::builtin(),
        args.asprs_table.as_deref(),
    )?;
    let ids = mapper.from_final(&labels, &args.output)?;
    let n = super::with_progress_bar(|p| write_labels_into(&args.cloud, &args.output, &ids, p))?;
    println!(
        "wrote {n} labels from {} into {}",
        source.display(),
        args.output.display()
    );
    Ok(())
}
