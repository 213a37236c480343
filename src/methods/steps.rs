//! The method combinations as tour steps: which model (the tour's own, or a cached COLMAP run
//! of frames/ or overlays/<segmenter>/), which masks, which subtitle filter (keywords.json), and
//! results/<method>/. Segmentation itself is not run here.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::{
    run_backprojection, run_overlay_classification, Approach, BackprojectionInputs, Method,
    MethodError, MethodJob, MethodSummary, SegmenterRole,
};
use indexmap::IndexMap;

use crate::backproject::{
    explain_point, load_label_maps, load_probability_maps, BackprojectSettings, Backprojection,
    ObservationRecord, ProbabilityMaps, SubtitleFilter, VoteMode,
};
use crate::classify::ColorClassifier;
use crate::dense::{dense_step, DenseSettings, DenseSource, DENSE_MODEL_DIR};
use crate::keywords::KeywordsFile;
use crate::labels::LabelId;
use crate::progress::Progress;
use crate::reconstruct::{
    check_images, read_output, reconstruct, reconstruct_from_poses, ColmapSettings, OverlayPoses,
    ReconstructOutput, StageTiming,
};
use crate::scene::{ImageId, LabelImage, Reconstruction};
use crate::tour::{InputHasher, StepOutcome, Tour};
use crate::video::FramesIndex;

/// Which frames a reconstruction is built from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReconstructInput {
    /// frames/ (shared by both back-projection methods)
    Original,
    /// overlays/<segmenter>/
    Overlay(String),
}

impl ReconstructInput {
    /// "original" or "overlay:SEGMENTER".
    pub fn parse(text: &str) -> Result<Self, MethodError> {
        match text.split_once(':') {
            None if text == "original" => Ok(ReconstructInput::Original),
            Some(("overlay", seg)) if !seg.is_empty() && !seg.contains(['/', '\\']) => {
                Ok(ReconstructInput::Overlay(seg.to_string()))
            }
            _ => Err(MethodError::UnknownInput(text.to_string())),
        }
    }

    /// The folder name under colmap/: "original" or "overlay-<segmenter>".
    pub fn variant(&self) -> String {
        match self {
            ReconstructInput::Original => "original".into(),
            ReconstructInput::Overlay(seg) => format!("overlay-{seg}"),
        }
    }

    pub fn images_dir(&self, tour: &Tour) -> PathBuf {
        match self {
            ReconstructInput::Original => tour.frames_dir(),
            ReconstructInput::Overlay(seg) => overlays_dir(tour, seg),
        }
    }
}

/// overlays/<segmenter>/ of a tour (the alpha-0.5 overlay frames the segment step writes).
pub fn overlays_dir(tour: &Tour, segmenter: &str) -> PathBuf {
    tour.dir().join("overlays").join(segmenter)
}

/// COLMAP settings of a tour: the `[colmap]` table of tour.toml over the defaults.
pub fn tour_colmap_settings(tour: &Tour) -> Result<ColmapSettings, MethodError> {
    match tour.config.settings.other.get("colmap") {
        None => Ok(ColmapSettings::default()),
        Some(value) => {
            value
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| MethodError::ColmapSettings {
                    tour: tour.dir().to_path_buf(),
                    reason: e.to_string(),
                })
        }
    }
}

