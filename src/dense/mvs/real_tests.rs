//! The real-data measurement (ignored; run in release): ScanNet scene0000_00 frames with their
//! true poses, depth maps against the sensor depth and the fused cloud against the GT cloud.
//! `CARGO_PROFILE_TEST_OPT_LEVEL=3 cargo test --no-default-features --lib dense::mvs::real -- --ignored
//! --nocapture` (or `--release`, which rebuilds every dependency).

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::time::Instant;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::*;
use crate::posed::{build_model, read_posed_folder, BuildOptions};

const POSED: &str = "../shared/data/scannet-scene0000_00/posed";
const GT: &str = "../shared/data/scannet-scene0000_00/scene0000_00_nyu40.ply";

fn env_usize(name: &str, default: usize) -> usize {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Frames `MVS_FIRST..MVS_FIRST + MVS_FRAMES` (default 0..20) at `MVS_SIZE` px (default 640).
#[test]
#[ignore = "real data, minutes in release: see the README's multi-view stereo section"]
fn real_scannet_frames_against_sensor_depth_and_gt_cloud() {
    let first = env_usize("MVS_FIRST", 0);
    let count = env_usize("MVS_FRAMES", 20);
    let mut frames = read_posed_folder(Path::new(POSED)).expect("the ScanNet posed frames");
    frames.frames = frames.frames.into_iter().skip(first).take(count).collect();
    let gt = crate::io::ply::read_ply_path(Path::new(GT)).expect("the ScanNet GT cloud");
    let (model, stats) = build_model(&frames, &gt, &BuildOptions::default()).unwrap();
    let defaults = MvsOptions::default();
    let options = MvsOptions {
        max_image_size: env_usize("MVS_SIZE", defaults.max_image_size as usize) as u32,
        iterations: env_usize("MVS_ITERATIONS", defaults.iterations),
        geometric_iterations: env_usize("MVS_GEOMETRIC", defaults.geometric_iterations),
        ..defaults
    };
    let progress = Progress::new();
    let start = Instant::now();
    let maps = depth_maps(&model, Path::new(POSED), &options, &progress).unwrap();
    let per_frame = start.elapsed().as_secs_f64() / maps.len() as f64;

    // Depth against the sensor (640 x 480, registered to the colour frame).
    let (mut with_depth, mut pixels, mut both) = (0usize, 0usize, 0usize);
    let (mut within_5cm, mut within_10pc, mut abs_rel) = (0usize, 0usize, 0.0f64);
    for (map, frame) in maps.iter().zip(&frames.frames) {
        let sensor = image::open(&frame.depth).unwrap().to_luma16();
        let (sw, sh) = (sensor.width() as f32, sensor.height() as f32);
        for y in 0..map.height {
            for x in 0..map.width {
                pixels += 1;
                let d = map.depth[(y * map.width + x) as usize];
                if d <= 0.0 {
                    continue;
                }
                with_depth += 1;
                let u = (x as f32 + 0.5) / map.width as f32 * sw;
                let v = (y as f32 + 0.5) / map.height as f32 * sh;
                let s = sensor.get_pixel(u as u32, v as u32)[0] as f32 / 1000.0;
                if s <= 0.0 {
                    continue;
                }
                both += 1;
                let e = (d - s).abs();
                within_5cm += usize::from(e <= 0.05);
                within_10pc += usize::from(e <= 0.1 * s);
                abs_rel += (e / s) as f64;
            }
        }
    }
    let share = |n: usize, of: usize| 100.0 * n as f64 / of.max(1) as f64;
    println!(
        "scannet frames {first}..{}: {}x{} maps, {} GT points seen ({} observations); \
         {:.2} s per frame; depth on {:.1}% of pixels; of those with sensor depth ({both}): \
         {:.1}% within 5 cm, {:.1}% within 10%, AbsRel {:.3}",
        first + maps.len(),
        maps[0].width,
        maps[0].height,
        stats.points_observed,
        stats.observations,
        per_frame,
        share(with_depth, pixels),
        share(within_5cm, both),
        share(within_10pc, both),
        abs_rel / both.max(1) as f64
    );

    // Fusion, scored in the GT cloud's axis-aligned frame against the GT points the frames see.
    let start = Instant::now();
    let cloud = fuse(&model, &maps, Path::new(POSED), &options, &progress).unwrap();
    let fuse_seconds = start.elapsed().as_secs_f64();
    let align = frames.axis_align.unwrap_or(glam::DMat4::IDENTITY);
    let fused: Vec<[f32; 3]> = cloud
        .positions
        .iter()
        .map(|p| {
            let v = glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            align.transform_point3(v).as_vec3().to_array()
        })
        .collect();
    let seen: Vec<[f32; 3]> = model
        .points3d
        .values()
        .zip(&gt.positions)
        .filter(|(p, _)| !p.track.is_empty())
        .map(|(_, q)| *q)
        .collect();
    let tol = 0.05f32;
    let gt_tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&gt.positions).unwrap();
    let fused_tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&fused).unwrap();
    let near = |tree: &ImmutableKdTree<f32, 3>, p: &[f32; 3]| {
        tree.query(p)
            .nearest_one::<SquaredEuclidean<f32>>()
            .execute()
            .distance
            <= tol * tol
    };
    let precision =
        fused.iter().filter(|p| near(&gt_tree, p)).count() as f64 / fused.len().max(1) as f64;
    let recall =
        seen.iter().filter(|p| near(&fused_tree, p)).count() as f64 / seen.len().max(1) as f64;
    let f = 2.0 * precision * recall / (precision + recall).max(1e-12);
    println!(
        "fused {} points in {:.1} s; vs the GT cloud at 5 cm (region: the {} GT points the \
         frames see): precision {:.3} recall {:.3} F {:.3}",
        cloud.len(),
        fuse_seconds,
        seen.len(),
        precision,
        recall,
        f
    );
    assert!(!cloud.is_empty());
}
