//! Dense clouds of the real posed RGB-D walks in ../shared: sensor depth fused by `tourlabel
//! dense` / `posed` without a cloud, scored against each scene's ground-truth vertices (F-score
//! at 5 cm over the vertices the frames see), and the model's depth-tested tracks.
//!
//! `bench_dense_rgbd` (ignored; `scripts/bench_dense` runs it in release) writes the README's
//! table: every voxel size and frame minimum on both walks, each chosen on one walk and reported
//! on the other.

use crate::common;

use std::path::Path;
use std::time::Instant;

use tourlabel::dense::{
    dense_model_from_posed, free_space_counts, fuse_rgbd, geometry_score, DenseSettings,
    GeometryScore, RgbdFusionOptions,
};
use tourlabel::io::ply::read_ply_path;
use tourlabel::posed::{build_model, read_posed_folder, BuildOptions, PosedFrames};
use tourlabel::progress::Progress;

const WALKS: [(&str, &str, &str); 2] = [
    (
        "scene0000_00",
        "data/scannet-scene0000_00/posed",
        "data/scannet-scene0000_00/scene0000_00_nyu40.ply",
    ),
    (
        "scene0113_00",
        "data/scannet-scene0113_00/posed",
        "data/scannet-scene0113_00/scene0113_00_boxes.ply",
    ),
];

/// The ground truth's vertices in the poses' raw frame: all of them (for precision) and those
/// some frame sees by the depth test (for recall: the frames cannot reconstruct the rest).
fn reference(frames: &PosedFrames, gt: &str) -> (Vec<[f32; 3]>, Vec<[f32; 3]>) {
    let cloud = read_ply_path(&common::shared(gt)).expect("read the ground truth");
    let (model, _) = build_model(frames, &cloud, &BuildOptions::default()).expect("model");
    let all: Vec<[f32; 3]> = model
        .points3d
        .values()
        .map(|p| p.xyz.as_vec3().to_array())
        .collect();
    let seen = model
        .points3d
        .values()
        .filter(|p| !p.track.is_empty())
        .map(|p| p.xyz.as_vec3().to_array())
        .collect();
    (all, seen)
}

/// Precision against every vertex, recall against the seen ones.
fn score(points: &[[f32; 3]], all: &[[f32; 3]], seen: &[[f32; 3]]) -> GeometryScore {
    let p = geometry_score(points, all, 0.05);
    let r = geometry_score(points, seen, 0.05);
    let fscore = 2.0 * p.precision * r.recall / (p.precision + r.recall).max(1e-12);
    GeometryScore {
        recall: r.recall,
        fscore,
        ..p
    }
}

/// Precision, recall, F-score at 5 cm and points of the first 10 frames at the defaults.
/// Measured (10 frames, 2 cm voxels, min 2 frames, free-space ratio 1; the default 0.5 carves a
/// few more): scene0000_00 P 0.963
/// R 0.890 F 0.925, 50,497 points; scene0113_00 P 0.873 R 0.982 F 0.924, 32,929 points.
const FLOORS: (f64, f64, f64, usize) = (0.85, 0.85, 0.9, 25_000);

fn first_frames(dir: &str, n: usize) -> PosedFrames {
    let mut frames = read_posed_folder(&common::shared(dir)).expect("posed folder");
    frames.keep_first(n);
    frames
}

