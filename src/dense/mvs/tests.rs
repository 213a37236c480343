//! Tests of multi-view stereo on the synthetic room (exact depth from its ray caster) and on
//! bad input; the real-data measurement is in `real_tests.rs`.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use glam::{DVec2, Vec3A};
use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::*;
use crate::scene::{
    Camera, CameraId, Image, Keypoint, Point3D, Point3DId, Reconstruction, TrackElement,
};
use crate::synthetic::look_at;
use crate::synthetic::shade::{VideoScene, View};
use crate::synthetic::walk::walk_at;

/// A few consecutive frames of the synthetic walk, written as PNG, with their true-pose model.
struct Synth {
    dir: tempfile::TempDir,
    model: Reconstruction,
    views: Vec<View>,
    scene: VideoScene,
}

/// `n` views `dt` of the loop apart from `t0`, `w` x `h` px; sparse points from exact hits on
/// a 12-px grid of every view, tracked in every view that sees them unoccluded.
fn synth(n: usize, t0: f64, dt: f64, w: u32, h: u32) -> Synth {
    let scene = VideoScene::new(7);
    let dir = tempfile::tempdir().unwrap();
    let views: Vec<View> = (0..n)
        .map(|k| {
            let (eye, target) = walk_at(t0 + k as f64 * dt);
            let (rotation, translation) = look_at(eye, target);
            View {
                rotation,
                translation,
                width: w,
                height: h,
            }
        })
        .collect();
    let camera_id = CameraId(1);
    let f = views[0].focal();
    let mut model = Reconstruction::default();
    model.cameras.insert(
        camera_id,
        Camera::pinhole(
            camera_id,
            w as u64,
            h as u64,
            f,
            f,
            w as f64 / 2.0,
            h as f64 / 2.0,
        ),
    );
    for (k, v) in views.iter().enumerate() {
        let name = format!("frame_{k:03}.png");
        scene.render(v).rgb.save(dir.path().join(&name)).unwrap();
        let id = ImageId(k as u32 + 1);
        model.images.insert(
            id,
            Image {
                id,
                rotation: v.rotation,
                translation: v.translation,
                camera_id,
                name,
                keypoints: Vec::new(),
            },
        );
    }
    let mut next_id = 1u64;
    for v in &views {
        let rays = v.rays();
        for y in (6..h).step_by(12) {
            for x in (6..w).step_by(12) {
                let dir = rays.dir(x as f32 + 0.5, y as f32 + 0.5);
                let Some(hit) = scene.cast(rays.origin, dir) else {
                    continue;
                };
                let p = rays.origin + dir * hit.t;
                let id = Point3DId(next_id);
                next_id += 1;
                let mut track = Vec::new();
                for (j, o) in views.iter().enumerate() {
                    if let Some(px) = sees(&scene, o, p) {
                        let image = &mut model.images[j];
                        track.push(TrackElement {
                            image_id: image.id,
                            point2d_idx: image.keypoints.len() as u32,
                        });
                        image.keypoints.push(Keypoint {
                            xy: px,
                            point3d_id: Some(id),
                        });
                    }
                }
                model.points3d.insert(
                    id,
                    Point3D {
                        id,
                        xyz: p.as_dvec3(),
                        rgb: [128; 3],
                        error: 0.0,
                        track,
                    },
                );
            }
        }
    }
    Synth {
        dir,
        model,
        views,
        scene,
    }
}

/// Where view `v` sees world point `p` unoccluded.
fn sees(scene: &VideoScene, v: &View, p: Vec3A) -> Option<DVec2> {
    let c = v.rotation * p.as_dvec3() + v.translation;
    if c.z <= 1e-6 {
        return None;
    }
    let px = DVec2::new(c.x / c.z, c.y / c.z) * v.focal()
        + DVec2::new(v.width as f64, v.height as f64) * 0.5;
    if px.x < 0.0 || px.y < 0.0 || px.x >= v.width as f64 || px.y >= v.height as f64 {
        return None;
    }
    let origin = v.centre().as_vec3a();
    let hit = scene.cast(origin, p - origin)?;
    ((hit.t - 1.0).abs() < 1e-3).then_some(px)
}

