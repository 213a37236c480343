//! SemanticKITTI `.label` files: one u32 little-endian per point, the class in the lower 16 bits
//! and the instance id in the upper 16; no header, so the file size is 4 x the point count.

use std::path::Path;

use crate::io::atomic::write_bytes_atomic;
use crate::io::label_common::{check_count, corrupt, read_file, LabelFileError};
use crate::labels::LabelId;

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
pub(super) fn read_kitti_words(path: &Path) -> Result<Vec<u32>, LabelFileError> {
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
