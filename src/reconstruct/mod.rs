//! Running COLMAP (feature extraction, matching, mapping) on a folder of frames, through the
//! `colmap` binary or pycolmap: checks before it starts, its log streamed into a [`Progress`],
//! cancel that kills the whole process group, and errors a user can act on. Not reading models
//! (that is `io::colmap`).
//!
//! All work happens in a hidden temporary folder beside the output; only a complete run is
//! renamed to the output folder, which then holds `database.db`, `colmap.log`, `sparse/N/` and
//! `reconstruct.json` (the chosen model, counts and checks). A cancelled or failed run leaves no
//! output folder (a failed run leaves its log as `<output>.failed.log`).

mod attempts;
mod binary;
mod checks;
pub mod known_poses;
mod process;
pub mod pycolmap;
mod run;
pub mod stability;

use std::path::{Path, PathBuf};

use crate::scene::CameraModel;
pub use binary::{parse_options, parse_version, ColmapBinary};
pub use checks::{CheckKind, CheckResult, ModelChecks};
use pycolmap::Pycolmap;
pub use run::{reconstruct, reconstruct_from_poses};

/// How many log lines an error quotes.
pub const LOG_TAIL_LINES: usize = 20;

/// Which matcher pairs images.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MatcherChoice {
    /// Exhaustive below [`ColmapSettings::exhaustive_below`] images, else sequential.
    Auto,
    /// Each frame with its `overlap` neighbours in name order (video frames).
    Sequential,
    /// Every pair (small sets; quadratic).
    Exhaustive,
}

/// Which COLMAP runs the stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BackendChoice {
    /// pycolmap when `tourlabel setup pycolmap` has made its venv (it matched the real walk
    /// about 3x faster per pair on these CPUs), else the `colmap` binary.
    Auto,
    /// The `colmap` program (any version; its options are read from its help).
    Binary,
    /// pycolmap in the venv of `tourlabel setup pycolmap` (or `pycolmap_python`).
    Pycolmap,
}

/// Which mapper turns the matches into a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MapperChoice {
    /// COLMAP's incremental mapper (image by image).
    Incremental,
    /// Global SfM (GLOMAP's method): pycolmap's `global_mapping`, COLMAP's `global_mapper`
    /// (3.14+) or `glomap mapper` on PATH.
    Global,
}

impl MapperChoice {
    /// The progress and timing name of its mapping stage.
    pub fn stage_name(self) -> &'static str {
        match self {
            MapperChoice::Global => "global mapping",
            MapperChoice::Incremental => "mapping",
        }
    }
}

/// Where the overlay frames' reconstruction (the -colmap methods) takes its camera poses from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OverlayPoses {
    /// Its own mapping, as the paper does (a separate SfM of the overlay frames).
    #[default]
    Own,
    /// The original frames' model: the overlay frames' features are triangulated from those
    /// poses (same views), with no mapper; much faster, and the two models share one frame.
    Original,
}

/// Settings of a COLMAP run.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ColmapSettings {
    /// The `colmap` program: a name looked up on PATH or a path (e.g. a CUDA build).
    pub colmap: PathBuf,
    pub camera_model: String,
    /// Use COLMAP's GPU SIFT (needs a CUDA build and, for extraction, a display or EGL).
    pub use_gpu: bool,
    /// `--SiftExtraction.max_image_size`: the longer side images are scaled to for SIFT.
    pub max_image_size: u32,
    /// `--SiftExtraction.max_num_features`: SIFT points kept per image (the largest scales
    /// first; each may carry two orientations). 4096 instead of 8192 saved 2% of the time on
    /// the synthetic walk and nothing on the real one (see the README).
    pub max_num_features: u32,
    /// `--SiftExtraction.first_octave`: -1 (COLMAP's default, kept) doubles each image before
    /// SIFT; 0 starts at the image's own size, about 3x faster. On the real ScanNet walk 0
    /// registered the same 75 of 75 frames, 3.3x faster, but its model fitted the ground truth
    /// a little worse, and the 30-frame synthetic walk's model was centimetres off instead of
    /// millimetres (see the README), so 0 is an option, not the default.
    pub first_octave: i32,
    pub matcher: MatcherChoice,
    /// `--SequentialMatching.overlap`.
    pub sequential_overlap: u32,
    /// `Auto` matches exhaustively when there are fewer images than this.
    pub exhaustive_below: usize,
    /// `--SequentialMatching.quadratic_overlap`: also match neighbours 2, 4, 8, ... frames away.
    pub quadratic_overlap: bool,
    pub backend: BackendChoice,
    pub mapper: MapperChoice,
    /// The Python whose pycolmap the pycolmap backend uses (default: the venv of
    /// `tourlabel setup pycolmap`).
    pub pycolmap_python: Option<PathBuf>,
    /// A sequential run whose largest model holds less than this share of the images is matched
    /// exhaustively (only the pairs not matched yet) and mapped again (0 = never).
    pub retry_below_share: f64,
    /// ... when there are fewer images than this (exhaustive matching is quadratic).
    pub retry_max_images: usize,
    /// The overlay frames' camera poses: their own mapping or the original frames' model.
    pub overlay_poses: OverlayPoses,
    /// A model that passes its checks is mapped again this many times from other start frames
    /// (the global mapper: other seeds) and must agree with each probe that holds half its
    /// frames (`checks::stability_check`); 0 = no probes. Walks under 10 frames get none.
    pub stability_probes: usize,
}

