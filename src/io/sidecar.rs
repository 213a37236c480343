//! The label sidecar saved next to a cloud (`<cloud>.labels`, or `labels.tourlabel` in a COLMAP
//! model folder), little-endian:
//! `b"TLLABELS"`, u32 version (1), u32 flags (bit 0: point ids present), u64 generation,
//! u64 point count N, u32 table length T, T bytes of JSON label table
//! (`[{"id":0,"name":"unlabeled","color":[0,0,0]},...]`), N x u32 labels in point order,
//! N x u64 COLMAP point3D ids when flagged, u32 CRC-32 (IEEE) of every byte before it.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::io::atomic::write_bytes_atomic;
use crate::io::label_common::{corrupt, crc32, put_u32s, read_file, LabelFileError, Reader};
use crate::labels::{FinalLabel, LabelId, LabelTable};
use crate::scene::Point3DId;

const SIDECAR_MAGIC: &[u8; 8] = b"TLLABELS";
/// Sidecar format version (the journal has its own).
const FORMAT_VERSION: u32 = 1;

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
