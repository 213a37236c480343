//! Running the real `colmap` binary (feature extraction, matching, mapping) on a folder of
//! frames: checks before it starts, its log streamed into a [`Progress`], cancel that kills the
//! whole process group, and errors a user can act on. Not reading models (that is `io::colmap`).
//!
//! All work happens in a hidden temporary folder beside the output; only a complete run is
//! renamed to the output folder, which then holds `database.db`, `colmap.log`, `sparse/N/` and
//! `reconstruct.json` (the chosen model and counts). A cancelled or failed run leaves no output
//! folder (a failed run leaves its log as `<output>.failed.log`).

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use crate::progress::Progress;
use crate::scene::CameraModel;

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
    pub matcher: MatcherChoice,
    /// `--SequentialMatching.overlap`.
    pub sequential_overlap: u32,
    /// `Auto` matches exhaustively when there are fewer images than this.
    pub exhaustive_below: usize,
}

impl Default for ColmapSettings {
    fn default() -> Self {
        Self {
            colmap: PathBuf::from("colmap"),
            camera_model: CameraModel::SimpleRadial.name().to_string(),
            use_gpu: false,
            max_image_size: 1600,
            matcher: MatcherChoice::Auto,
            sequential_overlap: 10,
            exhaustive_below: 30,
        }
    }
}

