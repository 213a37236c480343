//! Ground truth for a tour reconstructed by COLMAP from frames whose true poses are known: the
//! tour's cameras are aligned to the true ones by a similarity (RANSAC + Umeyama over camera
//! centres), then every tour point takes the label of its nearest ground-truth point.

use std::collections::HashMap;

use glam::DVec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::align::{frame_key, ransac_sim3, Alignment, RansacConfig};
use super::EvalError;
use crate::labels::{LabelId, UNLABELED};
use crate::scene::{PointCloud, Reconstruction};
use crate::video::FramesIndex;

/// How tour images are paired with the images of the true-pose model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PosePairing {
    /// By file stem, or by the source image frames.json records for a tour frame.
    ByName,
    /// The true images, sorted by name, were taken at `fps` (image k at k / fps seconds); each
    /// tour frame pairs with the one at its timestamp (frames.json), within half a true frame.
    ByTime { fps: f64 },
}

/// Settings of [`transfer_ground_truth`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruthOptions {
    pub pairing: PosePairing,
    /// A tour point farther than this from every ground-truth point (in the ground truth's units,
    /// after alignment) gets no ground truth (label 0, not annotated).
    pub max_distance: f64,
    pub ransac: RansacConfig,
}

impl Default for GroundTruthOptions {
    fn default() -> Self {
        Self {
            pairing: PosePairing::ByName,
            max_distance: 0.05,
            ransac: RansacConfig::default(),
        }
    }
}

/// The tour's points with ground-truth labels, and how well the two lined up.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruthTransfer {
    /// One final label per tour point (model order); 0 where no ground-truth point was near.
    pub labels: Vec<LabelId>,
    pub alignment: Alignment,
    /// Tour points with a ground-truth point within `max_distance`.
    pub with_partner: usize,
    /// Median distance of the partnered points to their ground-truth point.
    pub median_distance: f64,
    /// Tour images paired with a true image.
    pub paired_images: usize,
    pub tour_images: usize,
}

/// Camera-centre pairs (tour, true) under `pairing`.
pub fn pair_cameras(
    tour: &Reconstruction,
    frames: Option<&FramesIndex>,
    truth: &Reconstruction,
    pairing: PosePairing,
) -> (Vec<DVec3>, Vec<DVec3>) {
    let by_file: HashMap<&str, &crate::video::FrameInfo> = frames
        .map(|f| f.frames.iter().map(|fr| (fr.file.as_str(), fr)).collect())
        .unwrap_or_default();
    let mut truth_sorted: Vec<_> = truth.images.values().collect();
    truth_sorted.sort_by(|a, b| a.name.cmp(&b.name));
    let truth_by_key: HashMap<String, DVec3> = truth_sorted
        .iter()
        .map(|im| (frame_key(&im.name), im.centre()))
        .collect();
    let mut tour_sorted: Vec<_> = tour.images.values().collect();
    tour_sorted.sort_by(|a, b| a.name.cmp(&b.name));
    let mut src = Vec::new();
    let mut dst = Vec::new();
    for im in tour_sorted {
        let file = std::path::Path::new(&im.name)
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| im.name.clone());
        let info = by_file.get(file.as_str());
        let partner = match pairing {
            PosePairing::ByName => truth_by_key.get(&frame_key(&im.name)).copied().or_else(|| {
                let source = info?.source.as_deref()?;
                truth_by_key.get(&frame_key(source)).copied()
            }),
            PosePairing::ByTime { fps } => info.and_then(|fr| {
                let k = fr.timestamp * fps;
                let nearest = k.round();
                ((k - nearest).abs() <= 0.5 && nearest >= 0.0)
                    .then(|| truth_sorted.get(nearest as usize).map(|t| t.centre()))
                    .flatten()
            }),
        };
        if let Some(t) = partner {
            src.push(im.centre());
            dst.push(t);
        }
    }
    (src, dst)
}

