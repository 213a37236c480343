//! Tours from known poses on real data: the 150 posed RGB-D ScanNet frames in ../shared with the
//! scene's ground-truth cloud, turned into a COLMAP model by the depth test, and its narration.

use crate::common;

use std::path::PathBuf;
use std::sync::OnceLock;

use tourlabel::io::colmap::{consistency_issues, read_model, write_model_bin};
use tourlabel::io::ply::read_ply_path;
use tourlabel::labels::LabelTable;
use tourlabel::posed::{
    build_model, narration_cues, point_id, read_posed_folder, BuildOptions, BuildStats,
    NarrationOptions, PosedFrames,
};
use tourlabel::scene::{PointCloud, Reconstruction};

const POSED: &str = "data/scannet-scene0000_00/posed";
const CLOUD: &str = "data/scannet-scene0000_00/scene0000_00_nyu40.ply";

struct Built {
    frames: PosedFrames,
    cloud: PointCloud,
    model: Reconstruction,
    stats: BuildStats,
}

/// The model of all 150 frames, built once for every test here.
fn built() -> &'static Built {
    static BUILT: OnceLock<Built> = OnceLock::new();
    BUILT.get_or_init(|| {
        let frames = read_posed_folder(&common::shared(POSED)).expect("read the posed folder");
        let cloud = read_ply_path(&common::shared(CLOUD)).expect("read the ground truth");
        let t = std::time::Instant::now();
        let (model, stats) =
            build_model(&frames, &cloud, &BuildOptions::default()).expect("build the model");
        eprintln!("built in {:.2} s: {stats:?}", t.elapsed().as_secs_f64());
        Built {
            frames,
            cloud,
            model,
            stats,
        }
    })
}

#[test]
fn every_frame_is_registered_and_tracks_are_sane() {
    let b = built();
    let s = &b.stats;
    assert_eq!(b.frames.frames.len(), 150);
    assert_eq!(b.model.images.len(), 150);
    assert_eq!(s.frames, 150);
    assert_eq!(b.model.cameras.len(), 1);
    // Every frame sees a good part of the scene.
    let least = s.per_frame.iter().copied().min().unwrap_or(0);
    assert!(least > 1000, "a frame observes only {least} points");
    // The cloud's points, all of them, in its order.
    assert_eq!(s.points, b.cloud.len());
    assert_eq!(b.model.points3d.len(), 81_369);
    for (i, id) in b.model.points3d.keys().enumerate().step_by(997) {
        assert_eq!(*id, point_id(i));
    }
    let share = s.points_observed as f64 / s.points as f64;
    assert!((0.5..0.95).contains(&share), "observed share {share}");
    assert_eq!(s.points_observed + s.points_unobserved, s.points);
    assert!(
        (5.0..60.0).contains(&s.mean_track_length),
        "mean track length {}",
        s.mean_track_length
    );
    assert!(
        s.median_depth_residual_m < 0.03,
        "median |z - depth| {} m",
        s.median_depth_residual_m
    );
    assert!(consistency_issues(&b.model).is_empty());
}

#[test]
fn keypoints_are_the_reprojections() {
    let b = built();
    let camera = &b.model.cameras[0];
    let mut checked = 0;
    for image in b.model.images.values().step_by(7) {
        for kp in image.keypoints.iter().step_by(31) {
            let id = kp.point3d_id.expect("every keypoint observes a point");
            let p = &b.model.points3d[&id];
            let xy = camera
                .project(image.world_to_camera(p.xyz))
                .expect("in front");
            assert!(
                (xy - kp.xy).length() < 1e-6,
                "{}: {xy} vs {}",
                image.name,
                kp.xy
            );
            checked += 1;
        }
    }
    assert!(checked > 1000);
}

#[test]
fn points_are_the_cloud_in_the_poses_frame() {
    let b = built();
    let a = b
        .frames
        .axis_align
        .expect("the folder has axis_align_matrix.txt");
    for (i, p) in b.model.points3d.values().enumerate().step_by(1013) {
        let back = a.transform_point3(p.xyz).as_vec3().to_array();
        let want = b.cloud.positions[i];
        for k in 0..3 {
            assert!(
                (back[k] - want[k]).abs() < 1e-4,
                "point {i}: {back:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn model_round_trips_through_the_colmap_files() {
    let b = built();
    let dir = tempfile::tempdir().expect("tempdir");
    write_model_bin(dir.path(), &b.model).expect("write");
    let back = read_model(dir.path()).expect("read back");
    assert_eq!(back, b.model);
    assert_eq!(back.images[0].name, "00000.jpg");
}

#[test]
fn narration_of_the_first_frames_says_what_is_in_view() {
    let b = built();
    let nyu40 = b.cloud.labels.as_deref().expect("NYU40 labels");
    let cues = narration_cues(
        &b.frames,
        &b.model,
        nyu40,
        &LabelTable::builtin(),
        &NarrationOptions::default(),
    );
    for c in &cues[..8] {
        eprintln!("{:.1}-{:.1} {}", c.start, c.end, c.text);
    }
    // 00000.jpg: a low table (a desk in ScanNet's labels) and a small wooden cabinet on the
    // left; no bed in view (the edge of an office chair is under the 2% share).
    let first = &cues[0];
    assert_eq!(first.start, 0.0);
    assert_eq!(first.text, "This is the desk. There is also a cabinet.");
    // Later the walk reaches the bed.
    assert!(cues
        .iter()
        .any(|c| c.text.starts_with("Here is the bed with its pillows.")));
    // Cues are in order, one frame at most half a frame either side of it.
    for w in cues.windows(2) {
        assert!(w[0].end <= w[1].start + 1e-9, "{w:?}");
    }
}

#[test]
fn a_bad_pose_file_is_named() {
    let src = common::shared(POSED);
    let dir = tempfile::tempdir().expect("tempdir");
    for name in ["00000", "00001"] {
        for ext in ["jpg", "png", "txt"] {
            let f = format!("{name}.{ext}");
            std::fs::copy(src.join(&f), dir.path().join(&f)).expect("copy");
        }
    }
    std::fs::copy(
        src.join("intrinsic_color.txt"),
        dir.path().join("intrinsic_color.txt"),
    )
    .expect("copy");
    let bad: PathBuf = dir.path().join("00001.txt");
    std::fs::write(&bad, "-inf -inf -inf -inf\n-inf -inf -inf -inf\n").expect("write");
    let e = read_posed_folder(dir.path())
        .expect_err("a bad pose")
        .to_string();
    assert!(e.contains("00001.txt") && e.contains("not finite"), "{e}");
}

/// `tourlabel new POSED_DIR` and `run`'s segmenting take the colour frames only: the 16-bit
/// depth PNGs beside them (same stems) are not frames.
#[test]
fn depth_maps_are_not_taken_as_frames() {
    let dir = common::shared(POSED);
    let images = tourlabel::video::list_images(&dir).expect("list images");
    let frames = tourlabel::segment::list_frames(&dir).expect("list frames");
    for list in [&images, &frames] {
        assert_eq!(list.len(), 150);
        assert!(list
            .iter()
            .all(|p| p.extension().is_some_and(|e| e == "jpg")));
    }
    assert!(images[0].ends_with("00000.jpg") && images[149].ends_with("00149.jpg"));
}