impl Default for ColmapSettings {
    fn default() -> Self {
        Self {
            colmap: PathBuf::from("colmap"),
            camera_model: CameraModel::SimpleRadial.name().to_string(),
            use_gpu: false,
            max_image_size: 1600,
            max_num_features: 8192,
            first_octave: -1,
            matcher: MatcherChoice::Auto,
            sequential_overlap: 10,
            exhaustive_below: 30,
            quadratic_overlap: false,
            backend: BackendChoice::Auto,
            mapper: MapperChoice::Incremental,
            pycolmap_python: None,
            retry_below_share: 0.9,
            retry_max_images: 400,
            overlay_poses: OverlayPoses::Own,
            stability_probes: 4,
        }
    }
}

impl ColmapSettings {
    /// Whether a first mapping after `matcher` whose kept model holds `registered` of `n`
    /// images (and `passed` its checks or not) is retried with exhaustive matching. Retries off
    /// (`retry_below_share` 0) means never.
    pub fn should_retry(
        &self,
        n: usize,
        matcher: MatcherChoice,
        registered: u64,
        passed: bool,
    ) -> bool {
        matcher == MatcherChoice::Sequential
            && n < self.retry_max_images
            && self.wants_retry(n, registered, passed)
    }

    /// Whether a run still holding less than `retry_below_share` of its `n` images after
    /// `mapper` (and any exhaustive retry), or whose model failed its checks, is mapped once
    /// more with the global mapper.
    pub fn should_try_global(
        &self,
        n: usize,
        mapper: MapperChoice,
        registered: u64,
        passed: bool,
    ) -> bool {
        mapper == MapperChoice::Incremental && self.wants_retry(n, registered, passed)
    }

    fn wants_retry(&self, n: usize, registered: u64, passed: bool) -> bool {
        self.retry_below_share > 0.0
            && (!passed || (registered as f64) < self.retry_below_share * n as f64)
    }

    /// The matcher actually used for `n_images`.
    pub fn effective_matcher(&self, n_images: usize) -> MatcherChoice {
        match self.matcher {
            MatcherChoice::Auto if n_images < self.exhaustive_below => MatcherChoice::Exhaustive,
            MatcherChoice::Auto => MatcherChoice::Sequential,
            m => m,
        }
    }
}

