//! The tour folder: `tour.toml` (inputs and settings), the path of every step's output, and the
//! step cache (a sha256 of each step's inputs + settings stored next to its output, so an
//! unchanged step is skipped). It also runs the frames, subtitles and keywords steps in order;
//! the work itself lives in `video`, `subtitles` and `keywords`.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::io::atomic::{write_bytes_atomic, AtomicWriteError};
use crate::keywords::{EmbeddingUse, KeywordError, KeywordSettings, KeywordsFile, OpenVocabulary};
use crate::labels::{LabelTable, LabelTableError, BUILTIN_TOML};
use crate::progress::{Cancelled, Progress};
use crate::subtitles::{self, Cue, SubtitleError, DEFAULT_CUE_WINDOW_S};
use crate::video::{self, FramesIndex, VideoError};

mod sources;

pub use sources::{find_sidecar, find_sidecars, SubtitleSource};

/// Name of the settings file inside a tour folder.
pub const TOUR_TOML: &str = "tour.toml";

/// Errors of the tour folder and its steps.
#[derive(Debug, thiserror::Error)]
pub enum TourError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Atomic(#[from] AtomicWriteError),
    #[error("{path}: {source}")]
    Toml {
        path: PathBuf,
        source: Box<toml::de::Error>,
    },
    #[error("{path}: {reason}")]
    Json { path: PathBuf, reason: String },
    #[error("{path} is not a tour folder (no tour.toml): make one with `tourlabel new VIDEO --out {path}`")]
    NotATour { path: PathBuf },
    #[error("input {path} does not exist")]
    MissingInput { path: PathBuf },
    #[error("{path} exists and is not a tour folder; choose an empty or new folder for --out")]
    OutNotEmpty { path: PathBuf },
    #[error("tour {path}: {reason}")]
    Settings { path: PathBuf, reason: String },
    #[error("tour {tour}: no frames yet: run `tourlabel frames {tour}` first")]
    NoFrames { tour: PathBuf },
    #[error("tour {tour}: no subtitles found: {tried}. Give a file with `tourlabel subtitles {tour} --srt FILE` or transcribe the audio")]
    NoSubtitles { tour: PathBuf, tried: String },
    #[error("tour {tour}: there is no {asked}. The video's subtitle tracks: {tracks}; subtitle files beside it: {sidecars}. Choose with `tourlabel subtitles {tour} --subtitle-track N` or `--subtitle-language LANG`")]
    NoSuchSubtitles {
        tour: PathBuf,
        asked: String,
        tracks: String,
        sidecars: String,
    },
    #[error("tour {tour}: no subtitles yet: run `tourlabel subtitles {tour}` first")]
    NoSubtitlesYet { tour: PathBuf },
    #[error(transparent)]
    Video(#[from] VideoError),
    #[error(transparent)]
    Subtitles(#[from] SubtitleError),
    #[error(transparent)]
    Keywords(#[from] KeywordError),
    #[error(transparent)]
    Labels(#[from] LabelTableError),
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

/// What a tour is made from (paths are stored absolute).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TourInputs {
    /// A video file (mp4, mkv, mov, webm, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub video: Option<PathBuf>,
    /// Or a folder of images (read in file-name order, opened by content).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frames_dir: Option<PathBuf>,
    /// A sidecar subtitle file (.srt / .vtt) given explicitly.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subtitles: Option<PathBuf>,
    /// An existing COLMAP model folder to use instead of reconstructing.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub colmap_model: Option<PathBuf>,
}

/// How frames are taken from the input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FrameSettings {
    /// Video: frames per second to extract. Frames folder: the rate the images were taken at
    /// (timestamp = position / fps).
    pub fps: f64,
    /// When set, take every k-th frame instead (of the video's frames, or of the folder's images).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub every: Option<u32>,
    /// Longer image side after scaling, in pixels (never upscaled).
    pub max_side: u32,
    /// JPEG quality of the written frames (1..=100).
    pub jpeg_quality: u8,
}

impl Default for FrameSettings {
    fn default() -> Self {
        FrameSettings {
            fps: 1.0,
            every: None,
            max_side: 1000,
            jpeg_quality: 92,
        }
    }
}

/// Which subtitle source wins when several exist.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SubtitlePreference {
    /// Explicit file, then a sidecar beside the video, then an embedded stream, then a transcript.
    #[default]
    Authored,
    /// A transcript (speech to text) first, then the authored sources.
    Transcribed,
}

/// Subtitle and cue settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SubtitleSettings {
    /// A frame gets the cues active within +/- this many seconds of its timestamp.
    pub cue_window_s: f64,
    pub prefer: SubtitlePreference,
    /// The embedded subtitle track to read (1-based among the video's subtitle streams);
    /// unset: see `language`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub track: Option<u32>,
    /// The subtitle language to read (`en`, `fra`, `French`, ...): a sidecar tagged with it
    /// (`house.fr.srt`) or the embedded track in it. Neither set: an untagged sidecar, else the
    /// first English track, else the track marked default, else the first text track.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub language: Option<String>,
}

impl Default for SubtitleSettings {
    fn default() -> Self {
        SubtitleSettings {
            cue_window_s: DEFAULT_CUE_WINDOW_S,
            prefer: SubtitlePreference::Authored,
            track: None,
            language: None,
        }
    }
}

/// All settings. Every field has a default, so older tour.toml files keep loading; sections
/// this version does not know (added by later steps) are kept as they are in `other`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TourSettings {
    pub frames: FrameSettings,
    pub subtitles: SubtitleSettings,
    pub keywords: crate::keywords::KeywordSettings,
    #[serde(flatten)]
    pub other: BTreeMap<String, toml::Value>,
}

