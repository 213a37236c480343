//! What the label file formats share: the one error type `LabelFileError` (messages name the
//! file), CRC-32 (IEEE) and a little-endian reader over a byte slice that reports where a file
//! ends early.

use std::path::{Path, PathBuf};

use crate::io::atomic::AtomicWriteError;
use crate::io::ply::PlyError;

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

pub(super) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> LabelFileError + '_ {
    move |source| LabelFileError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub(super) fn corrupt(path: &Path, reason: impl Into<String>) -> LabelFileError {
    LabelFileError::Corrupt {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

pub(super) fn read_file(path: &Path) -> Result<Vec<u8>, LabelFileError> {
    std::fs::read(path).map_err(io_err(path))
}

pub(super) fn check_count(
    path: &Path,
    expected: usize,
    actual: usize,
) -> Result<(), LabelFileError> {
    if expected != actual {
        return Err(LabelFileError::WrongCount {
            path: path.to_path_buf(),
            expected,
            actual,
        });
    }
    Ok(())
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

pub(super) struct Reader<'a> {
    pub(super) bytes: &'a [u8],
    pub(super) pos: usize,
    pub(super) path: &'a Path,
}

impl<'a> Reader<'a> {
    pub(super) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], LabelFileError> {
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
    pub(super) fn u8(&mut self, what: &str) -> Result<u8, LabelFileError> {
        Ok(self.take(1, what)?[0])
    }
    pub(super) fn u16(&mut self, what: &str) -> Result<u16, LabelFileError> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    pub(super) fn u32(&mut self, what: &str) -> Result<u32, LabelFileError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    pub(super) fn u64(&mut self, what: &str) -> Result<u64, LabelFileError> {
        let b = self.take(8, what)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    pub(super) fn u32s(&mut self, n: usize, what: &str) -> Result<Vec<u32>, LabelFileError> {
        let len = n
            .checked_mul(4)
            .ok_or_else(|| corrupt(self.path, format!("{what}: count {n} too large")))?;
        let b = self.take(len, what)?;
        Ok(b.chunks_exact(4)
            .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

pub(super) fn put_u32s(out: &mut Vec<u8>, v: &[u32]) {
    out.reserve(v.len() * 4);
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32_matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }
}
