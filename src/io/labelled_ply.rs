//! Labels in a PLY: writes a cloud with a `label` uint property per vertex (binary
//! little-endian) and reads that property back (or `class` / `semantic`) for a cloud.

use std::path::Path;

use crate::io::label_common::{check_count, LabelFileError};
use crate::io::ply::{read_ply_path, write_ply_path};
use crate::labels::LabelId;
use crate::scene::PointCloud;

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
