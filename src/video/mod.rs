//! Video input through the system ffmpeg/ffprobe: frame extraction (upright, exact timestamps,
//! also for variable frame rates), embedded subtitle streams to SRT, and importing a folder of
//! images as frames, with the frames section of tour.toml (`FrameSettings`). Probing and track
//! choice are in `probe`; parsing subtitles in `subtitles`.

mod probe;

pub use probe::{
    audio_streams, canonical_language, choose_subtitle_stream, describe_tracks, file_url,
    language_matches, probe, AudioStream, SubtitleStream, TrackChoice, VideoInfo,
};

use std::collections::VecDeque;
use std::ffi::OsString;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::io::atomic::{write_bytes_atomic, AtomicWriteError};
use crate::progress::{Cancelled, Progress};

/// Errors of ffmpeg calls and frame import.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    #[error("{tool} not found: install it with `apt-get install ffmpeg`")]
    ToolNotFound { tool: &'static str },
    #[error("cannot start {tool}: {source}")]
    Spawn {
        tool: PathBuf,
        source: std::io::Error,
    },
    #[error("{tool} failed on {input} ({status}):\n{stderr_tail}")]
    Failed {
        tool: &'static str,
        input: PathBuf,
        status: String,
        stderr_tail: String,
    },
    #[error("ffprobe output for {input} is not what was expected: {reason}")]
    Probe { input: PathBuf, reason: String },
    #[error("{input} has no video stream")]
    NoVideoStream { input: PathBuf },
    #[error(
        "{input}: subtitle stream #{stream} is {codec}, an image format that cannot become text"
    )]
    BitmapSubtitles {
        input: PathBuf,
        stream: u32,
        codec: String,
    },
    #[error("{input}: there is no {asked}; its subtitle tracks: {available}")]
    NoSuchSubtitleTrack {
        input: PathBuf,
        asked: String,
        available: String,
    },
    #[error("ffmpeg wrote no frames from {input}:\n{stderr_tail}")]
    NoFrames { input: PathBuf, stderr_tail: String },
    #[error("{dir} holds no images")]
    NoImages { dir: PathBuf },
    #[error("cannot read image {path}: {reason}")]
    Image { path: PathBuf, reason: String },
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
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

/// The ffmpeg and ffprobe executables found on PATH.
#[derive(Debug, Clone, PartialEq)]
pub struct Ffmpeg {
    pub ffmpeg: PathBuf,
    pub ffprobe: PathBuf,
}

impl Ffmpeg {
    /// Find both tools on PATH.
    pub fn locate() -> Result<Self, VideoError> {
        Self::locate_in(&std::env::var_os("PATH").unwrap_or_default())
    }

    /// Find both tools in a PATH-style list of folders.
    pub fn locate_in(path: &std::ffi::OsStr) -> Result<Self, VideoError> {
        let find = |tool: &'static str| {
            std::env::split_paths(path)
                .map(|d| d.join(tool))
                .find(|p| is_executable(p))
                .ok_or(VideoError::ToolNotFound { tool })
        };
        Ok(Ffmpeg {
            ffmpeg: find("ffmpeg")?,
            ffprobe: find("ffprobe")?,
        })
    }
}

fn is_executable(p: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::metadata(p).is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    }
    #[cfg(not(unix))]
    {
        p.is_file()
    }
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

/// One extracted frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameInfo {
    /// 1-based frame number, as in the file name.
    pub number: u32,
    /// File name inside frames/ ("000001.jpg").
    pub file: String,
    /// Seconds on the video's timeline (0 = the container's start, as players and subtitles).
    pub timestamp: f64,
    /// Video: the frame's raw presentation time (pts * time_base, seconds).
    /// Frames folder: None.
    #[serde(default)]
    pub pts_time: Option<f64>,
    /// Frames folder: the source image's file name. Video: None.
    #[serde(default)]
    pub source: Option<String>,
    pub width: u32,
    pub height: u32,
}

