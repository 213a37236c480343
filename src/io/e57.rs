//! E57 scans through the `e57` crate: every point cloud of the file merged into one (poses
//! applied, spherical coordinates converted), with the scan index kept per point, colours (or
//! grey from intensity) and intensity. E57 has no standard label field: labels go out as LAS/PLY.

use std::path::{Path, PathBuf};

use crate::io::cloud_common::display_origin;
use crate::progress::Progress;
use crate::scene::PointCloud;

/// Points between progress updates and cancel checks.
const STEP: usize = 1 << 16;

/// Errors reading E57, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum E57Error {
    #[error("{path}: not a readable E57 file: {source}")]
    Header { path: PathBuf, source: e57::Error },
    #[error("{path}: scan {scan}: cannot read its points: {source}")]
    Points {
        path: PathBuf,
        scan: usize,
        source: e57::Error,
    },
    #[error("{path}: scan {scan}: corrupted data (the decoder failed)")]
    Corrupt { path: PathBuf, scan: usize },
    #[error("{path}: scan {scan}: truncated: {expected} points declared, {found} read")]
    Truncated {
        path: PathBuf,
        scan: usize,
        expected: u64,
        found: u64,
    },
    #[error("reading {path} was cancelled")]
    Cancelled { path: PathBuf },
}

/// An E57 file read: the merged cloud (positions relative to `origin`), the scan each point came
/// from (index into the file's point clouds), and intensity (0..1) where the scans have it.
#[derive(Debug, Clone, PartialEq)]
pub struct E57Cloud {
    pub cloud: PointCloud,
    pub origin: [f64; 3],
    pub scan_index: Vec<u32>,
    pub intensity: Option<Vec<f32>>,
    pub scans: usize,
    /// Points without valid Cartesian coordinates (direction-only or invalid), left out.
    pub skipped: u64,
}

/// Open an E57 file: all scans merged in file order.
pub fn read_e57_path(path: &Path, progress: &Progress) -> Result<E57Cloud, E57Error> {
    let p = path.to_path_buf();
    // The decoder is new code facing hostile input: a panic in it is a bad file.
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(path, progress))) {
        Ok(r) => r,
        Err(_) => Err(E57Error::Corrupt { path: p, scan: 0 }),
    }
}

fn read(path: &Path, progress: &Progress) -> Result<E57Cloud, E57Error> {
    let mut reader = e57::E57Reader::from_file(path).map_err(|source| E57Error::Header {
        path: path.to_path_buf(),
        source,
    })?;
    let scans = reader.pointclouds();
    let total: u64 = scans.iter().map(|s| s.records).sum();
    let bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    let cap = total.min(bytes) as usize;
    let any_intensity = scans.iter().any(|s| s.has_intensity());
    let (mut xyz, mut colors, mut scan_index) = (
        Vec::with_capacity(cap),
        Vec::with_capacity(cap),
        Vec::with_capacity(cap),
    );
    let mut intensity = Vec::with_capacity(if any_intensity { cap } else { 0 });
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let (mut done, mut skipped) = (0usize, 0u64);
    for (scan, pc) in scans.iter().enumerate() {
        let points = reader
            .pointcloud_simple(pc)
            .map_err(|source| E57Error::Points {
                path: path.to_path_buf(),
                scan,
                source,
            })?;
        let mut found = 0u64;
        for point in points {
            if done % STEP == 0 {
                if progress.check().is_err() {
                    return Err(E57Error::Cancelled {
                        path: path.to_path_buf(),
                    });
                }
                progress.set_done(done, total as usize);
            }
            done += 1;
            found += 1;
            let point = point.map_err(|source| E57Error::Points {
                path: path.to_path_buf(),
                scan,
                source,
            })?;
            let e57::CartesianCoordinate::Valid { x, y, z } = point.cartesian else {
                skipped += 1;
                continue;
            };
            let p = [x, y, z];
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
            xyz.push(p);
            // colour, or grey from intensity (the crate's default), else light grey
            let c = point.color.map_or([200; 3], |c| {
                [c.red, c.green, c.blue].map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            });
            colors.push(c);
            scan_index.push(scan as u32);
            if any_intensity {
                intensity.push(point.intensity.unwrap_or(0.0));
            }
        }
        if found != pc.records {
            return Err(E57Error::Truncated {
                path: path.to_path_buf(),
                scan,
                expected: pc.records,
                found,
            });
        }
    }
    let origin = if xyz.is_empty() {
        [0.0; 3]
    } else {
        display_origin(lo, hi)
    };
    let positions = xyz
        .iter()
        .map(|p: &[f64; 3]| [0, 1, 2].map(|k| (p[k] - origin[k]) as f32))
        .collect();
    Ok(E57Cloud {
        cloud: PointCloud {
            positions,
            colors,
            labels: None,
            point_ids: None,
        },
        origin,
        scan_index,
        intensity: any_intensity.then_some(intensity),
        scans: scans.len(),
        skipped,
    })
}
