//! `tourlabel info PATH`: what a COLMAP model folder or a cloud file (PLY, LAS/LAZ, PCD) holds.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::io::asprs::AsprsTable;
use crate::io::cloud::read_cloud_path;
use crate::labels::LabelTable;
use crate::scene::PointCloud;

#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// A COLMAP model folder (bin or txt) or a .ply, .las, .laz or .pcd file.
    pub path: PathBuf,
    /// How to name label values: final label ids (the label table), NYU40 ids (ScanNet) or
    /// ASPRS classes (LAS classification, through the ASPRS table).
    #[arg(long, value_enum, default_value_t = LabelNames::Final)]
    pub labels: LabelNames,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LabelNames {
    Final,
    Nyu40,
    Asprs,
}

pub fn run(args: &InfoArgs) -> anyhow::Result<()> {
    let table = LabelTable::builtin();
    let mut origin = [0.0; 3];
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
        let opened = crate::cli::with_progress_bar(|p| read_cloud_path(&args.path, p))?;
        println!("{} {}", opened.format.name(), args.path.display());
        println!("  format:       {}", opened.detail);
        println!("  points:       {}", opened.cloud.len());
        origin = opened.origin;
        if origin != [0.0; 3] {
            println!(
                "  origin:       [{:.3}, {:.3}, {:.3}] (positions are shown relative to it)",
                origin[0], origin[1], origin[2]
            );
        }
        opened.cloud
    };
    let asprs = match args.labels {
        LabelNames::Asprs => Some(AsprsTable::builtin(&table)?),
        _ => None,
    };
    print_cloud_summary(&cloud, origin, &table, args.labels, asprs.as_ref());
    Ok(())
}

fn print_cloud_summary(
    cloud: &PointCloud,
    origin: [f64; 3],
    table: &LabelTable,
    names: LabelNames,
    asprs: Option<&AsprsTable>,
) {
    if let Some((lo, hi)) = cloud.bounds() {
        let lo = [0, 1, 2].map(|k| origin[k] + f64::from(lo[k]));
        let hi = [0, 1, 2].map(|k| origin[k] + f64::from(hi[k]));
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
            LabelNames::Asprs => match asprs.map(|t| t.to_final(&[label], Path::new(""))) {
                Some(Ok(f)) => format!("asprs {label} -> {}", table.name(f[0])),
                _ => format!("asprs {label} (not in the ASPRS table)"),
            },
        };
        println!("    {label:>5} {name:<28} {count}");
    }
}