/// Where the frames came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FramesSource {
    Video {
        path: PathBuf,
        start_time: f64,
        video_start_time: f64,
        duration: f64,
        frame_rate: f64,
        /// Clockwise degrees the stored picture was turned to make the frames upright.
        #[serde(default)]
        rotation_cw: u32,
    },
    Images {
        dir: PathBuf,
        fps: f64,
    },
}

/// frames.json: every frame with its timestamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramesIndex {
    pub source: FramesSource,
    pub settings: FrameSettings,
    pub frames: Vec<FrameInfo>,
}

impl FramesIndex {
    pub fn timestamps(&self) -> Vec<f64> {
        self.frames.iter().map(|f| f.timestamp).collect()
    }
}

/// Keeps the last lines of a tool's stderr for error messages.
#[derive(Debug, Default)]
struct Tail {
    lines: VecDeque<String>,
}

impl Tail {
    const KEEP: usize = 15;
    fn push(&mut self, line: &str) {
        if self.lines.len() == Self::KEEP {
            self.lines.pop_front();
        }
        self.lines.push_back(line.to_string());
    }
    fn text(&self) -> String {
        self.lines.iter().cloned().collect::<Vec<_>>().join("\n")
    }
}

/// Start a tool with stderr piped; stdout piped only when the caller reads it (an unread
/// pipe could fill up and stall the tool).
fn spawn(tool: &Path, args: &[OsString], read_stdout: bool) -> Result<Child, VideoError> {
    Command::new(tool)
        .args(args)
        .stdin(Stdio::null())
        .stdout(if read_stdout {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|source| VideoError::Spawn {
            tool: tool.to_path_buf(),
            source,
        })
}

pub(crate) fn last_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join("\n")
}

/// The ffmpeg scale filter that fits the frame into max_side x max_side, never upscaling.
fn scale_filter(max_side: u32) -> String {
    format!("scale='min({max_side},iw)':'min({max_side},ih)':force_original_aspect_ratio=decrease")
}

/// The select filter expression for the sampling settings. fps: the first frame in every
/// 1/fps-long bin counted from the video stream's start (real frames, real timestamps, unlike
/// the fps filter, which retimes); every: frames 0, k, 2k, ...
fn select_expr(settings: &FrameSettings, video_start: f64) -> String {
    match settings.every {
        Some(k) => format!("not(mod(n,{k}))"),
        None => {
            let f = settings.fps;
            let bin = |v: &str| format!("floor(({v}-({video_start}))*{f}+1e-6)");
            format!(
                "isnan(prev_selected_t)+gte({},{}+1)",
                bin("t"),
                bin("prev_selected_t")
            )
        }
    }
}

/// A sibling temp folder for building `target`, removed if it already exists.
fn temp_sibling(target: &Path) -> Result<PathBuf, VideoError> {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = target.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|source| VideoError::Write {
            path: tmp.clone(),
            source,
        })?;
    }
    std::fs::create_dir_all(&tmp).map_err(|source| VideoError::Write {
        path: tmp.clone(),
        source,
    })?;
    Ok(tmp)
}

/// Put a finished temp folder in place of `target` and write the index next to it.
fn install_frames(
    tmp: &Path,
    target: &Path,
    index_path: &Path,
    index: &FramesIndex,
) -> Result<(), VideoError> {
    let werr = |path: &Path| {
        let path = path.to_path_buf();
        move |source| VideoError::Write { path, source }
    };
    // The index goes first so that a crash in between leaves no index that names old frames.
    if index_path.exists() {
        std::fs::remove_file(index_path).map_err(werr(index_path))?;
    }
    if target.exists() {
        let old = target.with_file_name(format!(".frames.old{}", std::process::id()));
        std::fs::rename(target, &old).map_err(werr(target))?;
        std::fs::remove_dir_all(&old).map_err(werr(&old))?;
    }
    std::fs::rename(tmp, target).map_err(werr(target))?;
    let text = serde_json::to_string_pretty(index).map_err(|e| VideoError::Write {
        path: index_path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })?;
    write_bytes_atomic(index_path, text.as_bytes())?;
    Ok(())
}

