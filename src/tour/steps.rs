//! The steps a tour runs itself, in order: frames (video or image folder), subtitles (the chosen
//! source, normalised to SRT) and keywords; and reading their outputs back. The work itself
//! lives in `video`, `subtitles` and `keywords`.

use std::path::{Path, PathBuf};

use super::{InputHasher, StepOutcome, SubtitleSource, Tour, TourError};
use crate::io::atomic::write_bytes_atomic;
use crate::keywords::{EmbeddingUse, KeywordError, KeywordSettings, KeywordsFile, OpenVocabulary};
use crate::labels::{LabelTable, BUILTIN_TOML};
use crate::progress::Progress;
use crate::subtitles::{self, Cue};
use crate::video::{self, FramesIndex};

impl Tour {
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
