//! Label files: the label sidecar saved next to a cloud, the autosave journal of edits and its
//! crash recovery, and import / export of SemanticKITTI `.label`, ScanNet-style `.txt` (one label
//! per line), CSV `point_id,label`, label tables, labelled PLY and per-label counts. Readers return new vectors and never touch labels in memory.
//!
//! Sidecar (`<cloud>.labels`, or `labels.tourlabel` in a COLMAP model folder), little-endian:
//! `b"TLLABELS"`, u32 version (1), u32 flags (bit 0: point ids present), u64 generation,
//! u64 point count N, u32 table length T, T bytes of JSON label table
//! (`[{"id":0,"name":"unlabeled","color":[0,0,0]},...]`), N x u32 labels in point order,
//! N x u64 COLMAP point3D ids when flagged, u32 CRC-32 (IEEE) of every byte before it.
//!
//! Journal (`<sidecar>.journal`): header `b"TLJOURNL"`, u32 version (1), u32 reserved, u64 base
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

use crate::annotate::{Change, LabelValues, NewLabels};
use crate::io::atomic::{write_bytes_atomic, AtomicWriteError};
use crate::io::ply::{read_ply_path, write_ply_path, PlyError};
use crate::labels::{FinalLabel, LabelId, LabelTable};
use crate::scene::{Point3DId, PointCloud};

const SIDECAR_MAGIC: &[u8; 8] = b"TLLABELS";
const JOURNAL_MAGIC: &[u8; 8] = b"TLJOURNL";
const FORMAT_VERSION: u32 = 1;
const JOURNAL_HEADER_LEN: usize = 24;
/// Largest journal record accepted (guards against a corrupt length field).
const MAX_RECORD_LEN: usize = 1 << 31;

/// How often the journal writer's background thread flushes and syncs pending records.
pub const JOURNAL_FLUSH_INTERVAL: Duration = Duration::from_millis(200);

