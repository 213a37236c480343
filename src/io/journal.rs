//! The autosave journal of edits (`<sidecar>.journal`) with its background flush thread, and
//! crash recovery (replaying it onto the sidecar). Little-endian:
//! header `b"TLJOURNL"`, u32 version (1), u32 reserved, u64 base
//! generation (the sidecar the edits apply to); then records `u32 payload length, u32 CRC-32 of
//! the payload, payload` where payload = u64 generation, u64 sequence, u64 unix time ms,
//! u8 kind (0: one label for all points, 1: one label per point), u16 name length, name bytes
//! (UTF-8), u32 point count n, [u32 label if kind 0], n x u32 point indices,
//! [n x u32 labels if kind 1]. Undo and redo are journaled as the changes they make.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use crate::io::atomic::write_bytes_atomic;
use crate::io::label_common::{
    corrupt, crc32, io_err, put_u32s, read_file, LabelFileError, Reader,
};
use crate::io::sidecar::{new_generation, read_sidecar, write_sidecar, LabelSidecar};
use crate::labels::{Change, FinalLabel, LabelId, LabelValues, NewLabels};
use crate::scene::Point3DId;

const JOURNAL_MAGIC: &[u8; 8] = b"TLJOURNL";
/// Journal format version (the sidecar has its own).
const FORMAT_VERSION: u32 = 1;
const JOURNAL_HEADER_LEN: usize = 24;
/// Largest journal record accepted (guards against a corrupt length field).
const MAX_RECORD_LEN: usize = 1 << 31;

/// How often the journal writer's background thread flushes and syncs pending records.
pub const JOURNAL_FLUSH_INTERVAL: Duration = Duration::from_millis(200);

/// The autosave journal of a sidecar: `<sidecar>.journal`.
pub fn journal_path(sidecar: &Path) -> PathBuf {
    let mut s = sidecar.as_os_str().to_owned();
    s.push(".journal");
    PathBuf::from(s)
}

/// Save: write the sidecar (with a new generation), then restart the journal on it. A crash
/// between the two leaves a journal of the older generation, which recovery ignores (its edits
/// are in the sidecar). Returns the new generation.
pub fn save_labels(
    path: &Path,
    labels: &[LabelId],
    point_ids: Option<&[Point3DId]>,
    table: &[FinalLabel],
    previous_generation: u64,
    journal: Option<&mut JournalWriter>,
) -> Result<u64, LabelFileError> {
    let generation = new_generation(previous_generation);
    let sidecar = LabelSidecar {
        generation,
        labels: labels.to_vec(),
        point_ids: point_ids.map(<[_]>::to_vec),
        table: table.to_vec(),
    };
    write_sidecar(path, &sidecar)?;
    if let Some(j) = journal {
        j.rotate(generation)?;
    }
    Ok(generation)
}

// ---------------------------------------------------------------------------------------------
// Journal.

/// One journaled change.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JournalRecord {
    pub generation: u64,
    pub seq: u64,
    pub unix_ms: u64,
    pub name: String,
    pub indices: Vec<u32>,
    pub new: NewLabels,
}

impl JournalRecord {
    fn encode(&self) -> Vec<u8> {
        let name = self.name.as_bytes();
        let name = &name[..name.len().min(u16::MAX as usize)];
        let mut p = Vec::with_capacity(40 + name.len() + self.indices.len() * 8);
        p.extend_from_slice(&self.generation.to_le_bytes());
        p.extend_from_slice(&self.seq.to_le_bytes());
        p.extend_from_slice(&self.unix_ms.to_le_bytes());
        p.push(matches!(self.new, NewLabels::PerPoint(_)) as u8);
        p.extend_from_slice(&(name.len() as u16).to_le_bytes());
        p.extend_from_slice(name);
        p.extend_from_slice(&(self.indices.len() as u32).to_le_bytes());
        if let NewLabels::Uniform(l) = self.new {
            p.extend_from_slice(&l.to_le_bytes());
        }
        put_u32s(&mut p, &self.indices);
        if let NewLabels::PerPoint(v) = &self.new {
            put_u32s(&mut p, v);
        }
        let mut out = Vec::with_capacity(p.len() + 8);
        out.extend_from_slice(&(p.len() as u32).to_le_bytes());
        out.extend_from_slice(&crc32(&p).to_le_bytes());
        out.extend_from_slice(&p);
        out
    }

