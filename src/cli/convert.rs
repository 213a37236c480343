//! `tourlabel convert IN OUT`: COLMAP bin <-> txt, COLMAP -> PLY, PLY ascii <-> binary.

use std::path::PathBuf;

use anyhow::{bail, Context};

use crate::io::colmap::{self, ModelFormat};
use crate::io::ply::{self, PlyFormat};

#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// A COLMAP model folder or a .ply file.
    pub input: PathBuf,
    /// A folder (COLMAP model) or a .ply file.
    pub output: PathBuf,
    /// Output format; by default a COLMAP model flips bin <-> txt and a .ply output is binary.
    #[arg(long, value_enum)]
    pub to: Option<ConvertTo>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ConvertTo {
    Bin,
    Txt,
    PlyBinary,
    PlyAscii,
    PlyBigEndian,
}

pub fn run(args: &ConvertArgs) -> anyhow::Result<()> {
    let out_is_ply = args
        .output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("ply"))
        || matches!(
            args.to,
            Some(ConvertTo::PlyBinary | ConvertTo::PlyAscii | ConvertTo::PlyBigEndian)
        );
    let ply_format = match args.to {
        Some(ConvertTo::PlyAscii) => PlyFormat::Ascii,
        Some(ConvertTo::PlyBigEndian) => PlyFormat::BinaryBigEndian,
        _ => PlyFormat::BinaryLittleEndian,
    };
    if args.input.is_dir() {
        let input = colmap::find_model_dir(&args.input)?;
        let in_format = colmap::detect_format(&input)?;
        let rec = colmap::read_model(&input)
            .with_context(|| format!("reading COLMAP model {}", input.display()))?;
        if out_is_ply {
            let cloud = rec.to_point_cloud();
            ply::write_ply_path_as(&args.output, &cloud, ply_format)?;
            println!("wrote {} points to {}", cloud.len(), args.output.display());
            return Ok(());
        }
        let out_format = match args.to {
            Some(ConvertTo::Bin) => ModelFormat::Bin,
            Some(ConvertTo::Txt) => ModelFormat::Txt,
            _ => match in_format {
                ModelFormat::Bin => ModelFormat::Txt,
                ModelFormat::Txt => ModelFormat::Bin,
            },
        };
        std::fs::create_dir_all(&args.output)
            .with_context(|| format!("creating output folder {}", args.output.display()))?;
        match out_format {
            ModelFormat::Bin => colmap::write_model_bin(&args.output, &rec)?,
            ModelFormat::Txt => colmap::write_model_txt(&args.output, &rec)?,
        }
        println!("wrote {:?} model to {}", out_format, args.output.display());
        return Ok(());
    }
    if !out_is_ply {
        bail!(
            "{}: a PLY file converts only to another .ply (COLMAP models need tracks)",
            args.input.display()
        );
    }
    let cloud = ply::read_ply_path(&args.input)?;
    ply::write_ply_path_as(&args.output, &cloud, ply_format)?;
    println!("wrote {} points to {}", cloud.len(), args.output.display());
    Ok(())
}
