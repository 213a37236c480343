//! Per-point label files without positions: SemanticKITTI `.label` (little-endian uint32 per
//! point, lower 16 bits = class, upper 16 = instance) and ScanNet-style text (one integer label
//! per line, as evaluate_semantic_label.py reads). Labelled PLYs are `io::ply`.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use super::atomic::{write_atomic, AtomicWriteError};
use crate::labels::LabelId;

/// Errors reading or writing a label file, naming the file and the record.
#[derive(Debug, thiserror::Error)]
pub enum LabelFileError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {len} bytes is not a whole number of 4-byte KITTI labels (truncated?)")]
    Truncated { path: PathBuf, len: usize },
    #[error("{path} line {line}: {text:?} is not a label id")]
    BadLine {
        path: PathBuf,
        line: usize,
        text: String,
    },
    #[error(transparent)]
    Write(#[from] AtomicWriteError),
}

/// The kinds of label file, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelFileKind {
    /// `.label`: SemanticKITTI binary.
    Kitti,
    /// `.txt` / `.labels`: one label per line.
    Text,
}

impl LabelFileKind {
    /// The kind of a path by its extension, if it is a label file.
    pub fn of(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "label" => Some(Self::Kitti),
            "txt" | "labels" => Some(Self::Text),
            _ => None,
        }
    }
}

/// Read KITTI labels (class = lower 16 bits) from any reader; `path` names it in errors.
pub fn read_kitti(mut r: impl Read, path: &Path) -> Result<Vec<LabelId>, LabelFileError> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)
        .map_err(|source| LabelFileError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    if bytes.len() % 4 != 0 {
        return Err(LabelFileError::Truncated {
            path: path.to_path_buf(),
            len: bytes.len(),
        });
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) & 0xFFFF)
        .collect())
}

/// Write KITTI labels (instance 0) atomically.
pub fn write_kitti(path: &Path, labels: &[LabelId]) -> Result<(), LabelFileError> {
    write_atomic(path, |w| {
        for &l in labels {
            w.write_all(&(l & 0xFFFF).to_le_bytes())
                .map_err(|source| AtomicWriteError::Io {
                    path: path.to_path_buf(),
                    source,
                })?;
        }
        Ok::<(), LabelFileError>(())
    })
}

/// Read text labels: one non-negative integer per non-empty line (surrounding spaces allowed).
pub fn read_text(mut r: impl Read, path: &Path) -> Result<Vec<LabelId>, LabelFileError> {
    let mut text = String::new();
    r.read_to_string(&mut text)
        .map_err(|source| LabelFileError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    let mut labels = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        let l = t.parse::<LabelId>().map_err(|_| LabelFileError::BadLine {
            path: path.to_path_buf(),
            line: i + 1,
            text: t.chars().take(40).collect(),
        })?;
        labels.push(l);
    }
    Ok(labels)
}

/// Write text labels, one per line, atomically.
pub fn write_text(path: &Path, labels: &[LabelId]) -> Result<(), LabelFileError> {
    write_atomic(path, |w| {
        for &l in labels {
            writeln!(w, "{l}").map_err(|source| AtomicWriteError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        }
        Ok::<(), LabelFileError>(())
    })
}

/// Read a label file of either kind (by extension; unknown extensions are read as text).
pub fn read_label_file(path: &Path) -> Result<Vec<LabelId>, LabelFileError> {
    let file = std::fs::File::open(path).map_err(|source| LabelFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let r = std::io::BufReader::new(file);
    match LabelFileKind::of(path) {
        Some(LabelFileKind::Kitti) => read_kitti(r, path),
        _ => read_text(r, path),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kitti_round_trip_keeps_the_class_bits() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.label");
        write_kitti(&p, &[0, 3, 11, 65535]).unwrap();
        assert_eq!(read_label_file(&p).unwrap(), vec![0, 3, 11, 65535]);
        // instance ids in the upper half are dropped
        let raw = (7u32 << 16 | 4).to_le_bytes();
        assert_eq!(read_kitti(&raw[..], &p).unwrap(), vec![4]);
        let e = read_kitti(&raw[..3], &p).unwrap_err().to_string();
        assert!(e.contains("a.label") && e.contains("3 bytes"), "{e}");
    }

    #[test]
    fn text_round_trip_and_bad_lines() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.txt");
        write_text(&p, &[1, 0, 7]).unwrap();
        assert_eq!(read_label_file(&p).unwrap(), vec![1, 0, 7]);
        let e = read_text(&b"1\n 2 \n\nbed\n"[..], &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 4") && e.contains("bed"), "{e}");
    }
}
