//! One entry for every point-cloud file format (PLY, LAS/LAZ, PCD, E57), chosen by extension: open,
//! write a new file, or write labels into a file's own points. The format by extension and the
//! f64 display origin live in `cloud_common`, below every reader; what a file's label ids mean
//! in `label_meaning`.

use std::path::{Path, PathBuf};

use crate::io::asprs::AsprsError;
use crate::io::e57::{read_e57_path, E57Error};
use crate::io::las::{self, LasError};
use crate::io::pcd::{self, PcdEncoding, PcdError};
use crate::io::ply::{self, PlyError, PlyFormat};
use crate::progress::Progress;
use crate::scene::PointCloud;

pub use crate::io::cloud_common::{display_origin, shift_origin, CloudFormat};
use crate::io::label_meaning::LabelMeaningError;

/// Errors of the format-independent entry points; the format's own error names file and cause.
#[derive(Debug, thiserror::Error)]
pub enum CloudError {
    #[error(transparent)]
    Ply(#[from] PlyError),
    #[error(transparent)]
    Las(#[from] LasError),
    #[error(transparent)]
    Pcd(#[from] PcdError),
    #[error(transparent)]
    E57(#[from] E57Error),
    #[error(transparent)]
    Asprs(#[from] AsprsError),
    #[error(transparent)]
    Meaning(#[from] LabelMeaningError),
    #[error("{path}: not a point-cloud file tourlabel reads (.ply, .las, .laz, .pcd, .e57)")]
    Unsupported { path: PathBuf },
    #[error("{path}: {reason}")]
    CannotHold { path: PathBuf, reason: String },
}

/// A cloud file opened: positions relative to `origin` (f64, zero unless the file's
/// coordinates are large), labels as the file stores them (see
/// [`LabelMapping`](crate::io::label_meaning::LabelMapping)).
#[derive(Debug, Clone, PartialEq)]
pub struct OpenedCloud {
    pub cloud: PointCloud,
    pub origin: [f64; 3],
    pub format: CloudFormat,
    /// A line about the file for `info` (version, point format, encoding).
    pub detail: String,
    /// The scan each point came from, for files of several scans (E57).
    pub scan_index: Option<Vec<u32>>,
}

/// Open any supported cloud file.
pub fn read_cloud_path(path: &Path, progress: &Progress) -> Result<OpenedCloud, CloudError> {
    let format = CloudFormat::of(path).ok_or_else(|| CloudError::Unsupported {
        path: path.to_path_buf(),
    })?;
    progress.stage(format!(
        "reading {}",
        path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned()
        )
    ));
    Ok(match format {
        CloudFormat::Ply => OpenedCloud {
            cloud: ply::read_ply_path(path)?,
            origin: [0.0; 3],
            format,
            detail: format!("{:?}", ply::read_ply_format(path)?),
            scan_index: None,
        },
        CloudFormat::Las | CloudFormat::Laz => {
            let l = las::read_las_path(path, progress)?;
            let s = &l.summary;
            OpenedCloud {
                detail: format!(
                    "LAS {}.{}, point format {}{}{}, scale {:?}, offset {:?}",
                    s.version.0,
                    s.version.1,
                    s.point_format,
                    if s.compressed { " (LAZ)" } else { "" },
                    if s.extra_bytes > 0 {
                        format!(", {} extra bytes per point", s.extra_bytes)
                    } else {
                        String::new()
                    },
                    s.scale,
                    s.offset
                ),
                cloud: l.cloud,
                origin: l.origin,
                format,
                scan_index: None,
            }
        }
        CloudFormat::Pcd => {
            let p = pcd::read_pcd_path(path, progress)?;
            OpenedCloud {
                detail: format!("{:?}, fields {}", p.encoding, p.fields.join(" ")),
                cloud: p.cloud,
                origin: p.origin,
                format,
                scan_index: None,
            }
        }
        CloudFormat::E57 => {
            let e = read_e57_path(path, progress)?;
            OpenedCloud {
                detail: format!(
                    "{} scans merged{}{} (no label field: labels export as LAS/LAZ or PLY)",
                    e.scans,
                    if e.intensity.is_some() {
                        ", intensity"
                    } else {
                        ""
                    },
                    if e.skipped > 0 {
                        format!(
                            ", {} points without Cartesian coordinates left out",
                            e.skipped
                        )
                    } else {
                        String::new()
                    }
                ),
                cloud: e.cloud,
                origin: e.origin,
                format,
                scan_index: Some(e.scan_index),
            }
        }
    })
}

/// How a new file is encoded, where its format has a choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WriteOptions {
    pub ply: PlyFormat,
    pub pcd: PcdEncoding,
    /// Allow writing positions relative to the origin into a format that holds only f32
    /// positions (PLY), dropping the origin.
    pub drop_origin: bool,
}

impl Default for WriteOptions {
    fn default() -> Self {
        Self {
            ply: PlyFormat::BinaryLittleEndian,
            pcd: PcdEncoding::Binary,
            drop_origin: false,
        }
    }
}

/// Write `cloud` (positions relative to `origin`) as a new file of `path`'s format, with
/// `labels` (already in the file's ids) where given. Formats that cannot hold the data say so.
pub fn write_cloud_path(
    path: &Path,
    cloud: &PointCloud,
    origin: [f64; 3],
    labels: Option<&[u32]>,
    options: WriteOptions,
) -> Result<(), CloudError> {
    let format = CloudFormat::of(path).ok_or_else(|| CloudError::Unsupported {
        path: path.to_path_buf(),
    })?;
    match format {
        CloudFormat::Ply => {
            if origin != [0.0; 3] && !options.drop_origin {
                return Err(CloudError::CannotHold {
                    path: path.to_path_buf(),
                    reason: format!(
                        "PLY holds f32 positions, which lose millimetres at these coordinates \
                         (origin {origin:?}); write LAS/LAZ or PCD, or allow positions relative \
                         to the origin (--drop-origin)"
                    ),
                });
            }
            let mut c = cloud.clone();
            c.labels = labels.map(<[u32]>::to_vec);
            ply::write_ply_path_as(path, &c, options.ply)?;
        }
        CloudFormat::Las | CloudFormat::Laz => las::write_las_path(path, cloud, origin, labels)?,
        CloudFormat::Pcd => pcd::write_pcd_path(path, cloud, origin, labels, options.pcd)?,
        CloudFormat::E57 => {
            return Err(CloudError::CannotHold {
                path: path.to_path_buf(),
                reason: "tourlabel reads E57 but does not write it (E57 has no standard label                          field); write LAS/LAZ, PCD or PLY"
                    .into(),
            })
        }
    }
    Ok(())
}

/// Write `labels` (in the file's ids) into `src`'s own points and save as `out` (may be `src`):
/// LAS/LAZ classification and PCD `label` keep every other field; a PLY is rewritten with its
/// positions, colours and the new label property.
pub fn write_labels_into(
    src: &Path,
    out: &Path,
    labels: &[u32],
    progress: &Progress,
) -> Result<usize, CloudError> {
    let (sf, of) = (CloudFormat::of(src), CloudFormat::of(out));
    if sf == Some(CloudFormat::E57) {
        return e57_labels_beside(src, out, labels, progress);
    }
    let same = matches!(
        (sf, of),
        (
            Some(CloudFormat::Las | CloudFormat::Laz),
            Some(CloudFormat::Las | CloudFormat::Laz)
        )
    ) || (sf.is_some() && sf == of);
    if !same {
        return Err(CloudError::CannotHold {
            path: out.to_path_buf(),
            reason: format!(
                "labels go into a file of the source's own format ({}); use `tourlabel convert` \
                 to change formats",
                sf.map_or("unknown", CloudFormat::name)
            ),
        });
    }
    Ok(match sf {
        Some(CloudFormat::Las | CloudFormat::Laz) => {
            las::write_classes_into(src, out, labels, progress)? as usize
        }
        Some(CloudFormat::Pcd) => pcd::write_labels_into(src, out, labels, progress)?,
        Some(CloudFormat::Ply) => {
            let format = ply::read_ply_format(src)?;
            let mut cloud = ply::read_ply_path(src)?;
            if labels.len() != cloud.len() {
                return Err(CloudError::CannotHold {
                    path: src.to_path_buf(),
                    reason: format!("{} labels for {} points", labels.len(), cloud.len()),
                });
            }
            cloud.labels = Some(labels.to_vec());
            ply::write_ply_path_as(out, &cloud, format)?;
            cloud.len()
        }
        Some(CloudFormat::E57) | None => {
            return Err(CloudError::Unsupported {
                path: src.to_path_buf(),
            })
        }
    })
}

/// E57 has no standard label field: the merged cloud goes out as a new LAS/LAZ (the scan index
/// as `point_source_id`) or PLY with the labels.
fn e57_labels_beside(
    src: &Path,
    out: &Path,
    labels: &[u32],
    progress: &Progress,
) -> Result<usize, CloudError> {
    let e = read_e57_path(src, progress)?;
    if labels.len() != e.cloud.len() {
        return Err(CloudError::CannotHold {
            path: src.to_path_buf(),
            reason: format!("{} labels for {} points", labels.len(), e.cloud.len()),
        });
    }
    match CloudFormat::of(out) {
        Some(CloudFormat::Las | CloudFormat::Laz) => {
            let sources: Vec<u16> = e
                .scan_index
                .iter()
                .map(|&s| u16::try_from(s).unwrap_or(u16::MAX))
                .collect();
            las::write_las_path_with_sources(out, &e.cloud, e.origin, Some(labels), Some(&sources))?
        }
        Some(CloudFormat::Ply) => write_cloud_path(
            out,
            &e.cloud,
            e.origin,
            Some(labels),
            WriteOptions::default(),
        )?,
        _ => {
            return Err(CloudError::CannotHold {
                path: out.to_path_buf(),
                reason: "E57 has no standard label field: export its labels as a .las, .laz or                          .ply beside it"
                    .into(),
            })
        }
    }
    Ok(labels.len())
}