#[test]
fn ten_real_frames_of_each_walk_fuse_into_a_cloud_on_the_true_surface() {
    let mut failures = Vec::new();
    for (name, dir, gt) in WALKS {
        let frames = first_frames(dir, 10);
        let (all, seen) = reference(&frames, gt);
        let started = Instant::now();
        let (cloud, stats) =
            fuse_rgbd(&frames, &RgbdFusionOptions::default(), &Progress::new()).expect("fuse");
        let seconds = started.elapsed().as_secs_f64();
        let s = score(&cloud.positions, &all, &seen);
        eprintln!("{name}: {stats:?} {s:?} ({seconds:.2} s in the test profile)");
        // Floors a little under the measured figures (see the comment in FLOORS).
        let (p, r, f, points) = FLOORS;
        if !(s.precision > p && s.recall > r && s.fscore > f && cloud.len() > points) {
            failures.push(format!("{name}: {} points, {s:?}", cloud.len()));
        }
        // Normals are unit vectors (or zero where the samples disagreed completely).
        let unit = cloud
            .normals
            .iter()
            .filter(|n| ((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-3)
            .count();
        assert!(unit as f64 > 0.99 * cloud.len() as f64);
    }
    assert!(
        failures.is_empty(),
        "under the floors {FLOORS:?}: {failures:?}"
    );
}

#[test]
fn the_dense_model_tracks_every_point_within_the_cap() {
    let (_, dir, _) = WALKS[0];
    let frames = first_frames(dir, 10);
    let settings = DenseSettings {
        max_track_length: 4,
        ..DenseSettings::default()
    };
    let (cloud, model, stats, _) =
        dense_model_from_posed(&frames, &settings, &Progress::new()).expect("dense model");
    assert_eq!(model.points3d.len(), cloud.len());
    assert_eq!(model.images.len(), 10);
    // Fused points lie on the depth they came from: nearly all pass the depth test somewhere.
    let share = stats.points_observed as f64 / stats.points as f64;
    assert!(share > 0.97, "observed share {share}");
    let longest = model.points3d.values().map(|p| p.track.len()).max();
    assert_eq!(longest, Some(4));
    assert!(stats.mean_track_length > 3.0, "{stats:?}");
    assert!(tourlabel::io::colmap::consistency_issues(&model).is_empty());
}

#[test]
fn posed_without_a_cloud_makes_a_dense_tour_that_dense_caches() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // A posed folder of the first 6 frames (links, nothing copied).
    let src = common::shared(WALKS[1].1);
    let posed = tmp.path().join("posed");
    std::fs::create_dir(&posed).expect("mkdir");
    for name in ["intrinsic_color.txt", "axis_align_matrix.txt"] {
        link(&src.join(name), &posed.join(name));
    }
    for k in 0..6 {
        for ext in ["jpg", "png", "txt"] {
            let f = format!("{k:05}.{ext}");
            link(&src.join(&f), &posed.join(&f));
        }
    }
    let model = tmp.path().join("model");
    let gt = common::shared(WALKS[1].2);
    let (ok, out) = common::run_tourlabel(&[&"posed", &posed, &"--out", &model]);
    assert!(ok, "{out}");
    assert!(
        out.contains("fused") && model.join("dense.ply").is_file(),
        "{out}"
    );
    let dense = read_ply_path(&model.join("dense.ply")).expect("dense.ply");
    let rec = tourlabel::io::colmap::read_model(&model).expect("model");
    assert_eq!(rec.points3d.len(), dense.len());
    assert_eq!(rec.images.len(), 6);
    // --srt without --cloud needs --truth; with it, the narration is written.
    let srt = tmp.path().join("n.srt");
    let (ok, out) = common::run_tourlabel(&[&"posed", &posed, &"--out", &model, &"--srt", &srt]);
    assert!(!ok && out.contains("--truth"), "{out}");
    let (ok, out) = common::run_tourlabel(&[
        &"posed", &posed, &"--out", &model, &"--srt", &srt, &"--truth", &gt,
    ]);
    assert!(ok && srt.is_file(), "{out}");

    // The tour of the posed folder: `dense` fuses it into TOUR/dense/rgbd/, then comes from the
    // cache.
    let tour = tmp.path().join("tour");
    let (ok, out) = common::run_tourlabel(&[
        &"new",
        &posed,
        &"--colmap",
        &model,
        &"--srt",
        &srt,
        &"--out",
        &tour,
    ]);
    assert!(ok, "{out}");
    let (ok, out) = common::run_tourlabel(&[&"dense", &tour]);
    assert!(ok && out.contains("made"), "{out}");
    for f in [
        "dense.ply",
        "dense.json",
        "model/points3D.bin",
        "model/images.bin",
    ] {
        assert!(
            tour.join("dense/rgbd").join(f).is_file(),
            "{f} missing: {out}"
        );
    }
    let (ok, out) = common::run_tourlabel(&[&"dense", &tour]);
    assert!(ok && out.contains("cached"), "{out}");
    // A changed setting runs it again.
    let (ok, out) = common::run_tourlabel(&[&"dense", &tour, &"--voxel", &"0.04"]);
    assert!(ok && out.contains("made"), "{out}");
    let (ok, out) = common::run_tourlabel(&[&"dense", &tour, &"--voxel", &"0"]);
    assert!(!ok && out.contains("voxel_m"), "{out}");
}

#[test]
fn a_frames_tour_of_the_synthetic_walk_gets_a_stereo_dense_cloud_on_its_surfaces() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let walk = tmp.path().join("walk");
    let (ok, out) = common::run_tourlabel(&[
        &"synth",
        &"--video",
        &"--frames",
        &"24",
        &"--width",
        &"160",
        &"--out",
        &walk,
    ]);
    assert!(ok, "{out}");
    let tour = tmp.path().join("tour");
    let (ok, out) = common::run_tourlabel(&[
        &"new",
        &walk.join("frames"),
        &"--colmap",
        &walk.join("true_model"),
        &"--out",
        &tour,
    ]);
    assert!(ok, "{out}");
    let (ok, out) = common::run_tourlabel(&[&"dense", &tour, &"--stereo-size", &"160"]);
    assert!(ok && out.contains("multi-view stereo"), "{out}");
    let dir = tour.join("dense/original");
    let dense = read_ply_path(&dir.join("dense.ply")).expect("dense.ply");
    let model = tourlabel::io::colmap::read_model(&dir.join("model")).expect("model");
    assert_eq!(model.points3d.len(), dense.len());
    assert_eq!(model.images.len(), 24);
    let tracked = model
        .points3d
        .values()
        .filter(|p| p.track.len() >= 2)
        .count();
    assert!(
        tracked as f64 > 0.95 * dense.len() as f64,
        "{tracked} of {}",
        dense.len()
    );
    // On the room's true surfaces (its ground-truth cloud samples them).
    let truth = read_ply_path(&walk.join("ground_truth.ply")).expect("truth");
    let s = geometry_score(&dense.positions, &truth.positions, 0.05);
    eprintln!("{} points, {s:?}", dense.len());
    assert!(
        dense.len() > 3_000 && s.precision > 0.8,
        "{} points, {s:?}",
        dense.len()
    );
    let (ok, out) = common::run_tourlabel(&[&"dense", &tour, &"--stereo-size", &"160"]);
    assert!(ok && out.contains("cached"), "{out}");

    // csail-bp on the dense points with the walk's exact masks, and `eval` of that result on
    // the walk's ground-truth cloud (in the model's frame): each ground-truth point takes its
    // nearest dense point's label.
    // The masks are the walk's label maps, named as the model's images (a `--colmap` tour
    // segments the model's own images).
    let (ok, out) = common::run_tourlabel(&[
        &"segment",
        &tour,
        &format!("--segmenter=import:{}", walk.join("label_maps").display()),
        &"--frames",
        &walk.join("frames"),
        &"--name",
        &"csail",
    ]);
    assert!(ok, "{out}");
    let (ok, out) = common::run_tourlabel(&[
        &"run",
        &tour,
        &"--method",
        &"csail-bp",
        &"--dense",
        &"--filter",
        &"none",
        &"--smooth",
        &"0",
    ]);
    assert!(ok, "{out}");
    let result = read_ply_path(&tour.join("results/csail-bp/csail-bp.ply")).expect("result");
    assert_eq!(result.len(), dense.len(), "{out}");
    std::fs::create_dir_all(tour.join("labels")).expect("mkdir");
    std::fs::copy(
        walk.join("ground_truth.ply"),
        tour.join("labels/ground_truth.ply"),
    )
    .expect("copy");
    let (ok, out) = common::run_tourlabel(&[&"eval", &tour]);
    assert!(ok, "{out}");
    assert!(out.contains("dense points"), "{out}");
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(tour.join("results/csail-bp/eval.json")).expect("eval.json"),
    )
    .expect("json");
    let miou = report["miou"].as_f64().expect("miou");
    eprintln!("{out}\ncsail-bp on the dense points, exact masks: mIoU {miou:.3}");
    assert!(miou > 0.6, "{out}");

    // `ground-truth` also labels the dense cloud (the model as colmap/original, the true poses
    // the same cameras: the alignment is the identity).
    let original = tour.join("colmap/original/sparse/0");
    std::fs::create_dir_all(&original).expect("mkdir");
    for f in ["cameras.bin", "images.bin", "points3D.bin"] {
        std::fs::copy(walk.join("true_model").join(f), original.join(f)).expect("copy");
    }
    let (ok, out) = common::run_tourlabel(&[
        &"ground-truth",
        &tour,
        &"--cloud",
        &walk.join("ground_truth.ply"),
        &"--poses",
        &walk.join("true_model"),
    ]);
    assert!(ok, "{out}");
    let dense_gt =
        read_ply_path(&tour.join("labels/ground_truth_dense.ply")).expect("ground_truth_dense");
    assert_eq!(dense_gt.len(), dense.len(), "{out}");
    let labelled = dense_gt
        .labels
        .as_ref()
        .expect("labels")
        .iter()
        .filter(|&&l| l != 0)
        .count();
    assert!(
        labelled as f64 > 0.8 * dense.len() as f64,
        "{labelled} of {} dense points labelled: {out}",
        dense.len()
    );
}