    fn decode(payload: &[u8], path: &Path) -> Result<Self, LabelFileError> {
        let mut r = Reader {
            bytes: payload,
            pos: 0,
            path,
        };
        let generation = r.u64("record generation")?;
        let seq = r.u64("record sequence")?;
        let unix_ms = r.u64("record time")?;
        let kind = r.u8("record kind")?;
        let name_len = r.u16("record name length")? as usize;
        let name = String::from_utf8_lossy(r.take(name_len, "record name")?).into_owned();
        let n = r.u32("record point count")? as usize;
        let (indices, new) = match kind {
            0 => {
                let l = r.u32("record label")?;
                (r.u32s(n, "record indices")?, NewLabels::Uniform(l))
            }
            1 => {
                let idx = r.u32s(n, "record indices")?;
                (idx, NewLabels::PerPoint(r.u32s(n, "record labels")?))
            }
            k => return Err(corrupt(path, format!("record {seq}: unknown kind {k}"))),
        };
        if r.pos != payload.len() {
            return Err(corrupt(
                path,
                format!("record {seq}: {} trailing bytes", payload.len() - r.pos),
            ));
        }
        Ok(JournalRecord {
            generation,
            seq,
            unix_ms,
            name,
            indices,
            new,
        })
    }
}

fn journal_header(generation: u64) -> Vec<u8> {
    let mut h = Vec::with_capacity(JOURNAL_HEADER_LEN);
    h.extend_from_slice(JOURNAL_MAGIC);
    h.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    h.extend_from_slice(&0u32.to_le_bytes());
    h.extend_from_slice(&generation.to_le_bytes());
    h
}

/// What `read_journal` found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct JournalContents {
    pub base_generation: u64,
    /// Complete, checksummed records in file order.
    pub records: Vec<JournalRecord>,
    /// Why reading stopped before the end of the file (cut-off or damaged tail), if it did.
    pub tail_warning: Option<String>,
}

/// Read a journal: a bad header is an error; a truncated or corrupt tail ends the records with
/// a warning.
pub fn read_journal(path: &Path) -> Result<JournalContents, LabelFileError> {
    parse_journal(&read_file(path)?, path)
}

/// [`read_journal`] on the bytes of a journal file (`path` only names it in messages).
pub fn parse_journal(bytes: &[u8], path: &Path) -> Result<JournalContents, LabelFileError> {
    if bytes.len() < JOURNAL_HEADER_LEN || &bytes[..8] != JOURNAL_MAGIC {
        return Err(corrupt(
            path,
            "not a tourlabel journal (bad magic or too short)",
        ));
    }
    let mut r = Reader {
        bytes,
        pos: 8,
        path,
    };
    let version = r.u32("journal version")?;
    if version != FORMAT_VERSION {
        return Err(LabelFileError::Unsupported {
            path: path.to_path_buf(),
            reason: format!("journal version {version}"),
        });
    }
    r.u32("reserved")?;
    let base_generation = r.u64("base generation")?;
    let mut records = Vec::new();
    let mut tail_warning = None;
    while r.pos < bytes.len() {
        let start = r.pos;
        let remaining = bytes.len() - start;
        if remaining < 8 {
            tail_warning = Some(format!(
                "{}: ignored {remaining} bytes of a cut-off record at byte {start}",
                path.display()
            ));
            break;
        }
        let len = u32::from_le_bytes([
            bytes[start],
            bytes[start + 1],
            bytes[start + 2],
            bytes[start + 3],
        ]) as usize;
        let crc = u32::from_le_bytes([
            bytes[start + 4],
            bytes[start + 5],
            bytes[start + 6],
            bytes[start + 7],
        ]);
        if len > MAX_RECORD_LEN || start + 8 + len > bytes.len() {
            tail_warning = Some(format!(
                "{}: ignored a cut-off record at byte {start} ({} of {len} payload bytes present)",
                path.display(),
                remaining - 8
            ));
            break;
        }
        let payload = &bytes[start + 8..start + 8 + len];
        if crc32(payload) != crc {
            tail_warning = Some(format!(
                "{}: ignored {} bytes from a record with a bad checksum at byte {start}",
                path.display(),
                remaining
            ));
            break;
        }
        match JournalRecord::decode(payload, path) {
            Ok(rec) => records.push(rec),
            Err(e) => {
                tail_warning = Some(format!(
                    "{}: ignored the rest from byte {start}: {e}",
                    path.display()
                ));
                break;
            }
        }
        r.pos = start + 8 + len;
    }
    Ok(JournalContents {
        base_generation,
        records,
        tail_warning,
    })
}

/// Result of replaying a journal.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecoveryReport {
    pub ops_applied: usize,
    /// The journal ended in a cut-off or damaged record, which was ignored.
    pub truncated_tail: bool,
    /// Human-readable notes (ignored tail, journal of another save, ...).
    pub warning: Option<String>,
    /// Time of the last applied record (unix ms).
    pub last_unix_ms: Option<u64>,
}