/// Extract frames from `video` into `frames_dir` (000001.jpg, ...) and write `index_path`
/// (frames.json). Works in a temp folder that replaces `frames_dir` only when complete;
/// cancelling kills ffmpeg and removes the temp folder.
pub fn extract_frames(
    tools: &Ffmpeg,
    video: &Path,
    frames_dir: &Path,
    index_path: &Path,
    settings: &FrameSettings,
    progress: &Progress,
) -> Result<FramesIndex, VideoError> {
    progress.stage("probing video");
    let info = probe(tools, video)?;
    let tmp = temp_sibling(frames_dir)?;
    let result = extract_into(tools, video, &info, &tmp, settings, progress);
    match result {
        Ok(frames) => {
            let index = FramesIndex {
                source: FramesSource::Video {
                    path: video.to_path_buf(),
                    start_time: info.start_time,
                    video_start_time: info.video_start_time,
                    duration: info.duration,
                    frame_rate: info.frame_rate,
                    rotation_cw: info.rotation_cw,
                },
                settings: settings.clone(),
                frames,
            };
            if let Err(e) = install_frames(&tmp, frames_dir, index_path, &index) {
                let _ = std::fs::remove_dir_all(&tmp);
                return Err(e);
            }
            progress.set_fraction(1.0);
            Ok(index)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            Err(e)
        }
    }
}

