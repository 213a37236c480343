//! The dense step of a tour: which source (the sensor depth of a posed RGB-D folder, or stereo
//! from a COLMAP model), the files of `TOUR/dense/<source>/`, their summary and the cache.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::mvs::MvsOptions;
use super::stereo::{dense_model_from_stereo, image_dir_of};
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
    /// Multi-view stereo (video and frames tours): the long side of the depth maps in pixels.
    pub stereo_max_image_size: u32,
}

impl Default for DenseSettings {
    fn default() -> Self {
        DenseSettings {
            use_for_methods: false,
            rgbd: RgbdFusionOptions::default(),
            max_track_length: 8,
            depth_tolerance_m: 0.05,
            stereo_max_image_size: MvsOptions::default().max_image_size,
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
    /// Multi-view stereo on the tour's model of its original frames (`--colmap` or
    /// colmap/original) and the folder with those frames.
    Stereo {
        model_dir: PathBuf,
        image_dir: PathBuf,
    },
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
        let given = tour.config.inputs.colmap_model.clone();
        let model_dir = match &given {
            Some(dir) => dir.clone(),
            None => crate::io::colmap::find_model_dir(&tour.colmap_dir("original"))
                .unwrap_or_else(|_| tour.colmap_dir("original")),
        };
        let model = match crate::io::colmap::read_model(&model_dir) {
            Ok(model) => model,
            Err(e) if given.is_none() => {
                return Err(DenseError::Unsupported {
                    tour: tour.dir().to_path_buf(),
                    reason: format!(
                        "multi-view stereo needs the tour's COLMAP model of its frames: run \
                         `tourlabel reconstruct TOUR` first, or make the tour with --colmap ({e})"
                    ),
                })
            }
            Err(e) => return Err(e.into()),
        };
        let mut candidates = vec![tour.frames_dir()];
        candidates.extend(tour.config.inputs.frames_dir.clone());
        let image_dir =
            image_dir_of(&model, &candidates).ok_or_else(|| DenseError::Unsupported {
                tour: tour.dir().to_path_buf(),
                reason: format!(
                "none of {} holds the images of the model {}: run `tourlabel frames TOUR` first",
                candidates
                    .iter()
                    .map(|c| c.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                model_dir.display()
            ),
            })?;
        Ok(DenseSource::Stereo {
            model_dir,
            image_dir,
        })
    }

    /// The folder name under dense/.
    pub fn name(&self) -> &'static str {
        match self {
            DenseSource::Rgbd(_) => "rgbd",
            DenseSource::Stereo { .. } => "original",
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
    parse_dense_summary(&text, &path)
}

/// Parses the text of a `dense.json` (`path` names it in errors).
pub fn parse_dense_summary(text: &str, path: &Path) -> Result<DenseSummary, DenseError> {
    serde_json::from_str(text).map_err(|e| DenseError::Summary {
        path: path.to_path_buf(),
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
    let step = format!("dense {}", source.name());
    let mut h = InputHasher::new(&step);
    h.add_serialized("settings", settings);
    let frames = match source {
        DenseSource::Rgbd(posed_dir) => {
            let frames = read_posed_folder(posed_dir)?;
            for f in &frames.frames {
                h.add_file(&format!("colour {}", f.name), &f.color)?;
                h.add_file(&format!("depth {}", f.name), &f.depth)?;
                h.add_file(&format!("pose {}", f.name), &f.pose_path)?;
            }
            h.add_file("intrinsics", &posed_dir.join(crate::posed::INTRINSICS_FILE))?;
            Some(frames)
        }
        DenseSource::Stereo {
            model_dir,
            image_dir,
        } => {
            for file in ["cameras", "images", "points3D"] {
                for ext in ["bin", "txt"] {
                    let path = model_dir.join(format!("{file}.{ext}"));
                    if path.is_file() {
                        h.add_file(&format!("model {file}.{ext}"), &path)?;
                    }
                }
            }
            let model = crate::io::colmap::read_model(model_dir)?;
            for image in model.images.values() {
                let path = image_dir.join(&image.name);
                if path.is_file() {
                    h.add_file(&format!("image {}", image.name), &path)?;
                }
            }
            None
        }
    };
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
    let summary = match (source, frames) {
        (_, Some(frames)) => write_dense_folder(&frames, settings, &out, progress)?,
        (
            DenseSource::Stereo {
                model_dir,
                image_dir,
            },
            None,
        ) => write_stereo_folder(model_dir, image_dir, settings, &out, progress)?,
        (DenseSource::Rgbd(dir), None) => {
            write_dense_folder(&read_posed_folder(dir)?, settings, &out, progress)?
        }
    };
    Tour::write_record(&out, &record)?;
    Ok((StepOutcome::Ran, summary))
}

/// Multi-view stereo of `model_dir`'s images in `image_dir`; writes dense.ply, model/ and
/// dense.json into `out`.
pub fn write_stereo_folder(
    model_dir: &Path,
    image_dir: &Path,
    settings: &DenseSettings,
    out: &Path,
    progress: &Progress,
) -> Result<DenseSummary, DenseError> {
    let started = Instant::now();
    let model = crate::io::colmap::read_model(model_dir)?;
    let options = MvsOptions {
        max_image_size: settings.stereo_max_image_size,
        ..MvsOptions::default()
    };
    let (cloud, dense, stats) = dense_model_from_stereo(
        &model,
        image_dir,
        &options,
        settings.max_track_length,
        progress,
    )?;
    if cloud.is_empty() {
        return Err(DenseError::Empty {
            tour: out.to_path_buf(),
            reason: format!(
                "{} of {} frames got a depth map (mean coverage {:.1}%); the frames may lack \
                 texture or overlap, or the model's cameras are off",
                stats.frames_with_depth,
                stats.frames,
                100.0 * stats.mean_coverage
            ),
        });
    }
    let observed = dense
        .points3d
        .values()
        .filter(|p| !p.track.is_empty())
        .count();
    let summary = DenseSummary {
        source: "original".into(),
        frames: stats.frames,
        points: cloud.len(),
        samples: 0,
        voxels: 0,
        points_observed: observed,
        mean_track_length: stats.observations as f64 / observed.max(1) as f64,
        settings: *settings,
        fusion_seconds: stats.depth_seconds + stats.fusion_seconds,
        tracks_seconds: 0.0,
        seconds_per_frame: started.elapsed().as_secs_f64() / stats.frames.max(1) as f64,
        ply: DENSE_PLY.into(),
        model: DENSE_MODEL_DIR.into(),
    };
    write_outputs(out, &cloud, &dense, &summary, progress)?;
    Ok(summary)
}

/// dense.ply, model/ and dense.json.
fn write_outputs(
    out: &Path,
    cloud: &DenseCloud,
    model: &Reconstruction,
    summary: &DenseSummary,
    progress: &Progress,
) -> Result<(), DenseError> {
    progress.stage("writing the dense cloud");
    std::fs::create_dir_all(out.join(DENSE_MODEL_DIR)).map_err(|source| DenseError::Write {
        path: out.join(DENSE_MODEL_DIR),
        source,
    })?;
    write_dense_ply(&out.join(DENSE_PLY), cloud)?;
    crate::io::colmap::write_model_bin(&out.join(DENSE_MODEL_DIR), model)?;
    let path = out.join(DENSE_SUMMARY);
    let text = serde_json::to_string_pretty(summary).map_err(|e| DenseError::Summary {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    crate::io::atomic::write_bytes_atomic(&path, text.as_bytes())?;
    Ok(())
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
    write_outputs(out, &cloud, &model, &summary, progress)?;
    Ok(summary)
}
