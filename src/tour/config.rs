//! tour.toml: what a tour is made from (`TourInputs`) and its settings (`TourSettings`, each
//! step's section typed in the step's module), and creating, opening, checking and saving it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::{Tour, TourError};
use crate::io::atomic::write_bytes_atomic;
use crate::subtitles::SubtitleSettings;
use crate::video::FrameSettings;

/// Name of the settings file inside a tour folder.
pub const TOUR_TOML: &str = "tour.toml";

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
}