#[test]
fn dense_on_a_tour_without_a_model_says_to_reconstruct_first() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let frames = tmp.path().join("frames");
    std::fs::create_dir(&frames).expect("mkdir");
    image::RgbImage::new(32, 24)
        .save(frames.join("a.jpg"))
        .expect("jpg");
    let tour = tmp.path().join("tour");
    let (ok, out) = common::run_tourlabel(&[&"new", &frames, &"--out", &tour]);
    assert!(ok, "{out}");
    let (ok, out) = common::run_tourlabel(&[&"dense", &tour]);
    assert!(!ok && out.contains("tourlabel reconstruct"), "{out}");
}

fn link(from: &Path, to: &Path) {
    #[cfg(unix)]
    std::os::unix::fs::symlink(from, to).expect("symlink");
    #[cfg(not(unix))]
    std::fs::copy(from, to).expect("copy");
}

/// Free-space ratios the benchmark tries (negative = carving off).
const RATIOS: [f64; 4] = [-1.0, 2.0, 1.0, 0.5];

/// One sweep row: voxel, min frames, free-space ratio, points, score, seconds a frame (fusion
/// without carving; carving's own time is the last field).
type Row = (f64, u32, f64, usize, GeometryScore, f64, f64);

/// One walk's row for each setting. Carving is a filter on the fused points, so each fusion is
/// carved at every ratio from one count.
fn sweep(name: &str, dir: &str, gt: &str) -> Vec<Row> {
    let frames = read_posed_folder(&common::shared(dir)).expect("posed folder");
    let (all, seen) = reference(&frames, gt);
    let mut rows = Vec::new();
    for voxel in [0.01, 0.02, 0.03] {
        for min_frames in [1, 2, 3] {
            let options = RgbdFusionOptions {
                voxel_m: voxel,
                min_frames,
                free_space_ratio: -1.0,
                ..RgbdFusionOptions::default()
            };
            let (cloud, stats) = fuse_rgbd(&frames, &options, &Progress::new()).expect("fuse");
            let per_frame = stats.seconds / stats.frames as f64;
            let t = Instant::now();
            let centres: Vec<glam::DVec3> = cloud
                .positions
                .iter()
                .map(|p| glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                .collect();
            let counts = free_space_counts(&frames, &centres, &Progress::new()).expect("counts");
            let carve_per_frame = t.elapsed().as_secs_f64() / stats.frames as f64;
            for ratio in RATIOS {
                let kept: Vec<[f32; 3]> = cloud
                    .positions
                    .iter()
                    .zip(&counts)
                    .filter(|(_, c)| ratio < 0.0 || c.through as f64 <= ratio * c.support as f64)
                    .map(|(p, _)| *p)
                    .collect();
                let s = score(&kept, &all, &seen);
                eprintln!(
                    "{name} voxel {voxel} min_frames {min_frames} ratio {ratio}: {} points, {s:?}, {per_frame:.3} + {carve_per_frame:.3} s a frame",
                    kept.len()
                );
                rows.push((
                    voxel,
                    min_frames,
                    ratio,
                    kept.len(),
                    s,
                    per_frame,
                    carve_per_frame,
                ));
            }
        }
    }
    rows
}

#[test]
#[ignore = "the dense benchmark of both walks (minutes): scripts/bench_dense runs it in release"]
fn bench_dense_rgbd() {
    let sweeps: Vec<_> = WALKS.iter().map(|(n, d, g)| sweep(n, d, g)).collect();
    println!("| walk | voxel | min frames | free-space ratio | points | precision | recall | F-score @ 5 cm | median distance | s a frame (fusion + carving) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for ((name, _, _), rows) in WALKS.iter().zip(&sweeps) {
        for (voxel, min_frames, ratio, points, s, t, tc) in rows {
            let ratio = if *ratio < 0.0 {
                "off".to_string()
            } else {
                ratio.to_string()
            };
            println!(
                "| {name} | {} cm | {min_frames} | {ratio} | {points} | {:.3} | {:.3} | {:.3} | {:.1} cm | {t:.3} + {tc:.3} |",
                voxel * 100.0,
                s.precision,
                s.recall,
                s.fscore,
                s.median_distance_m * 100.0
            );
        }
    }
    // Chosen on one walk (best F-score), reported on the other.
    for (choose, report) in [(0, 1), (1, 0)] {
        let best = sweeps[choose]
            .iter()
            .max_by(|a, b| a.4.fscore.total_cmp(&b.4.fscore))
            .expect("rows");
        let on_other = sweeps[report]
            .iter()
            .find(|r| r.0 == best.0 && r.1 == best.1 && r.2 == best.2)
            .expect("same setting");
        println!(
            "chosen on {}: voxel {} cm, min frames {}, free-space ratio {} (F {:.3} there); on {}: P {:.3} R {:.3} F {:.3}, {} points",
            WALKS[choose].0,
            best.0 * 100.0,
            best.1,
            best.2,
            best.4.fscore,
            WALKS[report].0,
            on_other.4.precision,
            on_other.4.recall,
            on_other.4.fscore,
            on_other.3
        );
    }
    // The defaults on both walks.
    for (name, dir, gt) in WALKS {
        let frames = read_posed_folder(&common::shared(dir)).expect("posed folder");
        let (all, seen) = reference(&frames, gt);
        let (cloud, stats) =
            fuse_rgbd(&frames, &RgbdFusionOptions::default(), &Progress::new()).expect("fuse");
        let s = score(&cloud.positions, &all, &seen);
        println!(
            "defaults on {name}: {} points, P {:.3} R {:.3} F {:.3}, {:.3} s a frame (fusion and carving)",
            cloud.len(),
            s.precision,
            s.recall,
            s.fscore,
            stats.seconds / stats.frames as f64
        );
    }
}

/// Smoke fuzzing of the dense.json reader (the `dense_json` fuzz target's body): the committed
/// seed parses, and 10,000 mutations of it and random texts fail with an error naming the
/// file, never a panic.
#[test]
fn dense_json_parses_its_seed_and_refuses_mutations_without_panicking() {
    use rand::{Rng, SeedableRng};
    let seed_path = common::root().join("tests/fuzz/seeds/dense_json/summary.json");
    let seed = std::fs::read(&seed_path).expect("seed");
    let name = Path::new("dense.json");
    let parsed = tourlabel::dense::parse_dense_summary(&String::from_utf8_lossy(&seed), name)
        .expect("the seed is a valid summary");
    assert_eq!(parsed.settings, DenseSettings::default());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(24);
    for _ in 0..10_000 {
        let mut bytes = seed.clone();
        match rng.random_range(0..3) {
            0 => bytes.truncate(rng.random_range(0..bytes.len())),
            1 => {
                for _ in 0..rng.random_range(1..8) {
                    let i = rng.random_range(0..bytes.len());
                    bytes[i] = rng.random();
                }
            }
            _ => bytes = (0..rng.random_range(0..64)).map(|_| rng.random()).collect(),
        }
        if let Err(e) =
            tourlabel::dense::parse_dense_summary(&String::from_utf8_lossy(&bytes), name)
        {
            assert!(e.to_string().contains("dense.json"), "{e}");
        }
    }
}