/// The content of tour.toml.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TourConfig {
    pub inputs: TourInputs,
    pub settings: TourSettings,
}

/// Whether a step ran or was skipped because its inputs were unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepOutcome {
    Ran,
    Skipped,
}

/// The record stored next to a step's output (`<output>.inputs.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: String,
    /// sha256 (hex) over the step's inputs and settings.
    pub inputs_sha256: String,
    /// Human-readable description of what went in (e.g. the subtitle source).
    #[serde(default)]
    pub inputs: BTreeMap<String, String>,
    pub tourlabel_version: String,
}

/// Builds a step's input hash from named parts (settings, file contents).
#[derive(Debug, Clone)]
pub struct InputHasher {
    sha: Sha256,
    described: BTreeMap<String, String>,
}

/// Files above this size are hashed by size, mtime and their first and last 4 MiB instead of
/// in full (a long video would otherwise take seconds to hash on every step).
const FULL_HASH_LIMIT: u64 = 256 << 20;

impl InputHasher {
    pub fn new(step: &str) -> Self {
        let mut h = InputHasher {
            sha: Sha256::new(),
            described: BTreeMap::new(),
        };
        h.add("step", step);
        // Outputs of another version may differ: re-run then.
        h.add("tourlabel", env!("CARGO_PKG_VERSION"));
        h
    }

    /// A named value (settings are added as their JSON text).
    pub fn add(&mut self, key: &str, value: &str) {
        self.sha.update((key.len() as u64).to_le_bytes());
        self.sha.update(key.as_bytes());
        self.sha.update((value.len() as u64).to_le_bytes());
        self.sha.update(value.as_bytes());
    }

    /// A named value that is also shown in the record.
    pub fn add_described(&mut self, key: &str, value: &str) {
        self.add(key, value);
        self.described.insert(key.to_string(), value.to_string());
    }

    pub fn add_serialized(&mut self, key: &str, value: &impl Serialize) {
        let text = serde_json::to_string(value).unwrap_or_default();
        self.add(key, &text);
    }