fn extract_into(
    tools: &Ffmpeg,
    video: &Path,
    info: &VideoInfo,
    tmp: &Path,
    settings: &FrameSettings,
    progress: &Progress,
) -> Result<Vec<FrameInfo>, VideoError> {
    progress.stage("extracting frames");
    let expected = match settings.every {
        Some(k) => info.frame_count.map(|n| n.div_ceil(k as u64) as usize),
        None => (info.duration > 0.0).then(|| (info.duration * settings.fps).ceil() as usize),
    }
    .unwrap_or(0);
    let filter = format!(
        "select='{}',{},showinfo",
        select_expr(settings, info.video_start_time),
        scale_filter(settings.max_side)
    );
    // JPEG quality 1..100 -> ffmpeg's mjpeg qscale 31..2.
    let q = 2 + ((100 - settings.jpeg_quality.min(100) as u32) * 29) / 99;
    let args: Vec<OsString> = vec![
        "-hide_banner".into(),
        "-nostdin".into(),
        "-nostats".into(),
        "-loglevel".into(),
        "info".into(),
        // Keep the file's own timestamps so a non-zero start_time is seen (and subtracted below).
        "-copyts".into(),
        // Turn the picture as its display matrix says (phone videos: portrait), before the
        // select/scale filters; ffmpeg's default, said explicitly since frames must be upright.
        "-autorotate".into(),
        "1".into(),
        "-i".into(),
        file_url(video),
        "-map".into(),
        format!("0:{}", info.video_stream).into(),
        "-vf".into(),
        filter.into(),
        "-fps_mode".into(),
        "passthrough".into(),
        "-q:v".into(),
        q.to_string().into(),
        "-f".into(),
        "image2".into(),
        image2_pattern(tmp),
    ];
    let mut child = spawn(&tools.ffmpeg, &args, false)?;
    let stderr = child.stderr.take();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        if let Some(stderr) = stderr {
            for line in BufReader::new(stderr).split(b'\n').map_while(Result::ok) {
                // ffmpeg ends progress lines with '\r'; keep the text after the last one.
                let s = String::from_utf8_lossy(&line);
                let s = s.rsplit('\r').next().unwrap_or("").to_string();
                if tx.send(s).is_err() {
                    break;
                }
            }
        }
    });
    let mut tail = Tail::default();
    let mut time_base: Option<(i64, i64)> = None;
    let mut pts: Vec<f64> = Vec::new();
    let cancelled = loop {
        if progress.is_cancelled() {
            break true;
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(line) => {
                if let Some(tb) = parse_config_time_base(&line) {
                    time_base.get_or_insert(tb);
                } else if let Some((p, pt)) = parse_showinfo_pts(&line) {
                    let t = match time_base {
                        Some((num, den)) if den != 0 => p as f64 * num as f64 / den as f64,
                        _ => pt,
                    };
                    pts.push(t);
                    if expected > 0 {
                        progress.set_done(pts.len().min(expected), expected);
                    }
                } else if !line.contains("Parsed_showinfo") {
                    tail.push(&line);
                }
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break false,
        }
    };
    if cancelled {
        let _ = child.kill();
        let _ = child.wait();
        let _ = reader.join();
        return Err(Cancelled.into());
    }
    let _ = reader.join();
    let status = child.wait().map_err(|source| VideoError::Spawn {
        tool: tools.ffmpeg.clone(),
        source,
    })?;
    if !status.success() {
        return Err(VideoError::Failed {
            tool: "ffmpeg",
            input: video.to_path_buf(),
            status: status.to_string(),
            stderr_tail: tail.text(),
        });
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(tmp)
        .map_err(|source| VideoError::Read {
            path: tmp.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "jpg"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(VideoError::NoFrames {
            input: video.to_path_buf(),
            stderr_tail: tail.text(),
        });
    }
    if files.len() != pts.len() {
        return Err(VideoError::Failed {
            tool: "ffmpeg",
            input: video.to_path_buf(),
            status: format!(
                "wrote {} frames but reported {} timestamps",
                files.len(),
                pts.len()
            ),
            stderr_tail: tail.text(),
        });
    }
    let mut frames = Vec::with_capacity(files.len());
    for (k, (file, pt)) in files.iter().zip(&pts).enumerate() {
        let (width, height) = image::image_dimensions(file).map_err(|e| VideoError::Image {
            path: file.clone(),
            reason: e.to_string(),
        })?;
        let timestamp = ((pt - info.start_time) * 1e6).round() / 1e6;
        frames.push(FrameInfo {
            number: k as u32 + 1,
            file: file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            timestamp,
            pts_time: Some(*pt),
            source: None,
            width,
            height,
        });
    }
    Ok(frames)
}

/// The image2 output pattern `DIR/%06d.jpg` as a `file:` URL, with any `%` in DIR doubled so
/// that ffmpeg does not read it as a number placeholder.
fn image2_pattern(dir: &Path) -> OsString {
    image2_pattern_in(dir, "%06d.jpg")
}

/// An ffmpeg image2 pattern (`pattern`, e.g. "%06d.jpg") inside `dir` as a `file:` URL, with
/// any '%' of the folder's name escaped.
pub(crate) fn image2_pattern_in(dir: &Path, pattern: &str) -> OsString {
    #[cfg(unix)]
    let dir: OsString = {
        use std::os::unix::ffi::{OsStrExt, OsStringExt};
        let mut bytes = Vec::new();
        for &b in dir.as_os_str().as_bytes() {
            bytes.push(b);
            if b == b'%' {
                bytes.push(b'%');
            }
        }
        OsString::from_vec(bytes)
    };
    #[cfg(not(unix))]
    let dir: OsString = dir.to_string_lossy().replace('%', "%%").into();
    file_url(&Path::new(&dir).join(pattern))
}

/// "config in time_base: 1/16384, frame_rate: 2/1" (showinfo, once) -> (1, 16384).
fn parse_config_time_base(line: &str) -> Option<(i64, i64)> {
    let rest = line.split("config in time_base:").nth(1)?;
    let tb = rest.split(',').next()?.trim();
    let (a, b) = tb.split_once('/')?;
    Some((a.trim().parse().ok()?, b.trim().parse().ok()?))
}

/// A showinfo frame line "... n:   3 pts:  49152 pts_time:3 ..." -> (pts, pts_time).
fn parse_showinfo_pts(line: &str) -> Option<(i64, f64)> {
    if !line.contains("Parsed_showinfo") {
        return None;
    }
    let field = |name: &str| -> Option<&str> {
        let at = line.find(name)? + name.len();
        line[at..].split_whitespace().next()
    };
    let pts: i64 = field(" pts:")?.parse().ok()?;
    let pts_time: f64 = field("pts_time:")?.parse().ok()?;
    Some((pts, pts_time))
}

/// Extract subtitle stream `stream` (ffprobe index) of `video` as SRT text. Times are on the
/// same timeline as frame timestamps (0 = the container's start).
pub fn extract_subtitle_stream(
    tools: &Ffmpeg,
    video: &Path,
    stream: u32,
    progress: &Progress,
) -> Result<String, VideoError> {
    progress.stage("extracting subtitles");
    let info = probe(tools, video)?;
    if let Some(s) = info.subtitle_streams.iter().find(|s| s.index == stream) {
        if !s.is_text() {
            return Err(VideoError::BitmapSubtitles {
                input: video.to_path_buf(),
                stream,
                codec: s.codec.clone(),
            });
        }
    }
    let args: Vec<OsString> = vec![
        "-hide_banner".into(),
        "-nostdin".into(),
        "-loglevel".into(),
        "error".into(),
        "-i".into(),
        file_url(video),
        "-map".into(),
        format!("0:{stream}").into(),
        "-c:s".into(),
        "srt".into(),
        "-f".into(),
        "srt".into(),
        "pipe:1".into(),
    ];
    let mut child = spawn(&tools.ffmpeg, &args, true)?;
    let mut stdout = child.stdout.take();
    let mut stderr = child.stderr.take();
    let err_reader = std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(e) = stderr.as_mut() {
            let _ = e.read_to_string(&mut s);
        }
        s
    });
    let out_reader = std::thread::spawn(move || {
        let mut b = Vec::new();
        if let Some(o) = stdout.as_mut() {
            let _ = o.read_to_end(&mut b);
        }
        b
    });
    let status = loop {
        if progress.is_cancelled() {
            let _ = child.kill();
            let _ = child.wait();
            return Err(Cancelled.into());
        }
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(source) => {
                return Err(VideoError::Spawn {
                    tool: tools.ffmpeg.clone(),
                    source,
                })
            }
        }
    };
    let err = err_reader.join().unwrap_or_default();
    let out = out_reader.join().unwrap_or_default();
    if !status.success() {
        return Err(VideoError::Failed {
            tool: "ffmpeg",
            input: video.to_path_buf(),
            status: status.to_string(),
            stderr_tail: last_lines(&err, Tail::KEEP),
        });
    }
    progress.set_fraction(1.0);
    Ok(String::from_utf8_lossy(&out).into_owned())
}

