//! Evaluation: standard IoU by hand and against numpy on the real ScanNet cloud, incremental
//! confusion against full recomputation, Sim(3) recovery with outliers, cross-reconstruction
//! transfer, and paper-mode IoU on clouds whose answer is worked out by hand.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::process::Command;

use glam::{DQuat, DVec3};
use indexmap::IndexMap;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tourlabel::eval::{
    align_reconstructions, paper_iou, ransac_sim3, standard_iou, standard_iou_rules,
    transfer_labels, umeyama, ConfusionMatrix, EvalError, IncrementalConfusion, IouRules,
    LabelChange, LabelSource, PaperCloud, PaperConfig, Proximity, RansacConfig, Scores, Sim3,
    Unpainted,
};
use tourlabel::labels::{LabelTable, BACKGROUND, UNLABELED};
use tourlabel::scene::{CameraId, Image, ImageId, PointCloud, Reconstruction};

fn table() -> LabelTable {
    LabelTable::builtin()
}

#[test]
fn standard_iou_small_cases_by_hand() {
    let t = table();
    // Ground truth entirely unlabeled: nothing is scored.
    let s = standard_iou(&[0, 0, 0], &[1, 2, 0], &t).unwrap();
    assert_eq!(s.miou, None);
    assert_eq!(s.accuracy, None);
    assert!(s
        .classes
        .iter()
        .all(|c| c.iou.is_none() && c.tp + c.fp + c.fn_ == 0));

    // gt:   bed bed bed  chair chair  -    rug
    // pred: bed  -  chair chair  bed  lamp rug
    let gt = [1, 1, 1, 4, 4, 0, 11];
    let pred = [1, 0, 4, 4, 1, 6, 11];
    let s = standard_iou(&gt, &pred, &t).unwrap();
    let c = |id| s.class(id).unwrap();
    // bed: TP 1; FN 2 (one predicted unlabeled, one chair); FP 1 (the chair point) -> 1/4
    assert_eq!(
        (c(1).tp, c(1).fp, c(1).fn_, c(1).iou),
        (1, 1, 2, Some(0.25))
    );
    // chair: TP 1; FP 1 (a bed point); FN 1 -> 1/3
    assert_eq!((c(4).tp, c(4).fp, c(4).fn_), (1, 1, 1));
    assert!((c(4).iou.unwrap() - 1.0 / 3.0).abs() < 1e-15);
    // lamp predicted only on ignored ground truth: empty denominator, excluded from the mean
    assert_eq!((c(6).tp, c(6).fp, c(6).fn_, c(6).iou), (0, 0, 0, None));
    assert_eq!(c(11).iou, Some(1.0));
    // classes in neither labelling
    assert_eq!(c(2).iou, None);
    assert_eq!(s.miou, Some((0.25 + 1.0 / 3.0 + 1.0) / 3.0));
    assert_eq!(s.accuracy, Some(3.0 / 6.0));

    // A class present in ground truth but never predicted has IoU 0 and counts in the mean.
    let s = standard_iou(&[3, 3, 5], &[3, 3, 0], &t).unwrap();
    assert_eq!(s.class(5).unwrap().iou, Some(0.0));
    assert_eq!(s.miou, Some(0.5));

    // Labels outside the table are rejected with the point named.
    let e = standard_iou(&[1, 40], &[1, 1], &t).unwrap_err();
    assert!(
        matches!(
            e,
            EvalError::LabelOutOfTable {
                point: 1,
                label: 40,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("--gt-mapping"), "{e}");
    assert!(matches!(
        standard_iou(&[1], &[1, 2], &t),
        Err(EvalError::LengthMismatch { gt: 1, pred: 2 })
    ));
}

/// A hand-made room: 4 bed points, 2 chair points and 14 wall points. Method `everything` labels
/// every point (the walls as bed); method `objects` leaves the walls alone and misses one bed
/// point. With background in the ground truth, `everything` must lose.
#[test]
fn labelling_walls_as_bed_loses_once_background_counts() {
    let t = table();
    let (bed, chair) = (1, 4);
    let mut gt_bg = vec![bed; 4];
    gt_bg.extend([chair; 2]);
    gt_bg.extend([BACKGROUND; 14]);
    let mut everything = vec![bed; 4];
    everything.extend([chair; 2]);
    everything.extend([bed; 14]);
    let mut objects = vec![bed, bed, bed, UNLABELED];
    objects.extend([chair; 2]);
    objects.extend([UNLABELED; 14]);
    // predicting background is predicting unlabeled
    let objects_bg: Vec<u32> = objects
        .iter()
        .enumerate()
        .map(|(i, &l)| if i >= 6 { BACKGROUND } else { l })
        .collect();

    // Background painted in the ground truth, default rules.
    let e = standard_iou(&gt_bg, &everything, &t).unwrap();
    let o = standard_iou(&gt_bg, &objects, &t).unwrap();
    let b = e.class(bed).unwrap();
    assert_eq!((b.tp, b.fp, b.fn_, b.iou), (4, 14, 0, Some(4.0 / 18.0)));
    assert_eq!(e.miou, Some((4.0 / 18.0 + 1.0) / 2.0));
    assert_eq!(e.accuracy, Some(6.0 / 20.0));
    let b = o.class(bed).unwrap();
    assert_eq!((b.tp, b.fp, b.fn_, b.iou), (3, 0, 1, Some(0.75)));
    assert_eq!(o.miou, Some((0.75 + 1.0) / 2.0));
    assert_eq!(o.accuracy, Some(19.0 / 20.0));
    assert!(o.miou > e.miou, "{:?} vs {:?}", o.miou, e.miou);
    assert_eq!((e.gt_background, e.no_background_warning()), (14, None));
    assert!(e.class(BACKGROUND).is_none() && e.classes.len() == 11);
    let mut o_bg = standard_iou(&gt_bg, &objects_bg, &t).unwrap();
    assert_eq!(o_bg, o);

    // The same room painted without background (walls left 0), read with Unpainted::Background.
    let gt_unpainted: Vec<u32> = gt_bg
        .iter()
        .map(|&l| if l == BACKGROUND { UNLABELED } else { l })
        .collect();
    let unpainted_bg = IouRules::default().with_unpainted(Unpainted::Background);
    let e2 = standard_iou_rules(&gt_unpainted, &everything, &t, unpainted_bg).unwrap();
    let o2 = standard_iou_rules(&gt_unpainted, &objects, &t, unpainted_bg).unwrap();
    assert_eq!((e2.miou, e2.accuracy), (e.miou, e.accuracy));
    assert_eq!((o2.miou, o2.accuracy), (o.miou, o.accuracy));
    assert_eq!(e2.classes, e.classes);
    assert!(o2.miou > e2.miou);
    // ... while with unpainted ignored nothing sees the walls, and the report says so
    let e3 = standard_iou(&gt_unpainted, &everything, &t).unwrap();
    let o3 = standard_iou(&gt_unpainted, &objects, &t).unwrap();
    assert!(e3.miou > o3.miou);
    assert!(e3
        .no_background_warning()
        .unwrap()
        .contains("use --unpainted background"));

    // The ScanNet rule gives the old numbers (walls ignored: labelling everything wins), from
    // either ground truth, and it is reported beside the background-counted mIoU.
    let old_everything = (Some(1.0), Some(1.0));
    let old_objects = (Some((0.75 + 1.0) / 2.0), Some(5.0 / 6.0));
    for gt in [&gt_bg, &gt_unpainted] {
        for rules in [
            IouRules::scannet(),
            IouRules::scannet().with_unpainted(Unpainted::Background),
        ] {
            let e4 = standard_iou_rules(gt, &everything, &t, rules).unwrap();
            let o4 = standard_iou_rules(gt, &objects, &t, rules).unwrap();
            assert_eq!((e4.miou, e4.accuracy), old_everything);
            assert_eq!((o4.miou, o4.accuracy), old_objects);
            assert_eq!(e4.miou_scannet, e4.miou);
            assert_eq!(e4.no_background_warning(), None);
        }
    }
    assert_eq!(e.miou_scannet, old_everything.0);
    assert_eq!(o.miou_scannet, old_objects.0);
    assert_eq!(e2.miou_scannet, old_everything.0);
    o_bg.rules = Some(IouRules::scannet());
    assert_ne!(o_bg, o, "the rules are part of the scores");
}

/// The NYU40 mapping of the ScanNet cloud gives exactly the background / unannotated / per-label
/// counts that numpy gives with the same table (tests/nyu40_mapping_check.py parses
/// assets/labels.toml and the PLY itself).
#[test]
fn nyu40_mapping_of_scannet_equals_numpy() {
    let t = table();
    let ply_path = common::shared("data/scannet-scene0000_00/scene0000_00_nyu40.ply");
    let cloud = tourlabel::io::ply::read_ply_path(&ply_path).unwrap();
    let nyu40 = cloud.labels.expect("the ScanNet PLY has a label property");
    let mapped: Vec<u32> = nyu40.iter().map(|&l| t.nyu40_to_final(l)).collect();
    let out = Command::new(common::python())
        .arg(common::root().join("tests/nyu40_mapping_check.py"))
        .arg(common::root().join("assets/labels.toml"))
        .arg(&ply_path)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "nyu40_mapping_check.py failed (needs numpy and plyfile: scripts/setup-test-env): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let np: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let count = |id: u32| mapped.iter().filter(|&&l| l == id).count() as u64;
    assert_eq!(np["points"].as_u64(), Some(mapped.len() as u64));
    assert_eq!(np["unannotated"].as_u64(), Some(count(UNLABELED)));
    assert_eq!(np["background"].as_u64(), Some(count(BACKGROUND)));
    for l in t.labels() {
        assert_eq!(
            np["per_label"][l.id.to_string()].as_u64(),
            Some(count(l.id)),
            "{}",
            l.name
        );
    }
    let nyu_count = |c: u32| nyu40.iter().filter(|&&l| l == c).count() as u64;
    for (k, v) in np["nyu40"].as_object().unwrap() {
        assert_eq!(v.as_u64(), Some(nyu_count(k.parse().unwrap())), "NYU40 {k}");
    }
    // What the scene holds: walls and floors are background, NYU40 0 and otherprop /
    // otherfurniture / otherstructure are unannotated.
    let (bg, unannotated) = (count(BACKGROUND), count(UNLABELED));
    assert!(bg >= nyu_count(1) + nyu_count(2), "{bg}");
    assert_eq!(
        unannotated,
        nyu_count(0) + nyu_count(38) + nyu_count(39) + nyu_count(40)
    );
    assert!(bg > 30_000 && unannotated > 10_000, "{bg} {unannotated}");
}

/// Standard IoU with background, written from the rules in the README: argv = gt, pred,
/// number of label ids, background id, unpainted (ignore|background), scannet (0|1).
const NUMPY_IOU: &str = r#"
import json, sys
import numpy as np
gt = np.fromfile(sys.argv[1], dtype="<u4").astype(np.int64)
pred = np.fromfile(sys.argv[2], dtype="<u4").astype(np.int64)
num, bg = int(sys.argv[3]), int(sys.argv[4])
unpainted, scannet = sys.argv[5], sys.argv[6] == "1"
scored = [c for c in range(1, num) if c != bg]
obj = np.isin(gt, scored)
if scannet:
    counted = obj
else:
    counted = obj | (gt == bg) | ((gt == 0) if unpainted == "background" else False)
bg_rows = counted & ~obj
out = {"classes": []}
ious = []
for c in scored:
    tp = int(np.sum((gt == c) & (pred == c)))
    fp = int(np.sum(counted & (gt != c) & (pred == c)))
    fn = int(np.sum((gt == c) & (pred != c)))
    d = tp + fp + fn
    iou = tp / d if d > 0 else None
    if iou is not None:
        ious.append(iou)
    out["classes"].append({"id": c, "tp": tp, "fp": fp, "fn": fn, "iou": iou})
out["miou"] = float(np.mean(ious)) if ious else None
correct = np.sum(obj & (gt == pred)) + np.sum(bg_rows & ((pred == 0) | (pred == bg)))
out["accuracy"] = float(correct / np.sum(counted))
out["background"] = int(np.sum(bg_rows))
print(json.dumps(out))
"#;

#[test]
fn standard_iou_on_scannet_equals_numpy() {
    let t = table();
    let ply = common::eval::read_fixed_ply(&common::shared(
        "data/scannet-scene0000_00/scene0000_00_nyu40.ply",
    ));
    assert_eq!(ply.labels.len(), 81_369);
    let gt: Vec<u32> = ply.labels.iter().map(|&l| t.nyu40_to_final(l)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let pred: Vec<u32> = gt
        .iter()
        .map(|&l| {
            if rng.random_bool(0.2) {
                rng.random_range(0..=t.max_id())
            } else {
                l
            }
        })
        .collect();
    let changed = gt.iter().zip(&pred).filter(|(a, b)| a != b).count();
    assert!(
        changed > 10_000,
        "perturbation changed only {changed} labels"
    );
    let labelled_classes = (1..=t.max_id()).filter(|c| gt.contains(c)).count();
    assert!(
        labelled_classes >= 6,
        "the ScanNet scene maps to only {labelled_classes} final labels"
    );

    let ours = standard_iou(&gt, &pred, &t).unwrap();
    assert!(ours.gt_background > 30_000, "{}", ours.gt_background);

    let dir = tempfile::tempdir().unwrap();
    let (gt_path, pred_path) = (dir.path().join("gt.bin"), dir.path().join("pred.bin"));
    common::eval::write_u32_le(&gt_path, &gt);
    common::eval::write_u32_le(&pred_path, &pred);
    let close = |a: Option<f64>, b: &serde_json::Value| match (a, b.as_f64()) {
        (Some(a), Some(b)) => (a - b).abs() <= 1e-12,
        (None, None) => b.is_null(),
        _ => false,
    };
    let unpainted_bg = IouRules::default().with_unpainted(Unpainted::Background);
    for (rules, unpainted, scannet) in [
        (IouRules::default(), "ignore", "0"),
        (unpainted_bg, "background", "0"),
        (IouRules::scannet(), "ignore", "1"),
    ] {
        let ours = standard_iou_rules(&gt, &pred, &t, rules).unwrap();
        let out = Command::new(common::python())
            .arg("-c")
            .arg(NUMPY_IOU)
            .arg(&gt_path)
            .arg(&pred_path)
            .arg((t.max_id() + 1).to_string())
            .arg(BACKGROUND.to_string())
            .arg(unpainted)
            .arg(scannet)
            .output()
            .expect("run python");
        assert!(
            out.status.success(),
            "numpy failed: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let np: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(
            close(ours.miou, &np["miou"]),
            "{rules:?}: miou {:?} vs {}",
            ours.miou,
            np["miou"]
        );
        assert!(
            close(ours.accuracy, &np["accuracy"]),
            "{rules:?}: accuracy {:?} vs {}",
            ours.accuracy,
            np["accuracy"]
        );
        if !rules.scannet {
            assert_eq!(np["background"].as_u64(), Some(ours.gt_background));
        }
        let np_classes = np["classes"].as_array().unwrap();
        assert_eq!(np_classes.len(), ours.classes.len());
        assert_eq!(ours.classes.len(), 11);
        for (c, n) in ours.classes.iter().zip(np_classes) {
            assert_eq!(n["id"].as_u64(), Some(u64::from(c.id)));
            assert_eq!(
                (n["tp"].as_u64(), n["fp"].as_u64(), n["fn"].as_u64()),
                (Some(c.tp), Some(c.fp), Some(c.fn_)),
                "{rules:?}: {}",
                c.name
            );
            assert!(
                close(c.iou, &n["iou"]),
                "{rules:?}: {}: {:?} vs {}",
                c.name,
                c.iou,
                n["iou"]
            );
        }
    }

    // The same labels through KITTI .label files score the same.
    let kitti = dir.path().join("pred.label");
    tourlabel::io::label_files::write_kitti_labels(&kitti, &pred, None).unwrap();
    let back = tourlabel::io::label_files::read_label_file(&kitti).unwrap();
    assert_eq!(standard_iou(&gt, &back, &t).unwrap(), ours);
}

/// Points 0..n with labels 0..num_labels, and a list of random edits of either layer.
/// Ground truth, prediction, edits (ground-truth layer?, point, new label) and batch sizes.
type EditCase = (Vec<u32>, Vec<u32>, Vec<(bool, usize, u32)>, Vec<usize>);

fn edit_case() -> impl Strategy<Value = EditCase> {
    (50usize..400).prop_flat_map(|n| {
        (
            prop::collection::vec(0u32..13, n),
            prop::collection::vec(0u32..13, n),
            prop::collection::vec((any::<bool>(), 0..n, 0u32..13), 1000..4000),
            prop::collection::vec(1usize..300, 1..40),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn incremental_equals_full_after_random_edits((mut gt, pred, edits, batch_sizes) in edit_case()) {
        let t = table();
        let n = t.max_id() as usize + 1;
        // background (12) in the ground truth from the start, besides what the edits paint
        gt[0] = BACKGROUND;
        let mut inc = IncrementalConfusion::new(gt.clone(), pred.clone(), n).unwrap();
        let (mut gt_now, mut pred_now) = (gt, pred);
        let mut rest = &edits[..];
        let mut sizes = batch_sizes.iter().cycle();
        while !rest.is_empty() {
            let k = (*sizes.next().unwrap()).min(rest.len());
            let (batch, tail) = rest.split_at(k);
            rest = tail;
            // Split the batch into runs of one layer, each applied as one call.
            let mut i = 0;
            while i < batch.len() {
                let layer_gt = batch[i].0;
                let mut changes = Vec::new();
                while i < batch.len() && batch[i].0 == layer_gt {
                    let (_, p, new) = batch[i];
                    let now = if layer_gt { &mut gt_now } else { &mut pred_now };
                    changes.push(LabelChange { point: p, old: now[p], new });
                    now[p] = new;
                    i += 1;
                }
                if layer_gt { inc.apply_gt_changes(&changes).unwrap() } else { inc.apply_pred_changes(&changes).unwrap() }
            }
            let full = ConfusionMatrix::from_labels(&gt_now, &pred_now, n).unwrap();
            prop_assert_eq!(inc.matrix(), &full);
        }
        prop_assert_eq!(inc.ground_truth(), &gt_now[..]);
        prop_assert_eq!(inc.prediction(), &pred_now[..]);
        for rules in [
            IouRules::default(),
            IouRules::default().with_unpainted(Unpainted::Background),
            IouRules::scannet(),
        ] {
            prop_assert_eq!(
                Scores::from_confusion(inc.matrix(), &t, rules),
                standard_iou_rules(&gt_now, &pred_now, &t, rules).unwrap()
            );
        }
    }
}

fn known_sim3() -> Sim3 {
    Sim3 {
        scale: 0.37,
        rotation: DQuat::from_euler(glam::EulerRot::ZYX, 1.1, -0.4, 2.3),
        translation: DVec3::new(-4.0, 12.5, 0.75),
    }
}

/// Camera centres on a circle at varying heights around a 6 x 5 m room (like the synthetic tour).
fn circle_centres(n: usize) -> Vec<DVec3> {
    (0..n)
        .map(|i| {
            let a = i as f64 / n as f64 * std::f64::consts::TAU;
            DVec3::new(
                3.0 + 2.4 * a.cos(),
                2.5 + 2.0 * a.sin(),
                1.4 + 0.3 * (3.0 * a).sin(),
            )
        })
        .collect()
}

fn assert_recovered(fit: &Sim3, truth: &Sim3) {
    assert!(
        (fit.scale - truth.scale).abs() < 1e-6,
        "scale {} vs {}",
        fit.scale,
        truth.scale
    );
    assert!(
        fit.rotation.angle_between(truth.rotation) < 1e-6,
        "rotation {:?} vs {:?}",
        fit.rotation,
        truth.rotation
    );
    assert!(
        (fit.translation - truth.translation).length() < 1e-6,
        "translation {} vs {}",
        fit.translation,
        truth.translation
    );
}

#[test]
fn sim3_recovered_exactly_and_with_20_percent_outliers() {
    let truth = known_sim3();
    let src = circle_centres(40);
    let dst: Vec<DVec3> = src.iter().map(|&p| truth.apply(p)).collect();
    assert_recovered(&umeyama(&src, &dst).unwrap(), &truth);
    let fit = ransac_sim3(&src, &dst, &RansacConfig::default()).unwrap();
    assert_recovered(&fit.sim3, &truth);
    assert_eq!(fit.inliers, 40);

    // 20% of the cameras moved far away: Umeyama alone is pulled off, RANSAC is not.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut bad = dst.clone();
    let outliers: Vec<usize> = (0..40).filter(|i| i % 5 == 2).collect();
    for &i in &outliers {
        bad[i] += DVec3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(1.0..3.0),
        );
    }
    let naive = umeyama(&src, &bad).unwrap();
    assert!((naive.translation - truth.translation).length() > 1e-3);
    let fit = ransac_sim3(&src, &bad, &RansacConfig::default()).unwrap();
    assert_recovered(&fit.sim3, &truth);
    assert_eq!(fit.inliers, 32);
    assert!(outliers.iter().all(|&i| !fit.inlier_mask[i]));
    assert!(fit.rms < 1e-9);
}

fn image(id: u32, name: &str, centre: DVec3, rotation: DQuat) -> Image {
    Image {
        id: ImageId(id),
        rotation,
        translation: -(rotation * centre),
        camera_id: CameraId(1),
        name: name.to_string(),
        keypoints: Vec::new(),
    }
}

/// A ground-truth model with 30 cameras, and the same tour reconstructed in another frame
/// (`truth` maps it back), with 20% of its cameras badly placed and a few images only in one.
fn two_models(truth: &Sim3) -> (Reconstruction, Reconstruction) {
    let centres = circle_centres(30);
    let mut gt = Reconstruction::default();
    let mut pred = Reconstruction::default();
    let inverse = truth.inverse();
    for (i, &c) in centres.iter().enumerate() {
        let r = DQuat::from_rotation_z(i as f64 * 0.2);
        let name = format!("{:04}", i + 1);
        if i != 7 {
            gt.images.insert(
                ImageId(i as u32 + 1),
                image(i as u32 + 1, &format!("frames/{name}.jpg"), c, r),
            );
        }
        let mut pc = inverse.apply(c);
        if i % 5 == 3 {
            pc += DVec3::new(0.9, -1.3, 2.0) * (1.0 + i as f64 / 10.0);
        }
        // the overlay model numbers its images differently and names them .png
        let id = 100 + 30 - i as u32;
        pred.images.insert(
            ImageId(id),
            image(id, &format!("{name}.png"), pc, r * truth.rotation),
        );
    }
    (gt, pred)
}

#[test]
fn align_reconstructions_by_frame_name_with_outlier_cameras() {
    let truth = known_sim3();
    let (gt, pred) = two_models(&truth);
    let fit = align_reconstructions(&gt, &pred, &RansacConfig::default()).unwrap();
    assert_eq!(fit.correspondences, 29);
    assert_eq!(fit.inliers, 23);
    assert_recovered(&fit.sim3, &truth);

    let few = Reconstruction {
        images: gt
            .images
            .iter()
            .take(2)
            .map(|(k, v)| (*k, v.clone()))
            .collect::<IndexMap<_, _>>(),
        ..Default::default()
    };
    let e = align_reconstructions(&few, &pred, &RansacConfig::default()).unwrap_err();
    assert!(
        matches!(
            e,
            EvalError::TooFewCorrespondences {
                found: 2,
                needed: 3,
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn cross_reconstruction_scoring_transfers_labels_and_reports_coverage() {
    let t = table();
    let truth = known_sim3();
    let (gt_model, pred_model) = two_models(&truth);
    // Ground truth: a 20 x 20 grid of points 0.1 m apart, label by column band.
    let mut gt = PointCloud::default();
    let mut gt_labels = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            gt.positions.push([i as f32 * 0.1, j as f32 * 0.1, 1.0]);
            gt.colors.push([0, 0, 0]);
            gt_labels.push(if i < 5 { 0 } else { (i / 5) as u32 });
        }
    }
    // The prediction: every point but the first 3 rows, in the other frame, with the bands of
    // label 2 predicted as 3.
    let inverse = truth.inverse();
    let mut pred = PointCloud::default();
    let mut pred_labels = Vec::new();
    for (k, p) in gt.positions.iter().enumerate() {
        if k % 20 < 3 {
            continue;
        }
        let q = inverse.apply(DVec3::from_array(p.map(f64::from)));
        pred.positions.push(q.as_vec3().to_array());
        pred.colors.push([0, 0, 0]);
        pred_labels.push(if gt_labels[k] == 2 { 3 } else { gt_labels[k] });
    }
    pred.labels = Some(pred_labels);

    let fit = align_reconstructions(&gt_model, &pred_model, &RansacConfig::default()).unwrap();
    let aligned = fit.sim3.transform_cloud(&pred);
    let transfer = transfer_labels(&gt, &aligned, Proximity::RelativeToDiagonal(0.01)).unwrap();
    assert_eq!(transfer.matched, 400 - 60);
    assert!((transfer.coverage - 340.0 / 400.0).abs() < 1e-12);
    let s = standard_iou(&gt_labels, &transfer.labels, &t).unwrap();
    // label 1 (rows i = 5..10): 100 points, 15 unmatched -> FN; 85 TP
    let bed = s.class(1).unwrap();
    assert_eq!((bed.tp, bed.fp, bed.fn_), (85, 0, 15));
    // label 2 all predicted as 3: IoU 0; label 3: TP 85, FP 85 (from label 2), FN 15
    assert_eq!(s.class(2).unwrap().iou, Some(0.0));
    let table_c = s.class(3).unwrap();
    assert_eq!((table_c.tp, table_c.fp, table_c.fn_), (85, 85, 15));
}

#[test]
fn paper_iou_on_hand_made_clouds() {
    let t = table();
    let bed = t.color(1);
    let shelf = t.color(2);
    let gt_cloud = PointCloud {
        positions: vec![
            [0.0, 0.0, 0.0], // g0 bed
            [1.0, 0.0, 0.0], // g1 bed
            [2.0, 0.0, 0.0], // g2 bed
            [5.0, 0.0, 0.0], // g3 shelf
            [6.0, 0.0, 0.0], // g4 shelf
            [8.0, 0.0, 0.0], // g5 unlabeled
        ],
        colors: vec![[90, 90, 90]; 6], // photo colours: ignored with LabelSource::Property
        labels: Some(vec![1, 1, 1, 2, 2, 0]),
        point_ids: None,
    };
    let gt = PaperCloud::from_cloud(
        &gt_cloud,
        LabelSource::Property,
        &t,
        tourlabel::eval::Layer::GroundTruth,
    )
    .unwrap();
    assert_eq!(gt.colors[3], shelf);
    let pred = PaperCloud {
        positions: vec![
            [0.00005, 0.0, 0.0], // p0 bed, 5e-5 from g0
            [1.0, 0.0, 0.0],     // p1 bed on g1
            [1.00009, 0.0, 0.0], // p2 bed, 9e-5 from g1: also matched
            [2.5, 0.0, 0.0],     // p3 bed far from everything: FP, and g2 is FN
            [5.0, 0.0, 0.0], // p4 shelf on g3 but a washed-out colour (cos 0.87): no intersection
            [6.0, 0.0, 0.00002], // p5 shelf on g4
            [8.0, 0.0, 0.0], // p6 table on unlabeled ground truth: FP (unlike standard IoU)
            [5.0, 0.0, 0.0], // p7 bed on shelf ground truth: FP of bed
            [0.0, 0.0, 0.0], // p8 unlabeled: takes part in nothing
        ],
        colors: vec![
            bed,
            bed,
            bed,
            bed,
            [150, 255, 47],
            shelf,
            t.color(3),
            bed,
            [0, 0, 0],
        ],
        labels: vec![1, 1, 1, 1, 2, 2, 3, 1, 0],
    };
    let s = paper_iou(&gt, &pred, &PaperConfig::default(), &t).unwrap();
    let c = |id| s.class(id).unwrap();
    assert_eq!((c(1).tp, c(1).fp, c(1).fn_), (2, 2, 1));
    assert_eq!(c(1).iou, Some(0.4));
    assert_eq!((c(2).tp, c(2).fp, c(2).fn_), (1, 1, 1));
    assert_eq!((c(3).tp, c(3).fp, c(3).fn_, c(3).iou), (0, 1, 0, Some(0.0)));
    assert_eq!(c(4).iou, None);
    let miou = s.miou.unwrap();
    assert!(
        (miou - (0.4 + 1.0 / 3.0 + 0.0) / 3.0).abs() < 1e-15,
        "{miou}"
    );
    assert_eq!(s.accuracy, Some(3.0 / 5.0));

    // A threshold of 1e-5 relative to the diagonal (8 m -> 8e-5): p2 (9e-5) no longer matches,
    // but g1 still has p1, so only bed's FP grows.
    let rel = PaperConfig {
        proximity: Proximity::RelativeToDiagonal(1e-5),
        ..PaperConfig::default()
    };
    let s = paper_iou(&gt, &pred, &rel, &t).unwrap();
    assert_eq!(
        (
            s.class(1).unwrap().tp,
            s.class(1).unwrap().fp,
            s.class(1).unwrap().fn_
        ),
        (2, 3, 1)
    );

    // Labels from colours: exact colours for back-projection output, cosine for overlay output.
    let pred_cloud = PointCloud {
        positions: pred.positions.clone(),
        colors: pred.colors.clone(),
        labels: None,
        point_ids: None,
    };
    let exact = PaperCloud::from_cloud(
        &pred_cloud,
        LabelSource::ExactColor,
        &t,
        tourlabel::eval::Layer::Prediction,
    )
    .unwrap();
    assert_eq!(exact.labels, vec![1, 1, 1, 1, 0, 2, 3, 1, 0]);
    let cosine = PaperCloud::from_cloud(
        &pred_cloud,
        LabelSource::CosineColor,
        &t,
        tourlabel::eval::Layer::Prediction,
    )
    .unwrap();
    // the washed-out shelf colour [150, 255, 47] is nearer in angle to painting [94, 255, 0]
    assert_eq!(cosine.labels, vec![1, 1, 1, 1, 9, 2, 3, 1, 0]);
    let s = paper_iou(&gt, &cosine, &PaperConfig::default(), &t).unwrap();
    let c = |id| s.class(id).unwrap();
    assert_eq!((c(1).tp, c(1).fp, c(1).fn_), (2, 2, 1));
    assert_eq!((c(2).tp, c(2).fp, c(2).fn_, c(2).iou), (1, 0, 1, Some(0.5)));
    assert_eq!((c(9).tp, c(9).fp, c(9).fn_, c(9).iou), (0, 1, 0, Some(0.0)));
    assert_eq!(s.miou, Some((0.4 + 0.5 + 0.0 + 0.0) / 4.0));
    assert_eq!(UNLABELED, exact.labels[4]);
}

#[test]
fn paper_iou_handles_many_duplicate_positions() {
    // Reconstructions can hold coincident points; the k-d tree must cope with more of them than
    // one leaf holds.
    let t = table();
    let n = 500;
    let cloud = PaperCloud {
        positions: vec![[1.0, 2.0, 3.0]; n],
        colors: vec![t.color(4); n],
        labels: vec![4; n],
    };
    let s = paper_iou(&cloud, &cloud, &PaperConfig::default(), &t).unwrap();
    assert_eq!(s.class(4).unwrap().iou, Some(1.0));
    assert_eq!(s.class(4).unwrap().tp, n as u64);
}

/// The synthetic scene's model moved into another frame by the inverse of `truth`, with every
/// fifth camera misplaced: pose rotations follow the frame change, centres are displaced.
fn moved_model(rec: &Reconstruction, truth: &Sim3) -> Reconstruction {
    let inverse = truth.inverse();
    let mut out = rec.clone();
    for (k, im) in out.images.values_mut().enumerate() {
        let mut centre = inverse.apply(im.centre());
        if k % 5 == 1 {
            centre += DVec3::new(0.8, -0.6, 1.1);
        }
        // x_cam = R (x_world) + t; the new world is inverse(x_world), so R' = R * truth.rotation.
        im.rotation = (im.rotation * truth.rotation).normalize();
        im.translation = -(im.rotation * centre);
    }
    for p in out.points3d.values_mut() {
        p.xyz = inverse.apply(p.xyz);
    }
    out
}

#[test]
fn synthetic_scene_realigned_and_scored_across_reconstructions() {
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig::default());
    let t = &scene.table;
    let truth = known_sim3();
    let pred_model = moved_model(&scene.reconstruction, &truth);
    let fit = align_reconstructions(&scene.reconstruction, &pred_model, &RansacConfig::default())
        .unwrap();
    assert_eq!(fit.correspondences, scene.reconstruction.images.len());
    assert_eq!(
        fit.inliers,
        (0..scene.reconstruction.images.len())
            .filter(|k| k % 5 != 1)
            .count()
    );
    assert_recovered(&fit.sim3, &truth);

    let gt = scene.reconstruction.to_point_cloud();
    let mut pred = pred_model.to_point_cloud();
    pred.labels = Some(scene.point_labels.clone());
    let aligned = fit.sim3.transform_cloud(&pred);
    let transfer = transfer_labels(&gt, &aligned, Proximity::RelativeToDiagonal(1e-4)).unwrap();
    assert_eq!(transfer.coverage, 1.0);
    let s = standard_iou(&scene.point_labels, &transfer.labels, t).unwrap();
    assert_eq!(s.accuracy, Some(1.0));
    assert_eq!(s.miou, Some(1.0));
    assert!(s.classes.iter().filter(|c| c.iou.is_some()).count() >= 10);
}

fn with_label_colours(mut cloud: PointCloud, labels: Vec<u32>, t: &LabelTable) -> PointCloud {
    cloud.colors = labels.iter().map(|&l| t.color(l)).collect();
    cloud.labels = Some(labels);
    cloud.point_ids = None;
    cloud
}

fn write_model(dir: &std::path::Path, rec: &Reconstruction) {
    std::fs::create_dir_all(dir).unwrap();
    tourlabel::io::colmap::write_model_bin(dir, rec).unwrap();
}

/// Equal up to JSON's decimal round trip.
fn assert_close(a: Option<f64>, b: Option<f64>) {
    match (a, b) {
        (Some(a), Some(b)) => assert!((a - b).abs() < 1e-12, "{a} vs {b}"),
        _ => assert_eq!(a, b),
    }
}

#[test]
fn tour_table1_through_the_cli() {
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig::default());
    let t = &scene.table;
    let tour = tempfile::tempdir().unwrap();
    let tour = tour.path();
    let gt_labels = scene.point_labels.clone();
    write_model(
        &tour.join("colmap/original/sparse/0"),
        &scene.reconstruction,
    );
    std::fs::create_dir_all(tour.join("labels")).unwrap();
    let gt = with_label_colours(scene.reconstruction.to_point_cloud(), gt_labels.clone(), t);
    tourlabel::io::ply::write_ply_path(&tour.join("labels/ground_truth.ply"), &gt).unwrap();

    // csail-bp: the same points, 10% of labels changed.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let bp_labels: Vec<u32> = gt_labels
        .iter()
        .map(|&l| {
            if rng.random_bool(0.1) {
                rng.random_range(0..=t.max_id())
            } else {
                l
            }
        })
        .collect();
    let bp = with_label_colours(scene.reconstruction.to_point_cloud(), bp_labels.clone(), t);
    std::fs::create_dir_all(tour.join("results/csail-bp")).unwrap();
    tourlabel::io::ply::write_ply_path(&tour.join("results/csail-bp/csail-bp.ply"), &bp).unwrap();

    // csail-colmap: its own reconstruction in another frame; tables predicted as chairs.
    let truth = known_sim3();
    let overlay = moved_model(&scene.reconstruction, &truth);
    write_model(&tour.join("colmap/overlay-csail/sparse/0"), &overlay);
    let colmap_labels: Vec<u32> = gt_labels
        .iter()
        .map(|&l| if l == 3 { 4 } else { l })
        .collect();
    let colmap = with_label_colours(overlay.to_point_cloud(), colmap_labels.clone(), t);
    std::fs::create_dir_all(tour.join("results/csail-colmap")).unwrap();
    tourlabel::io::ply::write_ply_path(
        &tour.join("results/csail-colmap/csail-colmap.ply"),
        &colmap,
    )
    .unwrap();

    // ovseg-bp on a different point set: reported as missing, not scored wrongly.
    let mut short = bp.clone();
    short.positions.truncate(100);
    short.colors.truncate(100);
    short.labels.as_mut().unwrap().truncate(100);
    std::fs::create_dir_all(tour.join("results/ovseg-bp")).unwrap();
    tourlabel::io::ply::write_ply_path(&tour.join("results/ovseg-bp/ovseg-bp.ply"), &short)
        .unwrap();

    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args(["eval"])
        .arg(tour)
        .args(["--format", "json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tour.join("results/table1.json")).unwrap())
            .unwrap();
    assert_eq!(stdout, file);
    let rows = file["rows"].as_array().unwrap();
    let methods: Vec<&str> = rows.iter().map(|r| r["method"].as_str().unwrap()).collect();
    assert_eq!(
        methods,
        ["csail-colmap", "csail-bp", "ovseg-colmap", "ovseg-bp"]
    );
    let expected_colmap = standard_iou(&gt_labels, &colmap_labels, t).unwrap();
    let expected_bp = standard_iou(&gt_labels, &bp_labels, t).unwrap();
    assert_close(rows[0]["report"]["miou"].as_f64(), expected_colmap.miou);
    assert_eq!(rows[0]["report"]["coverage"].as_f64(), Some(1.0));
    assert!(
        rows[0]["note"].as_str().unwrap().contains("camera inliers"),
        "{}",
        rows[0]["note"]
    );
    assert_close(rows[1]["report"]["miou"].as_f64(), expected_bp.miou);
    assert_close(rows[1]["report"]["accuracy"].as_f64(), expected_bp.accuracy);
    assert!(rows[1]["report"]["coverage"].is_null());
    assert!(rows[2]["report"].is_null());
    assert!(
        rows[3]["missing"].as_str().unwrap().contains("100 points"),
        "{}",
        rows[3]["missing"]
    );
    let md = std::fs::read_to_string(tour.join("results/table1.md")).unwrap();
    assert!(md.starts_with("| method | bed | shelf | table | chair | cabinet | lamp | screen | cloth | painting | clock | rug | mIoU |"), "{md}");
    let csv = std::fs::read_to_string(tour.join("results/table1.csv")).unwrap();
    assert_eq!(csv.lines().count(), 5);
    assert!(tour.join("results/csail-bp/eval.png").is_file());

    // Pair mode on the same files, and the chart.
    let png = tour.join("bp.png");
    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .arg("eval")
        .arg(tour.join("results/csail-bp/csail-bp.ply"))
        .arg(tour.join("labels/ground_truth.ply"))
        .args(["--format", "json", "--png"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let pair: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_close(pair["miou"].as_f64(), expected_bp.miou);
    assert_eq!(pair["classes"].as_array().unwrap().len(), 11);
    assert!(image::open(&png).unwrap().width() > 300);
    // The rules are said: the synthetic ground truth paints no background, so the default
    // (unpainted ignored) warns, and --unpainted background counts the walls.
    assert_eq!(pair["rules"]["unpainted"], "ignore");
    assert_close(pair["miou_scannet"].as_f64(), expected_bp.miou_scannet);
    assert!(pair["warning"]
        .as_str()
        .unwrap()
        .starts_with("ground truth has no background points"));
    assert!(md.contains("| mIoU | mIoU ScanNet rule |"), "{md}");
    assert!(md.contains("rules: background counted"), "{md}");
    assert!(
        md.contains("warning: ground truth has no background points"),
        "{md}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .arg("eval")
        .arg(tour.join("results/csail-bp/csail-bp.ply"))
        .arg(tour.join("labels/ground_truth.ply"))
        .args(["--unpainted", "background"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let unpainted_bg = IouRules::default().with_unpainted(Unpainted::Background);
    let expected = standard_iou_rules(&gt_labels, &bp_labels, t, unpainted_bg).unwrap();
    let pct = |v: Option<f64>| format!("{:.1} %", 100.0 * v.unwrap());
    assert!(
        text.contains(&format!("mIoU: {}", pct(expected.miou))),
        "{text}"
    );
    assert!(
        text.contains(&format!(
            "mIoU (ScanNet rule, background ignored): {}",
            pct(expected_bp.miou_scannet)
        )),
        "{text}"
    );
    assert!(
        text.contains("unpainted points read as background"),
        "{text}"
    );
    assert!(!text.contains("warning"), "{text}");
    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .arg("eval")
        .arg(tour.join("results/csail-bp/csail-bp.ply"))
        .arg(tour.join("labels/ground_truth.ply"))
        .args(["--unpainted", "background", "--mode", "paper"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("paper mode keeps the paper's rules"));

    // Different point counts without --transfer: a clear error, exit code 1.
    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .arg("eval")
        .arg(tour.join("results/ovseg-bp/ovseg-bp.ply"))
        .arg(tour.join("labels/ground_truth.ply"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("has 100 points") && err.contains("--transfer"),
        "{err}"
    );

    // Painting saves to a sidecar beside the ground-truth PLY: it wins over the PLY's labels.
    use tourlabel::io::label_files::{sidecar_path, table_rows, write_sidecar, LabelSidecar};
    let saved = LabelSidecar {
        generation: 1,
        labels: bp_labels.clone(),
        point_ids: None,
        table: table_rows(t),
    };
    write_sidecar(&sidecar_path(&tour.join("labels/ground_truth.ply")), &saved).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .arg("eval")
        .arg(tour)
        .args(["--format", "json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(table["rows"][1]["report"]["miou"].as_f64(), Some(1.0));
}