/// Errors of a COLMAP run.
#[derive(Debug, thiserror::Error)]
pub enum ReconstructError {
    #[error(
        "COLMAP was not found (tried to run {program}): install it with `apt-get install colmap`, \
         or set the path to your COLMAP build"
    )]
    ColmapMissing { program: PathBuf },
    #[error("cannot start COLMAP ({program}): {source}")]
    Spawn {
        program: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read the image folder {dir}: {source}")]
    ImagesDir {
        dir: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a readable image: {reason}")]
    UnreadableImage { path: PathBuf, reason: String },
    #[error("{dir} holds {found} images; COLMAP needs at least 3 (more is better: 20+ frames with overlap)")]
    TooFewImages { dir: PathBuf, found: usize },
    #[error("COLMAP {stage} failed ({status}); last lines of its log:\n{log_tail}")]
    Failed {
        stage: &'static str,
        status: String,
        log_tail: String,
    },
    #[error(
        "COLMAP's mapper could not build a model from the {images} images in {dir} ({reason}). \
         Try: more frames (extract frames more densely), frames with more overlap between \
         neighbours, a higher resolution (max image size, now {max_image_size} px), or exhaustive \
         matching. Last lines of its log:\n{log_tail}"
    )]
    MapperGaveUp {
        dir: PathBuf,
        images: usize,
        max_image_size: u32,
        reason: String,
        log_tail: String,
    },
    #[error(
        "{colmap} has no global mapper (COLMAP 3.14+ has `global_mapper`; GLOMAP's `glomap` on \
         PATH works too): use the pycolmap backend (`tourlabel setup pycolmap`, then \
         `--backend pycolmap`) or `--mapper incremental`"
    )]
    NoGlobalMapper { colmap: String },
    #[error(
        "pycolmap is not set up ({reason}): run `tourlabel setup pycolmap` (a venv in the user \
         cache, needs python3-venv and PyPI once), or use `--backend binary`"
    )]
    PycolmapMissing { reason: String },
    #[error(
        "COLMAP made no usable model of the {images} frames in {dir}: every model failed the \
         model checks, so none is used. Tried:\n{tried}\nWhat to try: {advice}"
    )]
    NoModelPassed {
        dir: PathBuf,
        images: usize,
        /// One line per strategy: what it registered and which check failed with its figure.
        tried: String,
        advice: String,
    },
    #[error("COLMAP wrote a model in {path} that cannot be read: {reason}")]
    BadModel { path: PathBuf, reason: String },
    #[error("cannot read COLMAP's database {path}: {reason}")]
    Database { path: PathBuf, reason: String },
    #[error("{poses}: its camera poses cannot be given to the images to triangulate: {reason}")]
    PosesMismatch { poses: PathBuf, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("reconstruction cancelled")]
    Cancelled,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ReconstructError + '_ {
    move |source| ReconstructError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Wall time of one COLMAP stage.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StageTiming {
    pub stage: String,
    pub seconds: f64,
}

/// A finished run: where the chosen model is and what it holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReconstructOutput {
    /// The output folder (database, log, all models).
    pub dir: PathBuf,
    /// The chosen (largest) model, `dir/sparse/N`.
    pub model_dir: PathBuf,
    pub input_images: usize,
    pub registered_images: u64,
    pub points: u64,
    /// Number of models COLMAP wrote (more than one when it split the scene).
    pub models: usize,
    pub matcher: MatcherChoice,
    /// Each mapping: the first, and the exhaustive retry when the first left the walk split.
    #[serde(default)]
    pub attempts: Vec<MappingAttempt>,
    /// What ran: "colmap 3.8 (/usr/bin/colmap)" or "pycolmap 4.2.1 (...)".
    #[serde(default)]
    pub backend: String,
    /// The mapper (not used when `known_poses` is set).
    #[serde(default = "incremental")]
    pub mapper: MapperChoice,
    /// The model whose camera poses the points were triangulated from, instead of mapping
    /// ([`reconstruct_from_poses`]).
    #[serde(default)]
    pub known_poses: Option<PathBuf>,
    /// The strategy whose model was kept ("exhaustive matching + global mapper").
    #[serde(default)]
    pub strategy: String,
    /// Its index in `attempts` (`None` with known poses).
    #[serde(default)]
    pub kept_attempt: Option<usize>,
    /// The kept model's checks (`None` in a folder made before the checks existed).
    #[serde(default)]
    pub checks: Option<ModelChecks>,
    pub timings: Vec<StageTiming>,
    pub settings: ColmapSettings,
}

/// One mapping of a run: after which matching, and what its largest model held.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MappingAttempt {
    pub matcher: MatcherChoice,
    #[serde(default = "incremental")]
    pub mapper: MapperChoice,
    /// Images in the model it would keep: the largest that passed the checks, else the
    /// largest (0: no model).
    pub registered_images: u64,
    pub models: usize,
    /// Points of that model.
    #[serde(default)]
    pub points: u64,
    /// That model's checks (`None`: no model).
    #[serde(default)]
    pub checks: Option<ModelChecks>,
}

fn incremental() -> MapperChoice {
    MapperChoice::Incremental
}

/// A backend ready to run: what `BackendChoice` resolved to.
#[derive(Debug, Clone, PartialEq)]
pub enum Backend {
    Binary(ColmapBinary),
    Pycolmap(Pycolmap),
}

