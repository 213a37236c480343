//! The dense step of a tour: which source (the sensor depth of a posed RGB-D folder, or stereo
//! from a COLMAP model), the files of `TOUR/dense/<source>/`, their summary and the cache.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::{fuse_rgbd, write_dense_ply, DenseCloud, DenseError, RgbdFusionOptions};
use crate::posed::{build_model, read_posed_folder, BuildOptions, BuildStats, PosedFrames};
use crate::progress::Progress;
use crate::scene::{PointCloud, Reconstruction};
use crate::tour::{InputHasher, StepOutcome, Tour};

/// The dense cloud's PLY in `TOUR/dense/<source>/`.
pub const DENSE_PLY: &str = "dense.ply";
/// The COLMAP model (cameras.bin, images.bin, points3D.bin) whose points3D are the dense
/// points, in [`DENSE_PLY`]'s order, with depth-tested tracks.
pub const DENSE_MODEL_DIR: &str = "model";
/// What the step did (points, frames, settings, timings).
pub const DENSE_SUMMARY: &str = "dense.json";

/// `[settings.dense]` of tour.toml.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DenseSettings {
    /// The back-projection methods vote on the dense points when the tour has them (`tourlabel
    /// run --dense` / `--no-dense` override it).
    pub use_for_methods: bool,
    /// Depth fusion of posed RGB-D frames.
    pub rgbd: RgbdFusionOptions,
    /// At most this many frames per dense point become its track (spread over the walk).
    pub max_track_length: usize,
    /// The depth test that gives each dense point its track: `|z - depth| <= max(M, 3% of
    /// depth)`, metres.
    pub depth_tolerance_m: f64,
}

impl Default for DenseSettings {
    fn default() -> Self {
        DenseSettings {
            use_for_methods: false,
            rgbd: RgbdFusionOptions::default(),
            max_track_length: 8,
            depth_tolerance_m: 0.05,
        }
    }
}

impl DenseSettings {
    /// `[settings.dense]` of the tour over the defaults.
    pub fn of_tour(tour: &Tour) -> Result<DenseSettings, DenseError> {
        match tour.config.settings.other.get("dense") {
            None => Ok(DenseSettings::default()),
            Some(value) => {
                value
                    .clone()
                    .try_into()
                    .map_err(|e: toml::de::Error| DenseError::Summary {
                        path: tour.toml_path(),
                        reason: format!("[settings.dense]: {e}"),
                    })
            }
        }
    }
}

/// Where a tour's dense cloud comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DenseSource {
    /// The sensor depth of the posed RGB-D folder the tour was made from.
    Rgbd(PathBuf),
}

impl DenseSource {
    /// The source of a tour: its frames folder when it is a posed RGB-D folder (colour, depth
    /// and a pose per frame, `intrinsic_color.txt`); otherwise an error saying what exists.
    pub fn of_tour(tour: &Tour) -> Result<DenseSource, DenseError> {
        if let Some(dir) = &tour.config.inputs.frames_dir {
            if dir.join(crate::posed::INTRINSICS_FILE).is_file() {
                return Ok(DenseSource::Rgbd(dir.clone()));
            }
        }
        Err(DenseError::Unsupported {
            tour: tour.dir().to_path_buf(),
            reason: "dense clouds need a posed RGB-D folder (a tour made with `tourlabel new \
                     POSED_DIR`, where POSED_DIR has NAME.jpg, NAME.png depth, NAME.txt poses and \
                     intrinsic_color.txt); multi-view stereo for video tours is not built in yet"
                .into(),
        })
    }

    /// The folder name under dense/.
    pub fn name(&self) -> &'static str {
        match self {
            DenseSource::Rgbd(_) => "rgbd",
        }
    }

    /// `TOUR/dense/<source>/`.
    pub fn dir(&self, tour: &Tour) -> PathBuf {
        tour.dir().join("dense").join(self.name())
    }
}

/// `dense.json`: what was made, from what, and how long it took.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DenseSummary {
    pub source: String,
    pub frames: usize,
    pub points: usize,
    /// Depth samples fused (RGB-D) into `voxels` voxels, of which `points` were kept.
    pub samples: u64,
    pub voxels: usize,
    /// Points that the depth test found in at least one frame (the others keep empty tracks).
    pub points_observed: usize,
    pub mean_track_length: f64,
    pub settings: DenseSettings,
    pub fusion_seconds: f64,
    pub tracks_seconds: f64,
    pub seconds_per_frame: f64,
    /// Where the files are, relative to this summary's folder.
    pub ply: String,
    pub model: String,
}