/// Align `tour` to `truth` by their cameras and give each tour point the label of the nearest
/// point of `gt` (positions in the true poses' frame, final labels).
pub fn transfer_ground_truth(
    tour: &Reconstruction,
    frames: Option<&FramesIndex>,
    truth: &Reconstruction,
    gt: &PointCloud,
    options: &GroundTruthOptions,
) -> Result<GroundTruthTransfer, EvalError> {
    let gt_labels = gt.labels.as_ref().ok_or_else(|| EvalError::Invalid {
        what: "ground-truth cloud".into(),
        reason: "has no labels".into(),
    })?;
    if gt.positions.is_empty() {
        return Err(EvalError::Empty {
            what: "ground-truth cloud".into(),
        });
    }
    let (src, dst) = pair_cameras(tour, frames, truth, options.pairing);
    if src.len() < 3 {
        let hint = match options.pairing {
            PosePairing::ByName => {
                "matched by file name; for a video tour give the true frames' rate (--poses-fps)"
            }
            PosePairing::ByTime { .. } => {
                "matched by frames.json timestamps and the true frames' rate"
            }
        };
        return Err(EvalError::TooFewCorrespondences {
            what: format!(
                "tour images with a true pose ({} tour images, {} true; {hint})",
                tour.images.len(),
                truth.images.len()
            ),
            found: src.len(),
            needed: 3,
        });
    }
    let alignment = ransac_sim3(&src, &dst, &options.ransac)?;
    let tree: ImmutableKdTree<f32, 3> =
        ImmutableKdTree::new_from_slice(&gt.positions).map_err(|e| EvalError::Invalid {
            what: "ground-truth cloud".into(),
            reason: format!("cannot build a k-d tree: {e:?}"),
        })?;
    let max2 = options.max_distance * options.max_distance;
    let found: Vec<(LabelId, Option<f64>)> = tour
        .points3d
        .values()
        .collect::<Vec<_>>()
        .par_iter()
        .map(|p| {
            let q = alignment.sim3.apply(p.xyz).as_vec3().to_array();
            let nn = tree
                .query(&q)
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute();
            if (nn.distance as f64) <= max2 {
                let label = gt_labels
                    .get(nn.item as usize)
                    .copied()
                    .unwrap_or(UNLABELED);
                (label, Some((nn.distance as f64).sqrt()))
            } else {
                (UNLABELED, None)
            }
        })
        .collect();
    let mut distances: Vec<f64> = found.iter().filter_map(|f| f.1).collect();
    distances.sort_by(f64::total_cmp);
    Ok(GroundTruthTransfer {
        labels: found.iter().map(|f| f.0).collect(),
        with_partner: distances.len(),
        median_distance: distances
            .get(distances.len() / 2)
            .copied()
            .unwrap_or(f64::NAN),
        alignment,
        paired_images: src.len(),
        tour_images: tour.images.len(),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::eval::Sim3;
    use crate::synthetic::{generate, SyntheticConfig};
    use glam::DQuat;

    /// The synthetic room moved by a known similarity, as COLMAP's arbitrary frame would be.
    fn moved(rec: &Reconstruction, t: &Sim3) -> Reconstruction {
        let mut out = rec.clone();
        for p in out.points3d.values_mut() {
            p.xyz = t.apply(p.xyz);
        }
        for im in out.images.values_mut() {
            // world' = t(world): R' = R * t.R^-1, centre' = t(centre)
            let centre = t.apply(im.centre());
            im.rotation = (im.rotation * t.rotation.inverse()).normalize();
            im.translation = -(im.rotation * centre);
        }
        out
    }

    #[test]
    fn labels_come_back_through_an_unknown_similarity() {
        let scene = generate(&SyntheticConfig::default());
        let t = Sim3 {
            scale: 0.37,
            rotation: DQuat::from_axis_angle(DVec3::new(0.3, -1.0, 0.2).normalize(), 1.1),
            translation: DVec3::new(4.0, -2.0, 0.5),
        };
        let tour = moved(&scene.reconstruction, &t);
        let mut gt = scene.reconstruction.to_point_cloud();
        gt.labels = Some(scene.point_labels.clone());
        let out = transfer_ground_truth(
            &tour,
            None,
            &scene.reconstruction,
            &gt,
            &GroundTruthOptions::default(),
        )
        .unwrap();
        assert_eq!(out.paired_images, scene.reconstruction.images.len());
        assert!((out.alignment.sim3.scale - 1.0 / 0.37).abs() < 1e-6);
        assert_eq!(out.with_partner, gt.len());
        assert_eq!(out.labels, scene.point_labels);
        assert!(out.median_distance < 1e-5);
    }

    #[test]
    fn too_few_paired_cameras_say_how_to_pair_them() {
        let scene = generate(&SyntheticConfig::default());
        let mut tour = scene.reconstruction.clone();
        for im in tour.images.values_mut() {
            im.name = format!("other_{}", im.name);
        }
        let mut gt = scene.reconstruction.to_point_cloud();
        gt.labels = Some(scene.point_labels.clone());
        let err = transfer_ground_truth(
            &tour,
            None,
            &scene.reconstruction,
            &gt,
            &GroundTruthOptions::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("--poses-fps"), "{err}");
    }
}
