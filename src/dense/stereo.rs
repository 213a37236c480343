//! The dense step for video and frames tours: multi-view stereo (`mvs`) on the tour's COLMAP
//! model and frames, and the dense model whose tracks are the views that agreed on each point
//! (their projections as keypoints), so back-projection votes on dense points as on RGB-D ones.

use std::path::{Path, PathBuf};
use std::time::Instant;

use indexmap::IndexMap;

use super::mvs::{depth_maps, fuse, MvsCloud, MvsOptions};
use super::{DenseCloud, DenseError};
use crate::progress::Progress;
use crate::scene::{Keypoint, Point3D, Point3DId, Reconstruction, TrackElement};

/// What [`dense_model_from_stereo`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoStats {
    pub frames: usize,
    /// Frames whose depth map has any depth.
    pub frames_with_depth: usize,
    /// Mean share of pixels with a depth over the frames.
    pub mean_coverage: f64,
    pub points: usize,
    pub observations: usize,
    pub depth_seconds: f64,
    pub fusion_seconds: f64,
}

/// Depth maps of every registered image of `model` (files in `image_dir`), fused into a dense
/// cloud, and the model with the fused points as points3D (tracks: the agreeing views, at most
/// `max_track_length`, evenly spread; 0 = all).
pub fn dense_model_from_stereo(
    model: &Reconstruction,
    image_dir: &Path,
    options: &MvsOptions,
    max_track_length: usize,
    progress: &Progress,
) -> Result<(DenseCloud, Reconstruction, StereoStats), DenseError> {
    let started = Instant::now();
    let maps = depth_maps(model, image_dir, options, progress)?;
    let depth_seconds = started.elapsed().as_secs_f64();
    let coverage: Vec<f64> = maps.iter().map(|m| m.coverage()).collect();
    let started = Instant::now();
    let cloud = fuse(model, &maps, image_dir, options, progress)?;
    let fusion_seconds = started.elapsed().as_secs_f64();
    let dense = model_from_views(model, &cloud, max_track_length);
    let stats = StereoStats {
        frames: maps.len(),
        frames_with_depth: coverage.iter().filter(|&&c| c > 0.0).count(),
        mean_coverage: coverage.iter().sum::<f64>() / coverage.len().max(1) as f64,
        points: cloud.len(),
        observations: dense.points3d.values().map(|p| p.track.len()).sum(),
        depth_seconds,
        fusion_seconds,
    };
    let out = DenseCloud {
        positions: cloud.positions,
        colors: cloud.colors,
        normals: cloud.normals,
    };
    Ok((out, dense, stats))
}

/// `model`'s cameras and images with `cloud`'s points as points3D (ids 1..=N in its order); each
/// point's track is its views (capped), each observation a keypoint at its projection.
pub fn model_from_views(
    model: &Reconstruction,
    cloud: &MvsCloud,
    max_track_length: usize,
) -> Reconstruction {
    let mut images = model.images.clone();
    for image in images.values_mut() {
        image.keypoints.clear();
    }
    let mut points3d = IndexMap::with_capacity(cloud.len());
    for (i, (p, views)) in cloud.positions.iter().zip(&cloud.views).enumerate() {
        let id = Point3DId(i as u64 + 1);
        let xyz = glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        let c = views.len();
        let cap = if max_track_length == 0 {
            c
        } else {
            max_track_length
        };
        let mut track = Vec::with_capacity(c.min(cap));
        for (k, image_id) in views.iter().enumerate() {
            if !crate::posed::evenly_kept(k, c, cap) {
                continue;
            }
            let Some(image) = images.get_mut(image_id) else {
                continue;
            };
            let Some(camera) = model.cameras.get(&image.camera_id) else {
                continue;
            };
            let Some(xy) = camera.project(image.world_to_camera(xyz)) else {
                continue;
            };
            track.push(TrackElement {
                image_id: *image_id,
                point2d_idx: image.keypoints.len() as u32,
            });
            image.keypoints.push(Keypoint {
                xy,
                point3d_id: Some(id),
            });
        }
        let rgb = cloud.colors.get(i).copied().unwrap_or([128, 128, 128]);
        points3d.insert(
            id,
            Point3D {
                id,
                xyz,
                rgb,
                error: 0.0,
                track,
            },
        );
    }
    Reconstruction {
        cameras: model.cameras.clone(),
        images,
        points3d,
    }
}

/// The folder that holds a model's images: the first of `candidates` with its first image.
pub fn image_dir_of(model: &Reconstruction, candidates: &[PathBuf]) -> Option<PathBuf> {
    let first = model.images.values().next()?;
    candidates
        .iter()
        .find(|d| d.join(&first.name).is_file())
        .cloned()
}
