//! `tourlabel reconstruct TOUR [--input original|overlay:SEG]`: run COLMAP on the tour's frames
//! (or a segmenter's overlay frames) into TOUR/colmap/<variant>/, skipped when nothing changed.

use std::path::PathBuf;

use anyhow::Result;

use tourlabel::methods::steps::{reconstruct_step, tour_colmap_settings, ReconstructInput};
use tourlabel::reconstruct::{
    BackendChoice, ColmapSettings, MapperChoice, MatcherChoice, OverlayPoses,
};
use tourlabel::tour::{StepOutcome, Tour};

/// COLMAP options shared by `reconstruct` and `run` (each overrides tour.toml's `[colmap]`).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ColmapArgs {
    /// The colmap program to run (default `colmap` on PATH), e.g. a CUDA build.
    #[arg(long = "colmap-bin")]
    pub colmap_bin: Option<PathBuf>,
    /// Use COLMAP's GPU SIFT (needs a CUDA build).
    #[arg(long)]
    pub gpu: bool,
    /// Longer image side for SIFT, in pixels (COLMAP's default 1600).
    #[arg(long)]
    pub max_image_size: Option<u32>,
    /// SIFT points kept per image (default 8192, COLMAP's).
    #[arg(long = "max-features")]
    pub max_num_features: Option<u32>,
    /// SIFT's first octave: -1 (default, COLMAP's) doubles each image first; 0 starts at the
    /// image's size: about 3x faster, fewer small features, a less exact model.
    #[arg(long, allow_hyphen_values = true)]
    pub first_octave: Option<i32>,
    /// auto (exhaustive below 30 images, else sequential), sequential or exhaustive.
    #[arg(long, value_parser = parse_matcher)]
    pub matcher: Option<MatcherChoice>,
    /// Neighbours each frame is matched with by the sequential matcher (default 10).
    #[arg(long)]
    pub overlap: Option<u32>,
    /// COLMAP camera model (default SIMPLE_RADIAL).
    #[arg(long)]
    pub camera_model: Option<String>,
    /// Sequential matching also pairs frames 2, 4, 8, ... apart (COLMAP's quadratic overlap).
    #[arg(long)]
    pub quadratic_overlap: bool,
    /// auto (pycolmap when `tourlabel setup pycolmap` has run, else the colmap binary),
    /// binary or pycolmap.
    #[arg(long, value_parser = parse_backend)]
    pub backend: Option<BackendChoice>,
    /// incremental (COLMAP's mapper) or global (GLOMAP's method: pycolmap, COLMAP 3.14+'s
    /// global_mapper, or glomap on PATH).
    #[arg(long, value_parser = parse_mapper)]
    pub mapper: Option<MapperChoice>,
    /// The Python whose pycolmap the pycolmap backend uses (default: the setup venv's).
    #[arg(long)]
    pub pycolmap_python: Option<PathBuf>,
    /// Camera poses of the overlay frames' reconstruction (the -colmap methods): own (their own
    /// mapping, the paper's; default) or original (triangulated from the original frames'
    /// model, which is made first if needed: no mapper, much faster).
    #[arg(long, value_parser = parse_overlay_poses)]
    pub overlay_poses: Option<OverlayPoses>,
    /// A model that passes its checks is mapped again from this many other start frames (the
    /// global mapper: seeds) and must agree with at least half of them (default 4; 0 = none).
    #[arg(long)]
    pub stability_probes: Option<usize>,
}

fn parse_overlay_poses(text: &str) -> Result<OverlayPoses, String> {
    match text {
        "own" => Ok(OverlayPoses::Own),
        "original" => Ok(OverlayPoses::Original),
        other => Err(format!("{other:?}: expected own or original")),
    }
}

fn parse_backend(text: &str) -> Result<BackendChoice, String> {
    match text {
        "auto" => Ok(BackendChoice::Auto),
        "binary" => Ok(BackendChoice::Binary),
        "pycolmap" => Ok(BackendChoice::Pycolmap),
        other => Err(format!("{other:?}: expected auto, binary or pycolmap")),
    }
}

fn parse_mapper(text: &str) -> Result<MapperChoice, String> {
    match text {
        "incremental" => Ok(MapperChoice::Incremental),
        "global" => Ok(MapperChoice::Global),
        other => Err(format!("{other:?}: expected incremental or global")),
    }
}

fn parse_matcher(text: &str) -> Result<MatcherChoice, String> {
    match text {
        "auto" => Ok(MatcherChoice::Auto),
        "sequential" => Ok(MatcherChoice::Sequential),
        "exhaustive" => Ok(MatcherChoice::Exhaustive),
        other => Err(format!(
            "{other:?}: expected auto, sequential or exhaustive"
        )),
    }
}

impl ColmapArgs {
    /// `base` with the options given on the command line.
    pub fn apply(&self, mut base: ColmapSettings) -> ColmapSettings {
        if let Some(p) = &self.colmap_bin {
            base.colmap = p.clone();
        }
        if self.gpu {
            base.use_gpu = true;
        }
        if let Some(s) = self.max_image_size {
            base.max_image_size = s;
        }
        if let Some(n) = self.max_num_features {
            base.max_num_features = n;
        }
        if let Some(o) = self.first_octave {
            base.first_octave = o;
        }
        if let Some(m) = self.matcher {
            base.matcher = m;
        }
        if let Some(o) = self.overlap {
            base.sequential_overlap = o;
        }
        if let Some(c) = &self.camera_model {
            base.camera_model = c.clone();
        }
        if self.quadratic_overlap {
            base.quadratic_overlap = true;
        }
        if let Some(b) = self.backend {
            base.backend = b;
        }
        if let Some(m) = self.mapper {
            base.mapper = m;
        }
        if let Some(p) = &self.pycolmap_python {
            base.pycolmap_python = Some(p.clone());
        }
        if let Some(p) = self.overlay_poses {
            base.overlay_poses = p;
        }
        if let Some(k) = self.stability_probes {
            base.stability_probes = k;
        }
        base
    }
}

#[derive(Debug, Clone, clap::Args)]
pub struct ReconstructArgs {
    /// The tour folder (after `frames`; for overlays after `segment`).
    pub tour: PathBuf,
    /// Which frames: `original` (frames/) or `overlay:SEGMENTER` (overlays/SEGMENTER/).
    #[arg(long, default_value = "original")]
    pub input: String,
    #[command(flatten)]
    pub colmap: ColmapArgs,
}

pub fn run(args: &ReconstructArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let input = ReconstructInput::parse(&args.input)?;
    let settings = args.colmap.apply(tour_colmap_settings(&tour)?);
    let (outcome, done) =
        super::with_progress_bar(|p| reconstruct_step(&tour, &input, &settings, p))?;
    let verb = match outcome {
        StepOutcome::Ran => "reconstructed:",
        StepOutcome::Skipped => "up to date (inputs unchanged):",
    };
    let strategy = if done.strategy.is_empty() {
        format!("{:?} matching, {:?} mapper", done.matcher, done.mapper)
    } else {
        done.strategy.clone()
    };
    println!(
        "{verb} {}, {} points ({strategy}, {}) -> {}",
        done.sentence(),
        done.points,
        done.backend,
        done.model_dir.display()
    );
    for line in done.summary_lines() {
        println!("  {line}");
    }
    if let Some(poses) = &done.known_poses {
        println!(
            "  camera poses from {} (triangulated, not mapped)",
            poses.display()
        );
    }
    for t in &done.timings {
        println!("  {:<28} {:>8.1} s", t.stage, t.seconds);
    }
    Ok(())
}
