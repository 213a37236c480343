//! A two-frame synthetic posed folder: 64x48 colour, 32x24 depth, known points.

use super::*;

const IDENTITY_POSE: &str = "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
/// Camera 1 sits at x = -0.5 (camera-to-world translation).
const SHIFTED_POSE: &str = "1 0 0 -0.5\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
/// OpenCV cx, cy: the image centre of a 64x48 frame is (31.5, 23.5).
const INTRINSICS: &str = "100 0 31.5 0\n0 100 23.5 0\n0 0 1 0\n0 0 0 1\n";
/// aligned = raw + (1, 0, 0).
const ALIGN: &str = "1 0 0 1\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";

/// Raw (poses' frame) points: 0 seen by both frames, 1 only by frame 0 (outside frame 1),
/// 2 hidden in frame 0 by a nearer depth value and seen by frame 1, 3 behind the cameras,
/// 4 outside both, 5 where both depth maps have no value.
const RAW: [[f32; 3]; 6] = [
    [0.0, 0.0, 2.0],
    [0.3, 0.2, 2.0],
    [-0.3, 0.0, 2.0],
    [0.0, 0.0, -1.0],
    [10.0, 0.0, 2.0],
    [0.01, -0.21, 2.0],
];

fn write_depth(path: &Path, holes: &[(u32, u32, u16)]) {
    let mut mm = vec![2000u16; 32 * 24];
    for &(x, y, v) in holes {
        mm[(y * 32 + x) as usize] = v;
    }
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(32, 24, mm)
        .expect("depth buffer");
    img.save(path).expect("write depth");
}

fn folder() -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    for name in ["00000", "00001"] {
        image::RgbImage::new(64, 48)
            .save(d.join(format!("{name}.jpg")))
            .expect("write jpg");
    }
    std::fs::write(d.join("00000.txt"), IDENTITY_POSE).expect("pose");
    std::fs::write(d.join("00001.txt"), SHIFTED_POSE).expect("pose");
    std::fs::write(d.join(INTRINSICS_FILE), INTRINSICS).expect("intrinsics");
    std::fs::write(d.join(AXIS_ALIGN_FILE), ALIGN).expect("align");
    // Frame 0: point 2 projects to COLMAP (17, 24) -> depth pixel (8, 12), covered at 1.5 m;
    // point 5 to (32.5, 13.5) -> (16, 6), no depth. Frame 1: point 5 to (57.5, 13.5) -> (28, 6).
    write_depth(
        &d.join("00000.png"),
        &[(8, 11, 1500), (8, 12, 1500), (16, 6, 0)],
    );
    write_depth(&d.join("00001.png"), &[(28, 6, 0)]);
    dir
}

fn aligned_cloud() -> PointCloud {
    let mut cloud = PointCloud::with_capacity(RAW.len());
    for p in RAW {
        cloud.positions.push([p[0] + 1.0, p[1], p[2]]);
        cloud.colors.push([10, 20, 30]);
    }
    cloud
}

fn track_images(model: &Reconstruction, i: usize) -> Vec<u32> {
    model.points3d[&point_id(i)]
        .track
        .iter()
        .map(|t| t.image_id.0)
        .collect()
}

#[test]
fn depth_test_keeps_visible_points_and_drops_occluded_ones() {
    let dir = folder();
    let frames = read_posed_folder(dir.path()).expect("read folder");
    assert_eq!(frames.frames.len(), 2);
    assert_eq!((frames.width, frames.height), (64, 48));
    let (model, stats) =
        build_model(&frames, &aligned_cloud(), &BuildOptions::default()).expect("build");
    let tracks: Vec<Vec<u32>> = (0..RAW.len()).map(|i| track_images(&model, i)).collect();
    assert_eq!(
        tracks,
        vec![vec![1, 2], vec![1], vec![2], vec![], vec![], vec![]]
    );
    assert_eq!(stats.points, 6);
    assert_eq!(stats.points_observed, 3);
    assert_eq!(stats.points_unobserved, 3);
    assert_eq!(stats.observations, 4);
    assert_eq!(stats.per_frame, vec![2, 2]);
    // Points keep the cloud's order, moved back into the poses' frame.
    let ids: Vec<u64> = model.points3d.keys().map(|id| id.0).collect();
    assert_eq!(ids, vec![1, 2, 3, 4, 5, 6]);
    for (i, p) in model.points3d.values().enumerate() {
        let raw = DVec3::from_array(RAW[i].map(f64::from));
        assert!((p.xyz - raw).length() < 1e-6, "point {i}: {:?}", p.xyz);
    }
    // COLMAP pixel convention: the OpenCV centre (31.5, 23.5) is COLMAP (32, 24).
    let first = &model.images[&ImageId(1)];
    assert_eq!(first.name, "00000.jpg");
    assert_eq!(first.keypoints[0].xy, DVec2::new(32.0, 24.0));
    assert_eq!(first.keypoints[0].point3d_id, Some(point_id(0)));
    let second = &model.images[&ImageId(2)];
    assert!((second.centre() - DVec3::new(-0.5, 0.0, 0.0)).length() < 1e-12);
    assert!((second.keypoints[0].xy - DVec2::new(57.0, 24.0)).length() < 1e-9);
    assert!(crate::io::colmap::consistency_issues(&model).is_empty());
}