/// The images of a folder in natural file-name order ("2.jpg" before "10.jpg"), recognised by
/// content (a JPEG named .png is still a JPEG; text files and the like are left out).
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>, VideoError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| VideoError::Read {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .filter(|p| {
            image::ImageReader::open(p)
                .ok()
                .and_then(|r| r.with_guessed_format().ok())
                .is_some_and(|r| r.format().is_some())
        })
        .filter(|p| !is_depth_map(p))
        .collect();
    files.sort_by(|a, b| natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    if files.is_empty() {
        return Err(VideoError::NoImages {
            dir: dir.to_path_buf(),
        });
    }
    Ok(files)
}

/// Whether an image file is a depth map rather than a frame: a 16-bit single-channel image
/// (as an RGB-D folder's `NNNNN.png` beside its `NNNNN.jpg`). Reads the header only.
pub fn is_depth_map(path: &Path) -> bool {
    use image::ImageDecoder;
    image::ImageReader::open(path)
        .ok()
        .and_then(|r| r.with_guessed_format().ok())
        .and_then(|r| r.into_decoder().ok())
        .is_some_and(|d| d.color_type() == image::ColorType::L16)
}

/// Compare strings with digit runs as numbers.
pub fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    let key = |s: &str| -> Vec<(String, u128)> {
        let mut out = Vec::new();
        let mut text = String::new();
        let mut chars = s.chars().peekable();
        while let Some(c) = chars.next() {
            if c.is_ascii_digit() {
                let mut n = c.to_string();
                while let Some(d) = chars.peek().filter(|d| d.is_ascii_digit()) {
                    n.push(*d);
                    chars.next();
                }
                out.push((std::mem::take(&mut text), n.parse().unwrap_or(u128::MAX)));
            } else {
                text.push(c);
            }
        }
        out.push((text, 0));
        out
    };
    key(a).cmp(&key(b)).then_with(|| a.cmp(b))
}

