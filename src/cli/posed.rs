//! `tourlabel posed POSED_DIR --cloud GT.ply --out MODEL_DIR [--srt FILE]`: a COLMAP model (and
//! an oracle narration) from a folder of posed RGB-D frames; the images stay where they are.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use crate::labels::LabelTable;
use crate::posed::{self, BuildOptions, NarrationOptions};

#[derive(Debug, Clone, clap::Args)]
pub struct PosedArgs {
    /// Folder of NAME.jpg colour frames with NAME.png depth (16-bit mm) and NAME.txt
    /// camera-to-world poses, intrinsic_color.txt and optionally axis_align_matrix.txt.
    pub input: PathBuf,
    /// The cloud whose points become the model's points3D, in its order (ground truth PLY;
    /// its `label` values are NYU40 ids for the narration).
    #[arg(long)]
    pub cloud: PathBuf,
    /// Model folder to write (cameras.bin, images.bin, points3D.bin).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the oracle narration (what each frame sees, from the ground truth) as SRT.
    #[arg(long)]
    pub srt: Option<PathBuf>,
    /// Only the first N frames.
    #[arg(long, conflicts_with = "every")]
    pub first: Option<usize>,
    /// Only every K-th frame.
    #[arg(long)]
    pub every: Option<usize>,
    /// Fixed part of the depth tolerance in metres: |z - depth| <= max(M, 3% of depth).
    #[arg(long, default_value_t = BuildOptions::default().depth_tolerance_m)]
    pub depth_tolerance: f64,
    /// Frame rate for the narration's timestamps (position in the folder / fps), the same as
    /// `tourlabel new POSED_DIR --fps F` (default 1).
    #[arg(long, default_value_t = NarrationOptions::default().fps)]
    pub fps: f64,
}

pub fn run(args: &PosedArgs) -> Result<()> {
    if !(args.depth_tolerance.is_finite() && args.depth_tolerance >= 0.0) {
        bail!(
            "--depth-tolerance must be a non-negative number of metres, not {}",
            args.depth_tolerance
        );
    }
    if !(args.fps.is_finite() && args.fps > 0.0) {
        bail!("--fps must be a positive number, not {}", args.fps);
    }
    let mut frames = posed::read_posed_folder(&args.input)?;
    if let Some(n) = args.first {
        frames.keep_first(n);
    }
    if let Some(k) = args.every {
        frames.keep_every(k);
    }
    if frames.frames.is_empty() {
        bail!("{}: no frames left to use", args.input.display());
    }
    let cloud = crate::io::ply::read_ply_path(&args.cloud)
        .with_context(|| format!("reading the cloud {}", args.cloud.display()))?;
    let options = BuildOptions {
        depth_tolerance_m: args.depth_tolerance,
        ..BuildOptions::default()
    };
    let started = std::time::Instant::now();
    let (model, stats) = posed::build_model(&frames, &cloud, &options)?;
    crate::io::colmap::write_model_bin(&args.out, &model)?;
    println!(
        "wrote {} ({:.1} s)",
        args.out.display(),
        started.elapsed().as_secs_f64()
    );
    println!("  frames:                 {}", stats.frames);
    println!(
        "  points observed:        {} of {} ({:.1}%)",
        stats.points_observed,
        stats.points,
        100.0 * stats.points_observed as f64 / stats.points.max(1) as f64
    );
    println!("  observations:           {}", stats.observations);
    println!(
        "  mean track length:      {:.2} (observed points)",
        stats.mean_track_length
    );
    println!(
        "  points seen by no frame: {} (kept in points3D with empty tracks)",
        stats.points_unobserved
    );
    println!(
        "  median |z - depth|:     {:.4} m",
        stats.median_depth_residual_m
    );
    if let Some(srt) = &args.srt {
        let Some(nyu40) = &cloud.labels else {
            bail!(
                "{}: the narration needs the cloud's NYU40 `label` values, and it has none",
                args.cloud.display()
            );
        };
        let narration = NarrationOptions {
            fps: args.fps,
            ..NarrationOptions::default()
        };
        let cues =
            posed::narration_cues(&frames, &model, nyu40, &LabelTable::builtin(), &narration);
        crate::io::atomic::write_bytes_atomic(srt, crate::subtitles::to_srt(&cues).as_bytes())?;
        println!(
            "wrote {} ({} cues, oracle narration from the ground truth)",
            srt.display(),
            cues.len()
        );
    }
    let srt = args
        .srt
        .as_ref()
        .map(|p| format!(" --srt {}", p.display()))
        .unwrap_or_default();
    println!(
        "next: tourlabel new {} --colmap {}{srt} --out TOUR",
        args.input.display(),
        args.out.display()
    );
    Ok(())
}
