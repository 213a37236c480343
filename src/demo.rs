//! The bundled demo: the default synthetic room with its exact ground truth and a predicted
//! labelling made by corrupting a share of the labels, plus the small per-class IoU the viewer
//! shows until `eval` lands. No GUI or GPU here, so the CLI and tests use it too.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::labels::{LabelId, LabelTable, UNLABELED};
use crate::scene::PointCloud;
use crate::synthetic::{generate, SyntheticConfig, SyntheticScene};

/// Share of points whose label the demo prediction changes.
pub const DEMO_CORRUPTION: f64 = 0.15;

/// The demo scene: the synthetic room, its cloud (prediction in `labels`), ground truth.
pub struct DemoScene {
    pub scene: SyntheticScene,
    pub cloud: PointCloud,
    pub ground_truth: Vec<LabelId>,
}

/// Generate the demo (deterministic: seeded).
pub fn demo_scene() -> DemoScene {
    let scene = generate(&SyntheticConfig::default());
    let mut cloud = scene.reconstruction.to_point_cloud();
    let ground_truth = scene.point_labels.clone();
    cloud.labels = Some(corrupt_labels(
        &ground_truth,
        &scene.table,
        DEMO_CORRUPTION,
        11,
    ));
    DemoScene {
        scene,
        cloud,
        ground_truth,
    }
}

/// A "prediction": each label is replaced with probability `share` by a different label of
/// `table` (drawn uniformly among the others, unlabeled included), seeded.
pub fn corrupt_labels(
    labels: &[LabelId],
    table: &LabelTable,
    share: f64,
    seed: u64,
) -> Vec<LabelId> {
    let ids: Vec<LabelId> = table.labels().iter().map(|l| l.id).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    labels
        .iter()
        .map(|&l| {
            if ids.len() > 1 && rng.random_bool(share.clamp(0.0, 1.0)) {
                let mut other = ids[rng.random_range(0..ids.len() - 1)];
                if other == l {
                    other = ids[ids.len() - 1];
                }
                other
            } else {
                l
            }
        })
        .collect()
}

/// Per-class IoU = TP / (TP + FP + FN) for label ids `0..num_labels` (index = id); points whose
/// ground truth is unlabeled are ignored; `None` where the denominator is 0 (and for id 0).
pub fn per_class_iou(
    ground_truth: &[LabelId],
    prediction: &[LabelId],
    num_labels: usize,
) -> Vec<Option<f64>> {
    let mut tp = vec![0u64; num_labels];
    let mut fp = vec![0u64; num_labels];
    let mut fn_ = vec![0u64; num_labels];
    for (&g, &p) in ground_truth.iter().zip(prediction) {
        if g == UNLABELED {
            continue;
        }
        let (g, p) = (g as usize, p as usize);
        if g == p {
            if g < num_labels {
                tp[g] += 1;
            }
        } else {
            if g < num_labels {
                fn_[g] += 1;
            }
            if p < num_labels {
                fp[p] += 1;
            }
        }
    }
    (0..num_labels)
        .map(|c| {
            let d = tp[c] + fp[c] + fn_[c];
            (c != UNLABELED as usize && d > 0).then(|| tp[c] as f64 / d as f64)
        })
        .collect()
}

/// Mean of the defined IoUs (`None` when none is defined).
pub fn mean_iou(ious: &[Option<f64>]) -> Option<f64> {
    let defined: Vec<f64> = ious.iter().flatten().copied().collect();
    (!defined.is_empty()).then(|| defined.iter().sum::<f64>() / defined.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_by_hand() {
        // gt:   1 1 2 2 0 3
        // pred: 1 2 2 2 1 0
        let gt = [1, 1, 2, 2, 0, 3];
        let pred = [1, 2, 2, 2, 1, 0];
        let iou = per_class_iou(&gt, &pred, 4);
        assert_eq!(iou[0], None);
        assert_eq!(iou[1], Some(1.0 / 2.0)); // tp 1, fn 1 (the ignored gt-0 point is no fp)
        assert_eq!(iou[2], Some(2.0 / 3.0)); // tp 2, fp 1
        assert_eq!(iou[3], Some(0.0)); // fn 1
        assert_eq!(mean_iou(&iou), Some((0.5 + 2.0 / 3.0 + 0.0) / 3.0));
        assert_eq!(per_class_iou(&[0, 0], &[1, 2], 3), vec![None, None, None]);
    }

    #[test]
    fn corruption_changes_about_the_share_asked_and_never_keeps_a_changed_label() {
        let table = LabelTable::builtin();
        let labels: Vec<LabelId> = (0..20_000).map(|i| (i % 12) as LabelId).collect();
        let pred = corrupt_labels(&labels, &table, 0.15, 3);
        let changed = labels.iter().zip(&pred).filter(|(a, b)| a != b).count();
        assert!((2700..3300).contains(&changed), "{changed}");
        assert_eq!(pred, corrupt_labels(&labels, &table, 0.15, 3), "seeded");
        assert!(pred.iter().all(|&l| l <= table.max_id()));
    }
}
