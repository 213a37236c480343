//! Ground truth for a tour reconstructed by COLMAP from frames whose true poses are known: the
//! tour's cameras are aligned to the true ones by a similarity (RANSAC + Umeyama over camera
//! centres), refined by point-to-point ICP of the tour's points on the ground-truth cloud (an SfM
//! model's cameras fit true poses only to a few centimetres), then every tour point takes the
//! label of its nearest ground-truth point.

use std::collections::HashMap;

use glam::DVec3;

use super::align::{frame_key, ransac_sim3, refine_icp, Alignment, IcpConfig, RansacConfig, Sim3};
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
    /// ICP rounds refining the camera alignment on the points (0 = cameras only).
    pub icp_rounds: usize,
}

impl Default for GroundTruthOptions {
    fn default() -> Self {
        Self {
            pairing: PosePairing::ByName,
            max_distance: 0.05,
            ransac: RansacConfig::default(),
            icp_rounds: 50,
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
    /// The similarity the labels were transferred with: the cameras' (`alignment.sim3`) refined
    /// by ICP on the points.
    pub refined: Sim3,
    /// ICP rounds run, and the median nearest-ground-truth distance of all tour points before
    /// and after them.
    pub icp_rounds: usize,
    pub median_distance_cameras: f64,
    pub median_distance_refined: f64,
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
    let points: Vec<DVec3> = tour.points3d.values().map(|p| p.xyz).collect();
    let icp = refine_icp(
        &points,
        &gt.positions,
        alignment.sim3,
        &IcpConfig {
            rounds: options.icp_rounds,
            min_radius: 2.0 * options.max_distance,
            tolerance: 1e-3 * options.max_distance,
        },
    )?;
    let nn = &icp.nearest;
    let found: Vec<(LabelId, Option<f64>)> = nn
        .iter()
        .map(|&(item, distance)| {
            if distance <= options.max_distance {
                let label = gt_labels.get(item).copied().unwrap_or(UNLABELED);
                (label, Some(distance))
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
        refined: icp.sim3,
        icp_rounds: icp.rounds,
        median_distance_cameras: icp.median_before,
        median_distance_refined: icp.median_after,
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

    /// SfM cameras fit true poses only approximately: here the tour's camera centres sit 6%
    /// farther from their mean than its points imply, so the camera fit alone misplaces the
    /// points by up to ~15 cm, and ICP on the points puts them back.
    #[test]
    fn icp_on_the_points_corrects_an_alignment_the_cameras_got_wrong() {
        let scene = generate(&SyntheticConfig::default());
        let mut tour = scene.reconstruction.clone();
        let n = tour.images.len() as f64;
        let mean = tour.images.values().map(|im| im.centre()).sum::<DVec3>() / n;
        for im in tour.images.values_mut() {
            let centre = mean + 1.06 * (im.centre() - mean);
            im.translation = -(im.rotation * centre);
        }
        let mut gt = scene.reconstruction.to_point_cloud();
        gt.labels = Some(scene.point_labels.clone());
        let run = |icp_rounds| {
            let options = GroundTruthOptions {
                icp_rounds,
                max_distance: 0.02,
                ..GroundTruthOptions::default()
            };
            transfer_ground_truth(&tour, None, &scene.reconstruction, &gt, &options).unwrap()
        };
        let cameras_only = run(0);
        let refined = run(50);
        let right = |out: &GroundTruthTransfer| {
            out.labels
                .iter()
                .zip(&scene.point_labels)
                .filter(|(a, b)| a == b)
                .count() as f64
                / gt.len() as f64
        };
        assert!(
            cameras_only.median_distance_cameras > 0.03,
            "{}",
            cameras_only.median_distance_cameras
        );
        assert!(
            cameras_only.with_partner * 2 < gt.len(),
            "{}",
            cameras_only.with_partner
        );
        assert!(refined.icp_rounds > 0);
        assert!(
            refined.median_distance_refined < 1e-3,
            "{}",
            refined.median_distance_refined
        );
        assert!(
            (refined.refined.scale - 1.0).abs() < 1e-3,
            "{:?}",
            refined.refined
        );
        assert!(right(&refined) > 0.99, "{}", right(&refined));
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