/// Errors reading or writing label files; messages name the file.
#[derive(Debug, thiserror::Error)]
pub enum LabelFileError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("label file {path} has {actual} labels but the cloud has {expected} points")]
    WrongCount {
        path: PathBuf,
        expected: usize,
        actual: usize,
    },
    #[error("label file {path} is corrupt: {reason}")]
    Corrupt { path: PathBuf, reason: String },
    #[error("label file {path}: {reason}")]
    Unsupported { path: PathBuf, reason: String },
    #[error(transparent)]
    Write(#[from] AtomicWriteError),
    #[error(transparent)]
    Ply(#[from] PlyError),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> LabelFileError + '_ {
    move |source| LabelFileError::Io {
        path: path.to_path_buf(),
        source,
    }
}

fn corrupt(path: &Path, reason: impl Into<String>) -> LabelFileError {
    LabelFileError::Corrupt {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn read_file(path: &Path) -> Result<Vec<u8>, LabelFileError> {
    std::fs::read(path).map_err(io_err(path))
}

// ---------------------------------------------------------------------------------------------
// CRC-32 (IEEE 802.3, reflected, as zlib / PNG).

const fn crc_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    let mut n = 0;
    while n < 256 {
        let mut c = n as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[n] = c;
        n += 1;
    }
    table
}

static CRC_TABLE: [u32; 256] = crc_table();

/// CRC-32 (IEEE) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c = CRC_TABLE[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

// ---------------------------------------------------------------------------------------------
// Little-endian reader over a byte slice.

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], LabelFileError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len());
        match end {
            Some(end) => {
                let s = &self.bytes[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(corrupt(
                self.path,
                format!("ends inside {what} at byte {}", self.pos),
            )),
        }
    }
    fn u8(&mut self, what: &str) -> Result<u8, LabelFileError> {
        Ok(self.take(1, what)?[0])
    }
    fn u16(&mut self, what: &str) -> Result<u16, LabelFileError> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self, what: &str) -> Result<u32, LabelFileError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self, what: &str) -> Result<u64, LabelFileError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn u32s(&mut self, n: usize, what: &str) -> Result<Vec<u32>, LabelFileError> {
        let len = n
            .checked_mul(4)
            .ok_or_else(|| corrupt(self.path, format!("{what}: count {n} too large")))?;
        let b = self.take(len, what)?;
        Ok(b.chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

fn put_u32s(out: &mut Vec<u8>, v: &[u32]) {
    out.reserve(v.len() * 4);
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

// ---------------------------------------------------------------------------------------------
// Sidecar.

/// A saved ground-truth layer.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelSidecar {
    /// Identifies this save; journal records name the generation they apply to. Never 0
    /// (0 means "no sidecar yet: all points unlabeled").
    pub generation: u64,
    pub labels: Vec<LabelId>,
    /// COLMAP point3D ids in point order, when the cloud is a COLMAP model.
    pub point_ids: Option<Vec<Point3DId>>,
    /// The label table the labels refer to.
    pub table: Vec<FinalLabel>,
}

/// How sidecar labels were matched onto a cloud.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MatchReport {
    /// True when matched by COLMAP point3D id, false when by point order.
    pub by_id: bool,
    /// Cloud points with no label in the file (set to unlabeled).
    pub missing_in_file: usize,
    /// File labels whose point id is not in the cloud (dropped).
    pub unknown_in_file: usize,
}

/// A fresh generation id (time-based, never 0, different from `previous`).
pub fn new_generation(previous: u64) -> u64 {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(1);
    let g = nanos ^ ((std::process::id() as u64) << 48);
    if g == 0 || g == previous {
        previous.wrapping_add(1).max(1)
    } else {
        g
    }
}

/// Where the sidecar of a cloud lives: `labels.tourlabel` inside a COLMAP model folder,
/// `<file>.labels` beside a cloud file.
pub fn sidecar_path(cloud: &Path) -> PathBuf {
    if cloud.is_dir() {
        cloud.join("labels.tourlabel")
    } else {
        let mut s = cloud.as_os_str().to_owned();
        s.push(".labels");
        PathBuf::from(s)
    }
}

/// The autosave journal of a sidecar: `<sidecar>.journal`.
pub fn journal_path(sidecar: &Path) -> PathBuf {
    let mut s = sidecar.as_os_str().to_owned();
    s.push(".journal");
    PathBuf::from(s)
}

/// The label table as (id, name, colour) rows.
pub fn table_rows(table: &LabelTable) -> Vec<FinalLabel> {
    table.labels().to_vec()
}

impl LabelSidecar {
    /// Encode to the documented binary format.
    pub fn to_bytes(&self) -> Result<Vec<u8>, serde_json::Error> {
        let table = serde_json::to_vec(&self.table)?;
        let n = self.labels.len();
        let ids = self.point_ids.as_ref().filter(|ids| ids.len() == n);
        let mut out = Vec::with_capacity(40 + table.len() + n * 12);
        out.extend_from_slice(SIDECAR_MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(ids.is_some() as u32).to_le_bytes());
        out.extend_from_slice(&self.generation.to_le_bytes());
        out.extend_from_slice(&(n as u64).to_le_bytes());
        out.extend_from_slice(&(table.len() as u32).to_le_bytes());
        out.extend_from_slice(&table);
        put_u32s(&mut out, &self.labels);
        if let Some(ids) = ids {
            for id in ids {
                out.extend_from_slice(&id.0.to_le_bytes());
            }
        }
        let crc = crc32(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        Ok(out)
    }

    /// Decode; `path` is only used in messages.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, LabelFileError> {
        if bytes.len() < 40 || &bytes[..8] != SIDECAR_MAGIC {
            return Err(corrupt(
                path,
                "not a tourlabel label sidecar (bad magic or too short)",
            ));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let stored = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
        if crc32(body) != stored {
            return Err(corrupt(
                path,
                "checksum mismatch (the file was damaged or cut short)",
            ));
        }
        let mut r = Reader {
            bytes: body,
            pos: 8,
            path,
        };
        let version = r.u32("version")?;
        if version != FORMAT_VERSION {
            return Err(LabelFileError::Unsupported {
                path: path.to_path_buf(),
                reason: format!("sidecar version {version}, this build reads {FORMAT_VERSION}"),
            });
        }
        let flags = r.u32("flags")?;
        let generation = r.u64("generation")?;
        let n = usize::try_from(r.u64("point count")?)
            .map_err(|_| corrupt(path, "point count too large"))?;
        let table_len = r.u32("table length")? as usize;
        let table: Vec<FinalLabel> = serde_json::from_slice(r.take(table_len, "label table")?)
            .map_err(|e| corrupt(path, format!("label table: {e}")))?;
        let expected_len = r.pos as u128 + n as u128 * if flags & 1 != 0 { 12 } else { 4 };
        if expected_len != body.len() as u128 {
            let per = if flags & 1 != 0 { 12 } else { 4 };
            let actual = (body.len().saturating_sub(r.pos)) / per;
            return Err(LabelFileError::WrongCount {
                path: path.to_path_buf(),
                expected: n,
                actual,
            });
        }
        let labels = r.u32s(n, "labels")?;
        let point_ids = if flags & 1 != 0 {
            let b = r.take(n * 8, "point ids")?;
            Some(
                b.chunks_exact(8)
                    .map(|c| {
                        let mut a = [0u8; 8];
                        a.copy_from_slice(c);
                        Point3DId(u64::from_le_bytes(a))
                    })
                    .collect(),
            )
        } else {
            None
        };
        Ok(LabelSidecar {
            generation,
            labels,
            point_ids,
            table,
        })
    }

    /// Labels for a cloud of `point_count` points: by COLMAP point3D id when both the file and
    /// the cloud have ids, else by point order (the counts must then agree).
    pub fn labels_for(
        &self,
        path: &Path,
        point_count: usize,
        cloud_ids: Option<&[Point3DId]>,
    ) -> Result<(Vec<LabelId>, MatchReport), LabelFileError> {
        match (cloud_ids, &self.point_ids) {
            (Some(cloud_ids), Some(file_ids)) => {
                if cloud_ids.len() != point_count {
                    return Err(LabelFileError::WrongCount {
                        path: path.to_path_buf(),
                        expected: point_count,
                        actual: cloud_ids.len(),
                    });
                }
                let by_id: std::collections::HashMap<u64, LabelId> = file_ids
                    .iter()
                    .zip(&self.labels)
                    .map(|(id, &l)| (id.0, l))
                    .collect();
                let mut missing = 0;
                let labels: Vec<LabelId> = cloud_ids
                    .iter()
                    .map(|id| {
                        by_id.get(&id.0).copied().unwrap_or_else(|| {
                            missing += 1;
                            0
                        })
                    })
                    .collect();
                let matched = point_count - missing;
                Ok((
                    labels,
                    MatchReport {
                        by_id: true,
                        missing_in_file: missing,
                        unknown_in_file: by_id.len().saturating_sub(matched),
                    },
                ))
            }
            _ => {
                if self.labels.len() != point_count {
                    return Err(LabelFileError::WrongCount {
                        path: path.to_path_buf(),
                        expected: point_count,
                        actual: self.labels.len(),
                    });
                }
                Ok((self.labels.clone(), MatchReport::default()))
            }
        }
    }
}

/// Write a sidecar atomically.
pub fn write_sidecar(path: &Path, sidecar: &LabelSidecar) -> Result<(), LabelFileError> {
    let bytes = sidecar
        .to_bytes()
        .map_err(|e| corrupt(path, format!("label table: {e}")))?;
    write_bytes_atomic(path, &bytes)?;
    Ok(())
}

pub fn read_sidecar(path: &Path) -> Result<LabelSidecar, LabelFileError> {
    LabelSidecar::from_bytes(&read_file(path)?, path)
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

// ---------------------------------------------------------------------------------------------
// Import / export.

fn check_count(path: &Path, expected: usize, actual: usize) -> Result<(), LabelFileError> {
    if expected != actual {
        return Err(LabelFileError::WrongCount {
            path: path.to_path_buf(),
            expected,
            actual,
        });
    }
    Ok(())
}

/// Write SemanticKITTI `.label`: u32 LE per point, class in the lower 16 bits, instance id
/// (if given) in the upper 16.
pub fn write_kitti_labels(
    path: &Path,
    labels: &[LabelId],
    instances: Option<&[u32]>,
) -> Result<(), LabelFileError> {
    if let Some(inst) = instances {
        check_count(path, labels.len(), inst.len())?;
    }
    if let Some(&l) = labels.iter().find(|&&l| l > 0xFFFF) {
        return Err(LabelFileError::Unsupported {
            path: path.to_path_buf(),
            reason: format!("label {l} does not fit the 16-bit class field"),
        });
    }
    let mut out = Vec::with_capacity(labels.len() * 4);
    for (k, &l) in labels.iter().enumerate() {
        let inst = instances.map(|v| v[k] & 0xFFFF).unwrap_or(0);
        out.extend_from_slice(&((inst << 16) | l).to_le_bytes());
    }
    write_bytes_atomic(path, &out)?;
    Ok(())
}

/// The raw u32 words of a SemanticKITTI `.label` file (any number of points).
fn read_kitti_words(path: &Path) -> Result<Vec<u32>, LabelFileError> {
    parse_kitti_words(&read_file(path)?, path)
}

/// The raw u32 words of the bytes of a SemanticKITTI `.label` file (`path` only names it in
/// messages).
pub fn parse_kitti_words(bytes: &[u8], path: &Path) -> Result<Vec<u32>, LabelFileError> {
    if bytes.len() % 4 != 0 {
        return Err(corrupt(
            path,
            format!(
                "size {} bytes is not a multiple of 4 (uint32 per point; truncated?)",
                bytes.len()
            ),
        ));
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// Read SemanticKITTI `.label` for a cloud of `expected` points: (class, instance) per point.
pub fn read_kitti_labels_with_instances(
    path: &Path,
    expected: usize,
) -> Result<(Vec<LabelId>, Vec<u32>), LabelFileError> {
    let raw = read_kitti_words(path)?;
    check_count(path, expected, raw.len())?;
    Ok((
        raw.iter().map(|v| v & 0xFFFF).collect(),
        raw.iter().map(|v| v >> 16).collect(),
    ))
}

/// Read SemanticKITTI `.label` classes (lower 16 bits) for a cloud of `expected` points.
pub fn read_kitti_labels(path: &Path, expected: usize) -> Result<Vec<LabelId>, LabelFileError> {
    Ok(read_kitti_labels_with_instances(path, expected)?.0)
}

/// Labels without positions, by extension: `.label` (SemanticKITTI) and `.txt` (ScanNet-style
/// text, one integer label per line, as evaluate_semantic_label.py reads).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelFileKind {
    /// `.label`: SemanticKITTI binary.
    Kitti,
    /// `.txt`: one label per line.
    Text,
}

impl LabelFileKind {
    /// The kind of a path by its extension, if it is such a label file.
    pub fn of(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "label" => Some(Self::Kitti),
            "txt" => Some(Self::Text),
            _ => None,
        }
    }
}

/// Read text labels: one non-negative integer per non-empty line (surrounding spaces allowed).
pub fn read_text_labels(path: &Path) -> Result<Vec<LabelId>, LabelFileError> {
    parse_text_labels(&read_file(path)?, path)
}

/// [`read_text_labels`] on the bytes of a file (`path` only names it in messages).
pub fn parse_text_labels(bytes: &[u8], path: &Path) -> Result<Vec<LabelId>, LabelFileError> {
    let text =
        std::str::from_utf8(bytes).map_err(|e| corrupt(path, format!("not UTF-8 text: {e}")))?;
    let mut labels = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        let l = t.parse::<LabelId>().map_err(|_| {
            corrupt(
                path,
                format!(
                    "line {}: {:?} is not a label id",
                    i + 1,
                    t.chars().take(40).collect::<String>()
                ),
            )
        })?;
        labels.push(l);
    }
    Ok(labels)
}

/// Write text labels, one per line, atomically.
pub fn write_text_labels(path: &Path, labels: &[LabelId]) -> Result<(), LabelFileError> {
    let mut out = String::with_capacity(labels.len() * 3);
    for l in labels {
        out.push_str(&l.to_string());
        out.push('\n');
    }
    write_bytes_atomic(path, out.as_bytes())?;
    Ok(())
}

/// Read a `.label` (classes, lower 16 bits) or `.txt` label file of any length (for scoring
/// labels that come without a cloud); other extensions are read as text.
pub fn read_label_file(path: &Path) -> Result<Vec<LabelId>, LabelFileError> {
    match LabelFileKind::of(path) {
        Some(LabelFileKind::Kitti) => Ok(read_kitti_words(path)?
            .into_iter()
            .map(|v| v & 0xFFFF)
            .collect()),
        _ => read_text_labels(path),
    }
}

/// Write CSV `point_id,label` (point id = COLMAP point3D id when given, else the index).
pub fn write_csv_labels(
    path: &Path,
    labels: &[LabelId],
    point_ids: Option<&[Point3DId]>,
) -> Result<(), LabelFileError> {
    if let Some(ids) = point_ids {
        check_count(path, labels.len(), ids.len())?;
    }
    let mut out = String::with_capacity(labels.len() * 10 + 16);
    out.push_str("point_id,label\n");
    for (k, l) in labels.iter().enumerate() {
        let id = point_ids.map(|ids| ids[k].0).unwrap_or(k as u64);
        out.push_str(&format!("{id},{l}\n"));
    }
    write_bytes_atomic(path, out.as_bytes())?;
    Ok(())
}

/// Read CSV `point_id,label` for a cloud of `expected` points: every point exactly once, ids
/// matched against `point_ids` when given, else taken as indices.
pub fn read_csv_labels(
    path: &Path,
    expected: usize,
    point_ids: Option<&[Point3DId]>,
) -> Result<Vec<LabelId>, LabelFileError> {
    parse_csv_labels(&read_file(path)?, path, expected, point_ids)
}

/// [`read_csv_labels`] on the bytes of a file (`path` only names it in messages).
pub fn parse_csv_labels(
    bytes: &[u8],
    path: &Path,
    expected: usize,
    point_ids: Option<&[Point3DId]>,
) -> Result<Vec<LabelId>, LabelFileError> {
    let text = std::str::from_utf8(bytes).map_err(|_| corrupt(path, "not UTF-8 text"))?;
    let index_of: Option<std::collections::HashMap<u64, usize>> =
        point_ids.map(|ids| ids.iter().enumerate().map(|(k, id)| (id.0, k)).collect());
    let mut labels = vec![0 as LabelId; expected];
    let mut seen = vec![false; expected];
    let mut rows = 0usize;
    for (line_no, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if line_no == 0 {
            if line.replace(' ', "") != "point_id,label" {
                return Err(corrupt(
                    path,
                    format!("line 1: expected header `point_id,label`, found `{line}`"),
                ));
            }
            continue;
        }
        let bad = |why: &str| corrupt(path, format!("line {}: {why}: `{line}`", line_no + 1));
        let (id, label) = line
            .split_once(',')
            .ok_or_else(|| bad("expected `point_id,label`"))?;
        let id: u64 = id.trim().parse().map_err(|_| bad("bad point id"))?;
        let label: LabelId = label.trim().parse().map_err(|_| bad("bad label"))?;
        rows += 1;
        let k = match &index_of {
            Some(map) => *map
                .get(&id)
                .ok_or_else(|| bad("point id not in the cloud"))?,
            None => usize::try_from(id)
                .ok()
                .filter(|&k| k < expected)
                .ok_or_else(|| bad("point index out of range"))?,
        };
        if std::mem::replace(&mut seen[k], true) {
            return Err(bad("point listed twice"));
        }
        labels[k] = label;
    }
    check_count(path, expected, rows)?;
    Ok(labels)
}

#[derive(serde::Serialize, serde::Deserialize)]
struct TableFile {
    label: Vec<FinalLabel>,
}

/// Write the label table used: TOML (`[[label]]` id/name/color, as assets/labels.toml) when the
/// file ends in `.toml`, JSON (`{"label":[...]}`) otherwise.
pub fn write_label_table(path: &Path, table: &[FinalLabel]) -> Result<(), LabelFileError> {
    let file = TableFile {
        label: table.to_vec(),
    };
    let text = if path.extension().is_some_and(|e| e == "toml") {
        toml::to_string(&file).map_err(|e| corrupt(path, e.to_string()))?
    } else {
        serde_json::to_string_pretty(&file).map_err(|e| corrupt(path, e.to_string()))?
    };
    write_bytes_atomic(path, text.as_bytes())?;
    Ok(())
}

/// Read a label table written by `write_label_table` (TOML or JSON by extension).
pub fn read_label_table(path: &Path) -> Result<Vec<FinalLabel>, LabelFileError> {
    let text = String::from_utf8(read_file(path)?).map_err(|_| corrupt(path, "not UTF-8 text"))?;
    let file: TableFile = if path.extension().is_some_and(|e| e == "toml") {
        toml::from_str(&text).map_err(|e| corrupt(path, e.to_string()))?
    } else {
        serde_json::from_str(&text).map_err(|e| corrupt(path, e.to_string()))?
    };
    Ok(file.label)
}

/// Write per-label point counts: CSV `label_id,name,count`, one row per table label and per
/// other label present.
pub fn write_label_counts(
    path: &Path,
    labels: &[LabelId],
    table: &[FinalLabel],
) -> Result<(), LabelFileError> {
    let mut counts = std::collections::BTreeMap::<LabelId, u64>::new();
    for t in table {
        counts.insert(t.id, 0);
    }
    for &l in labels {
        *counts.entry(l).or_insert(0) += 1;
    }
    let mut out = String::from("label_id,name,count\n");
    for (id, c) in counts {
        let name = table
            .iter()
            .find(|t| t.id == id)
            .map(|t| t.name.clone())
            .unwrap_or_else(|| format!("label {id}"));
        out.push_str(&format!("{id},{},{c}\n", name.replace(',', " ")));
    }
    write_bytes_atomic(path, out.as_bytes())?;
    Ok(())
}

/// Read per-label counts written by `write_label_counts`: (label id, name, count).
pub fn read_label_counts(path: &Path) -> Result<Vec<(LabelId, String, u64)>, LabelFileError> {
    let text = String::from_utf8(read_file(path)?).map_err(|_| corrupt(path, "not UTF-8 text"))?;
    let mut rows = Vec::new();
    for (line_no, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let bad = || {
            corrupt(
                path,
                format!(
                    "line {}: expected `label_id,name,count`: `{line}`",
                    line_no + 1
                ),
            )
        };
        let mut parts = line.split(',');
        let (Some(id), Some(name), Some(count), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(bad());
        };
        rows.push((
            id.trim().parse().map_err(|_| bad())?,
            name.to_string(),
            count.trim().parse().map_err(|_| bad())?,
        ));
    }
    Ok(rows)
}

/// Write `cloud` with `labels` as a labelled PLY (binary little-endian, `label` uint property).
pub fn write_labelled_ply(
    path: &Path,
    cloud: &PointCloud,
    labels: &[LabelId],
) -> Result<(), LabelFileError> {
    check_count(path, cloud.len(), labels.len())?;
    let labelled = PointCloud {
        positions: cloud.positions.clone(),
        colors: cloud.colors.clone(),
        labels: Some(labels.to_vec()),
        point_ids: cloud.point_ids.clone(),
    };
    write_ply_path(path, &labelled)?;
    Ok(())
}

/// Read the `label` property of a PLY for a cloud of `expected` points.
pub fn read_ply_labels(path: &Path, expected: usize) -> Result<Vec<LabelId>, LabelFileError> {
    let cloud = read_ply_path(path)?;
    let labels = cloud.labels.ok_or_else(|| LabelFileError::Unsupported {
        path: path.to_path_buf(),
        reason: "the PLY has no integer `label` (or class / semantic) property".into(),
    })?;
    check_count(path, expected, labels.len())?;
    Ok(labels)
}

/// Import labels for a cloud of `expected` points from any supported label file, chosen by
/// extension: `.label` (SemanticKITTI), `.csv`, `.ply` (labelled PLY), `.labels` /
/// `.tourlabel` (sidecar). The result
/// is a new vector; nothing in memory changes on failure.
pub fn import_labels(
    path: &Path,
    expected: usize,
    point_ids: Option<&[Point3DId]>,
) -> Result<Vec<LabelId>, LabelFileError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "label" => read_kitti_labels(path, expected),
        "csv" => read_csv_labels(path, expected, point_ids),
        "ply" => read_ply_labels(path, expected),
        "labels" | "tourlabel" => Ok(read_sidecar(path)?.labels_for(path, expected, point_ids)?.0),
        _ => Err(LabelFileError::Unsupported {
            path: path.to_path_buf(),
            reason: "unknown label file type (expected .label, .csv, .ply, .labels or .tourlabel)"
                .into(),
        }),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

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

    #[test]
    fn kitti_and_text_files_of_any_length() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.label");
        write_kitti_labels(&p, &[0, 3, 11, 65535], None).unwrap();
        assert_eq!(read_label_file(&p).unwrap(), vec![0, 3, 11, 65535]);
        // instance ids in the upper half are dropped
        std::fs::write(&p, (7u32 << 16 | 4).to_le_bytes()).unwrap();
        assert_eq!(read_label_file(&p).unwrap(), vec![4]);
        std::fs::write(&p, [1u8, 2, 3]).unwrap();
        let e = read_label_file(&p).unwrap_err().to_string();
        assert!(e.contains("a.label") && e.contains("3 bytes"), "{e}");

        let t = dir.path().join("a.txt");
        write_text_labels(&t, &[1, 0, 7]).unwrap();
        assert_eq!(read_label_file(&t).unwrap(), vec![1, 0, 7]);
        std::fs::write(&t, "1\n 2 \n\nbed\n").unwrap();
        let e = read_label_file(&t).unwrap_err().to_string();
        assert!(
            e.contains("a.txt") && e.contains("line 4") && e.contains("bed"),
            "{e}"
        );
        assert_eq!(
            LabelFileKind::of(Path::new("x.LABEL")),
            Some(LabelFileKind::Kitti)
        );
        assert_eq!(LabelFileKind::of(Path::new("x.ply")), None);
    }
}
