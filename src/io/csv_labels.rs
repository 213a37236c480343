//! CSV labels: a `point_id,label` header, then one row per point; the point id is the COLMAP
//! point3D id when the cloud has ids, else the point index. Every point must be listed once.

use std::path::Path;

use crate::io::atomic::write_bytes_atomic;
use crate::io::label_common::{check_count, corrupt, read_file, LabelFileError};
use crate::labels::LabelId;
use crate::scene::Point3DId;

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