/// Reconstruct `input` into colmap/<variant>/ unless its inputs (every image and the settings)
/// are unchanged since the last complete run.
pub fn reconstruct_step(
    tour: &Tour,
    input: &ReconstructInput,
    settings: &ColmapSettings,
    progress: &Progress,
) -> Result<(StepOutcome, ReconstructOutput), MethodError> {
    let images_dir = input.images_dir(tour);
    let out = tour.colmap_dir(&input.variant());
    let images = check_images(&images_dir)?;
    let step = format!("reconstruct {}", input.variant());
    // With `overlay_poses = original` the overlay frames take the poses of the original frames'
    // model: the one the tour was made with (`new --colmap`), else colmap/original, which comes
    // first (from the cache when it is up to date).
    let poses: Option<PathBuf> = match input {
        ReconstructInput::Overlay(_) if settings.overlay_poses == OverlayPoses::Original => {
            Some(match &tour.config.inputs.colmap_model {
                Some(model) => model.clone(),
                None => {
                    reconstruct_step(tour, &ReconstructInput::Original, settings, progress)?
                        .1
                        .model_dir
                }
            })
        }
        _ => None,
    };
    let mut h = InputHasher::new(&step);
    // The program path and GPU switch do not change the result enough to redo a run; the
    // overlays' pose source changes only overlay runs.
    let mut hashed = settings.clone();
    hashed.colmap = PathBuf::new();
    if poses.is_none() {
        hashed.overlay_poses = OverlayPoses::Own;
    }
    h.add_serialized("settings", &hashed);
    if let Some(model_dir) = &poses {
        for file in ["images.bin", "images.txt", "cameras.bin", "cameras.txt"] {
            let path = model_dir.join(file);
            if path.is_file() {
                h.add_file(&format!("poses {file}"), &path)?;
            }
        }
    }
    for image in &images {
        let name = image
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        h.add_file(&format!("image {name}"), image)?;
    }
    let record = h.finish(&step);
    if Tour::is_fresh(&out, &record) {
        // A model made before the model checks existed is made (and checked) again.
        if let Some(done) = read_output(&out).ok().filter(|d| d.checks.is_some()) {
            return Ok((StepOutcome::Skipped, done));
        }
    }
    Tour::clear_record(&out)?;
    let done = match &poses {
        Some(model_dir) => {
            reconstruct_from_poses(&images_dir, model_dir, &out, settings, progress)?
        }
        None => reconstruct(&images_dir, &out, settings, progress)?,
    };
    Tour::write_record(&out, &record)?;
    Ok((StepOutcome::Ran, done))
}

/// How the subtitles filter the back-projected labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FilterMode {
    /// No filter.
    None,
    /// Labels mentioned anywhere in the video.
    Video,
    /// Labels mentioned in each frame's cue window.
    Frame,
}

/// The subtitle filter for `reconstruction` from keywords.json. Per frame, a model image is
/// matched to a keywords frame by the frame's file name in frames/ ("000001.jpg", the model of
/// the tour's own frames) or, through frames.json (`frames`), by the source image it was taken
/// from ("00000.jpg", the model of a tour made with `--colmap`); file stems match too.
/// A per-frame filter that matches none of the model's images is an error saying why.
pub fn filter_from_keywords(
    keywords: &KeywordsFile,
    frames: Option<&FramesIndex>,
    reconstruction: &Reconstruction,
    mode: FilterMode,
    method: &str,
) -> Result<SubtitleFilter, MethodError> {
    Ok(match mode {
        FilterMode::None => SubtitleFilter::None,
        FilterMode::Video => {
            SubtitleFilter::WholeVideo(keywords.vocabulary.labels.iter().map(|l| l.id).collect())
        }
        FilterMode::Frame => {
            let file_name = |f: &str| {
                Path::new(f)
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| f.to_string())
            };
            let source_of: HashMap<u32, String> = frames
                .map(|ix| {
                    ix.frames
                        .iter()
                        .filter_map(|f| f.source.as_ref().map(|s| (f.number, file_name(s))))
                        .collect()
                })
                .unwrap_or_default();
            let mut by_name: HashMap<String, BTreeSet<LabelId>> = HashMap::new();
            for frame in &keywords.frames {
                let set: BTreeSet<LabelId> = frame.labels.iter().map(|l| l.id).collect();
                if let Some(source) = source_of.get(&frame.number) {
                    by_name.insert(source.clone(), set.clone());
                }
                by_name.insert(file_name(&frame.file), set);
            }
            let filter = SubtitleFilter::per_image_by_name(reconstruction, &by_name);
            if let SubtitleFilter::PerImage(per) = &filter {
                if per.is_empty() && !reconstruction.images.is_empty() {
                    let mut image_names: Vec<&str> = reconstruction
                        .images
                        .values()
                        .map(|im| im.name.as_str())
                        .collect();
                    image_names.sort_unstable();
                    let hint = if keywords.frames.is_empty() {
                        ": keywords.json has no frames".to_string()
                    } else if frames.is_none() {
                        ": frames.json is missing, so frames cannot be traced to their source images".to_string()
                    } else {
                        String::new()
                    };
                    return Err(MethodError::FilterMatchesNoImage {
                        method: method.to_string(),
                        images: reconstruction.images.len(),
                        keyword_example: keywords
                            .frames
                            .first()
                            .map(|f| f.file.clone())
                            .unwrap_or_default(),
                        image_example: image_names
                            .first()
                            .map(|s| s.to_string())
                            .unwrap_or_default(),
                        hint,
                    });
                }
            }
            filter
        }
    })
}

