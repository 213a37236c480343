//! Subtitle files: SRT and WebVTT parsing into timed cues (tolerant of real-world quirks, with
//! line-numbered errors otherwise), SRT writing, and the frame <-> cue map. Extracting embedded
//! streams from a video is `video`'s job; finding nouns in the text is `keywords`'. The
//! subtitle section of tour.toml (`SubtitleSettings`) is typed here.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Default half-width of the window around a frame's timestamp in which cues count (seconds).
pub const DEFAULT_CUE_WINDOW_S: f64 = 2.0;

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

/// Errors while reading or parsing a subtitle file.
#[derive(Debug, thiserror::Error)]
pub enum SubtitleError {
    #[error("cannot read subtitles {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("subtitles {path}: not UTF-8 text")]
    NotText { path: PathBuf },
    #[error("subtitles {path}, line {line}: {reason}")]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("subtitles {path}: unknown format (expected .srt or .vtt)")]
    UnknownFormat { path: PathBuf },
}

/// One timed piece of subtitle text. Times are seconds on the video's timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cue {
    /// The cue's number in the file (SRT counter or numeric VTT identifier), else its 1-based
    /// position in the file.
    pub index: u32,
    pub start: f64,
    pub end: f64,
    /// Plain text: tags stripped, entities decoded, lines joined with '\n'.
    pub text: String,
}

impl Cue {
    /// Whether the cue, widened by `window` seconds on both sides, covers time `t`.
    pub fn active_at(&self, t: f64, window: f64) -> bool {
        t >= self.start - window && t <= self.end + window
    }
}

/// Subtitle file formats this module reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SubtitleFormat {
    Srt,
    Vtt,
}

impl SubtitleFormat {
    /// Format from a file extension (case-insensitive), if known.
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_string_lossy().to_ascii_lowercase();
        match ext.as_str() {
            "srt" => Some(Self::Srt),
            "vtt" | "webvtt" => Some(Self::Vtt),
            _ => None,
        }
    }
}

/// Read and parse a subtitle file; the format comes from the content ("WEBVTT" header) or the
/// extension.
pub fn read_subtitles(path: &Path) -> Result<Vec<Cue>, SubtitleError> {
    let bytes = std::fs::read(path).map_err(|source| SubtitleError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let text = decode_text(&bytes).ok_or_else(|| SubtitleError::NotText {
        path: path.to_path_buf(),
    })?;
    let looks_vtt = strip_bom(&text).trim_start().starts_with("WEBVTT");
    match (looks_vtt, SubtitleFormat::from_path(path)) {
        (true, _) | (false, Some(SubtitleFormat::Vtt)) => parse_vtt(&text, path),
        (false, Some(SubtitleFormat::Srt)) => parse_srt(&text, path),
        (false, None) => {
            if text.contains("-->") {
                parse_srt(&text, path)
            } else {
                Err(SubtitleError::UnknownFormat {
                    path: path.to_path_buf(),
                })
            }
        }
    }
}

/// UTF-8 (with or without BOM) or UTF-16 with BOM; Latin-1 as a last resort for old SRT files.
fn decode_text(bytes: &[u8]) -> Option<String> {
    if let Some(rest) = bytes.strip_prefix(&[0xFF, 0xFE]) {
        return utf16(rest, u16::from_le_bytes);
    }
    if let Some(rest) = bytes.strip_prefix(&[0xFE, 0xFF]) {
        return utf16(rest, u16::from_be_bytes);
    }
    match std::str::from_utf8(bytes) {
        Ok(s) => Some(s.to_string()),
        // Latin-1: every byte is a code point. NUL bytes mean binary data, not text.
        Err(_) if !bytes.contains(&0) => Some(bytes.iter().map(|&b| b as char).collect()),
        Err(_) => None,
    }
}

fn utf16(bytes: &[u8], f: fn([u8; 2]) -> u16) -> Option<String> {
    let units: Vec<u16> = bytes.chunks_exact(2).map(|c| f([c[0], c[1]])).collect();
    String::from_utf16(&units).ok()
}

fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{FEFF}').unwrap_or(text)
}

/// Lines with CRLF / CR normalised, BOM removed; numbered from 1.
fn lines(text: &str) -> Vec<&str> {
    strip_bom(text)
        .split('\n')
        .map(|l| l.strip_suffix('\r').unwrap_or(l))
        .collect()
}