/// Import a folder of images as frames: every image (or every k-th), scaled to max_side and
/// written as JPEG; timestamp = position in the folder / fps.
pub fn import_frames(
    images: &[PathBuf],
    frames_dir: &Path,
    index_path: &Path,
    settings: &FrameSettings,
    progress: &Progress,
) -> Result<FramesIndex, VideoError> {
    progress.stage("importing frames");
    let step = settings.every.unwrap_or(1).max(1) as usize;
    let picked: Vec<(usize, &PathBuf)> = images.iter().enumerate().step_by(step).collect();
    let tmp = temp_sibling(frames_dir)?;
    let done = AtomicUsize::new(0);
    let result: Result<Vec<FrameInfo>, VideoError> = picked
        .par_iter()
        .enumerate()
        .map(|(k, (pos, src))| {
            progress.check()?;
            let img = image::ImageReader::open(src)
                .map_err(|e| VideoError::Image {
                    path: src.to_path_buf(),
                    reason: e.to_string(),
                })?
                .with_guessed_format()
                .map_err(|e| VideoError::Image {
                    path: src.to_path_buf(),
                    reason: e.to_string(),
                })?
                .decode()
                .map_err(|e| VideoError::Image {
                    path: src.to_path_buf(),
                    reason: e.to_string(),
                })?;
            let (w, h) = (img.width(), img.height());
            let max = settings.max_side;
            let img = if w.max(h) > max {
                img.resize(max, max, image::imageops::FilterType::Triangle)
            } else {
                img
            };
            let rgb = img.to_rgb8();
            let file = format!("{:06}.jpg", k + 1);
            let out = tmp.join(&file);
            let mut bytes = Vec::new();
            let encoder = image::codecs::jpeg::JpegEncoder::new_with_quality(
                &mut bytes,
                settings.jpeg_quality,
            );
            rgb.write_with_encoder(encoder)
                .map_err(|e| VideoError::Image {
                    path: out.clone(),
                    reason: e.to_string(),
                })?;
            std::fs::write(&out, &bytes).map_err(|source| VideoError::Write {
                path: out.clone(),
                source,
            })?;
            progress.set_done(done.fetch_add(1, Ordering::Relaxed) + 1, picked.len());
            Ok(FrameInfo {
                number: k as u32 + 1,
                file,
                timestamp: ((*pos as f64 / settings.fps) * 1e6).round() / 1e6,
                pts_time: None,
                source: src.file_name().map(|n| n.to_string_lossy().into_owned()),
                width: rgb.width(),
                height: rgb.height(),
            })
        })
        .collect();
    let frames = match result {
        Ok(f) => f,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    let dir = images
        .first()
        .and_then(|p| p.parent())
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let index = FramesIndex {
        source: FramesSource::Images {
            dir,
            fps: settings.fps,
        },
        settings: settings.clone(),
        frames,
    };
    if let Err(e) = install_frames(&tmp, frames_dir, index_path, &index) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    Ok(index)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn showinfo_lines() {
        let l = "[Parsed_showinfo_2 @ 0x55] n:   3 pts:  49152 pts_time:3       pos:    81812 fmt:yuvj420p";
        assert_eq!(parse_showinfo_pts(l), Some((49152, 3.0)));
        assert_eq!(
            parse_config_time_base(
                "[Parsed_showinfo_1 @ 0x5] config in time_base: 1/16384, frame_rate: 2/1"
            ),
            Some((1, 16384))
        );
        assert_eq!(parse_showinfo_pts("frame=  1 fps=0"), None);
    }

    #[test]
    fn natural_order() {
        let mut v = vec!["10.jpg", "2.jpg", "1.jpg", "0002b.jpg"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(v, ["1.jpg", "2.jpg", "0002b.jpg", "10.jpg"]);
    }

    #[test]
    fn filters_and_patterns() {
        let s = FrameSettings {
            every: Some(5),
            ..FrameSettings::default()
        };
        assert_eq!(select_expr(&s, 0.0), "not(mod(n,5))");
        assert!(scale_filter(1000).contains("min(1000,iw)"));
        assert_eq!(
            image2_pattern(Path::new("t 100%/x")),
            OsString::from("file:t 100%%/x/%06d.jpg")
        );
    }
}
