//! `tourlabel info PATH`: what a COLMAP model folder or a PLY file holds.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::labels::LabelTable;
use crate::scene::PointCloud;

#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// A COLMAP model folder (bin or txt) or a .ply file.
    pub path: PathBuf,
    /// How to name label values: final label ids (the label table) or NYU40 ids (ScanNet).
    #[arg(long, value_enum, default_value_t = LabelNames::Final)]
    pub labels: LabelNames,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LabelNames {
    Final,
    Nyu40,
}

pub fn run(args: &InfoArgs) -> anyhow::Result<()> {
    let table = LabelTable::builtin();
    let cloud = if args.path.is_dir() {
        let dir = crate::io::colmap::find_model_dir(&args.path)?;
        let rec = crate::io::colmap::read_model(&dir)
            .with_context(|| format!("reading COLMAP model {}", dir.display()))?;
        let s = rec.stats();
        println!("COLMAP model {}", dir.display());
        println!("  cameras:      {}", s.cameras);
        println!("  images:       {}", s.images);
        println!("  points:       {}", s.points);
        println!("  observations: {}", s.observations);
        println!("  mean track:   {:.3}", s.mean_track_length);
        for issue in crate::io::colmap::consistency_issues(&rec).iter().take(10) {
            println!("  warning: {issue}");
        }
        rec.to_point_cloud()
    } else {
        let cloud = crate::io::ply::read_ply_path(&args.path)?;
        println!("PLY {}", args.path.display());
        println!("  points:       {}", cloud.len());
        cloud
    };
    print_cloud_summary(&cloud, &table, args.labels, &args.path);
    Ok(())
}

fn print_cloud_summary(cloud: &PointCloud, table: &LabelTable, names: LabelNames, _path: &Path) {
    if let Some((lo, hi)) = cloud.bounds() {
        println!(
            "  bounding box: min [{:.3}, {:.3}, {:.3}]  max [{:.3}, {:.3}, {:.3}]",
            lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
        );
    }
    let hist = cloud.label_histogram();
    if hist.is_empty() {
        println!("  labels:       none");
        return;
    }
    println!("  labels:");
    for (label, count) in hist {
        let name = match names {
            LabelNames::Final => table.name(label),
            LabelNames::Nyu40 => format!(
                "nyu40 {label} -> {}",
                table.name(table.nyu40_to_final(label))
            ),
        };
        println!("    {label:>5} {name:<28} {count}");
    }
}