/// Back-projection settings of a tour: the `[backproject]` table of tour.toml over the
/// defaults (a missing table: the defaults).
pub fn tour_backproject_settings(tour: &Tour) -> Result<BackprojectSettings, MethodError> {
    match tour.config.settings.other.get("backproject") {
        None => Ok(BackprojectSettings::default()),
        Some(value) => value.clone().try_into().map_err(|e: toml::de::Error| {
            MethodError::BackprojectSettings {
                tour: tour.dir().to_path_buf(),
                reason: e.to_string(),
            }
        }),
    }
}

/// Options of [`run_method_in_tour`].
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Folder name under masks/ and overlays/ of the segmenter playing each role (the segment
    /// step names them after the model, e.g. "ade20k-deeplabv3-mnv2"); a role without an entry
    /// uses [`SegmenterRole::dir_name`].
    pub segmenters: BTreeMap<SegmenterRole, String>,
    pub filter: FilterMode,
    pub backproject: BackprojectSettings,
    pub classifier: ColorClassifier,
    pub colmap: ColmapSettings,
    /// The back-projection methods vote on the tour's dense points (made by the dense step,
    /// cached) instead of its sparse model: `Some(true)` / `Some(false)` (`run --dense` /
    /// `--no-dense`), `None` for the tour's `[settings.dense] use_for_methods`.
    pub dense: Option<bool>,
}

fn timed<T>(timings: &mut Vec<StageTiming>, stage: &str, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let r = f();
    timings.push(StageTiming {
        stage: stage.to_string(),
        seconds: t.elapsed().as_secs_f64(),
    });
    r
}

/// What a back-projection run keeps in memory so a GUI can explain each point's votes.
#[derive(Debug, Clone)]
pub struct BackprojectProvenance {
    pub reconstruction: Reconstruction,
    pub maps: IndexMap<ImageId, LabelImage>,
    /// Probability maps (probability votes only).
    pub probabilities: Option<ProbabilityMaps>,
    pub filter: SubtitleFilter,
    pub settings: BackprojectSettings,
    pub result: Backprojection,
    /// Folders that may hold the model's images (by image name), most likely first.
    pub image_dirs: Vec<PathBuf>,
}

impl BackprojectProvenance {
    /// Every observation of the point at `point_index` (points3D order, the order of the result
    /// PLY), or `None` past the end.
    pub fn explain(&self, point_index: usize) -> Option<Vec<ObservationRecord>> {
        let (&id, _) = self.reconstruction.points3d.get_index(point_index)?;
        explain_point(
            &self.reconstruction,
            &self.maps,
            self.probabilities.as_ref(),
            &self.filter,
            &self.settings,
            id,
        )
    }

    /// The file of a model image, from the first of [`Self::image_dirs`] that has it.
    pub fn image_path(&self, name: &str) -> Option<PathBuf> {
        self.image_dirs
            .iter()
            .map(|d| d.join(name))
            .find(|p| p.is_file())
    }
}

/// A finished method: its summary and, for back-projection, the provenance.
#[derive(Debug, Clone)]
pub struct MethodRun {
    pub summary: MethodSummary,
    pub provenance: Option<BackprojectProvenance>,
}

/// Run one method on a tour and write results/<method>/. Reconstructions are reused when their
/// inputs are unchanged (both "-bp" methods share colmap/original, or the tour's own model when
/// it was made with `--colmap`). Segmentation must already be there (masks/ and overlays/).
pub fn run_method_in_tour(
    tour: &Tour,
    method: Method,
    options: &RunOptions,
    progress: &Progress,
) -> Result<MethodSummary, MethodError> {
    run_method_with_provenance(tour, method, options, progress).map(|r| r.summary)
}

/// The reconstruct.json of the COLMAP run `method` uses in `tour`: colmap/original for the
/// "-bp" methods (`None` when the tour was made with its own model), colmap/overlay-SEG for the
/// "-colmap" ones; `None` before it has run.
pub fn method_reconstruction(
    tour: &Tour,
    method: Method,
    options: &RunOptions,
) -> Option<ReconstructOutput> {
    let input = match method.approach {
        Approach::Backprojection if tour.config.inputs.colmap_model.is_some() => return None,
        Approach::Backprojection => ReconstructInput::Original,
        Approach::ColmapOnOverlays => ReconstructInput::Overlay(
            options
                .segmenters
                .get(&method.segmenter)
                .cloned()
                .unwrap_or_else(|| method.segmenter.dir_name().to_string()),
        ),
    };
    read_output(&tour.colmap_dir(&input.variant())).ok()
}

