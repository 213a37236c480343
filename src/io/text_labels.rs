//! ScanNet-style text labels (`.txt`): one non-negative integer label per line, in point order,
//! as ScanNet's evaluate_semantic_label.py reads them.

use std::path::Path;

use crate::io::atomic::write_bytes_atomic;
use crate::io::label_common::{corrupt, read_file, LabelFileError};
use crate::labels::LabelId;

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