/// Exact depth (camera z) of every pixel centre of view `v` (0 = no hit).
fn true_depth(scene: &VideoScene, v: &View) -> Vec<f32> {
    let rays = v.rays();
    let caster = scene.caster(rays.origin);
    let mut out = Vec::with_capacity((v.width * v.height) as usize);
    for y in 0..v.height {
        for x in 0..v.width {
            let dir = rays.dir(x as f32 + 0.5, y as f32 + 0.5);
            out.push(caster.nearest(dir).map_or(0.0, |h| h.t));
        }
    }
    out
}

/// Textured pixels: grey standard deviation over the 5 x 5 window above 0.03 (0..1 grey),
/// read from the frame as written.
fn textured(path: &Path) -> Vec<bool> {
    let img = image::open(path).unwrap().to_luma32f();
    let (w, h) = (img.width() as i32, img.height() as i32);
    let g = img.into_raw();
    let mut out = vec![false; (w * h) as usize];
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let (mut s1, mut s2) = (0.0f32, 0.0f32);
            for dy in -2..=2 {
                for dx in -2..=2 {
                    let v = g[((y + dy) * w + x + dx) as usize];
                    s1 += v;
                    s2 += v * v;
                }
            }
            let m = s1 / 25.0;
            out[(y * w + x) as usize] = (s2 / 25.0 - m * m).max(0.0).sqrt() > 0.03;
        }
    }
    out
}

/// Pixels whose matching window (radius 4) holds no depth edge: the true depth varies by at most
/// 5% over it. Pixels at occlusion edges (where a window straddles two surfaces) are left out of
/// the depth check, as stereo benchmarks score them apart.
fn away_from_depth_edges(truth: &[f32], w: u32, h: u32) -> Vec<bool> {
    let (w, h) = (w as i32, h as i32);
    let mut out = vec![false; truth.len()];
    for y in 4..h - 4 {
        for x in 4..w - 4 {
            let d = truth[(y * w + x) as usize];
            let mut ok = d > 0.0;
            for dy in -4..=4 {
                for dx in -4..=4 {
                    let e = truth[((y + dy) * w + x + dx) as usize];
                    ok &= e > 0.0 && (e - d).abs() <= 0.05 * d;
                }
            }
            out[(y * w + x) as usize] = ok;
        }
    }
    out
}