/// Replay the journal at `journal` onto `labels` (the sidecar of `generation`, or all-unlabeled
/// for generation 0). Records of another generation, or with out-of-range indices, stop the
/// replay with a warning; the labels passed in are consumed and returned updated.
pub fn recover_onto(
    labels: Vec<LabelId>,
    generation: u64,
    journal: &Path,
) -> Result<(Vec<LabelId>, RecoveryReport), LabelFileError> {
    let contents = read_journal(journal)?;
    Ok(replay_journal(labels, generation, contents, journal))
}

/// [`recover_onto`] with the journal already read (`journal` only names it in warnings).
pub fn replay_journal(
    mut labels: Vec<LabelId>,
    generation: u64,
    contents: JournalContents,
    journal: &Path,
) -> (Vec<LabelId>, RecoveryReport) {
    let mut report = RecoveryReport {
        truncated_tail: contents.tail_warning.is_some(),
        ..Default::default()
    };
    let mut warnings: Vec<String> = contents.tail_warning.into_iter().collect();
    if contents.base_generation != generation {
        warnings.push(format!(
            "{}: journal belongs to save {} but the labels are save {}; nothing replayed",
            journal.display(),
            contents.base_generation,
            generation
        ));
    } else {
        for rec in &contents.records {
            if rec.generation != generation {
                warnings.push(format!(
                    "{}: record {} is of save {}; replay stopped",
                    journal.display(),
                    rec.seq,
                    rec.generation
                ));
                break;
            }
            if let Some(&bad) = rec.indices.iter().find(|&&i| i as usize >= labels.len()) {
                warnings.push(format!(
                    "{}: record {} names point {bad} of a {}-point cloud; replay stopped",
                    journal.display(),
                    rec.seq,
                    labels.len()
                ));
                break;
            }
            match &rec.new {
                NewLabels::Uniform(l) => rec.indices.iter().for_each(|&i| labels[i as usize] = *l),
                NewLabels::PerPoint(v) => rec
                    .indices
                    .iter()
                    .zip(v)
                    .for_each(|(&i, &l)| labels[i as usize] = l),
            }
            report.ops_applied += 1;
            report.last_unix_ms = Some(rec.unix_ms);
        }
    }
    if !warnings.is_empty() {
        report.warning = Some(warnings.join("; "));
    }
    (labels, report)
}

/// Load the sidecar and replay its journal: `(labels, report)`, labels in sidecar point order.
pub fn recover(
    sidecar: &Path,
    journal: &Path,
) -> Result<(Vec<LabelId>, RecoveryReport), LabelFileError> {
    let s = read_sidecar(sidecar)?;
    recover_onto(s.labels, s.generation, journal)
}

/// True when `journal` holds at least one edit newer than the sidecar of `generation` (offer
/// recovery on start).
pub fn journal_has_recoverable_edits(journal: &Path, generation: u64) -> bool {
    match read_journal(journal) {
        Ok(c) => {
            c.base_generation == generation
                && c.records
                    .first()
                    .is_some_and(|r| r.generation == generation)
        }
        Err(_) => false,
    }
}

/// Records appended but not yet written: the only thing `append` locks, for a memcpy.
struct Pending {
    bytes: Vec<u8>,
    /// The last write or sync error of the flush thread, reported by the next append.
    error: Option<String>,
}

/// What the UI thread and the flush thread share. `pending` is held only to add or take bytes;
/// `file` is held while writing and syncing, which may take long on a slow disk, and `append`
/// never takes it, so the UI never waits for the disk.
struct JournalShared {
    pending: Mutex<Pending>,
    file: Mutex<File>,
    /// Extra time each sync takes (a slow-disk double for tests; zero otherwise).
    sync_delay: Mutex<Duration>,
}

/// Append-only autosave journal. Records are queued in memory and a background thread writes
/// and syncs them every `JOURNAL_FLUSH_INTERVAL`, so an edit reaches the disk within 1 s.
pub struct JournalWriter {
    path: PathBuf,
    generation: u64,
    seq: u64,
    shared: Arc<JournalShared>,
    stop: Option<mpsc::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for JournalWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JournalWriter")
            .field("path", &self.path)
            .field("generation", &self.generation)
            .field("seq", &self.seq)
            .finish()
    }
}

fn lock_err(path: &Path) -> LabelFileError {
    LabelFileError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other("journal writer lock poisoned"),
    }
}

impl JournalShared {
    /// Write and sync what is pending. The file lock is held throughout (one flusher at a
    /// time, in order); the pending lock only while taking the bytes.
    fn flush(&self) -> std::io::Result<()> {
        let mut file = self
            .file
            .lock()
            .map_err(|_| std::io::Error::other("journal file lock poisoned"))?;
        let bytes = match self.pending.lock() {
            Ok(mut p) => std::mem::take(&mut p.bytes),
            Err(_) => return Err(std::io::Error::other("journal queue lock poisoned")),
        };
        if bytes.is_empty() {
            return Ok(());
        }
        let result = file.write_all(&bytes).and_then(|()| {
            let delay = self.sync_delay.lock().map(|d| *d).unwrap_or_default();
            if !delay.is_zero() {
                std::thread::sleep(delay);
            }
            file.sync_data()
        });
        if let Err(e) = &result {
            if let Ok(mut p) = self.pending.lock() {
                p.error = Some(e.to_string());
            }
        }
        result
    }
}

