//! What ffprobe says about a video: its streams (video, audio, subtitle tracks with languages),
//! displayed size after the rotation metadata of phone videos, frame rates; and the choice of a
//! subtitle track by number or language.

use std::ffi::OsString;
use std::path::Path;
use std::process::{Command, Stdio};

use serde::{Deserialize, Serialize};

use super::{last_lines, Ffmpeg, Tail, VideoError};

/// A subtitle stream inside a video.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SubtitleStream {
    /// ffprobe's absolute stream index (`-map 0:INDEX`).
    pub index: u32,
    /// 1-based number among the video's subtitle streams (`--subtitle-track N`).
    #[serde(default)]
    pub track: u32,
    pub codec: String,
    pub language: Option<String>,
    /// The stream's title tag (e.g. "Français (forced)"), if any.
    #[serde(default)]
    pub title: Option<String>,
    /// Marked as the default track.
    #[serde(default)]
    pub default: bool,
}

impl SubtitleStream {
    /// Text codecs ffmpeg can turn into SRT (bitmap ones like dvd_subtitle or PGS cannot).
    pub fn is_text(&self) -> bool {
        matches!(
            self.codec.as_str(),
            "mov_text" | "subrip" | "srt" | "ass" | "ssa" | "webvtt" | "text"
        )
    }

    /// "track 2 (fra, subrip, stream #3)".
    pub fn describe(&self) -> String {
        let mut parts = vec![self
            .language
            .clone()
            .unwrap_or_else(|| "no language".into())];
        parts.push(self.codec.clone());
        if let Some(t) = &self.title {
            parts.push(format!("\"{t}\""));
        }
        if self.default {
            parts.push("default".into());
        }
        if !self.is_text() {
            parts.push("image, not usable".into());
        }
        parts.push(format!("stream #{}", self.index));
        format!("track {} ({})", self.track, parts.join(", "))
    }
}

/// The subtitle tracks of a video in one line ("none" when there are none).
pub fn describe_tracks(streams: &[SubtitleStream]) -> String {
    if streams.is_empty() {
        return "none".into();
    }
    streams
        .iter()
        .map(SubtitleStream::describe)
        .collect::<Vec<_>>()
        .join("; ")
}

/// An audio stream inside a video.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AudioStream {
    /// ffprobe's absolute stream index.
    pub index: u32,
    pub codec: String,
    pub language: Option<String>,
}

/// What ffprobe says about a video.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VideoInfo {
    /// Container start time (seconds): time 0 for players and for extracted subtitles.
    pub start_time: f64,
    /// Start time of the video stream (seconds; often equal to `start_time`).
    pub video_start_time: f64,
    /// Duration in seconds (0 when unknown).
    pub duration: f64,
    /// Displayed width: the coded width, or the coded height when the video is turned by 90°.
    pub width: u32,
    /// Displayed height (see `width`).
    pub height: u32,
    /// Width and height as stored in the stream, before rotation.
    pub coded_width: u32,
    pub coded_height: u32,
    /// Clockwise degrees (0, 90, 180 or 270) the stored picture is turned for display, from the
    /// display matrix (ffprobe's `rotation` is the same counter-clockwise: -90 is 90 here, the
    /// usual portrait phone video).
    pub rotation_cw: u32,
    /// Average frame rate (frames per second; 0 when unknown).
    pub frame_rate: f64,
    /// Whether the frame rate varies (the average differs from the stream's base rate, as in
    /// screen recordings).
    pub variable_frame_rate: bool,
    /// Frame count when the container says (else estimated from duration and rate).
    pub frame_count: Option<u64>,
    pub video_stream: u32,
    pub audio_streams: Vec<AudioStream>,
    pub subtitle_streams: Vec<SubtitleStream>,
}

/// A path as an ffmpeg/ffprobe URL: `file:` in front, so that a name with a colon
/// ("tour 12:30.mp4") is not taken for a protocol. Spaces and non-ASCII need nothing.
pub fn file_url(path: &Path) -> OsString {
    let mut s = OsString::from("file:");
    s.push(path.as_os_str());
    s
}

