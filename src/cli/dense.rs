//! `tourlabel dense TOUR`: the tour's dense cloud in TOUR/dense/<source>/ (depth fusion of a
//! posed RGB-D tour's frames, or multi-view stereo on a video tour's model), cached like the
//! other steps.

use std::path::PathBuf;

use anyhow::Result;

use tourlabel::dense::{dense_step, DenseSettings, DenseSource, DENSE_MODEL_DIR, DENSE_PLY};
use tourlabel::tour::{StepOutcome, Tour};

#[derive(Debug, Clone, clap::Args)]
pub struct DenseArgs {
    /// The tour folder.
    pub tour: PathBuf,
    /// Voxel edge in metres (default: `[settings.dense.rgbd] voxel_m`, else 0.02).
    #[arg(long)]
    pub voxel: Option<f64>,
    /// Frames that must see a voxel for it to become a point (default 2).
    #[arg(long)]
    pub min_frames: Option<u32>,
    /// Depth samples beyond this many metres are dropped (default 4).
    #[arg(long)]
    pub max_depth: Option<f64>,
    /// At most this many frames per point become its track (default 8; 0 = every frame).
    #[arg(long)]
    pub max_track: Option<usize>,
    /// Multi-view stereo (video and frames tours): long side of the depth maps in pixels
    /// (default 640; about 20 CPU-seconds a frame at 640).
    #[arg(long)]
    pub stereo_size: Option<u32>,
}

impl DenseArgs {
    /// The tour's `[settings.dense]` with this command's flags over it.
    pub fn settings(&self, tour: &Tour) -> Result<DenseSettings> {
        let mut s = DenseSettings::of_tour(tour)?;
        if let Some(v) = self.voxel {
            s.rgbd.voxel_m = v;
        }
        if let Some(v) = self.min_frames {
            s.rgbd.min_frames = v;
        }
        if let Some(v) = self.max_depth {
            s.rgbd.max_depth_m = v;
        }
        if let Some(v) = self.max_track {
            s.max_track_length = v;
        }
        if let Some(v) = self.stereo_size {
            s.stereo_max_image_size = v;
        }
        s.rgbd.check()?;
        Ok(s)
    }
}

pub fn run(args: &DenseArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let settings = args.settings(&tour)?;
    let source = DenseSource::of_tour(&tour)?;
    let (outcome, summary) =
        super::with_progress_bar(|p| dense_step(&tour, &source, &settings, p))?;
    let dir = source.dir(&tour);
    let how = match outcome {
        StepOutcome::Ran => "made",
        StepOutcome::Skipped => "up to date (cached)",
    };
    println!("dense {}: {how}", source.name());
    if summary.voxels > 0 {
        println!(
            "  points:       {} from {} frames ({} depth samples in {} voxels)",
            summary.points, summary.frames, summary.samples, summary.voxels
        );
    } else {
        println!(
            "  points:       {} from {} frames (multi-view stereo)",
            summary.points, summary.frames
        );
    }
    println!(
        "  tracks:       {} of {} points seen by a frame, mean track {:.1} frames",
        summary.points_observed, summary.points, summary.mean_track_length
    );
    println!(
        "  time:         {:.1} s depth and fusion + {:.1} s tracks ({:.3} s a frame)",
        summary.fusion_seconds, summary.tracks_seconds, summary.seconds_per_frame
    );
    println!("  cloud:        {}", dir.join(DENSE_PLY).display());
    println!("  model:        {}", dir.join(DENSE_MODEL_DIR).display());
    println!(
        "next: tourlabel run {} --dense   (the -bp methods vote on the dense points)",
        args.tour.display()
    );
    Ok(())
}
