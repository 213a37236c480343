//! What the point-cloud readers share, below all of them and the `cloud` entry: the format of a
//! path by extension and the f64 display origin that keeps survey coordinates precise in f32.

use std::path::Path;

use crate::scene::PointCloud;

/// Coordinates beyond this (metres from 0) are re-centred for display.
const RECENTRE_BEYOND: f64 = 10_000.0;

/// A point-cloud file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloudFormat {
    Ply,
    Las,
    Laz,
    Pcd,
    E57,
}

impl CloudFormat {
    /// The format of a path, by extension (case-insensitive).
    pub fn of(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "ply" => CloudFormat::Ply,
            "las" => CloudFormat::Las,
            "laz" => CloudFormat::Laz,
            "pcd" => CloudFormat::Pcd,
            "e57" => CloudFormat::E57,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            CloudFormat::Ply => "PLY",
            CloudFormat::Las => "LAS",
            CloudFormat::Laz => "LAZ",
            CloudFormat::Pcd => "PCD",
            CloudFormat::E57 => "E57",
        }
    }
}

/// The origin positions are stored relative to, per axis: 0 while the axis stays within
/// 10 km of 0 (indoor scans keep their own frame), else the bounds' centre rounded to the
/// metre, so that f32 offsets keep sub-millimetre steps over a few kilometres.
pub fn display_origin(lo: [f64; 3], hi: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|k| {
        if lo[k].abs().max(hi[k].abs()) <= RECENTRE_BEYOND || !(lo[k] + hi[k]).is_finite() {
            0.0
        } else {
            ((lo[k] + hi[k]) / 2.0).round()
        }
    })
}

/// Re-express `cloud`'s positions (relative to `from`) relative to `to`.
pub fn shift_origin(cloud: &mut PointCloud, from: [f64; 3], to: [f64; 3]) {
    if from == to {
        return;
    }
    let d = [0, 1, 2].map(|k| from[k] - to[k]);
    for p in &mut cloud.positions {
        for k in 0..3 {
            p[k] = (f64::from(p[k]) + d[k]) as f32;
        }
    }
}
