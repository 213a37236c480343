//! The tour folder: an open tour (`Tour`), the path of every step's output, and the errors of
//! the tour and its steps. `config` reads and writes tour.toml, `cache` skips unchanged steps,
//! `steps` runs frames, subtitles and keywords, `sources` chooses where subtitles come from.

use std::path::{Path, PathBuf};

use crate::io::atomic::AtomicWriteError;
use crate::keywords::KeywordError;
use crate::labels::LabelTableError;
use crate::progress::Cancelled;
use crate::subtitles::SubtitleError;
use crate::video::VideoError;

mod cache;
mod config;
mod sources;
mod steps;

pub use cache::{InputHasher, StepOutcome, StepRecord};
pub use config::{TourConfig, TourInputs, TourSettings, TOUR_TOML};
pub use sources::{find_sidecar, find_sidecars, SubtitleSource};
pub use steps::{parse_frames_json, parse_keywords_json};
// Each step's settings live in the step's module; re-exported here, where tour.toml holds them.
pub use crate::subtitles::{SubtitlePreference, SubtitleSettings};
pub use crate::video::FrameSettings;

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

/// An open tour folder.
#[derive(Debug, Clone)]
pub struct Tour {
    dir: PathBuf,
    pub config: TourConfig,
}

impl Tour {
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
    /// Frame list with timestamps ([`FramesIndex`](crate::video::FramesIndex)).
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
}
