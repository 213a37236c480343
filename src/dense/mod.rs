//! Dense clouds: depth fusion of posed RGB-D frames (`rgbd`), multi-view stereo (`mvs`,
//! `stereo`) and, for the tour step, the files
//! of `TOUR/dense/<source>/`: a coloured PLY with normals and a COLMAP model whose points3D are
//! the dense points with the frames that see them as tracks, so back-projection needs no SIFT.

pub mod mvs;
mod rgbd;
mod score;
mod step;
mod stereo;

pub use rgbd::{free_space_counts, fuse_rgbd, FreeSpaceCount, RgbdFusionOptions, RgbdFusionStats};
pub use score::{geometry_score, GeometryScore};
pub use step::{
    dense_model_from_posed, dense_step, parse_dense_summary, read_dense_summary,
    write_dense_folder, DenseSettings, DenseSource, DenseSummary, DENSE_MODEL_DIR, DENSE_PLY,
    DENSE_SUMMARY,
};
pub use stereo::{dense_model_from_stereo, model_from_views, StereoStats};

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::io::atomic::{write_atomic, AtomicWriteError};

/// Errors of the dense step.
#[derive(Debug, thiserror::Error)]
pub enum DenseError {
    #[error("dense setting {setting}: {reason}")]
    Settings {
        setting: &'static str,
        reason: String,
    },
    #[error("{dir}: no frames to fuse")]
    NoFrames { dir: PathBuf },
    #[error("{path}: {reason}")]
    Image { path: PathBuf, reason: String },
    #[error(transparent)]
    Posed(#[from] crate::posed::PosedError),
    #[error(transparent)]
    Stereo(#[from] mvs::MvsError),
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Atomic(#[from] AtomicWriteError),
    #[error(transparent)]
    Colmap(#[from] crate::io::colmap::ColmapError),
    #[error(transparent)]
    Tour(#[from] crate::tour::TourError),
    #[error("{path}: {reason}")]
    Summary { path: PathBuf, reason: String },
    #[error("tour {tour}: {reason}")]
    Unsupported { tour: PathBuf, reason: String },
    #[error("tour {tour}: the fused cloud is empty: {reason}")]
    Empty { tour: PathBuf, reason: String },
    #[error(transparent)]
    Cancelled(#[from] crate::progress::Cancelled),
}

/// A dense cloud: positions, colours and unit normals (zero where unknown), one per point.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct DenseCloud {
    pub positions: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    pub normals: Vec<[f32; 3]>,
}

impl DenseCloud {
    pub fn with_capacity(n: usize) -> Self {
        DenseCloud {
            positions: Vec::with_capacity(n),
            colors: Vec::with_capacity(n),
            normals: Vec::with_capacity(n),
        }
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// The points and colours as a plain cloud (normals dropped).
    pub fn to_point_cloud(&self) -> crate::scene::PointCloud {
        let mut cloud = crate::scene::PointCloud::with_capacity(self.len());
        cloud.positions.extend_from_slice(&self.positions);
        cloud.colors.extend_from_slice(&self.colors);
        cloud
    }
}

/// Writes `cloud` as binary little-endian PLY with `x y z nx ny nz red green blue`, atomically.
/// Every reader of the app reads it (extra properties are skipped).
pub fn write_dense_ply(path: &Path, cloud: &DenseCloud) -> Result<(), DenseError> {
    let n = cloud.len();
    if cloud.colors.len() != n || cloud.normals.len() != n {
        return Err(DenseError::Write {
            path: path.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{n} positions, {} colours and {} normals",
                    cloud.colors.len(),
                    cloud.normals.len()
                ),
            ),
        });
    }
    write_atomic(path, |w| {
        let header = format!(
            "ply\nformat binary_little_endian 1.0\ncomment written by tourlabel (dense)\n\
             element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n\
             property float nx\nproperty float ny\nproperty float nz\n\
             property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n"
        );
        let io = |source| DenseError::Write {
            path: path.to_path_buf(),
            source,
        };
        w.write_all(header.as_bytes()).map_err(io)?;
        let mut buf = Vec::with_capacity(1 << 20);
        for i in 0..n {
            for v in cloud.positions[i].iter().chain(&cloud.normals[i]) {
                buf.extend_from_slice(&v.to_le_bytes());
            }
            buf.extend_from_slice(&cloud.colors[i]);
            if buf.len() >= 1 << 20 {
                w.write_all(&buf).map_err(io)?;
                buf.clear();
            }
        }
        w.write_all(&buf).map_err(io)?;
        w.flush().map_err(io)
    })
}