impl Backend {
    /// Resolve `settings.backend`: `Auto` takes pycolmap when it imports, else the binary.
    pub fn resolve(settings: &ColmapSettings) -> Result<Backend, ReconstructError> {
        match settings.backend {
            BackendChoice::Binary => Ok(Backend::Binary(ColmapBinary::detect(&settings.colmap)?)),
            BackendChoice::Pycolmap => Ok(Backend::Pycolmap(Pycolmap::find(
                settings.pycolmap_python.as_deref(),
            )?)),
            BackendChoice::Auto => match Pycolmap::find(settings.pycolmap_python.as_deref()) {
                Ok(p) => Ok(Backend::Pycolmap(p)),
                Err(_) => Ok(Backend::Binary(ColmapBinary::detect(&settings.colmap)?)),
            },
        }
    }

    /// Whether `--mapper global` can run (pycolmap always; a binary with `global_mapper` or a
    /// `glomap` beside it).
    pub fn has_global_mapper(&self) -> bool {
        match self {
            Backend::Binary(b) => b.has_global_mapper(),
            Backend::Pycolmap(_) => true,
        }
    }

    pub fn describe(&self) -> String {
        match self {
            Backend::Binary(b) => b.describe(),
            Backend::Pycolmap(p) => p.describe(),
        }
    }
}

