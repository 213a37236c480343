//! Where a tour's subtitles come from: an explicit file, a sidecar beside the video, an embedded
//! text track (by number, by language, or the default rule), or the transcript; and the errors
//! that say what was tried and which tracks and files exist.

use std::path::{Path, PathBuf};

use super::{SubtitlePreference, Tour, TourError};
use crate::video::{self, TrackChoice, VideoError};

/// Where a tour's subtitles come from.
#[derive(Debug, Clone, PartialEq)]
pub enum SubtitleSource {
    /// A file: `kind` is "explicit", "sidecar" or "transcribed".
    File { path: PathBuf, kind: &'static str },
    /// A text subtitle stream in the video: ffprobe stream index, 1-based track number and
    /// language tag.
    Embedded {
        video: PathBuf,
        stream: u32,
        track: u32,
        language: Option<String>,
    },
}

impl SubtitleSource {
    pub fn describe(&self) -> String {
        match self {
            SubtitleSource::File { path, kind } => format!("{kind} file {}", path.display()),
            SubtitleSource::Embedded {
                video,
                stream,
                track,
                language,
            } => format!(
                "subtitle track {track} ({}, stream #{stream}) of {}",
                language.as_deref().unwrap_or("no language"),
                video.display()
            ),
        }
    }
}

/// The subtitle files beside `video` with the same stem: the plain `house.srt` / `house.vtt`
/// first, then language-tagged ones (`house.en.srt`, `house.fr.vtt`) in name order.
pub fn find_sidecars(video: &Path) -> Vec<PathBuf> {
    let mut found: Vec<PathBuf> = ["srt", "vtt", "SRT", "VTT"]
        .iter()
        .map(|ext| video.with_extension(ext))
        .filter(|p| p.is_file())
        .collect();
    let Some(stem) = video.file_stem().map(|s| s.to_string_lossy().into_owned()) else {
        return found;
    };
    let dir = video
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let Ok(entries) = std::fs::read_dir(dir) else {
        return found;
    };
    let mut tagged: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let lower = name.to_ascii_lowercase();
            name.starts_with(&format!("{stem}."))
                && (lower.ends_with(".srt") || lower.ends_with(".vtt"))
                && p.is_file()
                && !found.contains(p)
        })
        .collect();
    tagged.sort();
    found.extend(tagged);
    found
}

/// A subtitle file beside `video` (the first of [`find_sidecars`]).
pub fn find_sidecar(video: &Path) -> Option<PathBuf> {
    find_sidecars(video).into_iter().next()
}

/// The language tag of a sidecar: the last dotted part before the extension that follows the
/// video's stem (`house.forced.fr.srt` -> "fr"); `None` for the plain `house.srt`.
fn sidecar_language(video: &Path, sidecar: &Path) -> Option<String> {
    let stem = video.file_stem()?.to_string_lossy().into_owned();
    let name = sidecar.file_stem()?.to_string_lossy().into_owned();
    let rest = name.strip_prefix(&stem)?.strip_prefix('.')?;
    rest.rsplit('.').next().map(String::from)
}