fn start_journal_file(path: &Path, generation: u64) -> Result<File, LabelFileError> {
    write_bytes_atomic(path, &journal_header(generation))?;
    OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(io_err(path))
}

impl JournalWriter {
    /// Start a new journal for the sidecar of `generation` (replacing any old journal at
    /// `path` atomically: recover from it first).
    pub fn create(path: &Path, generation: u64) -> Result<Self, LabelFileError> {
        let file = start_journal_file(path, generation)?;
        let shared = Arc::new(JournalShared {
            pending: Mutex::new(Pending {
                bytes: Vec::new(),
                error: None,
            }),
            file: Mutex::new(file),
            sync_delay: Mutex::new(Duration::ZERO),
        });
        let (tx, rx) = mpsc::channel::<()>();
        let flusher = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("journal-flush".into())
            .spawn(move || {
                while let Err(RecvTimeoutError::Timeout) = rx.recv_timeout(JOURNAL_FLUSH_INTERVAL) {
                    // an error is kept in `pending` and reported by the next append
                    let _ = flusher.flush();
                }
            })
            .map_err(io_err(path))?;
        Ok(JournalWriter {
            path: path.to_path_buf(),
            generation,
            seq: 0,
            shared,
            stop: Some(tx),
            thread: Some(thread),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Make every sync take `delay` longer: a slow disk, for tests of what waits for it.
    pub fn simulate_slow_disk(&self, delay: Duration) {
        if let Ok(mut d) = self.shared.sync_delay.lock() {
            *d = delay;
        }
    }

    /// Journal one change (as reported by `History`), under the operation's name.
    pub fn append(&mut self, name: &str, change: &Change<'_>) -> Result<(), LabelFileError> {
        let new = match change.new {
            LabelValues::Uniform(l) => NewLabels::Uniform(l),
            LabelValues::PerPoint(v) => NewLabels::PerPoint(v.to_vec()),
        };
        self.append_labels(name, change.indices, new)
    }

    /// Journal new labels for `indices`. Only queues the record: never waits for the disk.
    pub fn append_labels(
        &mut self,
        name: &str,
        indices: &[u32],
        new: NewLabels,
    ) -> Result<(), LabelFileError> {
        if indices.is_empty() {
            return Ok(());
        }
        let unix_ms = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_millis() as u64)
            .unwrap_or(0);
        self.seq += 1;
        let rec = JournalRecord {
            generation: self.generation,
            seq: self.seq,
            unix_ms,
            name: name.to_string(),
            indices: indices.to_vec(),
            new,
        };
        let bytes = rec.encode();
        let mut p = self
            .shared
            .pending
            .lock()
            .map_err(|_| lock_err(&self.path))?;
        if let Some(e) = p.error.take() {
            return Err(LabelFileError::Io {
                path: self.path.clone(),
                source: std::io::Error::other(e),
            });
        }
        p.bytes.extend_from_slice(&bytes);
        Ok(())
    }

    /// Write and sync now (the background thread does this within `JOURNAL_FLUSH_INTERVAL`).
    pub fn flush(&self) -> Result<(), LabelFileError> {
        self.shared.flush().map_err(io_err(&self.path))
    }

    /// After saving the sidecar as `generation`: restart the journal empty on it (atomically).
    pub fn rotate(&mut self, generation: u64) -> Result<(), LabelFileError> {
        let _ = self.shared.flush();
        let mut file = self.shared.file.lock().map_err(|_| lock_err(&self.path))?;
        *file = start_journal_file(&self.path, generation)?;
        let mut p = self
            .shared
            .pending
            .lock()
            .map_err(|_| lock_err(&self.path))?;
        p.bytes.clear();
        p.error = None;
        self.generation = generation;
        self.seq = 0;
        Ok(())
    }
}

impl Drop for JournalWriter {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = self.shared.flush();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn journal_record_round_trip() {
        let rec = JournalRecord {
            generation: 9,
            seq: 3,
            unix_ms: 77,
            name: "brush".into(),
            indices: vec![1, 5, 2],
            new: NewLabels::PerPoint(vec![4, 4, 0]),
        };
        let bytes = rec.encode();
        let back = JournalRecord::decode(&bytes[8..], Path::new("j")).unwrap();
        assert_eq!(back, rec);
    }
}
