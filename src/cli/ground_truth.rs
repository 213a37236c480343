//! `tourlabel ground-truth TOUR --cloud GT --poses MODEL`: ground truth on the tour's own points
//! when its frames have true poses: align colmap/original to the true cameras, take each
//! point's nearest ground-truth label, write TOUR/labels/ground_truth.ply for `tourlabel eval`.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use super::eval::{map_labels, MappingArg};
use tourlabel::eval::ground_truth::{transfer_ground_truth, GroundTruthOptions, PosePairing};
use tourlabel::eval::tour::{find_model, load_labelled_cloud_with_origin};
use tourlabel::labels::LabelTable;
use tourlabel::tour::Tour;

#[derive(Debug, Clone, clap::Args)]
pub struct GroundTruthArgs {
    /// The tour folder (after `reconstruct`: colmap/original holds its model).
    pub tour: PathBuf,
    /// The labelled ground-truth cloud (any cloud format with labels).
    #[arg(long)]
    pub cloud: PathBuf,
    /// A COLMAP model of the true camera poses (e.g. `tourlabel posed` or `synth --video`'s
    /// true_model). When its points are the cloud's points (same count), their positions are
    /// used, so a cloud in another frame (ScanNet's axis-aligned one) still lines up.
    #[arg(long)]
    pub poses: PathBuf,
    /// What the cloud's label ids mean.
    #[arg(long, value_enum, default_value = "auto")]
    pub gt_mapping: MappingArg,
    /// The true images, sorted by name, were taken at this rate: tour frames pair with them by
    /// timestamp (a tour made from a video of them). Default: pair by file name.
    #[arg(long)]
    pub poses_fps: Option<f64>,
    /// Tour points farther than this from every ground-truth point (after alignment, in the
    /// ground truth's units) get no ground truth.
    #[arg(long, default_value_t = 0.05)]
    pub max_distance: f64,
    /// ICP rounds refining the camera alignment on the points (0: cameras only).
    #[arg(long, default_value_t = 50)]
    pub icp_rounds: usize,
}

pub fn run(args: &GroundTruthArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let original = tour.dir().join("colmap").join("original");
    let model = find_model(&original)?.with_context(|| {
        format!(
            "{} holds no model: run `tourlabel reconstruct {}` first",
            original.display(),
            args.tour.display()
        )
    })?;
    let truth_dir = tourlabel::io::colmap::find_model_dir(&args.poses)?;
    let truth = tourlabel::io::colmap::read_model(&truth_dir)
        .with_context(|| format!("reading the true poses {}", truth_dir.display()))?;
    let (mut gt, _) = load_labelled_cloud_with_origin(&args.cloud)?;
    if gt.labels.is_none() {
        bail!(
            "{}: the ground truth has no label property",
            args.cloud.display()
        );
    }
    let table = LabelTable::builtin();
    map_labels(
        &mut gt,
        args.gt_mapping,
        &table,
        None,
        &args.cloud,
        "--gt-mapping",
    )?;
    if truth.points3d.len() == gt.len() {
        gt.positions = truth
            .points3d
            .values()
            .map(|p| p.xyz.as_vec3().to_array())
            .collect();
    }
    let frames = tour.load_frames().ok();
    let options = GroundTruthOptions {
        pairing: match args.poses_fps {
            Some(fps) => PosePairing::ByTime { fps },
            None => PosePairing::ByName,
        },
        max_distance: args.max_distance,
        icp_rounds: args.icp_rounds,
        ..GroundTruthOptions::default()
    };
    let out = transfer_ground_truth(&model, frames.as_ref(), &truth, &gt, &options)?;
    let mut cloud = model.to_point_cloud();
    cloud.labels = Some(out.labels.clone());
    let dir = tour.dir().join("labels");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join("ground_truth.ply");
    tourlabel::io::ply::write_ply_path(&path, &cloud)?;
    let a = &out.alignment;
    println!(
        "aligned {} of {} tour images to their true poses ({} inliers, camera rms {:.4}, scale {:.4})",
        out.paired_images, out.tour_images, a.inliers, a.rms, a.sim3.scale
    );
    println!(
        "ICP on the points: {} rounds, median distance to the ground truth {:.4} -> {:.4} (scale {:.4})",
        out.icp_rounds,
        out.median_distance_cameras,
        out.median_distance_refined,
        out.refined.scale
    );
    println!(
        "{} of {} tour points have a ground-truth point within {} (median {:.4}) -> {}",
        out.with_partner,
        cloud.len(),
        args.max_distance,
        out.median_distance,
        path.display()
    );
    if out.with_partner == 0 {
        bail!(
            "no tour point lies within {} of the ground truth: the alignment failed or the units differ (--max-distance)",
            args.max_distance
        );
    }
    dense_ground_truth(&tour, &gt, &out.refined, args.max_distance)?;
    Ok(())
}

/// The same ground truth on the tour's dense cloud, when `tourlabel dense` made one: each dense
/// point (moved by the tour's alignment) takes its nearest ground-truth point's label within
/// `max_distance`, written as labels/ground_truth_dense.ply in the tour's frame (to paint on or
/// view beside the dense results; `eval` scores dense results on ground_truth.ply's points).
fn dense_ground_truth(
    tour: &Tour,
    gt: &tourlabel::scene::PointCloud,
    to_gt: &tourlabel::eval::Sim3,
    max_distance: f64,
) -> Result<()> {
    let Ok(source) = tourlabel::dense::DenseSource::of_tour(tour) else {
        return Ok(());
    };
    let ply = source.dir(tour).join(tourlabel::dense::DENSE_PLY);
    if !ply.is_file() {
        return Ok(());
    }
    let mut dense = tourlabel::io::ply::read_ply_path(&ply)?;
    let moved = tourlabel::scene::PointCloud {
        positions: dense
            .positions
            .iter()
            .map(|p| {
                to_gt
                    .apply(glam::DVec3::from_array(p.map(f64::from)))
                    .as_vec3()
                    .to_array()
            })
            .collect(),
        ..Default::default()
    };
    let t = tourlabel::eval::transfer_labels(
        &moved,
        gt,
        tourlabel::eval::Proximity::Absolute(max_distance),
    )?;
    dense.labels = Some(t.labels);
    let path = tour.dir().join("labels").join("ground_truth_dense.ply");
    tourlabel::io::ply::write_ply_path(&path, &dense)?;
    println!(
        "{} of {} dense points ({}) have a ground-truth point within {max_distance} -> {}",
        t.matched,
        dense.len(),
        ply.display(),
        path.display()
    );
    Ok(())
}