#[test]
fn synthetic_depth_and_fusion_match_the_exact_room() {
    let s = synth(6, 0.10, 0.016, 224, 168);
    let options = MvsOptions::default();
    let progress = Progress::new();
    let start = std::time::Instant::now();
    let maps = depth_maps(&s.model, s.dir.path(), &options, &progress).unwrap();
    let mvs_seconds = start.elapsed().as_secs_f64();
    assert_eq!(maps.len(), s.views.len());

    // Depth: within 2% of the exact depth on textured pixels of every map.
    let (mut good, mut total, mut has, mut ten) = (0usize, 0usize, 0usize, 0usize);
    for (map, (v, im)) in maps.iter().zip(s.views.iter().zip(s.model.images.values())) {
        assert_eq!((map.width, map.height), (v.width, v.height));
        let truth = true_depth(&s.scene, v);
        let tex = textured(&s.dir.path().join(&im.name));
        let smooth = away_from_depth_edges(&truth, v.width, v.height);
        for i in 0..truth.len() {
            if !tex[i] || !smooth[i] || truth[i] <= 0.0 {
                continue;
            }
            total += 1;
            let d = map.depth[i];
            if d > 0.0 {
                has += 1;
                ten += usize::from((d - truth[i]).abs() <= 0.1 * truth[i]);
            }
            if d > 0.0 && (d - truth[i]).abs() <= 0.02 * truth[i] {
                good += 1;
            }
        }
    }
    let depth_share = good as f64 / total.max(1) as f64;
    println!(
        "textured with depth {:.3}, of those within 2% {:.3}, within 10% {:.3}; per map coverage {:?}",
        has as f64 / total as f64,
        good as f64 / has.max(1) as f64,
        ten as f64 / has.max(1) as f64,
        maps.iter().map(|m| (m.coverage() * 100.0).round()).collect::<Vec<_>>()
    );

    // Fusion against points on the exact surfaces, one per pixel of every view.
    let cloud = fuse(&s.model, &maps, s.dir.path(), &options, &progress).unwrap();
    assert!(!cloud.is_empty());
    assert_eq!(cloud.views.len(), cloud.len());
    assert!(cloud.views.iter().all(|v| v.len() >= options.min_views));
    let mut truth_pts = Vec::new();
    let mut recall_pts = Vec::new();
    for (v, im) in s.views.iter().zip(s.model.images.values()) {
        let rays = v.rays();
        let tex = textured(&s.dir.path().join(&im.name));
        for y in 0..v.height {
            for x in 0..v.width {
                let dir = rays.dir(x as f32 + 0.5, y as f32 + 0.5);
                let Some(hit) = s.scene.cast(rays.origin, dir) else {
                    continue;
                };
                let p = rays.origin + dir * hit.t;
                truth_pts.push(p.to_array());
                // Recall counts textured points that two other views see too.
                let i = (y * v.width + x) as usize;
                let others = s
                    .views
                    .iter()
                    .filter(|o| *o != v && sees(&s.scene, o, p).is_some())
                    .count();
                if tex[i] && others >= 2 && (x + y) % 2 == 0 {
                    recall_pts.push(p.to_array());
                }
            }
        }
    }
    // About two pixels' footprint at the room's typical 3 m depth at 224 px (f = 134 px).
    let tol = 0.05f32;
    let truth_tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&truth_pts).unwrap();
    let fused_tree: ImmutableKdTree<f32, 3> =
        ImmutableKdTree::new_from_slice(&cloud.positions).unwrap();
    let near = |tree: &ImmutableKdTree<f32, 3>, p: &[f32; 3]| {
        tree.query(p)
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute()
            .distance
            <= tol * tol
    };
    let precision = cloud
        .positions
        .iter()
        .filter(|p| near(&truth_tree, p))
        .count() as f64
        / cloud.len() as f64;
    let recall = recall_pts.iter().filter(|p| near(&fused_tree, p)).count() as f64
        / recall_pts.len().max(1) as f64;
    let f = 2.0 * precision * recall / (precision + recall).max(1e-12);
    println!(
        "synthetic: {} views {}x{}, depth within 2% on {:.1}% of {} textured pixels, \
         {:.2} s for the maps; fused {} points, precision {:.3} recall {:.3} F {:.3} at {} m",
        s.views.len(),
        s.views[0].width,
        s.views[0].height,
        100.0 * depth_share,
        total,
        mvs_seconds,
        cloud.len(),
        precision,
        recall,
        f,
        tol
    );
    assert!(depth_share >= 0.8, "depth within 2%: {depth_share:.3}");
    assert!(
        f >= 0.9,
        "F-score {f:.3} (precision {precision:.3}, recall {recall:.3})"
    );
}

fn tiny_model(name: &str, w: u64, h: u64) -> Reconstruction {
    let mut model = Reconstruction::default();
    let cid = CameraId(1);
    model
        .cameras
        .insert(cid, Camera::pinhole(cid, w, h, 50.0, 50.0, 16.0, 12.0));
    let id = ImageId(3);
    model.images.insert(
        id,
        Image {
            id,
            rotation: glam::DQuat::IDENTITY,
            translation: glam::DVec3::ZERO,
            camera_id: cid,
            name: name.into(),
            keypoints: Vec::new(),
        },
    );
    model
}

#[test]
fn an_empty_model_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let err = depth_maps(
        &Reconstruction::default(),
        dir.path(),
        &MvsOptions::default(),
        &Progress::new(),
    )
    .unwrap_err();
    assert!(matches!(err, MvsError::NoImages), "{err}");
}

#[test]
fn a_missing_image_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let model = tiny_model("missing_frame.jpg", 32, 24);
    let err = depth_maps(&model, dir.path(), &MvsOptions::default(), &Progress::new()).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, MvsError::ImageRead { id: 3, .. }), "{text}");
    assert!(text.contains("missing_frame.jpg"), "{text}");
}