#[test]
fn depth_tolerance_is_an_option() {
    let dir = folder();
    let frames = read_posed_folder(dir.path()).expect("read folder");
    let loose = BuildOptions {
        depth_tolerance_m: 0.6,
        ..BuildOptions::default()
    };
    let (model, _) = build_model(&frames, &aligned_cloud(), &loose).expect("build");
    // 0.5 m in front of the covering surface: within 0.6 m.
    assert_eq!(track_images(&model, 2), vec![1, 2]);
}

#[test]
fn subsets_keep_folder_positions() {
    let dir = folder();
    let mut frames = read_posed_folder(dir.path()).expect("read folder");
    frames.keep_every(2);
    assert_eq!(frames.frames.len(), 1);
    let mut frames = read_posed_folder(dir.path()).expect("read folder");
    frames.frames.remove(0);
    assert_eq!(frames.frames[0].position, 1);
}

fn error_of(pose: &str) -> String {
    let dir = folder();
    std::fs::write(dir.path().join("00001.txt"), pose).expect("pose");
    match read_posed_folder(dir.path()) {
        Ok(_) => panic!("a bad pose was accepted: {pose:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_poses_are_errors_naming_the_file() {
    for (pose, words) in [
        ("1 0 0\n0 1 0\n", "16 numbers"),
        ("1 0 0 0\n0 1 0 0\n0 0 x 0\n0 0 0 1\n", "not a number"),
        ("1 0 0 0\n0 1 0 0\n0 0 1 inf\n0 0 0 1\n", "not finite"),
        ("1 0 0 0\n0 1 0 0\n0 0 1 nan\n0 0 0 1\n", "not finite"),
        ("2 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "not orthonormal"),
        ("-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n", "reflection"),
        ("1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n", "last row"),
    ] {
        let e = error_of(pose);
        assert!(
            e.contains("00001.txt") && e.contains(words),
            "{pose:?}: {e}"
        );
    }
}

#[test]
fn missing_pose_depth_or_intrinsics_are_named() {
    let dir = folder();
    std::fs::remove_file(dir.path().join("00001.png")).expect("rm");
    let e = read_posed_folder(dir.path())
        .expect_err("no depth")
        .to_string();
    assert!(e.contains("00001.png") && e.contains("depth"), "{e}");
    let dir = folder();
    std::fs::remove_file(dir.path().join("00000.txt")).expect("rm");
    let e = read_posed_folder(dir.path())
        .expect_err("no pose")
        .to_string();
    assert!(e.contains("00000.txt") && e.contains("pose"), "{e}");
    let dir = folder();
    std::fs::write(dir.path().join(INTRINSICS_FILE), "1 2 3").expect("write");
    let e = read_posed_folder(dir.path())
        .expect_err("bad K")
        .to_string();
    assert!(e.contains(INTRINSICS_FILE), "{e}");
}

#[test]
fn colour_depth_maps_are_refused() {
    let dir = folder();
    image::RgbImage::new(32, 24)
        .save(dir.path().join("00001.png"))
        .expect("write");
    let frames = read_posed_folder(dir.path()).expect("read folder");
    let e = build_model(&frames, &aligned_cloud(), &BuildOptions::default())
        .expect_err("rgb depth")
        .to_string();
    assert!(e.contains("00001.png") && e.contains("16-bit"), "{e}");
}

#[test]
fn evenly_kept_keeps_exactly_the_cap_spread_over_the_track() {
    let kept: Vec<usize> = (0..10).filter(|&i| evenly_kept(i, 10, 4)).collect();
    assert_eq!(kept, vec![0, 3, 5, 8]);
    assert!(
        (0..3).all(|i| evenly_kept(i, 3, 4)),
        "a short track keeps everything"
    );
}