fn parse_rate(s: &str) -> Option<f64> {
    let (a, b) = s.split_once('/').unwrap_or((s, "1"));
    let (a, b): (f64, f64) = (a.trim().parse().ok()?, b.trim().parse().ok()?);
    (b != 0.0 && a.is_finite()).then(|| a / b)
}

/// Run ffprobe's JSON output of format and streams.
fn ffprobe_json(tools: &Ffmpeg, input: &Path) -> Result<serde_json::Value, VideoError> {
    let output = Command::new(&tools.ffprobe)
        .args([
            "-v",
            "error",
            "-print_format",
            "json",
            "-show_format",
            "-show_streams",
        ])
        .arg(file_url(input))
        .stdin(Stdio::null())
        .output()
        .map_err(|source| VideoError::Spawn {
            tool: tools.ffprobe.clone(),
            source,
        })?;
    if !output.status.success() {
        return Err(VideoError::Failed {
            tool: "ffprobe",
            input: input.to_path_buf(),
            status: output.status.to_string(),
            stderr_tail: last_lines(&String::from_utf8_lossy(&output.stderr), Tail::KEEP),
        });
    }
    serde_json::from_slice(&output.stdout).map_err(|e| VideoError::Probe {
        input: input.to_path_buf(),
        reason: format!("not JSON: {e}"),
    })
}

fn num(v: Option<&serde_json::Value>) -> Option<f64> {
    match v? {
        serde_json::Value::String(s) => s.trim().parse().ok(),
        serde_json::Value::Number(n) => n.as_f64(),
        _ => None,
    }
}

fn codec_type(s: &serde_json::Value) -> Option<&str> {
    s.get("codec_type").and_then(|t| t.as_str())
}

fn tag(s: &serde_json::Value, name: &str) -> Option<String> {
    s.get("tags")
        .and_then(|t| t.get(name))
        .and_then(|l| l.as_str())
        .map(String::from)
}

fn index(s: &serde_json::Value) -> u32 {
    s.get("index").and_then(|i| i.as_u64()).unwrap_or(0) as u32
}

fn codec_name(s: &serde_json::Value) -> String {
    s.get("codec_name")
        .and_then(|c| c.as_str())
        .unwrap_or("unknown")
        .to_string()
}

/// Clockwise display rotation of a video stream: the display matrix side data (ffprobe >= 5,
/// counter-clockwise degrees) or the older `rotate` tag (clockwise), rounded to 90°.
fn rotation_cw(video: &serde_json::Value) -> u32 {
    let from_matrix = video
        .get("side_data_list")
        .and_then(|l| l.as_array())
        .and_then(|l| l.iter().find_map(|sd| num(sd.get("rotation"))))
        .map(|ccw| -ccw);
    let degrees = from_matrix
        .or_else(|| tag(video, "rotate").and_then(|r| r.trim().parse().ok()))
        .unwrap_or(0.0);
    (((degrees / 90.0).round() as i64).rem_euclid(4) * 90) as u32
}

/// The audio streams of any media file (an audio-only file too).
pub fn audio_streams(tools: &Ffmpeg, input: &Path) -> Result<Vec<AudioStream>, VideoError> {
    let json = ffprobe_json(tools, input)?;
    Ok(streams_of(&json)
        .iter()
        .filter(|s| codec_type(s) == Some("audio"))
        .map(|s| AudioStream {
            index: index(s),
            codec: codec_name(s),
            language: tag(s, "language"),
        })
        .collect())
}

fn streams_of(json: &serde_json::Value) -> Vec<serde_json::Value> {
    json.get("streams")
        .and_then(|s| s.as_array())
        .cloned()
        .unwrap_or_default()
}