fn describe_sidecars(video: &Path, sidecars: &[PathBuf]) -> String {
    if sidecars.is_empty() {
        return "none".into();
    }
    sidecars
        .iter()
        .map(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            match sidecar_language(video, p) {
                Some(l) => format!("{name} ({l})"),
                None => format!("{name} (no language tag)"),
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

impl Tour {
    /// The embedded-track choice of `settings.subtitles` (track number or language).
    pub fn track_choice(&self) -> TrackChoice {
        let s = &self.config.settings.subtitles;
        TrackChoice {
            track: s.track,
            language: s.language.clone(),
        }
    }

    /// Where the subtitles come from: an explicit file (`explicit` or inputs.subtitles), then
    /// (authored preference) a sidecar beside the video, then an embedded text track, then the
    /// transcript. `settings.subtitles.track` picks an embedded track (sidecars are skipped);
    /// `settings.subtitles.language` picks a sidecar tagged with it or the track in it. A choice
    /// that matches nothing is [`TourError::NoSuchSubtitles`] listing the tracks and files;
    /// no source at all is [`TourError::NoSubtitles`] naming what was tried.
    pub fn find_subtitle_source(
        &self,
        explicit: Option<&Path>,
    ) -> Result<SubtitleSource, TourError> {
        let mut tried = Vec::new();
        let file = |path: &Path, kind: &'static str| SubtitleSource::File {
            path: path.to_path_buf(),
            kind,
        };
        if let Some(p) = explicit.or(self.config.inputs.subtitles.as_deref()) {
            if !p.is_file() {
                return Err(TourError::MissingInput {
                    path: p.to_path_buf(),
                });
            }
            return Ok(file(p, "explicit"));
        }
        let choice = self.track_choice();
        let transcript = self.transcript_srt();
        // A subtitles.srt that the subtitles step did not write (no record) is a transcript too.
        let foreign = self.subtitles_srt();
        let transcript_path = if transcript.is_file() {
            Some(transcript.clone())
        } else if foreign.is_file() && Self::record(&foreign).is_none() {
            Some(foreign)
        } else {
            None
        };
        // An explicit track or language choice is about authored subtitles: it wins over the
        // transcript preference.
        let prefer_transcript = choice.is_default()
            && self.config.settings.subtitles.prefer == SubtitlePreference::Transcribed;
        if prefer_transcript {
            if let Some(p) = &transcript_path {
                return Ok(file(p, "transcribed"));
            }
        }
        if let Some(video) = &self.config.inputs.video {
            let sidecars = find_sidecars(video);
            let matching = sidecars.iter().find(|p| {
                match (&choice.track, &choice.language, sidecar_language(video, p)) {
                    (Some(_), _, _) => false,
                    (None, None, _) => true,
                    (None, Some(want), Some(tag)) => video::language_matches(&tag, want),
                    (None, Some(_), None) => false,
                }
            });
            if let Some(side) = matching {
                return Ok(file(side, "sidecar"));
            }
            tried.push(format!(
                "no {} next to the video",
                video.with_extension("srt|vtt").display()
            ));
            if video.is_file() {
                let tools = video::Ffmpeg::locate()?;
                let info = video::probe(&tools, video)?;
                match video::choose_subtitle_stream(&info, &choice, video) {
                    Ok(Some(s)) => {
                        return Ok(SubtitleSource::Embedded {
                            video: video.clone(),
                            stream: s.index,
                            track: s.track,
                            language: s.language.clone(),
                        })
                    }
                    Ok(None) if info.subtitle_streams.is_empty() => {
                        tried.push("no subtitle stream in the video".into())
                    }
                    Ok(None) => {
                        tried.push("the video's subtitle streams are images (not text)".into())
                    }
                    Err(VideoError::NoSuchSubtitleTrack {
                        asked, available, ..
                    }) => {
                        let asked = match &choice.language {
                            Some(_) if choice.track.is_none() => {
                                format!("{asked} and no subtitle file tagged with it")
                            }
                            _ => asked,
                        };
                        return Err(TourError::NoSuchSubtitles {
                            tour: self.dir.clone(),
                            asked,
                            tracks: available,
                            sidecars: describe_sidecars(video, &sidecars),
                        });
                    }
                    Err(e) => return Err(e.into()),
                }
            }
        }
        if let Some(p) = &transcript_path {
            return Ok(file(p, "transcribed"));
        }
        tried.push(format!("no transcript {}", transcript.display()));
        Err(TourError::NoSubtitles {
            tour: self.dir.clone(),
            tried: tried.join("; "),
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn sidecar_language_tags() {
        let v = Path::new("/d/house.mp4");
        assert_eq!(sidecar_language(v, Path::new("/d/house.srt")), None);
        assert_eq!(
            sidecar_language(v, Path::new("/d/house.fr.srt")).as_deref(),
            Some("fr")
        );
        assert_eq!(
            sidecar_language(v, Path::new("/d/house.forced.eng.vtt")).as_deref(),
            Some("eng")
        );
    }
}
