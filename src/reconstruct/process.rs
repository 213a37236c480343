//! Running one reconstruction stage as a child process: its log streamed line by line into the
//! run's log file and a [`Progress`], cancel that kills the whole process group, and the parsers
//! for the progress lines COLMAP (binary or pycolmap) prints.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use super::{ReconstructError, LOG_TAIL_LINES};
use crate::progress::Progress;

/// One external program of a backend (the `colmap` binary, or pycolmap's Python running the
/// project's script): what to run before the stage's own arguments.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    pub program: PathBuf,
    /// Arguments before the stage's (the script path for pycolmap).
    pub leading_args: Vec<String>,
}

pub(super) struct StageRunner<'a> {
    pub program: Program,
    pub progress: &'a Progress,
    pub log: &'a mut std::fs::File,
    pub tail: Vec<String>,
}

impl StageRunner<'_> {
    pub fn tail_text(&self) -> String {
        self.tail.join("\n")
    }

    pub fn check_status(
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
    pub fn run(
        &mut self,
        stage: &'static str,
        args: &[String],
        mut on_line: impl FnMut(&str, &Progress),
    ) -> Result<ExitStatus, ReconstructError> {
        use std::io::Write;
        self.progress
            .check()
            .map_err(|_| ReconstructError::Cancelled)?;
        let program = &self.program.program;
        let _ = writeln!(
            self.log,
            "$ {} {}",
            program.display(),
            self.program
                .leading_args
                .iter()
                .chain(args)
                .cloned()
                .collect::<Vec<_>>()
                .join(" ")
        );
        let mut cmd = piped_command(program);
        cmd.args(&self.program.leading_args).args(args);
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

pub(super) fn spawn_reader(stream: impl Read + Send + 'static, tx: mpsc::Sender<String>) {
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
pub(super) fn kill_group(child: &mut Child) {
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

pub(super) fn describe_status(status: ExitStatus) -> String {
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

/// "Processed file [3/8]" -> (3, 8); also "Matching block [1/4, 2/4]" -> (1, 4). The prefix may
/// follow a glog header ("I1222 05:14:50 feature_extraction.cc:270] Processed file [3/8]").
pub(super) fn parse_bracket_count(line: &str, prefix: &str) -> Option<(usize, usize)> {
    let rest = &line[line.find(prefix)? + prefix.len()..];
    let inner = rest.split([']', ',']).next()?;
    let (i, n) = inner.split_once('/')?;
    Some((i.trim().parse().ok()?, n.trim().parse().ok()?))
}

/// "Registering image #4 (3)" -> 3 (images registered once this one is); COLMAP 3.9+ writes
/// "(num_reg_frames=3)" or "(num_reg_images=3)"; the pycolmap script "tourlabel-progress mapping
/// 3 N".
pub(super) fn parse_registering(line: &str) -> Option<usize> {
    if let Some(rest) = line
        .trim_start()
        .strip_prefix("tourlabel-progress mapping ")
    {
        return rest.split_whitespace().next()?.parse().ok();
    }
    parse_image_count(line, "Registering image #")
}

/// "Triangulating image #66 (3)" -> 3 (the point triangulator's count of images done).
pub(super) fn parse_triangulating(line: &str) -> Option<usize> {
    parse_image_count(line, "Triangulating image #")
}

/// The count in parentheses after `prefix`: "(3)", "(num_reg_frames=3)".
fn parse_image_count(line: &str, prefix: &str) -> Option<usize> {
    let rest = &line[line.find(prefix)?..];
    let open = rest.find('(')?;
    let close = rest[open..].find(')')? + open;
    let inner = rest[open + 1..close].trim();
    let number = inner.rsplit('=').next()?.trim();
    number.parse().ok()
}

/// `program` with stdout and stderr piped, no stdin, no display (COLMAP's Qt), in a process group
/// of its own so cancelling can kill it with its children.
fn piped_command(program: &Path) -> Command {
    let mut cmd = Command::new(program);
    cmd.stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .env("QT_QPA_PLATFORM", "offscreen");
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        cmd.process_group(0);
    }
    cmd
}

/// Everything `program ARGS` prints (stdout and stderr lines, interleaved), for version and
/// option probes; `None` when it cannot start. Waits at most `timeout`, then kills it.
pub(super) fn probe_output(program: &Path, args: &[&str], timeout: Duration) -> Option<String> {
    let mut cmd = piped_command(program);
    cmd.args(args);
    let mut child = cmd.spawn().ok()?;
    let (tx, rx) = mpsc::channel::<String>();
    if let Some(out) = child.stdout.take() {
        spawn_reader(out, tx.clone());
    }
    if let Some(err) = child.stderr.take() {
        spawn_reader(err, tx.clone());
    }
    drop(tx);
    let deadline = Instant::now() + timeout;
    let mut lines = Vec::new();
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            kill_group(&mut child);
            break;
        }
        match rx.recv_timeout(left) {
            Ok(line) => lines.push(line),
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                kill_group(&mut child);
                break;
            }
        }
    }
    let _ = child.wait();
    Some(lines.join("\n"))
}
