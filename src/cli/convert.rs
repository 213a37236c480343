//! `tourlabel convert IN OUT`: COLMAP bin <-> txt, and any cloud (COLMAP model, PLY, LAS/LAZ,
//! PCD) to any cloud format that can hold it, labels mapped between meanings on the way.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use tourlabel::io::cloud::{read_cloud_path, write_cloud_path, CloudFormat, WriteOptions};

use tourlabel::io::colmap::{self, ModelFormat};
use tourlabel::io::label_meaning::LabelMapper;
use tourlabel::io::pcd::PcdEncoding;
use tourlabel::io::ply::PlyFormat;
use tourlabel::labels::LabelTable;

use super::eval::MappingArg;

#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// A COLMAP model folder or a .ply, .las, .laz or .pcd file.
    pub input: PathBuf,
    /// A folder (COLMAP model) or a .ply, .las, .laz or .pcd file.
    pub output: PathBuf,
    /// Output format; by default a COLMAP model flips bin <-> txt, a .ply output is binary and a
    /// .pcd output binary.
    #[arg(long, value_enum)]
    pub to: Option<ConvertTo>,
    /// What the input's label ids mean (LAS classification, PCD/PLY label); auto tells from the
    /// ids and the file, or asks (an error) when unsure.
    #[arg(long, value_enum, default_value_t = MappingArg::Auto)]
    pub in_mapping: MappingArg,
    /// What the output's label ids should mean (final or asprs). Without it the ids are copied
    /// as they are (checked against --in-mapping when that is given).
    #[arg(long, value_enum)]
    pub out_mapping: Option<MappingArg>,
    /// ASPRS table for the asprs mappings (default: the built-in assets/asprs.toml).
    #[arg(long)]
    pub asprs_table: Option<PathBuf>,
    /// Write a re-centred survey cloud into PLY (f32 positions) relative to its origin.
    #[arg(long)]
    pub drop_origin: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ConvertTo {
    Bin,
    Txt,
    PlyBinary,
    PlyAscii,
    PlyBigEndian,
    PcdAscii,
    PcdBinary,
    PcdCompressed,
}

fn write_options(args: &ConvertArgs) -> WriteOptions {
    WriteOptions {
        ply: match args.to {
            Some(ConvertTo::PlyAscii) => PlyFormat::Ascii,
            Some(ConvertTo::PlyBigEndian) => PlyFormat::BinaryBigEndian,
            _ => PlyFormat::BinaryLittleEndian,
        },
        pcd: match args.to {
            Some(ConvertTo::PcdAscii) => PcdEncoding::Ascii,
            Some(ConvertTo::PcdCompressed) => PcdEncoding::BinaryCompressed,
            _ => PcdEncoding::Binary,
        },
        drop_origin: args.drop_origin,
    }
}

/// The output as a cloud file: by extension, or a `--to` that names a cloud format.
fn cloud_output(args: &ConvertArgs) -> anyhow::Result<Option<PathBuf>> {
    let to_ext = match args.to {
        Some(ConvertTo::PlyBinary | ConvertTo::PlyAscii | ConvertTo::PlyBigEndian) => Some("ply"),
        Some(ConvertTo::PcdAscii | ConvertTo::PcdBinary | ConvertTo::PcdCompressed) => Some("pcd"),
        _ => None,
    };
    match (CloudFormat::of(&args.output), to_ext) {
        (Some(f), Some(ext)) if !f.name().eq_ignore_ascii_case(ext) => bail!(
            "{}: --to {:?} writes .{ext}, not {}",
            args.output.display(),
            args.to,
            f.name()
        ),
        (Some(_), _) => Ok(Some(args.output.clone())),
        (None, Some(ext)) => Ok(Some(args.output.with_extension(ext))),
        (None, None) => Ok(None),
    }
}

pub fn run(args: &ConvertArgs) -> anyhow::Result<()> {
    let cloud_out = cloud_output(args)?;
    if args.input.is_dir() {
        let input = colmap::find_model_dir(&args.input)?;
        let in_format = colmap::detect_format(&input)?;
        let rec = colmap::read_model(&input)
            .with_context(|| format!("reading COLMAP model {}", input.display()))?;
        if let Some(out) = cloud_out {
            let cloud = rec.to_point_cloud();
            write_cloud_path(&out, &cloud, [0.0; 3], None, write_options(args))?;
            println!("wrote {} points to {}", cloud.len(), out.display());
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
    let Some(out) = cloud_out else {
        bail!(
            "{}: a point cloud converts only to a .ply, .las, .laz or .pcd file (a COLMAP model \
             needs cameras and tracks, which a cloud file does not hold)",
            args.input.display()
        );
    };
    let n = convert_cloud(args, &out)?;
    println!("wrote {n} points to {}", out.display());
    Ok(())
}

fn convert_cloud(args: &ConvertArgs, out: &Path) -> anyhow::Result<usize> {
    let opened = super::with_progress_bar(|p| read_cloud_path(&args.input, p))?;
    let table = LabelTable::builtin();
    let asprs = args.asprs_table.as_deref();
    let labels = match &opened.cloud.labels {
        // Ids copied as they are: checked against the input's meaning when one was given.
        Some(ids) if args.out_mapping.is_none() => {
            if args.in_mapping != MappingArg::Auto {
                let m = args.in_mapping.named_or_final();
                LabelMapper::new(m, table, asprs)?
                    .for_file(&args.input)?
                    .to_final(ids, &args.input)?;
            }
            Some(ids.clone())
        }
        Some(ids) => {
            let m = args
                .in_mapping
                .resolve(&args.input, ids, &table, "--in-mapping")?;
            let finals = LabelMapper::new(m, table.clone(), asprs)?
                .for_file(&args.input)?
                .to_final(ids, &args.input)?;
            let out_mapping = args
                .out_mapping
                .unwrap_or(MappingArg::Final)
                .named_or_final();
            Some(LabelMapper::new(out_mapping, table, asprs)?.from_final(&finals, out)?)
        }
        None => None,
    };
    write_cloud_path(
        out,
        &opened.cloud,
        opened.origin,
        labels.as_deref(),
        write_options(args),
    )?;
    Ok(opened.cloud.len())
}
