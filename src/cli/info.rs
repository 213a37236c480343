//! `tourlabel info PATH`: what a COLMAP model folder, a cloud file (PLY, LAS/LAZ, PCD, E57) or a
//! video holds (a video: size as displayed, rotation, frame rate, audio and subtitle tracks).

use std::path::{Path, PathBuf};

use anyhow::Context;

use tourlabel::io::asprs::AsprsTable;
use tourlabel::io::cloud::read_cloud_path;
use tourlabel::labels::LabelTable;
use tourlabel::scene::PointCloud;

#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// A COLMAP model folder (bin or txt), a .ply, .las, .laz, .pcd or .e57 file, or a video.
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
    // A cloud file by extension (or a PLY by its first bytes); any other file is probed as a video.
    let is_cloud = args.path.extension().is_some_and(|e| {
        ["ply", "las", "laz", "pcd", "e57"]
            .iter()
            .any(|c| e.eq_ignore_ascii_case(c))
    }) || starts_with_ply(&args.path);
    if args.path.is_file() && !is_cloud {
        let tools = tourlabel::video::Ffmpeg::locate()?;
        let info = tourlabel::video::probe(&tools, &args.path)?;
        println!("video {}", args.path.display());
        print_video(&info);
        return Ok(());
    }
    let mut origin = [0.0; 3];
    let cloud = if args.path.is_dir() {
        let dir = tourlabel::io::colmap::find_model_dir(&args.path)?;
        let rec = tourlabel::io::colmap::read_model(&dir)
            .with_context(|| format!("reading COLMAP model {}", dir.display()))?;
        let s = rec.stats();
        println!("COLMAP model {}", dir.display());
        println!("  cameras:      {}", s.cameras);
        println!("  images:       {}", s.images);
        println!("  points:       {}", s.points);
        println!("  observations: {}", s.observations);
        println!("  mean track:   {:.3}", s.mean_track_length);
        for issue in tourlabel::io::colmap::consistency_issues(&rec)
            .iter()
            .take(10)
        {
            println!("  warning: {issue}");
        }
        rec.to_point_cloud()
    } else {
        let opened = crate::cli::with_progress_bar(|p| read_cloud_path(&args.path, p))?;
        println!("{} {}", opened.format.name(), args.path.display());
        println!("  format:       {}", opened.detail);
        println!("  points:       {}", opened.cloud.len());
        if let Some(files) = tourlabel::io::scannet::scannet_files(&args.path) {
            print_scannet(&files, opened.cloud.len());
        }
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

/// The ScanNet files found beside a `*_vh_clean_2.ply` and what they hold.
fn print_scannet(files: &tourlabel::io::scannet::ScanNetFiles, vertices: usize) {
    use tourlabel::io::scannet::{read_scannet_labels, read_scannet_segments};
    println!("  ScanNet scene {}:", files.scene);
    let name = |p: &Path| {
        p.file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into())
    };
    match &files.labels {
        Some(p) => match read_scannet_labels(p, vertices) {
            Ok(_) => println!(
                "    labels:       {} (NYU40 ids; opens as ground truth)",
                name(p)
            ),
            Err(e) => println!("    labels:       {e}"),
        },
        None => println!("    labels:       none beside it"),
    }
    match &files.segs {
        Some(p) => match read_scannet_segments(p, files.aggregation.as_deref(), vertices) {
            Ok(s) => {
                let instances = s
                    .instance_of_segment
                    .as_ref()
                    .map_or_else(String::new, |_| {
                        format!(", {} annotated instances", s.instance_labels.len())
                    });
                println!(
                    "    segments:     {} ({} segments{instances}; the superpoints)",
                    name(p),
                    s.segments()
                );
            }
            Err(e) => println!("    segments:     {e}"),
        },
        None => println!("    segments:     no segs.json beside it"),
    }
}

fn starts_with_ply(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 3];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok()
        && &head == b"ply"
}

/// The lines `info` and `new` print about a video.
pub fn print_video(info: &tourlabel::video::VideoInfo) {
    let turned = match info.rotation_cw {
        0 => String::new(),
        r => format!(
            " (stored {}x{}, turned {r}° clockwise for display; frames are upright)",
            info.coded_width, info.coded_height
        ),
    };
    println!("  size:         {}x{}{turned}", info.width, info.height);
    let variable = if info.variable_frame_rate {
        " on average (variable frame rate)"
    } else {
        ""
    };
    println!("  frame rate:   {:.3} fps{variable}", info.frame_rate);
    println!("  duration:     {:.3} s", info.duration);
    let audio = if info.audio_streams.is_empty() {
        "none (transcription needs sound: give subtitles instead)".to_string()
    } else {
        info.audio_streams
            .iter()
            .map(|a| {
                format!(
                    "{} ({}, stream #{})",
                    a.codec,
                    a.language.as_deref().unwrap_or("no language"),
                    a.index
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    println!("  audio:        {audio}");
    if info.subtitle_streams.is_empty() {
        println!("  subtitles:    none");
    } else {
        println!("  subtitle tracks (--subtitle-track N / --subtitle-language LANG):");
        for s in &info.subtitle_streams {
            println!("    {}", s.describe());
        }
    }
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