    /// A file's content (see [`FULL_HASH_LIMIT`] for big files).
    pub fn add_file(&mut self, key: &str, path: &Path) -> Result<(), TourError> {
        let read_err = |source| TourError::Read {
            path: path.to_path_buf(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read_err)?;
        let mut file_sha = Sha256::new();
        let mut file = std::fs::File::open(path).map_err(read_err)?;
        if meta.len() <= FULL_HASH_LIMIT {
            std::io::copy(&mut file, &mut file_sha).map_err(read_err)?;
        } else {
            use std::io::{Seek, SeekFrom};
            let mut buf = vec![0u8; 4 << 20];
            file.read_exact(&mut buf).map_err(read_err)?;
            file_sha.update(&buf);
            file.seek(SeekFrom::End(-(buf.len() as i64)))
                .map_err(read_err)?;
            file.read_exact(&mut buf).map_err(read_err)?;
            file_sha.update(&buf);
            file_sha.update(meta.len().to_le_bytes());
            let mtime = meta
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
            file_sha.update(mtime.map(|d| d.as_nanos()).unwrap_or(0).to_le_bytes());
        }
        let digest = hex(&file_sha.finalize());
        self.add(key, &digest);
        self.described
            .insert(key.to_string(), path.display().to_string());
        Ok(())
    }

    pub fn finish(self, step: &str) -> StepRecord {
        StepRecord {
            step: step.to_string(),
            inputs_sha256: hex(&self.sha.finalize()),
            inputs: self.described,
            tourlabel_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// An open tour folder.
#[derive(Debug, Clone)]
pub struct Tour {
    dir: PathBuf,
    pub config: TourConfig,
}

impl Tour {
    /// Make a tour folder at `out` for `input` (a video file or a folder of images) with default
    /// settings, and write its tour.toml. An existing tour at `out` gets its inputs replaced
    /// (its outputs stay and are reused where their inputs did not change).
    pub fn create(input: &Path, out: &Path) -> Result<Tour, TourError> {
        Self::create_with(input, out, TourSettings::default())
    }

    /// Like [`Tour::create`] with the given settings.
    pub fn create_with(
        input: &Path,
        out: &Path,
        settings: TourSettings,
    ) -> Result<Tour, TourError> {
        let input = absolute(input)?;
        let mut inputs = TourInputs::default();
        if input.is_dir() {
            inputs.frames_dir = Some(input);
        } else {
            inputs.video = Some(input);
        }
        let mut tour = Self::create_empty(out)?;
        tour.config = TourConfig { inputs, settings };
        tour.save()?;
        Ok(tour)
    }

    fn create_empty(out: &Path) -> Result<Tour, TourError> {
        if out.join(TOUR_TOML).is_file() {
            return Self::open(out);
        }
        if out.exists() {
            let non_empty = std::fs::read_dir(out)
                .map_err(|source| TourError::Read {
                    path: out.to_path_buf(),
                    source,
                })?
                .next()
                .is_some();
            if non_empty || !out.is_dir() {
                return Err(TourError::OutNotEmpty {
                    path: out.to_path_buf(),
                });
            }
        }
        std::fs::create_dir_all(out).map_err(|source| TourError::Write {
            path: out.to_path_buf(),
            source,
        })?;
        Ok(Tour {
            dir: out.to_path_buf(),
            config: TourConfig::default(),
        })
    }

    /// Open an existing tour folder.
    pub fn open(dir: &Path) -> Result<Tour, TourError> {
        let path = dir.join(TOUR_TOML);
        if !path.is_file() {
            return Err(TourError::NotATour {
                path: dir.to_path_buf(),
            });
        }
        let text = std::fs::read_to_string(&path).map_err(|source| TourError::Read {
            path: path.clone(),
            source,
        })?;
        Self::from_toml(dir, &text)
    }

    /// A tour of folder `dir` from the text of its tour.toml, settings checked (no file access).
    pub fn from_toml(dir: &Path, text: &str) -> Result<Tour, TourError> {
        let config: TourConfig = toml::from_str(text).map_err(|e| TourError::Toml {
            path: dir.join(TOUR_TOML),
            source: Box::new(e),
        })?;
        let tour = Tour {
            dir: dir.to_path_buf(),
            config,
        };
        tour.check_settings()?;
        Ok(tour)
    }

    /// Write tour.toml (atomically).
    pub fn save(&self) -> Result<(), TourError> {
        self.check_settings()?;
        let text = toml::to_string_pretty(&self.config).map_err(|e| TourError::Settings {
            path: self.dir.clone(),
            reason: format!("cannot write settings: {e}"),
        })?;
        let header =
            "# tourlabel tour: inputs and settings. Edit freely; steps whose inputs or settings\n\
                      # change are re-run, the others are reused.\n\n";
        write_bytes_atomic(&self.toml_path(), format!("{header}{text}").as_bytes())?;
        Ok(())
    }

    fn check_settings(&self) -> Result<(), TourError> {
        let bad = |reason: String| {
            Err(TourError::Settings {
                path: self.dir.clone(),
                reason,
            })
        };
        let f = &self.config.settings.frames;
        if !(f.fps.is_finite() && f.fps > 0.0) {
            return bad(format!(
                "settings.frames.fps must be a positive number, not {}",
                f.fps
            ));
        }
        if f.every == Some(0) {
            return bad("settings.frames.every must be at least 1".into());
        }
        if f.max_side < 16 {
            return bad(format!(
                "settings.frames.max_side {} is too small (at least 16 px)",
                f.max_side
            ));
        }
        if !(1..=100).contains(&f.jpeg_quality) {
            return bad(format!(
                "settings.frames.jpeg_quality {} is not in 1..=100",
                f.jpeg_quality
            ));
        }
        let w = self.config.settings.subtitles.cue_window_s;
        if !(w.is_finite() && w >= 0.0) {
            return bad(format!(
                "settings.subtitles.cue_window_s must be >= 0, not {w}"
            ));
        }
        let sub = &self.config.settings.subtitles;
        if sub.track == Some(0) {
            return bad("settings.subtitles.track counts from 1".into());
        }
        if sub.track.is_some() && sub.language.is_some() {
            return bad("settings.subtitles: set track or language, not both".into());
        }
        if sub.language.as_deref().is_some_and(|l| l.trim().is_empty()) {
            return bad("settings.subtitles.language is empty".into());
        }
        Ok(())
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }
    pub fn toml_path(&self) -> PathBuf {
        self.dir.join(TOUR_TOML)
    }
    /// frames/000001.jpg, ...
    pub fn frames_dir(&self) -> PathBuf {
        self.dir.join("frames")
    }
    /// Frame list with timestamps ([`FramesIndex`]).
    pub fn frames_json(&self) -> PathBuf {
        self.dir.join("frames.json")
    }
    /// The subtitles the keyword step reads (normalised SRT, written by the subtitles step).
    pub fn subtitles_srt(&self) -> PathBuf {
        self.dir.join("subtitles.srt")
    }
    /// Where speech transcription writes its subtitles (read by the subtitles step as a source).
    pub fn transcript_srt(&self) -> PathBuf {
        self.dir.join("transcript.srt")
    }
    pub fn keywords_json(&self) -> PathBuf {
        self.dir.join("keywords.json")
    }
    /// The tour's own label table (edited in the GUI); the built-in one when absent.
    pub fn labels_toml(&self) -> PathBuf {
        self.dir.join("labels.toml")
    }
    /// masks/<segmenter>/
    pub fn masks_dir(&self, segmenter: &str) -> PathBuf {
        self.dir.join("masks").join(segmenter)
    }
    /// colmap/<variant>/ (e.g. "original", "overlay-<segmenter>")
    pub fn colmap_dir(&self, variant: &str) -> PathBuf {
        self.dir.join("colmap").join(variant)
    }
    /// Painted ground truth.
    pub fn labels_dir(&self) -> PathBuf {
        self.dir.join("labels")
    }
    pub fn results_dir(&self) -> PathBuf {
        self.dir.join("results")
    }

    /// The record path of an output: `<output>.inputs.json` beside it.
    pub fn record_path(output: &Path) -> PathBuf {
        let mut name = output
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_default();
        name.push(".inputs.json");
        output.with_file_name(name)
    }

    /// The stored record of an output, if any (an unreadable record counts as none).
    pub fn record(output: &Path) -> Option<StepRecord> {
        let text = std::fs::read_to_string(Self::record_path(output)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Whether `output` exists and was made from inputs with this hash.
    pub fn is_fresh(output: &Path, record: &StepRecord) -> bool {
        output.exists()
            && Self::record(output).is_some_and(|r| r.inputs_sha256 == record.inputs_sha256)
    }

    /// Store the record of a finished output.
    pub fn write_record(output: &Path, record: &StepRecord) -> Result<(), TourError> {
        let path = Self::record_path(output);
        let text = serde_json::to_string_pretty(record).map_err(|e| TourError::Json {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        write_bytes_atomic(&path, text.as_bytes())?;
        Ok(())
    }

    /// Remove an output's record (before rewriting the output, so a crash leaves it stale).
    pub fn clear_record(output: &Path) -> Result<(), TourError> {
        let path = Self::record_path(output);
        match std::fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(TourError::Write { path, source }),
        }
    }

    /// The label table for this tour: its own labels.toml if present, else the built-in one;
    /// with the table text (for input hashes).
    pub fn label_table(&self) -> Result<(LabelTable, String), TourError> {
        let path = self.labels_toml();
        if path.is_file() {
            let text = std::fs::read_to_string(&path).map_err(|source| TourError::Read {
                path: path.clone(),
                source,
            })?;
            let table = LabelTable::parse(&text, &path)?;
            Ok((table, text))
        } else {
            Ok((LabelTable::builtin(), BUILTIN_TOML.to_string()))
        }
    }

    /// The frame list written by the frames step.
    pub fn load_frames(&self) -> Result<FramesIndex, TourError> {
        let path = self.frames_json();
        if !path.is_file() {
            return Err(TourError::NoFrames {
                tour: self.dir.clone(),
            });
        }
        let text = std::fs::read_to_string(&path).map_err(|source| TourError::Read {
            path: path.clone(),
            source,
        })?;
        parse_frames_json(&text, &path)
    }

    /// The cues written by the subtitles step.
    pub fn load_cues(&self) -> Result<Vec<Cue>, TourError> {
        let path = self.subtitles_srt();
        if !path.is_file() || Self::record(&path).is_none() {
            return Err(TourError::NoSubtitlesYet {
                tour: self.dir.clone(),
            });
        }
        Ok(subtitles::read_subtitles(&path)?)
    }

    /// The keyword file written by the keywords step.
    pub fn load_keywords(&self) -> Result<KeywordsFile, TourError> {
        let path = self.keywords_json();
        let text = std::fs::read_to_string(&path).map_err(|source| TourError::Read {
            path: path.clone(),
            source,
        })?;
        parse_keywords_json(&text, &path)
    }

    /// Frames step: extract (video) or import (folder) frames into frames/ and frames.json.
    pub fn run_frames(&self, progress: &Progress) -> Result<StepOutcome, TourError> {
        let settings = &self.config.settings.frames;
        let mut h = InputHasher::new("frames");
        h.add_serialized("settings.frames", settings);
        let out = self.frames_json();
        if let Some(video) = &self.config.inputs.video {
            if !video.is_file() {
                return Err(TourError::MissingInput {
                    path: video.clone(),
                });
            }
            h.add_file("video", video)?;
            let record = h.finish("frames");
            if Self::is_fresh(&out, &record) && self.frames_dir().is_dir() {
                return Ok(StepOutcome::Skipped);
            }
            Self::clear_record(&out)?;
            let tools = video::Ffmpeg::locate()?;
            video::extract_frames(&tools, video, &self.frames_dir(), &out, settings, progress)?;
            Self::write_record(&out, &record)?;
        } else if let Some(dir) = &self.config.inputs.frames_dir {
            if !dir.is_dir() {
                return Err(TourError::MissingInput { path: dir.clone() });
            }
            let images = video::list_images(dir)?;
            h.add_described("frames_dir", &dir.display().to_string());
            for p in &images {
                h.add_file(&format!("image {}", p.display()), p)?;
            }
            let record = h.finish("frames");
            if Self::is_fresh(&out, &record) && self.frames_dir().is_dir() {
                return Ok(StepOutcome::Skipped);
            }
            Self::clear_record(&out)?;
            video::import_frames(&images, &self.frames_dir(), &out, settings, progress)?;
            Self::write_record(&out, &record)?;
        } else {
            return Err(TourError::Settings {
                path: self.dir.clone(),
                reason: "tour.toml names no input (inputs.video or inputs.frames_dir)".into(),
            });
        }
        Ok(StepOutcome::Ran)
    }

    /// Subtitles step: pick a source (in the order of `settings.subtitles.prefer`), parse it and
    /// write the normalised subtitles.srt. `explicit` (e.g. `--srt FILE`) wins over everything
    /// and is remembered in tour.toml by the caller if wanted.
    pub fn run_subtitles(
        &self,
        explicit: Option<&Path>,
        progress: &Progress,
    ) -> Result<StepOutcome, TourError> {
        progress.stage("subtitles");
        let out = self.subtitles_srt();
        // A subtitles.srt this step did not write (e.g. from speech transcription) is kept as
        // the transcript, since this step rewrites subtitles.srt.
        let transcript = self.transcript_srt();
        if out.is_file() && Self::record(&out).is_none() && !transcript.exists() {
            std::fs::rename(&out, &transcript).map_err(|source| TourError::Write {
                path: transcript.clone(),
                source,
            })?;
        }
        let source = self.find_subtitle_source(explicit)?;
        let mut h = InputHasher::new("subtitles");
        h.add_described("source", &source.describe());
        match &source {
            SubtitleSource::File { path, .. } => h.add_file("file", path)?,
            SubtitleSource::Embedded { video, stream, .. } => {
                h.add_file("video", video)?;
                h.add("stream", &stream.to_string());
            }
        }
        let record = h.finish("subtitles");
        if Self::is_fresh(&out, &record) {
            return Ok(StepOutcome::Skipped);
        }
        Self::clear_record(&out)?;
        let cues = match &source {
            SubtitleSource::File { path, .. } => subtitles::read_subtitles(path)?,
            SubtitleSource::Embedded { video, stream, .. } => {
                let tools = video::Ffmpeg::locate()?;
                let text = video::extract_subtitle_stream(&tools, video, *stream, progress)?;
                subtitles::parse_srt(&text, &video.with_extension(format!("stream{stream}.srt")))?
            }
        };
        write_bytes_atomic(&out, subtitles::to_srt(&cues).as_bytes())?;
        Self::write_record(&out, &record)?;
        progress.set_fraction(1.0);
        Ok(StepOutcome::Ran)
    }

    /// Keywords step: nouns of every cue, mapped to labels, per cue and per frame
    /// (keywords.json). Needs frames.json and subtitles.srt.
    pub fn run_keywords(
        &self,
        progress: &Progress,
    ) -> Result<(StepOutcome, KeywordsFile), TourError> {
        progress.stage("keywords");
        let out = self.keywords_json();
        let frames = self.load_frames()?;
        let cues = self.load_cues()?;
        let (table, table_text) = self.label_table()?;
        let mut h = InputHasher::new("keywords");
        h.add_file("frames.json", &self.frames_json())?;
        h.add_file("subtitles.srt", &self.subtitles_srt())?;
        h.add("label table", &table_text);
        h.add("lexicon", crate::keywords::LEXICON_TEXT);
        h.add_serialized(
            "settings.subtitles.cue_window_s",
            &self.config.settings.subtitles.cue_window_s,
        );
        let settings = &self.config.settings.keywords;
        h.add_serialized("settings.keywords", settings);
        let model_dir = embedding_model_dir(settings);
        if let Some(d) = &model_dir {
            let size = std::fs::metadata(d.join("model.safetensors")).map_or(0, |m| m.len());
            h.add_serialized("embedding model", &(d, size));
        }
        let record = h.finish("keywords");
        if Self::is_fresh(&out, &record) {
            if let Ok(file) = self.load_keywords() {
                return Ok((StepOutcome::Skipped, file));
            }
        }
        Self::clear_record(&out)?;
        let extractor = crate::keywords::KeywordExtractor::new(&table);
        let open_vocabulary =
            load_open_vocabulary(model_dir.as_deref(), &table, settings.embedding_threshold)?;
        let embedding = match (&open_vocabulary, settings.embedding) {
            (Some(ov), _) => EmbeddingUse::Used {
                threshold: ov.threshold(),
            },
            (None, false) => EmbeddingUse::Disabled,
            (None, true) if cfg!(feature = "embed") => EmbeddingUse::NotInstalled,
            (None, true) => EmbeddingUse::Unavailable,
        };
        let file = crate::keywords::build_keywords_file(
            &extractor,
            open_vocabulary.as_deref(),
            embedding,
            &cues,
            &frames,
            self.config.settings.subtitles.cue_window_s,
            progress,
        )?;
        let text = serde_json::to_string_pretty(&file).map_err(|e| TourError::Json {
            path: out.clone(),
            reason: e.to_string(),
        })?;
        write_bytes_atomic(&out, text.as_bytes())?;
        Self::write_record(&out, &record)?;
        Ok((StepOutcome::Ran, file))
    }
}

/// The installed embedding model's folder, when the keywords step should use it.
fn embedding_model_dir(settings: &KeywordSettings) -> Option<PathBuf> {
    #[cfg(feature = "embed")]
    if settings.embedding && crate::embed::MiniLm::is_installed() {
        return crate::embed::cache_dir().ok();
    }
    let _ = settings;
    None
}

/// The embedding mapper of the model in `dir` for `table`.
fn load_open_vocabulary(
    dir: Option<&Path>,
    table: &LabelTable,
    threshold: f32,
) -> Result<Option<Box<dyn OpenVocabulary>>, KeywordError> {
    let Some(dir) = dir else {
        return Ok(None);
    };
    #[cfg(feature = "embed")]
    {
        let load = || -> Result<_, crate::embed::EmbedError> {
            let model = crate::embed::MiniLm::load(dir)?;
            crate::embed::ClassMapper::new(model, table, threshold)
        };
        let mapper = load().map_err(|e| KeywordError::EmbeddingModel {
            reason: e.to_string(),
        })?;
        Ok(Some(Box::new(mapper)))
    }
    #[cfg(not(feature = "embed"))]
    {
        let _ = (dir, table, threshold);
        Ok(None)
    }
}

/// Parse the text of a frames.json (`path` only names it in messages).
pub fn parse_frames_json(text: &str, path: &Path) -> Result<FramesIndex, TourError> {
    serde_json::from_str(text).map_err(|e| TourError::Json {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Parse the text of a keywords.json (`path` only names it in messages).
pub fn parse_keywords_json(text: &str, path: &Path) -> Result<KeywordsFile, TourError> {
    serde_json::from_str(text).map_err(|e| TourError::Json {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

fn absolute(p: &Path) -> Result<PathBuf, TourError> {
    if !p.exists() {
        return Err(TourError::MissingInput {
            path: p.to_path_buf(),
        });
    }
    std::fs::canonicalize(p).map_err(|source| TourError::Read {
        path: p.to_path_buf(),
        source,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn settings_round_trip_and_unknown_sections_are_kept() {
        let text = "[inputs]\nvideo = \"/v.mp4\"\n[settings.frames]\nevery = 5\n[settings.segment]\nmodel = \"x\"\n";
        let c: TourConfig = toml::from_str(text).unwrap();
        assert_eq!(c.settings.frames.every, Some(5));
        assert_eq!(c.settings.frames.max_side, 1000);
        assert_eq!(c.settings.subtitles.cue_window_s, 2.0);
        assert!(c.settings.other.contains_key("segment"));
        let back: TourConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn hash_depends_on_every_part() {
        let a = {
            let mut h = InputHasher::new("s");
            h.add("k", "v");
            h.finish("s").inputs_sha256
        };
        let b = {
            let mut h = InputHasher::new("s");
            h.add("k", "w");
            h.finish("s").inputs_sha256
        };
        let c = {
            let mut h = InputHasher::new("s");
            h.add("kv", "");
            h.finish("s").inputs_sha256
        };
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 64);
    }

    #[test]
    fn record_path_is_beside_output() {
        assert_eq!(
            Tour::record_path(Path::new("/t/frames.json")),
            Path::new("/t/frames.json.inputs.json")
        );
    }
}