/// Probe a video with ffprobe.
pub fn probe(tools: &Ffmpeg, input: &Path) -> Result<VideoInfo, VideoError> {
    let json = ffprobe_json(tools, input)?;
    let bad = |reason: String| VideoError::Probe {
        input: input.to_path_buf(),
        reason,
    };
    let streams = json
        .get("streams")
        .and_then(|s| s.as_array())
        .ok_or_else(|| bad("no streams list".into()))?;
    let format = json.get("format");
    let video = streams
        .iter()
        .find(|s| {
            codec_type(s) == Some("video")
                && s.get("disposition")
                    .and_then(|d| d.get("attached_pic"))
                    .and_then(|a| a.as_i64())
                    != Some(1)
        })
        .ok_or_else(|| VideoError::NoVideoStream {
            input: input.to_path_buf(),
        })?;
    let video_start_time = num(video.get("start_time")).unwrap_or(0.0);
    let start_time = num(format.and_then(|f| f.get("start_time"))).unwrap_or(video_start_time);
    let duration = num(video.get("duration"))
        .or_else(|| num(format.and_then(|f| f.get("duration"))))
        .unwrap_or(0.0);
    let rate = |key: &str| {
        video
            .get(key)
            .and_then(|r| r.as_str())
            .and_then(parse_rate)
            .filter(|r| *r > 0.0)
    };
    let (avg_rate, base_rate) = (rate("avg_frame_rate"), rate("r_frame_rate"));
    let frame_rate = avg_rate.or(base_rate).unwrap_or(0.0);
    let variable_frame_rate =
        matches!((avg_rate, base_rate), (Some(a), Some(b)) if (a - b).abs() > 1e-3 * b);
    let frame_count = num(video.get("nb_frames")).map(|n| n as u64).or_else(|| {
        (duration > 0.0 && frame_rate > 0.0).then(|| (duration * frame_rate).round() as u64)
    });
    let subtitle_streams = streams
        .iter()
        .filter(|s| codec_type(s) == Some("subtitle"))
        .enumerate()
        .map(|(k, s)| SubtitleStream {
            index: index(s),
            track: k as u32 + 1,
            codec: codec_name(s),
            language: tag(s, "language").filter(|l| l != "und"),
            title: tag(s, "title"),
            default: s
                .get("disposition")
                .and_then(|d| d.get("default"))
                .and_then(|d| d.as_i64())
                == Some(1),
        })
        .collect();
    let audio_streams = streams
        .iter()
        .filter(|s| codec_type(s) == Some("audio"))
        .map(|s| AudioStream {
            index: index(s),
            codec: codec_name(s),
            language: tag(s, "language"),
        })
        .collect();
    let dim = |key: &str| video.get(key).and_then(|w| w.as_u64()).unwrap_or(0) as u32;
    let (coded_width, coded_height) = (dim("width"), dim("height"));
    let rotation_cw = rotation_cw(video);
    let (width, height) = if rotation_cw % 180 == 90 {
        (coded_height, coded_width)
    } else {
        (coded_width, coded_height)
    };
    Ok(VideoInfo {
        start_time,
        video_start_time,
        duration,
        width,
        height,
        coded_width,
        coded_height,
        rotation_cw,
        frame_rate,
        variable_frame_rate,
        frame_count,
        video_stream: index(video),
        audio_streams,
        subtitle_streams,
    })
}

/// Which embedded subtitle track to use: by number, by language, or (neither) the default.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TrackChoice {
    /// 1-based number among the subtitle streams.
    pub track: Option<u32>,
    /// A language code (`en`, `eng`, `fr`, `fra`, `fre`, ...) or English name ("French").
    pub language: Option<String>,
}

impl TrackChoice {
    pub fn is_default(&self) -> bool {
        self.track.is_none() && self.language.is_none()
    }
}