/// The images COLMAP will see in `dir` (non-hidden regular files), each checked to be a readable
/// image by its content (not its extension). Sorted by name.
pub fn check_images(dir: &Path) -> Result<Vec<PathBuf>, ReconstructError> {
    let entries = std::fs::read_dir(dir).map_err(|source| ReconstructError::ImagesDir {
        dir: dir.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| ReconstructError::ImagesDir {
            dir: dir.to_path_buf(),
            source,
        })?;
        let path = entry.path();
        let hidden = entry.file_name().to_string_lossy().starts_with('.');
        if !hidden && path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    for path in &files {
        let unreadable = |reason: String| ReconstructError::UnreadableImage {
            path: path.clone(),
            reason,
        };
        let reader = image::ImageReader::open(path)
            .and_then(|r| r.with_guessed_format())
            .map_err(|e| unreadable(e.to_string()))?;
        if reader.format().is_none() {
            return Err(unreadable("unknown image format".into()));
        }
        let (w, h) = reader
            .into_dimensions()
            .map_err(|e| unreadable(e.to_string()))?;
        if w == 0 || h == 0 {
            return Err(unreadable(format!("size {w}x{h}")));
        }
    }
    if files.len() < 3 {
        return Err(ReconstructError::TooFewImages {
            dir: dir.to_path_buf(),
            found: files.len(),
        });
    }
    Ok(files)
}

/// Read back `reconstruct.json` of a finished run (its presence marks a complete output).
pub fn read_output(dir: &Path) -> Result<ReconstructOutput, ReconstructError> {
    let path = dir.join("reconstruct.json");
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    let mut output: ReconstructOutput =
        serde_json::from_str(&text).map_err(|e| ReconstructError::BadModel {
            path,
            reason: e.to_string(),
        })?;
    // The paths were written as the run was given them (maybe relative to another folder):
    // they are read back below `dir`, wherever it now is.
    if let Ok(rel) = output.model_dir.strip_prefix(&output.dir) {
        output.model_dir = dir.join(rel);
    }
    output.dir = dir.to_path_buf();
    Ok(output)
}

/// Model folders `sparse/N` (N numeric) that hold cameras, images and points, sorted by N.
fn list_models(sparse: &Path) -> Result<Vec<PathBuf>, ReconstructError> {
    let mut models: Vec<(u64, PathBuf)> = Vec::new();
    let entries = std::fs::read_dir(sparse).map_err(io_err(sparse))?;
    for entry in entries.flatten() {
        let path = entry.path();
        let Some(idx) = entry
            .file_name()
            .to_str()
            .and_then(|s| s.parse::<u64>().ok())
        else {
            continue;
        };
        let has = |stem: &str| {
            path.join(format!("{stem}.bin")).is_file() || path.join(format!("{stem}.txt")).is_file()
        };
        if path.is_dir() && has("cameras") && has("images") && has("points3D") {
            models.push((idx, path));
        }
    }
    models.sort();
    Ok(models.into_iter().map(|(_, p)| p).collect())
}

/// (registered images, points) of a model folder, from the headers of images.bin and points3D.bin
/// (or the record lines of the .txt files).
pub fn model_counts(dir: &Path) -> Result<(u64, u64), ReconstructError> {
    Ok((
        count_records(dir, "images", 2)?,
        count_records(dir, "points3D", 1)?,
    ))
}

fn count_records(dir: &Path, stem: &str, lines_per_record: usize) -> Result<u64, ReconstructError> {
    let bin = dir.join(format!("{stem}.bin"));
    let bad = |path: &Path, reason: String| ReconstructError::BadModel {
        path: path.to_path_buf(),
        reason,
    };
    if bin.is_file() {
        let bytes = std::fs::read(&bin).map_err(io_err(&bin))?;
        let head: [u8; 8] = bytes
            .get(..8)
            .and_then(|b| b.try_into().ok())
            .ok_or_else(|| {
                bad(
                    &bin,
                    format!("{} bytes, too short for a record count", bytes.len()),
                )
            })?;
        let count = u64::from_le_bytes(head);
        // Each image record is at least 64 bytes, each point at least 43 (+8 per track element).
        let min_record = if stem == "images" { 64 } else { 43 };
        if count.saturating_mul(min_record) > bytes.len() as u64 {
            return Err(bad(
                &bin,
                format!("claims {count} records but holds {} bytes", bytes.len()),
            ));
        }
        return Ok(count);
    }
    let txt = dir.join(format!("{stem}.txt"));
    let text = std::fs::read_to_string(&txt).map_err(io_err(&txt))?;
    let records = text
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .count();
    Ok((records / lines_per_record) as u64)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::process::{parse_bracket_count, parse_registering, parse_triangulating};
    use super::*;

    #[test]
    fn parses_colmap_progress_lines() {
        assert_eq!(
            parse_bracket_count("Processed file [3/8]", "Processed file ["),
            Some((3, 8))
        );
        assert_eq!(
            parse_bracket_count("Matching block [1/4, 2/4] in 3.2s", "Matching block ["),
            Some((1, 4))
        );
        assert_eq!(
            parse_bracket_count("Matching image [12/50] in 2.1s", "Matching image ["),
            Some((12, 50))
        );
        assert_eq!(
            parse_bracket_count("Processed file", "Processed file ["),
            None
        );
        assert_eq!(parse_registering("Registering image #4 (3)"), Some(3));
        assert_eq!(parse_registering("Registering image #4"), None);
        assert_eq!(
            parse_triangulating(
                "I20261222 12:15:49.577 incremental_pipeline.cc:870] Triangulating image #66 (7)"
            ),
            Some(7)
        );
        assert_eq!(parse_triangulating("Triangulating image #66"), None);
        // pycolmap / COLMAP 4 write glog headers and name the count.
        assert_eq!(
            parse_bracket_count(
                "I20261222 05:14:50.552 1402 feature_extraction.cc:270] Processed file [7/150]",
                "Processed file ["
            ),
            Some((7, 150))
        );
        assert_eq!(
            parse_bracket_count(
                "I1222 05:16:49 pairing.cc:214] Processing block [1/3, 2/3]",
                "Processing block ["
            ),
            Some((1, 3))
        );
        assert_eq!(
            parse_registering("I1222 incremental.cc:9] Registering image #12 (num_reg_frames=5)"),
            Some(5)
        );
        assert_eq!(
            parse_registering("tourlabel-progress mapping 9 150"),
            Some(9)
        );
    }

    #[test]
    fn auto_matcher_switches_at_the_threshold() {
        let s = ColmapSettings::default();
        assert_eq!(s.effective_matcher(8), MatcherChoice::Exhaustive);
        assert_eq!(s.effective_matcher(29), MatcherChoice::Exhaustive);
        assert_eq!(s.effective_matcher(30), MatcherChoice::Sequential);
    }

    #[test]
    fn too_few_and_unreadable_images_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let img = image::RgbImage::from_pixel(8, 8, image::Rgb([1, 2, 3]));
        // a JPEG named .png is fine: read by content
        img.save_with_format(dir.path().join("a.png"), image::ImageFormat::Jpeg)
            .unwrap();
        img.save(dir.path().join("b.jpg")).unwrap();
        assert!(matches!(
            check_images(dir.path()),
            Err(ReconstructError::TooFewImages { found: 2, .. })
        ));
        img.save(dir.path().join("c.jpg")).unwrap();
        assert_eq!(check_images(dir.path()).unwrap().len(), 3);
        std::fs::write(dir.path().join("d.jpg"), b"not an image").unwrap();
        let err = check_images(dir.path()).unwrap_err();
        assert!(
            matches!(err, ReconstructError::UnreadableImage { .. }),
            "{err}"
        );
        assert!(err.to_string().contains("d.jpg"));
    }
}
