//! `tourlabel posed POSED_DIR [--cloud GT.ply] --out MODEL_DIR [--srt FILE]`: a COLMAP model (and
//! an oracle narration) from a folder of posed RGB-D frames, its points a given cloud's or the
//! frames' own depth fused (dense); the images stay where they are.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use tourlabel::labels::LabelTable;
use tourlabel::posed::{self, BuildOptions, NarrationOptions};

#[derive(Debug, Clone, clap::Args)]
pub struct PosedArgs {
    /// Folder of NAME.jpg colour frames with NAME.png depth (16-bit mm) and NAME.txt
    /// camera-to-world poses, intrinsic_color.txt and optionally axis_align_matrix.txt.
    pub input: PathBuf,
    /// The cloud whose points become the model's points3D, in its order (ground truth PLY;
    /// its `label` values are NYU40 ids for the narration). Without it, the frames' sensor
    /// depth is fused into a dense cloud (see `tourlabel dense`), written as MODEL_DIR/dense.ply.
    #[arg(long)]
    pub cloud: Option<PathBuf>,
    /// Without --cloud: a ground-truth cloud (NYU40 `label`, the scene's axis-aligned frame)
    /// whose labels give the oracle narration (--srt), moved onto the fused points by nearest
    /// neighbour within 5 cm.
    #[arg(long, conflicts_with = "cloud")]
    pub truth: Option<PathBuf>,
    /// Without --cloud: the fusion's voxel edge in metres.
    #[arg(long, default_value_t = tourlabel::dense::RgbdFusionOptions::default().voxel_m)]
    pub voxel: f64,
    /// Model folder to write (cameras.bin, images.bin, points3D.bin).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the oracle narration (what each frame sees, from the ground truth) as SRT.
    #[arg(long)]
    pub srt: Option<PathBuf>,
    /// Skip the first N frames (applied before --first, so `--skip 75 --first 75` is frames
    /// 75-149; frames keep their position in the folder and so their timestamps).
    #[arg(long)]
    pub skip: Option<usize>,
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
    if let Some(n) = args.skip {
        frames.skip_first(n);
    }
    if let Some(n) = args.first {
        frames.keep_first(n);
    }
    if let Some(k) = args.every {
        frames.keep_every(k);
    }
    if frames.frames.is_empty() {
        bail!("{}: no frames left to use", args.input.display());
    }
    let started = std::time::Instant::now();
    let (model, stats, narration_labels) = match &args.cloud {
        Some(path) => {
            let cloud = tourlabel::io::ply::read_ply_path(path)
                .with_context(|| format!("reading the cloud {}", path.display()))?;
            let options = BuildOptions {
                depth_tolerance_m: args.depth_tolerance,
                ..BuildOptions::default()
            };
            let (model, stats) = posed::build_model(&frames, &cloud, &options)?;
            let labels = cloud.labels.ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: the narration needs the cloud's NYU40 `label` values, and it has none",
                    path.display()
                )
            });
            (model, stats, labels)
        }
        None => fused_model(args, &frames)?,
    };
    tourlabel::io::colmap::write_model_bin(&args.out, &model)?;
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
        let nyu40 = narration_labels?;
        let nyu40 = &nyu40;
        let narration = NarrationOptions {
            fps: args.fps,
            ..NarrationOptions::default()
        };
        let cues =
            posed::narration_cues(&frames, &model, nyu40, &LabelTable::builtin(), &narration);
        tourlabel::io::atomic::write_bytes_atomic(
            srt,
            tourlabel::subtitles::to_srt(&cues).as_bytes(),
        )?;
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

/// Without --cloud: the depth fused into a dense cloud, the model's points3D with depth-tested
/// tracks (in the poses' raw frame), dense.ply and dense.json beside the model; the narration's
/// labels from --truth.
fn fused_model(
    args: &PosedArgs,
    frames: &posed::PosedFrames,
) -> Result<(
    tourlabel::scene::Reconstruction,
    posed::BuildStats,
    Result<Vec<u32>>,
)> {
    let mut settings = tourlabel::dense::DenseSettings::default();
    settings.rgbd.voxel_m = args.voxel;
    settings.depth_tolerance_m = args.depth_tolerance;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let (cloud, model, stats, fusion) = super::with_progress_bar(|p| {
        tourlabel::dense::dense_model_from_posed(frames, &settings, p)
    })?;
    let ply = args.out.join(tourlabel::dense::DENSE_PLY);
    tourlabel::dense::write_dense_ply(&ply, &cloud)?;
    println!(
        "fused {} points from {} frames ({} depth samples in {} voxels of {} m, {:.1} s): {}",
        fusion.points,
        fusion.frames,
        fusion.samples,
        fusion.voxels,
        settings.rgbd.voxel_m,
        fusion.seconds,
        ply.display()
    );
    let labels = match &args.truth {
        None => Err(anyhow::anyhow!(
            "--srt without --cloud needs --truth GT.ply (the ground truth's NYU40 labels)"
        )),
        Some(path) => truth_on_fused(path, frames, &cloud.to_point_cloud()),
    };
    Ok((model, stats, labels))
}

/// The ground truth's labels moved onto the fused points (nearest neighbour within 5 cm; farther
/// points get 0, unannotated). The ground truth is in the scene's aligned frame, the fused points
/// in the poses' raw frame.
fn truth_on_fused(
    path: &std::path::Path,
    frames: &posed::PosedFrames,
    fused: &tourlabel::scene::PointCloud,
) -> Result<Vec<u32>> {
    let mut truth = tourlabel::io::ply::read_ply_path(path)
        .with_context(|| format!("reading the ground truth {}", path.display()))?;
    if truth.labels.is_none() {
        bail!("{}: the ground truth has no `label` values", path.display());
    }
    if let Some(a) = frames.axis_align {
        let to_raw = a.inverse();
        for p in &mut truth.positions {
            let v =
                to_raw.transform_point3(glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            *p = v.as_vec3().to_array();
        }
    }
    let moved = tourlabel::eval::transfer_labels(
        fused,
        &truth,
        tourlabel::eval::Proximity::Absolute(0.05),
    )?;
    Ok(moved.labels)
}