/// ISO 639-1, 639-2/T, 639-2/B codes and the English name of common languages.
const LANGUAGES: &[(&str, &str, &str, &str)] = &[
    ("ar", "ara", "ara", "arabic"),
    ("bg", "bul", "bul", "bulgarian"),
    ("ca", "cat", "cat", "catalan"),
    ("cs", "ces", "cze", "czech"),
    ("da", "dan", "dan", "danish"),
    ("de", "deu", "ger", "german"),
    ("el", "ell", "gre", "greek"),
    ("en", "eng", "eng", "english"),
    ("es", "spa", "spa", "spanish"),
    ("et", "est", "est", "estonian"),
    ("eu", "eus", "baq", "basque"),
    ("fa", "fas", "per", "persian"),
    ("fi", "fin", "fin", "finnish"),
    ("fr", "fra", "fre", "french"),
    ("he", "heb", "heb", "hebrew"),
    ("hi", "hin", "hin", "hindi"),
    ("hr", "hrv", "hrv", "croatian"),
    ("hu", "hun", "hun", "hungarian"),
    ("id", "ind", "ind", "indonesian"),
    ("is", "isl", "ice", "icelandic"),
    ("it", "ita", "ita", "italian"),
    ("ja", "jpn", "jpn", "japanese"),
    ("ko", "kor", "kor", "korean"),
    ("lt", "lit", "lit", "lithuanian"),
    ("lv", "lav", "lav", "latvian"),
    ("nl", "nld", "dut", "dutch"),
    ("no", "nor", "nor", "norwegian"),
    ("pl", "pol", "pol", "polish"),
    ("pt", "por", "por", "portuguese"),
    ("ro", "ron", "rum", "romanian"),
    ("ru", "rus", "rus", "russian"),
    ("sk", "slk", "slo", "slovak"),
    ("sl", "slv", "slv", "slovenian"),
    ("sr", "srp", "srp", "serbian"),
    ("sv", "swe", "swe", "swedish"),
    ("th", "tha", "tha", "thai"),
    ("tr", "tur", "tur", "turkish"),
    ("uk", "ukr", "ukr", "ukrainian"),
    ("vi", "vie", "vie", "vietnamese"),
    ("zh", "zho", "chi", "chinese"),
];

/// A language code or name in one canonical form (ISO 639-2/T when known, else lower case;
/// a region suffix like "en-US" or "pt_BR" is dropped).
pub fn canonical_language(code: &str) -> String {
    let lower = code.trim().to_lowercase();
    let base = lower.split(['-', '_']).next().unwrap_or("").to_string();
    LANGUAGES
        .iter()
        .find(|(a, t, b, name)| [*a, *t, *b, *name].contains(&base.as_str()))
        .map(|(_, t, _, _)| t.to_string())
        .unwrap_or(base)
}

/// Whether a stream's language tag is the asked language ("fr" matches "fra" and "fre").
pub fn language_matches(tag: &str, wanted: &str) -> bool {
    let t = canonical_language(tag);
    !t.is_empty() && t == canonical_language(wanted)
}