#[test]
fn a_file_of_another_size_than_its_camera_is_named() {
    let dir = tempfile::tempdir().unwrap();
    image::RgbImage::new(40, 30)
        .save(dir.path().join("f.png"))
        .unwrap();
    let model = tiny_model("f.png", 32, 24);
    let err = depth_maps(&model, dir.path(), &MvsOptions::default(), &Progress::new()).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, MvsError::ImageSize { .. }), "{text}");
    assert!(text.contains("f.png") && text.contains("40x30"), "{text}");
}

#[test]
fn an_image_without_sparse_points_gets_an_empty_map_and_an_unknown_camera_is_named() {
    let dir = tempfile::tempdir().unwrap();
    image::RgbImage::new(32, 24)
        .save(dir.path().join("f.png"))
        .unwrap();
    let mut model = tiny_model("f.png", 32, 24);
    let maps = depth_maps(&model, dir.path(), &MvsOptions::default(), &Progress::new()).unwrap();
    assert_eq!(maps.len(), 1);
    assert_eq!(maps[0].image_id, ImageId(3));
    assert_eq!(maps[0].coverage(), 0.0);
    let cloud = fuse(
        &model,
        &maps,
        dir.path(),
        &MvsOptions::default(),
        &Progress::new(),
    )
    .unwrap();
    assert!(cloud.is_empty());

    model.images[0].camera_id = CameraId(9);
    let err = depth_maps(&model, dir.path(), &MvsOptions::default(), &Progress::new()).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, MvsError::BadCamera { camera: 9, .. }),
        "{text}"
    );
    assert!(text.contains("f.png"), "{text}");
}

#[test]
fn fusing_a_map_of_an_unregistered_image_or_a_bad_size_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let model = tiny_model("f.png", 32, 24);
    let map = DepthNormalMap {
        image_id: ImageId(42),
        width: 32,
        height: 24,
        depth: vec![0.0; 32 * 24],
        normal: vec![[0.0; 3]; 32 * 24],
        fx: 50.0,
        fy: 50.0,
        cx: 16.0,
        cy: 12.0,
    };
    let err = fuse(
        &model,
        std::slice::from_ref(&map),
        dir.path(),
        &MvsOptions::default(),
        &Progress::new(),
    )
    .unwrap_err();
    assert!(matches!(err, MvsError::BadMap { id: 42, .. }), "{err}");
    let short = DepthNormalMap {
        image_id: ImageId(3),
        depth: vec![0.0; 5],
        ..map
    };
    let err = fuse(
        &model,
        &[short],
        dir.path(),
        &MvsOptions::default(),
        &Progress::new(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("5 depths"), "{err}");
}

#[test]
fn bad_options_and_cancellation_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let model = tiny_model("f.png", 32, 24);
    let options = MvsOptions {
        source_views: 0,
        ..MvsOptions::default()
    };
    let err = depth_maps(&model, dir.path(), &options, &Progress::new()).unwrap_err();
    assert!(matches!(err, MvsError::BadOptions { .. }), "{err}");
    let progress = Progress::new();
    progress.cancel();
    let err = depth_maps(&model, dir.path(), &MvsOptions::default(), &progress).unwrap_err();
    assert!(matches!(err, MvsError::Cancelled(_)), "{err}");
}

#[test]
fn source_views_are_the_neighbours_with_shared_points() {
    let s = synth(5, 0.3, 0.01, 96, 72);
    let options = MvsOptions {
        source_views: 2,
        ..MvsOptions::default()
    };
    let image = &s.model.images[2];
    let plan = select::plan(&s.model, image, &options);
    assert_eq!(plan.source_ids.len(), 2);
    // The middle frame's best sources are among its direct neighbours' ring (frames 1..=5).
    assert!(plan.source_ids.iter().all(|id| id.0 != 3), "{plan:?}");
    let (near, far) = plan.depth_range.unwrap();
    let truth = true_depth(&s.scene, &s.views[2]);
    let hit: Vec<f32> = truth.into_iter().filter(|&d| d > 0.0).collect();
    let inside = hit.iter().filter(|&&d| d >= near && d <= far).count();
    assert!(inside as f64 >= 0.95 * hit.len() as f64, "{near}..{far}");
}
