//! The bundled demo: the default synthetic room with its exact ground truth and a predicted
//! labelling made by corrupting a share of the labels (the app scores it with `eval`). No GUI
//! or GPU here, so the CLI and tests use it too; also the
//! generated clouds of the renderer benchmarks.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::labels::{LabelId, LabelTable};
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
    // A prediction never holds background (segmenters do not predict it).
    let ids: Vec<LabelId> = table
        .labels()
        .iter()
        .filter(|l| !l.background)
        .map(|l| l.id)
        .collect();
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

/// A generated cloud of `n` points filling a 10 m x 8 m x 3 m box with random colours.
pub fn generated_cloud(n: usize, seed: u64) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cloud = PointCloud::with_capacity(n);
    for _ in 0..n {
        let p = glam::Vec3::new(
            rng.random_range(-5.0..5.0),
            rng.random_range(-4.0..4.0),
            rng.random_range(0.0..3.0),
        );
        cloud.positions.push(p.to_array());
        cloud
            .colors
            .push([rng.random(), rng.random(), rng.random()]);
    }
    cloud.labels = Some((0..n).map(|i| (i % 12) as LabelId).collect());
    cloud
}

#[cfg(test)]
mod tests {
    use super::*;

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