/// Parse SRT text. `path` is only used in messages.
///
/// Tolerated: BOM, CRLF, missing final blank line, missing blank lines between cues, missing or
/// out-of-order cue numbers, '.' instead of ',' before milliseconds, hours or milliseconds left
/// out ("01:02,5", "1:02.5"), SRT position suffixes ("X1:.. Y1:.."), HTML/ASS tags in the text.
/// Cues are returned sorted by start time (stable), overlaps kept.
pub fn parse_srt(text: &str, path: &Path) -> Result<Vec<Cue>, SubtitleError> {
    let lines = lines(text);
    let err = |line: usize, reason: String| SubtitleError::Parse {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut cues = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i].trim();
        if line.is_empty() {
            i += 1;
            continue;
        }
        let mut index = None;
        let timing_at;
        if line.contains("-->") {
            timing_at = i;
        } else if let Ok(n) = line.parse::<u32>() {
            index = Some(n);
            match lines.get(i + 1) {
                Some(next) if next.contains("-->") => timing_at = i + 1,
                Some(next) => {
                    return Err(err(
                        i + 2,
                        format!("expected a timing line \"00:00:01,000 --> 00:00:02,000\" after cue number {n}, found {:?}", next.trim()),
                    ))
                }
                None => return Err(err(i + 1, format!("cue number {n} has no timing line"))),
            }
        } else {
            return Err(err(
                i + 1,
                format!(
                    "expected a cue number or a timing line, found {:?}",
                    truncate(line, 60)
                ),
            ));
        }
        let (start, end) =
            parse_timing(lines[timing_at], false).map_err(|r| err(timing_at + 1, r))?;
        let mut text_lines = Vec::new();
        let mut j = timing_at + 1;
        while j < lines.len() {
            let l = lines[j].trim_end();
            if l.trim().is_empty() {
                break;
            }
            // A cue that starts without a blank line before it.
            if l.contains("-->") && parse_timing(l, false).is_ok() {
                break;
            }
            if l.trim().parse::<u32>().is_ok()
                && lines
                    .get(j + 1)
                    .is_some_and(|n| n.contains("-->") && parse_timing(n, false).is_ok())
            {
                break;
            }
            text_lines.push(l);
            j += 1;
        }
        let index = index.unwrap_or(cues.len() as u32 + 1);
        cues.push(Cue {
            index,
            start,
            end,
            text: clean_text(&text_lines),
        });
        i = j;
    }
    cues.sort_by(|a, b| a.start.total_cmp(&b.start));
    Ok(cues)
}

