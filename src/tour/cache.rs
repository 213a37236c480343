//! The step cache: a sha256 of each step's inputs and settings (`InputHasher`), stored next to
//! its output as `<output>.inputs.json` (`StepRecord`), so a step whose inputs did not change
//! is skipped.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{Tour, TourError};
use crate::io::atomic::write_bytes_atomic;

/// Whether a step ran or was skipped because its inputs were unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepOutcome {
    Ran,
    Skipped,
}

/// The record stored next to a step's output (`<output>.inputs.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: String,
    /// sha256 (hex) over the step's inputs and settings.
    pub inputs_sha256: String,
    /// Human-readable description of what went in (e.g. the subtitle source).
    #[serde(default)]
    pub inputs: BTreeMap<String, String>,
    pub tourlabel_version: String,
}

/// Builds a step's input hash from named parts (settings, file contents).
#[derive(Debug, Clone)]
pub struct InputHasher {
    sha: Sha256,
    described: BTreeMap<String, String>,
}

/// Files above this size are hashed by size, mtime and their first and last 4 MiB instead of
/// in full (a long video would otherwise take seconds to hash on every step).
const FULL_HASH_LIMIT: u64 = 256 << 20;

impl InputHasher {
    pub fn new(step: &str) -> Self {
        let mut h = InputHasher {
            sha: Sha256::new(),
            described: BTreeMap::new(),
        };
        h.add("step", step);
        // Outputs of another version may differ: re-run then.
        h.add("tourlabel", env!("CARGO_PKG_VERSION"));
        h
    }

    /// A named value (settings are added as their JSON text).
    pub fn add(&mut self, key: &str, value: &str) {
        self.sha.update((key.len() as u64).to_le_bytes());
        self.sha.update(key.as_bytes());
        self.sha.update((value.len() as u64).to_le_bytes());
        self.sha.update(value.as_bytes());
    }

    /// A named value that is also shown in the record.
    pub fn add_described(&mut self, key: &str, value: &str) {
        self.add(key, value);
        self.described.insert(key.to_string(), value.to_string());
    }

    pub fn add_serialized(&mut self, key: &str, value: &impl Serialize) {
        let text = serde_json::to_string(value).unwrap_or_default();
        self.add(key, &text);
    }

    /// A file's content (see [`FULL_HASH_LIMIT`] for big files).
    pub fn add_file(&mut self, key: &str, path: &Path) -> Result<(), TourError> {
        let read_err = |source| TourError::Read {
            path: path.to_path_buf(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read_err)?;
        let mut file_sha = Sha256::new();
        let mut file = std::fs::File::open(path).map_err(read_err)?;
        if meta.len() <= FULL_HASH_LIMIT {
            std::io::copy(&mut file, &mut file_sha).map_err(read_err)?;
        } else {
            use std::io::{Seek, SeekFrom};
            let mut buf = vec![0u8; 4 << 20];
            file.read_exact(&mut buf).map_err(read_err)?;
            file_sha.update(&buf);
            file.seek(SeekFrom::End(-(buf.len() as i64)))
                .map_err(read_err)?;
            file.read_exact(&mut buf).map_err(read_err)?;
            file_sha.update(&buf);
            file_sha.update(meta.len().to_le_bytes());
            let mtime = meta
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok());
            file_sha.update(mtime.map(|d| d.as_nanos()).unwrap_or(0).to_le_bytes());
        }
        let digest = hex(&file_sha.finalize());
        self.add(key, &digest);
        self.described
            .insert(key.to_string(), path.display().to_string());
        Ok(())
    }

    pub fn finish(self, step: &str) -> StepRecord {
        StepRecord {
            step: step.to_string(),
            inputs_sha256: hex(&self.sha.finalize()),
            inputs: self.described,
            tourlabel_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Tour {
    /// The record path of an output: `<output>.inputs.json` beside it.
    pub fn record_path(output: &Path) -> PathBuf {
        let mut name = output
            .file_name()
            .map(|n| n.to_os_string())
            .unwrap_or_default();
        name.push(".inputs.json");
        output.with_file_name(name)
    }

    /// The stored record of an output, if any (an unreadable record counts as none).
    pub fn record(output: &Path) -> Option<StepRecord> {
        let text = std::fs::read_to_string(Self::record_path(output)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Whether `output` exists and was made from inputs with this hash.
    pub fn is_fresh(output: &Path, record: &StepRecord) -> bool {
        output.exists()
            && Self::record(output).is_some_and(|r| r.inputs_sha256 == record.inputs_sha256)
    }

    /// Store the record of a finished output.
    pub fn write_record(output: &Path, record: &StepRecord) -> Result<(), TourError> {
        let path = Self::record_path(output);
        let text = serde_json::to_string_pretty(record).map_err(|e| TourError::Json {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        write_bytes_atomic(&path, text.as_bytes())?;
        Ok(())
    }

    /// Remove an output's record (before rewriting the output, so a crash leaves it stale).
    pub fn clear_record(output: &Path) -> Result<(), TourError> {
        let path = Self::record_path(output);
        match std::fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(source) => Err(TourError::Write { path, source }),
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn hash_depends_on_every_part() {
        let a = {
            let mut h = InputHasher::new("s");
            h.add("k", "v");
            h.finish("s").inputs_sha256
        };
        let b = {
            let mut h = InputHasher::new("s");
            h.add("k", "w");
            h.finish("s").inputs_sha256
        };
        let c = {
            let mut h = InputHasher::new("s");
            h.add("kv", "");
            h.finish("s").inputs_sha256
        };
        assert_ne!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 64);
    }

    #[test]
    fn record_path_is_beside_output() {
        assert_eq!(
            Tour::record_path(Path::new("/t/frames.json")),
            Path::new("/t/frames.json.inputs.json")
        );
    }
}