impl ColmapSettings {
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
    #[error("COLMAP wrote a model in {path} that cannot be read: {reason}")]
    BadModel { path: PathBuf, reason: String },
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
    pub timings: Vec<StageTiming>,
    pub settings: ColmapSettings,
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

/// Run COLMAP on `images_dir` and put the result in `out_dir` (replaced only when the run
/// succeeds). Blocks; cancel through `progress` (checked several times a second).
pub fn reconstruct(
    images_dir: &Path,
    out_dir: &Path,
    settings: &ColmapSettings,
    progress: &Progress,
) -> Result<ReconstructOutput, ReconstructError> {
    progress.stage("checking images");
    let images = check_images(images_dir)?;
    let n = images.len();
    let images_dir = std::path::absolute(images_dir).map_err(io_err(images_dir))?;
    let out_name = out_dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "colmap".into());
    let parent = match out_dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io_err(&parent))?;
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let work = parent.join(format!(
        ".{out_name}.partial-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(work.join("sparse")).map_err(io_err(&work))?;
    let failed_log = parent.join(format!("{out_name}.failed.log"));
    let result = run_in(&images_dir, n, &work, out_dir, settings, progress);
    match &result {
        Ok(_) => {
            let _ = std::fs::remove_file(&failed_log);
        }
        Err(e) => {
            if !matches!(e, ReconstructError::Cancelled) {
                let _ = std::fs::copy(work.join("colmap.log"), &failed_log);
            }
            let _ = std::fs::remove_dir_all(&work);
        }
    }
    result
}

fn run_in(
    images_dir: &Path,
    n: usize,
    work: &Path,
    out_dir: &Path,
    settings: &ColmapSettings,
    progress: &Progress,
) -> Result<ReconstructOutput, ReconstructError> {
    let log_path = work.join("colmap.log");
    let mut log = std::fs::File::create(&log_path).map_err(io_err(&log_path))?;
    let db = work.join("database.db");
    let gpu = if settings.use_gpu { "1" } else { "0" };
    let mut timings = Vec::new();
    let mut runner = StageRunner {
        settings,
        progress,
        log: &mut log,
        tail: Vec::new(),
    };

    // 1. features
    let mut extract = vec![
        "feature_extractor".into(),
        "--database_path".into(),
        db.display().to_string(),
        "--image_path".into(),
        images_dir.display().to_string(),
        "--ImageReader.single_camera".into(),
        "1".into(),
        "--ImageReader.camera_model".into(),
        settings.camera_model.clone(),
        "--SiftExtraction.use_gpu".into(),
        gpu.into(),
        "--SiftExtraction.max_image_size".into(),
        settings.max_image_size.to_string(),
    ];
    if !settings.use_gpu {
        extract.push("--SiftExtraction.num_threads".into());
        extract.push("-1".into());
    }
    progress.stage(format!("feature extraction 0/{n}"));
    let t = Instant::now();
    let status = runner.run("feature extraction", &extract, |line, p| {
        if let Some((i, total)) = parse_bracket_count(line, "Processed file [") {
            p.stage(format!("feature extraction {i}/{total}"));
            p.set_done(i, total);
        }
    })?;
    runner.check_status("feature extraction", status)?;
    timings.push(StageTiming {
        stage: "feature extraction".into(),
        seconds: t.elapsed().as_secs_f64(),
    });

    // 2. matching
    let matcher = settings.effective_matcher(n);
    let mut matching = match matcher {
        MatcherChoice::Sequential | MatcherChoice::Auto => vec![
            "sequential_matcher".to_string(),
            "--SequentialMatching.overlap".into(),
            settings.sequential_overlap.to_string(),
        ],
        MatcherChoice::Exhaustive => vec!["exhaustive_matcher".to_string()],
    };
    matching.extend([
        "--database_path".into(),
        db.display().to_string(),
        "--SiftMatching.use_gpu".into(),
        gpu.into(),
    ]);
    progress.stage("matching");
    let t = Instant::now();
    let status = runner.run("matching", &matching, |line, p| {
        if let Some((i, total)) = parse_bracket_count(line, "Matching image [") {
            p.stage(format!("matching {i}/{total}"));
            p.set_done(i, total);
        } else if let Some((i, total)) = parse_bracket_count(line, "Matching block [") {
            p.stage(format!("matching block {i}/{total}"));
            p.set_done(i, total);
        }
    })?;
    runner.check_status("matching", status)?;
    timings.push(StageTiming {
        stage: "matching".into(),
        seconds: t.elapsed().as_secs_f64(),
    });

    // 3. mapping
    let sparse = work.join("sparse");
    let mapping = vec![
        "mapper".to_string(),
        "--database_path".into(),
        db.display().to_string(),
        "--image_path".into(),
        images_dir.display().to_string(),
        "--output_path".into(),
        sparse.display().to_string(),
    ];
    progress.stage("mapping");
    let t = Instant::now();
    let mut gave_up = false;
    let status = runner.run("mapping", &mapping, |line, p| {
        if line.contains("No good initial image pair found") {
            gave_up = true;
        }
        if let Some(k) = parse_registering(line) {
            p.stage(format!("mapping: registered {k} images"));
            p.set_done(k, n);
        }
    })?;
    let tail = runner.tail_text();
    let models = list_models(&sparse)?;
    if models.is_empty() {
        let reason = if gave_up {
            "\"No good initial image pair found\": no two images share enough well-spread matches"
                .to_string()
        } else if status.success() {
            "it finished without writing a model".to_string()
        } else {
            format!(
                "it stopped with {} without writing a model",
                describe_status(status)
            )
        };
        return Err(ReconstructError::MapperGaveUp {
            dir: images_dir.to_path_buf(),
            images: n,
            max_image_size: settings.max_image_size,
            reason,
            log_tail: tail,
        });
    }
    runner.check_status("mapping", status)?;
    timings.push(StageTiming {
        stage: "mapping".into(),
        seconds: t.elapsed().as_secs_f64(),
    });

    // 4. the largest model: most registered images, then most points
    let mut best: Option<(PathBuf, u64, u64)> = None;
    for m in &models {
        let (imgs, pts) = model_counts(m)?;
        if best
            .as_ref()
            .is_none_or(|(_, bi, bp)| (imgs, pts) > (*bi, *bp))
        {
            best = Some((m.clone(), imgs, pts));
        }
    }
    let Some((best_dir, registered_images, points)) = best else {
        return Err(ReconstructError::BadModel {
            path: sparse,
            reason: "no model".into(),
        });
    };
    // The whole model must read back (the headers alone may look fine).
    crate::io::colmap::read_model(&best_dir).map_err(|e| ReconstructError::BadModel {
        path: best_dir.clone(),
        reason: e.to_string(),
    })?;
    let rel = best_dir
        .strip_prefix(work)
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| best_dir.clone());
    progress.check().map_err(|_| ReconstructError::Cancelled)?;

    let output = ReconstructOutput {
        dir: out_dir.to_path_buf(),
        model_dir: out_dir.join(rel),
        input_images: n,
        registered_images,
        points,
        models: models.len(),
        matcher,
        timings,
        settings: settings.clone(),
    };
    let summary = work.join("reconstruct.json");
    let text = serde_json::to_string_pretty(&output).map_err(|e| ReconstructError::Io {
        path: summary.clone(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(&summary, text).map_err(io_err(&summary))?;
    drop(log);
    if out_dir.exists() {
        std::fs::remove_dir_all(out_dir).map_err(io_err(out_dir))?;
    }
    std::fs::rename(work, out_dir).map_err(io_err(out_dir))?;
    progress.stage(format!(
        "done: {registered_images}/{n} images, {points} points"
    ));
    progress.set_fraction(1.0);
    Ok(output)
}

/// Read back `reconstruct.json` of a finished run (its presence marks a complete output).
pub fn read_output(dir: &Path) -> Result<ReconstructOutput, ReconstructError> {
    let path = dir.join("reconstruct.json");
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    serde_json::from_str(&text).map_err(|e| ReconstructError::BadModel {
        path,
        reason: e.to_string(),
    })
}

struct StageRunner<'a> {
    settings: &'a ColmapSettings,
    progress: &'a Progress,
    log: &'a mut std::fs::File,
    tail: Vec<String>,
}

impl StageRunner<'_> {
    fn tail_text(&self) -> String {
        self.tail.join("\n")
    }

    fn check_status(
        &self,
        stage: &'static str,
        status: ExitStatus,
    ) -> Result<(), ReconstructError> {
        if status.success() {
            Ok(())
        } else {
            Err(ReconstructError::Failed {
                stage,
                status: describe_status(status),
                log_tail: self.tail_text(),
            })
        }
    }

    /// Run one COLMAP subcommand, feeding each log line to `on_line`; cancel kills its group.
    fn run(
        &mut self,
        stage: &'static str,
        args: &[String],
        mut on_line: impl FnMut(&str, &Progress),
    ) -> Result<ExitStatus, ReconstructError> {
        use std::io::Write;
        self.progress
            .check()
            .map_err(|_| ReconstructError::Cancelled)?;
        let program = &self.settings.colmap;
        let _ = writeln!(self.log, "$ {} {}", program.display(), args.join(" "));
        let mut cmd = Command::new(program);
        cmd.args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .env("QT_QPA_PLATFORM", "offscreen");
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            cmd.process_group(0);
        }
        let mut child = cmd.spawn().map_err(|source| match source.kind() {
            std::io::ErrorKind::NotFound => ReconstructError::ColmapMissing {
                program: program.clone(),
            },
            _ => ReconstructError::Spawn {
                program: program.clone(),
                source,
            },
        })?;
        let (tx, rx) = mpsc::channel::<String>();
        if let Some(out) = child.stdout.take() {
            spawn_reader(out, tx.clone());
        }
        if let Some(err) = child.stderr.take() {
            spawn_reader(err, tx.clone());
        }
        drop(tx);
        let mut exited: Option<(ExitStatus, Instant)> = None;
        loop {
            match rx.recv_timeout(Duration::from_millis(50)) {
                Ok(line) => {
                    let _ = writeln!(self.log, "{line}");
                    if !line.trim().is_empty() {
                        self.tail.push(line.clone());
                        if self.tail.len() > LOG_TAIL_LINES {
                            self.tail.remove(0);
                        }
                    }
                    on_line(&line, self.progress);
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            if self.progress.is_cancelled() {
                kill_group(&mut child);
                let _ = writeln!(self.log, "cancelled during {stage}");
                return Err(ReconstructError::Cancelled);
            }
            match exited {
                None => {
                    if let Ok(Some(status)) = child.try_wait() {
                        exited = Some((status, Instant::now()));
                    }
                }
                // A grandchild still holding the pipes must not keep us waiting.
                Some((_, at)) if at.elapsed() > Duration::from_secs(2) => break,
                Some(_) => {}
            }
        }
        let status = match exited {
            Some((s, _)) => s,
            None => child.wait().map_err(|source| ReconstructError::Spawn {
                program: program.clone(),
                source,
            })?,
        };
        let _ = writeln!(self.log, "[{stage}: {}]", describe_status(status));
        Ok(status)
    }
}

fn spawn_reader(stream: impl Read + Send + 'static, tx: mpsc::Sender<String>) {
    std::thread::spawn(move || {
        let mut reader = BufReader::new(stream);
        let mut buf = Vec::new();
        loop {
            buf.clear();
            match reader.read_until(b'\n', &mut buf) {
                Ok(0) | Err(_) => break,
                Ok(_) => {
                    let line = String::from_utf8_lossy(&buf)
                        .trim_end_matches(['\r', '\n'])
                        .to_string();
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            }
        }
    });
}

/// SIGTERM to the child's whole process group, SIGKILL after 2 s if anything is left; reaps the child.
fn kill_group(child: &mut Child) {
    let pgid = child.id();
    let signal = |sig: &str| {
        let _ = Command::new("kill")
            .args([sig, "--", &format!("-{pgid}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    };
    signal("-TERM");
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut reaped = false;
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            reaped = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // The group may still have members even when the leader is gone.
    signal("-KILL");
    if !reaped {
        let _ = child.kill();
        let _ = child.wait();
    }
}

fn describe_status(status: ExitStatus) -> String {
    if let Some(code) = status.code() {
        return format!("exit code {code}");
    }
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if let Some(sig) = status.signal() {
            return format!("killed by signal {sig}");
        }
    }
    "abnormal exit".into()
}

/// "Processed file [3/8]" -> (3, 8); also "Matching block [1/4, 2/4]" -> (1, 4).
fn parse_bracket_count(line: &str, prefix: &str) -> Option<(usize, usize)> {
    let rest = line.trim_start().strip_prefix(prefix)?;
    let inner = rest.split([']', ',']).next()?;
    let (i, n) = inner.split_once('/')?;
    Some((i.trim().parse().ok()?, n.trim().parse().ok()?))
}

/// "Registering image #4 (3)" -> 3 (images registered once this one is).
fn parse_registering(line: &str) -> Option<usize> {
    let rest = line.trim_start().strip_prefix("Registering image #")?;
    let open = rest.find('(')?;
    let close = rest[open..].find(')')? + open;
    rest[open + 1..close].trim().parse().ok()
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