/// Parse WebVTT text. `path` is only used in messages.
///
/// Skipped: the header block, NOTE, STYLE and REGION blocks, cue settings after the timing
/// ("align:start position:10%"). Tags (<v Name>, <c.class>, <i>, <00:00:01.000>) are stripped.
pub fn parse_vtt(text: &str, path: &Path) -> Result<Vec<Cue>, SubtitleError> {
    let lines = lines(text);
    let err = |line: usize, reason: String| SubtitleError::Parse {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let first = lines.first().map(|l| l.trim_start()).unwrap_or("");
    if !first.starts_with("WEBVTT") {
        return Err(err(
            1,
            format!(
                "a WebVTT file must start with \"WEBVTT\", found {:?}",
                truncate(first, 40)
            ),
        ));
    }
    // Skip the header block.
    let mut i = 1;
    while i < lines.len() && !lines[i].trim().is_empty() {
        if lines[i].contains("-->") {
            // No blank line after the header: treat this as the first cue.
            break;
        }
        i += 1;
    }
    let mut cues = Vec::new();
    while i < lines.len() {
        let line = lines[i].trim();
        if line.is_empty() {
            i += 1;
            continue;
        }
        let word = line.split_whitespace().next().unwrap_or("");
        if !line.contains("-->") && matches!(word, "NOTE" | "STYLE" | "REGION") {
            while i < lines.len() && !lines[i].trim().is_empty() {
                i += 1;
            }
            continue;
        }
        let mut ident = None;
        let timing_at;
        if line.contains("-->") {
            timing_at = i;
        } else {
            ident = Some(line);
            match lines.get(i + 1) {
                Some(next) if next.contains("-->") => timing_at = i + 1,
                _ => {
                    return Err(err(
                        i + 2,
                        format!(
                            "cue {:?} has no timing line \"00:01.000 --> 00:02.000\"",
                            truncate(line, 40)
                        ),
                    ))
                }
            }
        }
        let (start, end) =
            parse_timing(lines[timing_at], true).map_err(|r| err(timing_at + 1, r))?;
        let mut text_lines = Vec::new();
        let mut j = timing_at + 1;
        while j < lines.len() && !lines[j].trim().is_empty() {
            if lines[j].contains("-->") && parse_timing(lines[j], true).is_ok() {
                break;
            }
            text_lines.push(lines[j].trim_end());
            j += 1;
        }
        let index = ident
            .and_then(|s| s.parse::<u32>().ok())
            .unwrap_or(cues.len() as u32 + 1);
        cues.push(Cue {
            index,
            start,
            end,
            text: clean_text(&text_lines),
        });
        i = j;
    }
    cues.sort_by(|a, b| a.start.total_cmp(&b.start));
    Ok(cues)
}

fn truncate(s: &str, n: usize) -> String {
    if s.chars().count() <= n {
        s.to_string()
    } else {
        let mut t: String = s.chars().take(n).collect();
        t.push_str("...");
        t
    }
}

/// "start --> end [settings]" -> seconds. `vtt` allows trailing cue settings; SRT allows its
/// "X1:... Y1:..." position suffix.
fn parse_timing(line: &str, vtt: bool) -> Result<(f64, f64), String> {
    let (a, b) = line.split_once("-->").ok_or_else(|| {
        format!(
            "expected \"start --> end\", found {:?}",
            truncate(line.trim(), 60)
        )
    })?;
    let mut rest = b.split_whitespace();
    let end_text = rest
        .next()
        .ok_or_else(|| "the timing line has no end time".to_string())?;
    if let Some(extra) = rest.next() {
        let srt_position = ["X1:", "X2:", "Y1:", "Y2:"]
            .iter()
            .any(|p| extra.starts_with(p));
        if !vtt && !srt_position {
            return Err(format!("unexpected text {extra:?} after the end time"));
        }
    }
    let start = parse_timestamp(a.trim()).map_err(|r| format!("start time {:?}: {r}", a.trim()))?;
    let end = parse_timestamp(end_text).map_err(|r| format!("end time {end_text:?}: {r}"))?;
    if end < start {
        return Err(format!(
            "the cue ends ({end_text}) before it starts ({})",
            a.trim()
        ));
    }
    Ok((start, end))
}

/// A subtitle timestamp in seconds: "hh:mm:ss,mmm", "hh:mm:ss.mmm", "mm:ss.mmm", "m:ss.s",
/// "hh:mm:ss" (no fraction), 1 to 3 fraction digits (more are rounded). Minutes and seconds
/// after the first field must be below 60.
pub fn parse_timestamp(s: &str) -> Result<f64, String> {
    let s = s.trim();
    if s.is_empty() {
        return Err("empty timestamp".into());
    }
    let (clock, frac) = match s.rfind([',', '.']) {
        Some(p) => (&s[..p], Some(&s[p + 1..])),
        None => (s, None),
    };
    let fields: Vec<&str> = clock.split(':').collect();
    if fields.len() < 2 || fields.len() > 3 {
        return Err("expected hh:mm:ss,mmm or mm:ss.mmm".into());
    }
    let mut total = 0.0;
    for (k, f) in fields.iter().enumerate() {
        if f.is_empty() || f.len() > 4 || !f.bytes().all(|b| b.is_ascii_digit()) {
            return Err(format!(
                "{f:?} is not a number of hours, minutes or seconds"
            ));
        }
        let v: u32 = f.parse().map_err(|_| format!("{f:?} is not a number"))?;
        if k > 0 && v >= 60 {
            return Err(format!("{v} is not below 60"));
        }
        total = total * 60.0 + v as f64;
    }
    if let Some(frac) = frac {
        if frac.is_empty() || frac.len() > 9 || !frac.bytes().all(|b| b.is_ascii_digit()) {
            return Err(format!("{frac:?} is not a fraction of a second"));
        }
        let v: u64 = frac
            .parse()
            .map_err(|_| format!("{frac:?} is not a number"))?;
        total += v as f64 / 10f64.powi(frac.len() as i32);
    }
    // Round to the microsecond so "0.1" etc. compare cleanly.
    Ok((total * 1e6).round() / 1e6)
}

/// Strip tags, decode entities, collapse inner whitespace; keep line breaks.
fn clean_text(lines: &[&str]) -> String {
    let out: Vec<String> = lines
        .iter()
        .map(|l| {
            decode_entities(&strip_tags(l))
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ")
        })
        .filter(|l| !l.is_empty())
        .collect();
    out.join("\n")
}

/// Remove `<...>` tags whose content looks like a tag (letter, '/', or a timestamp digit) and
/// ASS override blocks `{\...}`; a lone '<' in prose stays.
fn strip_tags(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut rest = line;
    while let Some(c) = rest.chars().next() {
        if c == '<' {
            if let Some(close) = rest.find('>') {
                let inner = &rest[1..close];
                let looks_tag = inner
                    .chars()
                    .next()
                    .is_some_and(|f| f.is_ascii_alphanumeric() || f == '/')
                    && !inner.contains('<');
                if looks_tag {
                    rest = &rest[close + 1..];
                    continue;
                }
            }
        } else if c == '{' && rest[1..].starts_with('\\') {
            if let Some(close) = rest.find('}') {
                rest = &rest[close + 1..];
                continue;
            }
        }
        out.push(c);
        rest = &rest[c.len_utf8()..];
    }
    out
}

fn decode_entities(s: &str) -> String {
    if !s.contains('&') {
        return s.to_string();
    }
    s.replace("&nbsp;", " ")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&#39;", "'")
        .replace("&#123;", "{")
        .replace("&lrm;", "")
        .replace("&rlm;", "")
        .replace("&amp;", "&")
}

/// Write cues as SRT (numbered 1.. in the given order, "hh:mm:ss,mmm"). Text that would read
/// back as markup is escaped ("-->" as "--&gt;", "&" and "<" as entities), so that parsing the
/// result gives the same cues.
pub fn to_srt(cues: &[Cue]) -> String {
    let mut s = String::new();
    for (k, c) in cues.iter().enumerate() {
        let text = c
            .text
            .replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('{', "&#123;")
            .replace("-->", "--&gt;");
        let _ = write!(
            s,
            "{}\n{} --> {}\n{}\n\n",
            k + 1,
            srt_time(c.start),
            srt_time(c.end),
            text
        );
    }
    s
}

/// Seconds as "hh:mm:ss,mmm".
pub fn srt_time(t: f64) -> String {
    let ms = (t.max(0.0) * 1000.0).round() as u64;
    format!(
        "{:02}:{:02}:{:02},{:03}",
        ms / 3_600_000,
        ms / 60_000 % 60,
        ms / 1000 % 60,
        ms % 1000
    )
}

/// Positions (into `cues`) of the cues active at `t`, widened by `window` seconds.
pub fn cues_at(cues: &[Cue], t: f64, window: f64) -> Vec<usize> {
    cues.iter()
        .enumerate()
        .filter(|(_, c)| c.active_at(t, window))
        .map(|(k, _)| k)
        .collect()
}

/// For each timestamp, the positions of the cues active around it (see [`cues_at`]).
pub fn frame_cue_map(cues: &[Cue], timestamps: &[f64], window: f64) -> Vec<Vec<usize>> {
    timestamps
        .iter()
        .map(|&t| cues_at(cues, t, window))
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn timestamps() {
        assert_eq!(parse_timestamp("00:00:01,500"), Ok(1.5));
        assert_eq!(parse_timestamp("00:00:01.500"), Ok(1.5));
        assert_eq!(parse_timestamp("1:02.5"), Ok(62.5));
        assert_eq!(parse_timestamp("01:00:00"), Ok(3600.0));
        assert!(parse_timestamp("00:61:00,000").is_err());
        assert!(parse_timestamp("ab:00:00,000").is_err());
        assert!(parse_timestamp("12").is_err());
        assert_eq!(srt_time(3723.0456), "01:02:03,046");
    }

    #[test]
    fn tags_are_stripped_but_prose_kept() {
        assert_eq!(strip_tags("<i>a</i> <font color=\"#fff\">b</font>"), "a b");
        assert_eq!(strip_tags("{\\an8}top"), "top");
        assert_eq!(strip_tags("1 < 2 and 3 > 2"), "1 < 2 and 3 > 2");
    }
}