/// The subtitle track to use. Default (no choice): the first English text track, since the
/// keyword step reads English; else the text track marked default; else the first text track;
/// `None` when the video has no text track. An asked track or language that does not exist
/// (or is an image format) is an error listing the tracks there are.
pub fn choose_subtitle_stream<'a>(
    info: &'a VideoInfo,
    choice: &TrackChoice,
    input: &Path,
) -> Result<Option<&'a SubtitleStream>, VideoError> {
    let streams = &info.subtitle_streams;
    let unusable = |asked: String| VideoError::NoSuchSubtitleTrack {
        input: input.to_path_buf(),
        asked,
        available: describe_tracks(streams),
    };
    if let Some(n) = choice.track {
        let s = streams
            .iter()
            .find(|s| s.track == n)
            .ok_or_else(|| unusable(format!("subtitle track {n}")))?;
        if !s.is_text() {
            return Err(VideoError::BitmapSubtitles {
                input: input.to_path_buf(),
                stream: s.index,
                codec: s.codec.clone(),
            });
        }
        return Ok(Some(s));
    }
    let text: Vec<&SubtitleStream> = streams.iter().filter(|s| s.is_text()).collect();
    let in_language = |lang: &str| {
        text.iter().copied().find(|s| {
            s.language
                .as_deref()
                .is_some_and(|l| language_matches(l, lang))
        })
    };
    if let Some(lang) = &choice.language {
        return in_language(lang)
            .map(Some)
            .ok_or_else(|| unusable(format!("text subtitle track in language \"{lang}\"")));
    }
    Ok(in_language("eng")
        .or_else(|| text.iter().copied().find(|s| s.default))
        .or_else(|| text.first().copied()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn stream(track: u32, codec: &str, language: Option<&str>, default: bool) -> SubtitleStream {
        SubtitleStream {
            index: track,
            track,
            codec: codec.into(),
            language: language.map(String::from),
            title: None,
            default,
        }
    }

    fn info(subs: Vec<SubtitleStream>) -> VideoInfo {
        VideoInfo {
            start_time: 0.0,
            video_start_time: 0.0,
            duration: 1.0,
            width: 1,
            height: 1,
            coded_width: 1,
            coded_height: 1,
            rotation_cw: 0,
            frame_rate: 1.0,
            variable_frame_rate: false,
            frame_count: None,
            video_stream: 0,
            audio_streams: vec![],
            subtitle_streams: subs,
        }
    }

    #[test]
    fn rates() {
        assert_eq!(
            parse_rate("30000/1001").map(|r| (r * 1000.0).round()),
            Some(29970.0)
        );
        assert_eq!(parse_rate("0/0"), None);
    }

    #[test]
    fn languages_match_across_code_forms() {
        assert!(language_matches("fre", "fr"));
        assert!(language_matches("fra", "French"));
        assert!(language_matches("ger", "de-AT"));
        assert!(language_matches("eng", "EN"));
        assert!(!language_matches("eng", "fra"));
        assert!(language_matches("tlh", "tlh"));
        assert!(!language_matches("", ""));
    }

    #[test]
    fn default_track_is_english_then_default_then_first() {
        let p = Path::new("v.mkv");
        let none = TrackChoice::default();
        let i = info(vec![
            stream(1, "hdmv_pgs_subtitle", Some("eng"), false),
            stream(2, "subrip", Some("fra"), false),
            stream(3, "subrip", Some("deu"), true),
            stream(4, "subrip", Some("eng"), false),
        ]);
        assert_eq!(
            choose_subtitle_stream(&i, &none, p).unwrap().unwrap().track,
            4
        );
        let i = info(vec![
            stream(1, "subrip", Some("fra"), false),
            stream(2, "subrip", Some("deu"), true),
        ]);
        assert_eq!(
            choose_subtitle_stream(&i, &none, p).unwrap().unwrap().track,
            2
        );
        let i = info(vec![stream(1, "dvd_subtitle", None, false)]);
        assert_eq!(choose_subtitle_stream(&i, &none, p).unwrap(), None);
        // Asking for the bitmap track by number: the bitmap error, not a silent other track.
        let asked = TrackChoice {
            track: Some(1),
            language: None,
        };
        assert!(matches!(
            choose_subtitle_stream(&i, &asked, p),
            Err(VideoError::BitmapSubtitles { .. })
        ));
    }

    #[test]
    fn rotation_from_matrix_and_tag() {
        let v: serde_json::Value =
            serde_json::from_str(r#"{"side_data_list":[{"rotation":-90}]}"#).unwrap();
        assert_eq!(rotation_cw(&v), 90);
        let v: serde_json::Value =
            serde_json::from_str(r#"{"side_data_list":[{"rotation":"90.00"}]}"#).unwrap();
        assert_eq!(rotation_cw(&v), 270);
        let v: serde_json::Value = serde_json::from_str(r#"{"tags":{"rotate":"180"}}"#).unwrap();
        assert_eq!(rotation_cw(&v), 180);
        assert_eq!(rotation_cw(&serde_json::json!({})), 0);
    }
}