/// Reads `dense.json` from a dense folder.
pub fn read_dense_summary(dir: &Path) -> Result<DenseSummary, DenseError> {
    let path = dir.join(DENSE_SUMMARY);
    let text = std::fs::read_to_string(&path).map_err(|e| DenseError::Summary {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    serde_json::from_str(&text).map_err(|e| DenseError::Summary {
        path,
        reason: e.to_string(),
    })
}

/// Fuses the sensor depth of `frames` and builds the dense model (tracks from a depth test of
/// every point in every frame, capped at `settings.max_track_length`). Everything stays in the
/// poses' frame (the folder's raw camera frame; `axis_align_matrix.txt` is not applied).
pub fn dense_model_from_posed(
    frames: &PosedFrames,
    settings: &DenseSettings,
    progress: &Progress,
) -> Result<
    (
        DenseCloud,
        Reconstruction,
        BuildStats,
        super::RgbdFusionStats,
    ),
    DenseError,
> {
    let mut raw = frames.clone();
    raw.axis_align = None;
    let (cloud, fusion) = fuse_rgbd(&raw, &settings.rgbd, progress)?;
    if cloud.is_empty() {
        return Err(DenseError::Empty {
            tour: frames.dir.clone(),
            reason: format!(
                "{} depth samples in {} voxels, none seen by {} frames; check the depth maps \
                 (millimetres, registered to the colour frames) or lower min_frames",
                fusion.samples, fusion.voxels, settings.rgbd.min_frames
            ),
        });
    }
    progress.stage("depth test of the dense points (tracks)");
    let plain: PointCloud = cloud.to_point_cloud();
    let options = BuildOptions {
        depth_tolerance_m: settings.depth_tolerance_m,
        max_track_length: settings.max_track_length,
        ..BuildOptions::default()
    };
    let (model, stats) = build_model(&raw, &plain, &options)?;
    Ok((cloud, model, stats, fusion))
}

/// Makes `TOUR/dense/<source>/` unless its inputs (every frame's colour, depth and pose file,
/// and the settings) are unchanged since the last complete run.
pub fn dense_step(
    tour: &Tour,
    source: &DenseSource,
    settings: &DenseSettings,
    progress: &Progress,
) -> Result<(StepOutcome, DenseSummary), DenseError> {
    let out = source.dir(tour);
    let DenseSource::Rgbd(posed_dir) = source;
    let frames = read_posed_folder(posed_dir)?;
    let step = format!("dense {}", source.name());
    let mut h = InputHasher::new(&step);
    h.add_serialized("settings", settings);
    for f in &frames.frames {
        h.add_file(&format!("colour {}", f.name), &f.color)?;
        h.add_file(&format!("depth {}", f.name), &f.depth)?;
        h.add_file(&format!("pose {}", f.name), &f.pose_path)?;
    }
    h.add_file("intrinsics", &posed_dir.join(crate::posed::INTRINSICS_FILE))?;
    let record = h.finish(&step);
    if Tour::is_fresh(&out, &record) {
        if let Ok(summary) = read_dense_summary(&out) {
            return Ok((StepOutcome::Skipped, summary));
        }
    }
    std::fs::create_dir_all(&out).map_err(|source| DenseError::Write {
        path: out.clone(),
        source,
    })?;
    Tour::clear_record(&out)?;
    let summary = write_dense_folder(&frames, settings, &out, progress)?;
    Tour::write_record(&out, &record)?;
    Ok((StepOutcome::Ran, summary))
}

/// Fuses `frames` and writes dense.ply, model/ and dense.json into `out` (created if needed).
pub fn write_dense_folder(
    frames: &PosedFrames,
    settings: &DenseSettings,
    out: &Path,
    progress: &Progress,
) -> Result<DenseSummary, DenseError> {
    let started = Instant::now();
    let (cloud, model, stats, fusion) = dense_model_from_posed(frames, settings, progress)?;
    let tracks_seconds = started.elapsed().as_secs_f64() - fusion.seconds;
    progress.stage("writing the dense cloud");
    std::fs::create_dir_all(out.join(DENSE_MODEL_DIR)).map_err(|source| DenseError::Write {
        path: out.join(DENSE_MODEL_DIR),
        source,
    })?;
    write_dense_ply(&out.join(DENSE_PLY), &cloud)?;
    crate::io::colmap::write_model_bin(&out.join(DENSE_MODEL_DIR), &model)?;
    let summary = DenseSummary {
        source: "rgbd".into(),
        frames: fusion.frames,
        points: cloud.len(),
        samples: fusion.samples,
        voxels: fusion.voxels,
        points_observed: stats.points_observed,
        mean_track_length: stats.mean_track_length,
        settings: *settings,
        fusion_seconds: fusion.seconds,
        tracks_seconds,
        seconds_per_frame: started.elapsed().as_secs_f64() / fusion.frames.max(1) as f64,
        ply: DENSE_PLY.into(),
        model: DENSE_MODEL_DIR.into(),
    };
    let path = out.join(DENSE_SUMMARY);
    let text = serde_json::to_string_pretty(&summary).map_err(|e| DenseError::Summary {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    crate::io::atomic::write_bytes_atomic(&path, text.as_bytes())?;
    Ok(summary)
}