/// [`run_method_in_tour`], also keeping the back-projection's votes and inputs in memory.
pub fn run_method_with_provenance(
    tour: &Tour,
    method: Method,
    options: &RunOptions,
    progress: &Progress,
) -> Result<MethodRun, MethodError> {
    let (table, _) = tour.label_table()?;
    let seg = options
        .segmenters
        .get(&method.segmenter)
        .map(String::as_str)
        .unwrap_or(method.segmenter.dir_name());
    let out_dir = tour.results_dir().join(method.name());
    let mut timings = Vec::new();
    let tour_dir = tour.dir().to_path_buf();
    match method.approach {
        Approach::Backprojection => {
            let masks = tour.masks_dir(seg);
            if !masks.is_dir() {
                return Err(MethodError::NoMasks {
                    tour: tour_dir,
                    dir: masks,
                    method: method.name().into(),
                    segmenter: seg.into(),
                });
            }
            let dense = match options.dense {
                Some(on) => on,
                None => DenseSettings::of_tour(tour)?.use_for_methods,
            };
            let model_dir = match &tour.config.inputs.colmap_model {
                _ if dense => {
                    let t = Instant::now();
                    let source = DenseSource::of_tour(tour)?;
                    let settings = DenseSettings::of_tour(tour)?;
                    let (outcome, _) = dense_step(tour, &source, &settings, progress)?;
                    let stage = match outcome {
                        StepOutcome::Ran => "dense cloud",
                        StepOutcome::Skipped => "dense cloud (cached)",
                    };
                    timings.push(StageTiming {
                        stage: stage.into(),
                        seconds: t.elapsed().as_secs_f64(),
                    });
                    source.dir(tour).join(DENSE_MODEL_DIR)
                }
                Some(model) => model.clone(),
                None => {
                    let t = Instant::now();
                    let (outcome, done) = reconstruct_step(
                        tour,
                        &ReconstructInput::Original,
                        &options.colmap,
                        progress,
                    )?;
                    let stage = match outcome {
                        StepOutcome::Ran => "COLMAP (original frames)",
                        StepOutcome::Skipped => "COLMAP (original frames, cached)",
                    };
                    timings.push(StageTiming {
                        stage: stage.into(),
                        seconds: t.elapsed().as_secs_f64(),
                    });
                    done.model_dir
                }
            };
            progress.stage(format!("{}: reading the model", method.name()));
            let rec = timed(&mut timings, "reading model", || {
                crate::io::colmap::read_model(&model_dir)
            })?;
            progress.stage(format!("{}: reading label maps", method.name()));
            let maps = timed(&mut timings, "reading label maps", || {
                load_label_maps(&rec, &masks)
            })?;
            let probabilities = match options.backproject.vote {
                VoteMode::Argmax => None,
                VoteMode::Probability => {
                    progress.stage(format!("{}: reading probability maps", method.name()));
                    Some(timed(&mut timings, "reading probability maps", || {
                        load_probability_maps(&rec, &masks)
                    })?)
                }
            };
            let filter = match options.filter {
                FilterMode::None => SubtitleFilter::None,
                mode => {
                    if !tour.keywords_json().is_file() {
                        return Err(MethodError::NoKeywords { tour: tour_dir });
                    }
                    let keywords = tour.load_keywords()?;
                    let frames = tour
                        .frames_json()
                        .is_file()
                        .then(|| tour.load_frames())
                        .transpose()?;
                    filter_from_keywords(&keywords, frames.as_ref(), &rec, mode, method.name())?
                }
            };
            let job = MethodJob {
                method: method.name(),
                reconstruction: &rec,
                model_dir: &model_dir,
                table: &table,
                out_dir: &out_dir,
            };
            let inputs = BackprojectionInputs {
                maps: &maps,
                probs: probabilities.as_ref(),
                masks_dir: &masks,
                filter: &filter,
                settings: &options.backproject,
            };
            let (result, summary) = run_backprojection(&job, &inputs, timings, progress)?;
            let mut image_dirs = vec![tour.frames_dir()];
            image_dirs.extend(tour.config.inputs.frames_dir.clone());
            Ok(MethodRun {
                summary,
                provenance: Some(BackprojectProvenance {
                    reconstruction: rec,
                    maps,
                    probabilities,
                    filter,
                    settings: options.backproject.clone(),
                    result,
                    image_dirs,
                }),
            })
        }
        Approach::ColmapOnOverlays => {
            let overlays = overlays_dir(tour, seg);
            if !overlays.is_dir() {
                return Err(MethodError::NoOverlays {
                    tour: tour_dir,
                    dir: overlays,
                    method: method.name().into(),
                    segmenter: seg.into(),
                });
            }
            let t = Instant::now();
            let input = ReconstructInput::Overlay(seg.to_string());
            let (outcome, done) = reconstruct_step(tour, &input, &options.colmap, progress)?;
            let stage = match outcome {
                StepOutcome::Ran => "COLMAP (overlay frames)",
                StepOutcome::Skipped => "COLMAP (overlay frames, cached)",
            };
            timings.push(StageTiming {
                stage: stage.into(),
                seconds: t.elapsed().as_secs_f64(),
            });
            progress.stage(format!("{}: reading the model", method.name()));
            let rec = timed(&mut timings, "reading model", || {
                crate::io::colmap::read_model(&done.model_dir)
            })?;
            let job = MethodJob {
                method: method.name(),
                reconstruction: &rec,
                model_dir: &done.model_dir,
                table: &table,
                out_dir: &out_dir,
            };
            let (_, summary) =
                run_overlay_classification(&job, options.classifier, timings, progress)?;
            Ok(MethodRun {
                summary,
                provenance: None,
            })
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scene::{Camera, CameraId, CameraModel, Image};
    use crate::video::{FrameInfo, FramesSource};
    use glam::{DQuat, DVec3};

    /// keywords.json of one frame, frames/000001.jpg, whose subtitles name the bed.
    fn keywords() -> KeywordsFile {
        serde_json::from_str(
            r#"{"version":1,"cue_window_s":1.0,"cues":[],
                "frames":[{"number":1,"file":"000001.jpg","timestamp":0.0,"cues":[],"keywords":[],
                           "labels":[{"id":1,"name":"bed"}],"unmapped":[]}],
                "vocabulary":{"keywords":[],"labels":[{"id":1,"name":"bed"}],"unmapped":[]}}"#,
        )
        .unwrap()
    }

    /// A model of one image named as the source image ("00000.jpg"), as with `new --colmap`.
    fn model() -> Reconstruction {
        let mut rec = Reconstruction::default();
        rec.cameras.insert(
            CameraId(1),
            Camera {
                id: CameraId(1),
                model: CameraModel::Pinhole,
                width: 10,
                height: 10,
                params: vec![5.0, 5.0, 5.0, 5.0],
            },
        );
        rec.images.insert(
            ImageId(7),
            Image {
                id: ImageId(7),
                rotation: DQuat::IDENTITY,
                translation: DVec3::ZERO,
                camera_id: CameraId(1),
                name: "00000.jpg".into(),
                keypoints: Vec::new(),
            },
        );
        rec
    }

    #[test]
    fn per_frame_filter_matches_model_images_through_the_frame_sources() {
        let frames = FramesIndex {
            source: FramesSource::Images {
                dir: PathBuf::from("/images"),
                fps: 1.0,
            },
            settings: Default::default(),
            frames: vec![FrameInfo {
                number: 1,
                file: "000001.jpg".into(),
                timestamp: 0.0,
                pts_time: None,
                source: Some("00000.jpg".into()),
                width: 10,
                height: 10,
            }],
        };
        let filter =
            filter_from_keywords(&keywords(), Some(&frames), &model(), FilterMode::Frame, "m")
                .unwrap();
        let SubtitleFilter::PerImage(per) = filter else {
            panic!("not a per-image filter");
        };
        assert_eq!(per.get(&ImageId(7)), Some(&[1].into_iter().collect()));
        // Without frames.json nothing can be traced: an error that says why, not a silent
        // all-unlabeled result.
        let e = filter_from_keywords(&keywords(), None, &model(), FilterMode::Frame, "csail-bp")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("matches none of the model's 1 images")
                && e.contains("000001.jpg")
                && e.contains("00000.jpg")
                && e.contains("--filter video"),
            "{e}"
        );
        // The whole-video filter does not need the match.
        assert!(matches!(
            filter_from_keywords(&keywords(), None, &model(), FilterMode::Video, "m").unwrap(),
            SubtitleFilter::WholeVideo(_)
        ));
    }
}
