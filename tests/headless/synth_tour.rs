//! Issue 16's exactness check, end to end through the real tools: a 30-frame synthetic tour
//! video (`synth --video`) goes through frames -> subtitles (its embedded track) -> keywords ->
//! the oracle masks imported -> real COLMAP (binary) -> csail-bp -> ground truth moved onto the
//! tour's points by Sim(3) and ICP to the true poses -> eval. Back-projection of exact masks must
//! score >= 97% accuracy and >= 0.9 mIoU (background counted) on the annotated points.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use tourlabel::labels::{BACKGROUND, UNLABELED};

use crate::common;

fn tourlabel(args: &[&dyn AsRef<std::ffi::OsStr>]) -> String {
    let (ok, text) = common::run_tourlabel(args);
    assert!(
        ok,
        "tourlabel {:?} failed:\n{text}",
        args.iter()
            .map(|a| a.as_ref().to_string_lossy().into_owned())
            .collect::<Vec<_>>()
    );
    text
}

/// The label maps renamed to the tour's frame names (frame k of the 1 fps video is
/// `00000k.jpg`), as a user imports masks made elsewhere.
fn oracle_masks(walk: &Path, into: &Path) -> usize {
    std::fs::create_dir_all(into).unwrap();
    let mut maps: Vec<_> = std::fs::read_dir(walk.join("label_maps"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    maps.sort();
    for (k, map) in maps.iter().enumerate() {
        std::fs::copy(map, into.join(format!("{:06}.png", k + 1))).unwrap();
    }
    maps.len()
}

#[test]
fn a_synthetic_tour_video_through_real_colmap_scores_near_exact_with_oracle_masks() {
    let tmp = tempfile::tempdir().unwrap();
    let walk = tmp.path().join("walk");
    let tour = tmp.path().join("tour");
    tourlabel(&[
        &"synth",
        &"--video",
        &"--frames",
        &"30",
        &"--width",
        &"640",
        &"--out",
        &walk,
    ]);
    tourlabel(&[&"new", &walk.join("tour.mp4"), &"--out", &tour]);
    tourlabel(&[&"frames", &tour]);
    let subs = tourlabel(&[&"subtitles", &tour]);
    println!("{subs}");
    assert!(
        std::fs::read_to_string(tour.join("subtitles.srt"))
            .unwrap()
            .contains("bed"),
        "the embedded narration was not read"
    );
    tourlabel(&[&"keywords", &tour]);
    let masks = tmp.path().join("oracle");
    assert_eq!(oracle_masks(&walk, &masks), 30);
    tourlabel(&[
        &"segment",
        &tour,
        &format!("--segmenter=import:{}", masks.display()),
        &"--name",
        &"csail",
        &"--overlays",
    ]);
    let rec = tourlabel(&[&"reconstruct", &tour, &"--backend", &"binary"]);
    println!("{rec}");
    assert!(
        rec.contains("30 of 30 frames registered in 1 model"),
        "not every frame registered: {rec}"
    );
    // Exact masks need no 3D smoothing (the default's smoothing is for noisy real masks; it
    // spreads object labels onto the walls round them).
    // Every step names the backend: a step run with another backend (`auto` is pycolmap where
    // it is set up) would reconstruct again.
    tourlabel(&[
        &"run",
        &tour,
        &"--method",
        &"csail-bp",
        &"--smooth",
        &"0",
        // The whole-video filter: the per-frame one drops the votes of objects a cue leaves
        // out (measured: the clock at 0.55, mIoU 0.899-0.919 from run to run of colmap 3.8),
        // which is the narration, not the geometry this test checks.
        &"--filter",
        &"video",
        &"--backend",
        &"binary",
    ]);
    // csail-colmap with the overlay frames triangulated from the original frames' poses: the
    // overlay model's cameras are exactly the original model's.
    let colour_run: [&dyn AsRef<std::ffi::OsStr>; 8] = [
        &"run",
        &tour,
        &"--method",
        &"csail-colmap",
        &"--backend",
        &"binary",
        &"--overlay-poses",
        &"original",
    ];
    let colour = tourlabel(&colour_run);
    println!("{colour}");
    let original = tourlabel::reconstruct::read_output(&tour.join("colmap/original")).unwrap();
    let overlay = tourlabel::reconstruct::read_output(&tour.join("colmap/overlay-csail")).unwrap();
    assert_eq!(
        overlay.known_poses,
        Some(std::path::absolute(&original.model_dir).unwrap())
    );
    assert_eq!(overlay.registered_images, 30, "{overlay:?}");
    let stem = |name: &str| name.split('.').next().unwrap().to_string();
    let original_model = tourlabel::io::colmap::read_model(&original.model_dir).unwrap();
    let overlay_model = tourlabel::io::colmap::read_model(&overlay.model_dir).unwrap();
    for image in overlay_model.images.values() {
        let same = original_model
            .images
            .values()
            .find(|o| stem(&o.name) == stem(&image.name))
            .unwrap();
        assert!(
            (image.centre() - same.centre()).length() < 1e-9,
            "{}",
            image.name
        );
    }
    assert!(overlay.points > 1000, "{overlay:?}");
    // Run again with nothing changed: both reconstructions come from the cache.
    tourlabel(&colour_run);
    let summary = std::fs::read_to_string(tour.join("results/csail-colmap/summary.json")).unwrap();
    assert!(
        summary.contains("COLMAP (overlay frames, cached)"),
        "{summary}"
    );
    let gt = tourlabel(&[
        &"ground-truth",
        &tour,
        &"--cloud",
        &walk.join("ground_truth.ply"),
        &"--poses",
        &walk.join("true_model"),
        &"--poses-fps",
        &"1",
    ]);
    println!("{gt}");
    let scores = tourlabel(&[&"eval", &tour]);
    println!("{scores}");
    assert!(scores.contains("csail-colmap"), "{scores}");

    // Accuracy over the annotated tour points (those with a ground-truth point within 5 cm, the
    // default: the ground-truth cloud's points are ~2 cm apart).
    let truth = tourlabel::io::ply::read_ply_path(&tour.join("labels/ground_truth.ply")).unwrap();
    let pred =
        tourlabel::io::ply::read_ply_path(&tour.join("results/csail-bp/csail-bp.ply")).unwrap();
    let (t, p) = (truth.labels.unwrap(), pred.labels.unwrap());
    assert_eq!(t.len(), p.len());
    let annotated: Vec<usize> = (0..t.len()).filter(|&i| t[i] != 0).collect();
    // At least 85%: COLMAP's multi-threaded matching and mapping differ run to run, and the
    // share of stray SfM points (no ground truth within 5 cm) with them; CI once saw 4048 of 4498
    // (89.99%) on a model whose checks all passed and whose cameras were 0.9 cm from the truth.
    assert!(
        annotated.len() * 100 >= t.len() * 85,
        "only {} of {} points have ground truth",
        annotated.len(),
        t.len()
    );
    // Background ground truth (walls, floor, ceiling) is right when left unlabeled.
    let right = annotated
        .iter()
        .filter(|&&i| t[i] == p[i] || (t[i] == BACKGROUND && p[i] == UNLABELED))
        .count();
    let accuracy = right as f64 / annotated.len() as f64;
    // mIoU (background counted: an object label on a wall point is a false positive) over the
    // classes with at least 20 ground-truth points: a class of one or two points (the table
    // top seen edge-on) scores 0 or 100 by one edge point's luck.
    let mut ious = Vec::new();
    for class in 1..=11u32 {
        let gt_count = annotated.iter().filter(|&&i| t[i] == class).count();
        if gt_count < 20 {
            continue;
        }
        let tp = annotated
            .iter()
            .filter(|&&i| t[i] == class && p[i] == class)
            .count();
        let fp = annotated
            .iter()
            .filter(|&&i| t[i] != class && p[i] == class)
            .count();
        ious.push((class, tp as f64 / (gt_count + fp) as f64));
    }
    assert!(ious.len() >= 5, "too few classes seen: {ious:?}");
    let miou = ious.iter().map(|c| c.1).sum::<f64>() / ious.len() as f64;
    let table = std::fs::read_to_string(tour.join("results/table1.md")).unwrap();
    println!("{table}");
    println!(
        "csail-bp with oracle masks through COLMAP: accuracy {:.2}% over {} annotated of {} points, mIoU {:.3} over {} classes of >= 20 points {:?}",
        accuracy * 100.0,
        annotated.len(),
        t.len(),
        miou,
        ious.len(),
        ious
    );
    assert!(accuracy >= 0.97, "accuracy {accuracy}");
    assert!(miou >= 0.9, "mIoU {miou}");
}
