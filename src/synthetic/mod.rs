//! Seeded synthetic furnished rooms with exact ground truth: a COLMAP-consistent reconstruction
//! (points sampled on object surfaces, tracks from exact visibility), per-point labels and
//! per-image label maps by ray casting. The fixture for exact tests and the bundled demo scene.
//!
//! World frame: metres, +Z up, floor at z = 0; the room spans x in [-3, 3], y in [-2.5, 2.5].
//! Cameras use COLMAP conventions (x right, y down, z forward; pixel centres at +0.5).
//! `tourlabel synth --video` renders a textured walk through the same room (`video`).

mod decor;
mod material;
pub mod shade;
pub mod texture;
pub mod video;
pub mod walk;

use glam::{DMat3, DQuat, DVec2, DVec3};
use indexmap::IndexMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::labels::{LabelId, LabelTable, UNLABELED};
use crate::scene::{
    Camera, CameraId, Image, ImageId, Keypoint, LabelImage, Point3D, Point3DId, Reconstruction,
    TrackElement,
};

/// What to generate. `Default` is the scene the demo and most tests use.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticConfig {
    pub seed: u64,
    pub num_images: usize,
    pub width: u32,
    pub height: u32,
    /// Surface samples per square metre before visibility filtering.
    pub points_per_m2: f64,
    /// Share of extra keypoints per image that observe no 3D point (as real feature detectors).
    pub unmatched_keypoint_share: f64,
}

impl Default for SyntheticConfig {
    fn default() -> Self {
        SyntheticConfig {
            seed: 7,
            num_images: 24,
            width: 320,
            height: 240,
            points_per_m2: 250.0,
            unmatched_keypoint_share: 0.1,
        }
    }
}

/// An axis-aligned box in the room, with its final label and base colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Primitive {
    pub name: &'static str,
    pub label: LabelId,
    pub min: DVec3,
    pub max: DVec3,
    pub color: [u8; 3],
}

impl Primitive {
    /// Ray-box slab test: the smallest t > `t_min` where `origin + t * dir` enters the box.
    fn hit(&self, origin: DVec3, inv_dir: DVec3, t_min: f64) -> Option<f64> {
        let t1 = (self.min - origin) * inv_dir;
        let t2 = (self.max - origin) * inv_dir;
        let t_near = t1.min(t2).max_element();
        let t_far = t1.max(t2).min_element();
        if t_far < t_near.max(t_min) {
            return None;
        }
        if t_near > t_min {
            Some(t_near)
        } else {
            None // origin inside the box: treat as no entry
        }
    }
}

/// A generated scene with its exact ground truth.
#[derive(Debug, Clone)]
pub struct SyntheticScene {
    pub reconstruction: Reconstruction,
    /// Ground-truth final label of each point, in `reconstruction.points3d` order.
    pub point_labels: Vec<LabelId>,
    /// Exact label map of each image (ray cast through pixel centres), at camera resolution.
    pub label_images: IndexMap<ImageId, LabelImage>,
    /// The room's boxes (walls and floor are label 0).
    pub primitives: Vec<Primitive>,
    pub table: LabelTable,
}

fn b(
    name: &'static str,
    label: LabelId,
    min: [f64; 3],
    max: [f64; 3],
    color: [u8; 3],
) -> Primitive {
    Primitive {
        name,
        label,
        min: DVec3::from(min),
        max: DVec3::from(max),
        color,
    }
}

/// The furnished room: one object per final label, plus floor and walls.
pub fn room() -> Vec<Primitive> {
    vec![
        b(
            "floor",
            UNLABELED,
            [-3.0, -2.5, -0.1],
            [3.0, 2.5, 0.0],
            [150, 140, 125],
        ),
        b(
            "wall west",
            UNLABELED,
            [-3.1, -2.5, 0.0],
            [-3.0, 2.5, 2.5],
            [220, 215, 205],
        ),
        b(
            "wall east",
            UNLABELED,
            [3.0, -2.5, 0.0],
            [3.1, 2.5, 2.5],
            [215, 220, 210],
        ),
        b(
            "wall south",
            UNLABELED,
            [-3.0, -2.6, 0.0],
            [3.0, -2.5, 2.5],
            [210, 210, 220],
        ),
        b(
            "wall north",
            UNLABELED,
            [-3.0, 2.5, 0.0],
            [3.0, 2.6, 2.5],
            [225, 218, 200],
        ),
        b(
            "rug",
            11,
            [-1.2, -0.9, 0.0],
            [0.8, 0.6, 0.02],
            [120, 40, 50],
        ),
        b(
            "table",
            3,
            [-0.6, -0.4, 0.02],
            [0.4, 0.2, 0.75],
            [140, 95, 60],
        ),
        b("chair", 4, [0.6, -0.3, 0.0], [1.1, 0.2, 0.9], [90, 70, 50]),
        b(
            "bed",
            1,
            [-2.9, 0.6, 0.0],
            [-1.1, 2.4, 0.55],
            [200, 200, 230],
        ),
        b(
            "pillow",
            8,
            [-2.6, 1.6, 0.55],
            [-1.8, 2.3, 0.7],
            [240, 240, 240],
        ),
        b(
            "cabinet",
            5,
            [1.8, 1.9, 0.0],
            [2.9, 2.45, 1.2],
            [160, 120, 80],
        ),
        b(
            "shelf",
            2,
            [2.55, -1.5, 0.0],
            [2.95, 0.5, 1.8],
            [110, 80, 55],
        ),
        b(
            "lamp",
            6,
            [-0.9, 1.9, 0.0],
            [-0.7, 2.1, 1.6],
            [230, 220, 150],
        ),
        b(
            "screen",
            7,
            [-0.5, -2.5, 1.0],
            [0.7, -2.44, 1.7],
            [30, 30, 35],
        ),
        b(
            "painting",
            9,
            [-3.0, -1.6, 1.2],
            [-2.96, -0.4, 1.9],
            [70, 110, 160],
        ),
        b(
            "clock",
            10,
            [0.2, 2.46, 1.8],
            [0.6, 2.5, 2.2],
            [245, 245, 235],
        ),
    ]
}

/// The camera pose (world -> camera) of a camera at `centre` looking at `target`, +Z world up.
pub fn look_at(centre: DVec3, target: DVec3) -> (DQuat, DVec3) {
    let forward = (target - centre).normalize();
    let right = forward.cross(DVec3::Z).normalize();
    let down = forward.cross(right);
    let rotation = DMat3::from_cols(right, down, forward).transpose();
    let q = DQuat::from_mat3(&rotation).normalize();
    (q, -(q * centre))
}

/// First primitive hit along a ray: (t, primitive index).
fn cast(prims: &[Primitive], origin: DVec3, dir: DVec3) -> Option<(f64, usize)> {
    let inv = DVec3::ONE / dir;
    let mut best: Option<(f64, usize)> = None;
    for (i, p) in prims.iter().enumerate() {
        if let Some(t) = p.hit(origin, inv, 1e-9) {
            if best.is_none_or(|(bt, _)| t < bt) {
                best = Some((t, i));
            }
        }
    }
    best
}

/// Sample points on the faces of every primitive that are not inside another primitive.
fn sample_surfaces(prims: &[Primitive], density: f64, rng: &mut ChaCha8Rng) -> Vec<(DVec3, usize)> {
    let mut out = Vec::new();
    for (i, p) in prims.iter().enumerate() {
        let size = p.max - p.min;
        for axis in 0..3 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let area = size[u] * size[v];
            let n = (area * density).round() as usize;
            for side in [p.min[axis], p.max[axis]] {
                for _ in 0..n {
                    let mut q = DVec3::ZERO;
                    q[axis] = side;
                    q[u] = p.min[u] + rng.random::<f64>() * size[u];
                    q[v] = p.min[v] + rng.random::<f64>() * size[v];
                    out.push((q, i));
                }
            }
        }
    }
    out
}

/// About `n` points sampled uniformly on the visible faces of the room's boxes (each box's faces
/// that do not lie inside another box), coloured by the box with a little noise, with their
/// ground-truth labels (floor and walls as background): a large labelled cloud for benchmarks (superpoints, time-to-label) without
/// cameras. Deterministic for a given `n` and `seed`.
pub fn surface_cloud(n: usize, seed: u64) -> (crate::scene::PointCloud, Vec<LabelId>) {
    let prims = room();
    // Faces of every box: (primitive, axis, side), with their areas.
    let mut faces = Vec::new();
    for (k, p) in prims.iter().enumerate() {
        let size = p.max - p.min;
        for axis in 0..3 {
            let area = size[(axis + 1) % 3] * size[(axis + 2) % 3];
            for side in 0..2 {
                faces.push((k, axis, side, area));
            }
        }
    }
    let total: f64 = faces.iter().map(|f| f.3).sum();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut cloud = crate::scene::PointCloud::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    let inside_other = |x: DVec3, own: usize| {
        prims
            .iter()
            .enumerate()
            .any(|(j, q)| j != own && (x.cmpgt(q.min + 1e-6).all() && x.cmplt(q.max - 1e-6).all()))
    };
    for &(k, axis, side, area) in &faces {
        let p = &prims[k];
        let count = (n as f64 * area / total).round() as usize;
        for _ in 0..count {
            let mut x = DVec3::new(
                rng.random_range(p.min.x..=p.max.x),
                rng.random_range(p.min.y..=p.max.y),
                rng.random_range(p.min.z..=p.max.z),
            );
            x[axis] = if side == 0 { p.min[axis] } else { p.max[axis] };
            if inside_other(x, k) {
                continue;
            }
            let noise = rng.random_range(-12i32..=12);
            let c = p.color.map(|v| (v as i32 + noise).clamp(0, 255) as u8);
            cloud.positions.push(x.as_vec3().to_array());
            cloud.colors.push(c);
            // Floor and walls are known non-objects: background, as a person labels them.
            labels.push(if p.label == UNLABELED {
                crate::labels::BACKGROUND
            } else {
                p.label
            });
        }
    }
    (cloud, labels)
}

/// Generate a scene. Deterministic for a given config.
pub fn generate(config: &SyntheticConfig) -> SyntheticScene {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
    let prims = room();
    let table = LabelTable::builtin();
    let (w, h) = (config.width, config.height);
    let f = 0.6 * w as f64;
    let camera = Camera::pinhole(
        CameraId(1),
        w as u64,
        h as u64,
        f,
        f,
        w as f64 / 2.0,
        h as f64 / 2.0,
    );

    // Cameras on a jittered circle inside the room, looking across it.
    let mut images: IndexMap<ImageId, Image> = IndexMap::new();
    for k in 0..config.num_images {
        let angle = std::f64::consts::TAU * k as f64 / config.num_images as f64
            + rng.random_range(-0.05..0.05);
        let radius = 1.9 + rng.random_range(-0.1..0.1);
        let centre = DVec3::new(
            radius * angle.cos(),
            radius * 0.8 * angle.sin(),
            1.5 + rng.random_range(-0.1..0.1),
        );
        let target = DVec3::new(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            1.0,
        );
        let (rotation, translation) = look_at(centre, target);
        let id = ImageId(k as u32 + 1);
        let name = format!("frame_{:04}.png", k + 1);
        images.insert(
            id,
            Image {
                id,
                rotation,
                translation,
                camera_id: camera.id,
                name,
                keypoints: Vec::new(),
            },
        );
    }

    let project = |im: &Image, p: DVec3| -> Option<DVec2> {
        let c = im.world_to_camera(p);
        if c.z <= 1e-6 {
            return None;
        }
        let px = DVec2::new(
            f * c.x / c.z + w as f64 / 2.0,
            f * c.y / c.z + h as f64 / 2.0,
        );
        (px.x >= 0.0 && px.y >= 0.0 && px.x < w as f64 && px.y < h as f64).then_some(px)
    };

    // Exact label maps: one ray through each pixel centre.
    let image_list: Vec<&Image> = images.values().collect();
    let label_images: IndexMap<ImageId, LabelImage> = image_list
        .par_iter()
        .map(|im| {
            let centre = im.centre();
            let to_world = im.rotation.inverse();
            let mut map = LabelImage::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    let ray_cam = DVec3::new(
                        (x as f64 + 0.5 - w as f64 / 2.0) / f,
                        (y as f64 + 0.5 - h as f64 / 2.0) / f,
                        1.0,
                    );
                    let dir = to_world * ray_cam;
                    if let Some((_, i)) = cast(&prims, centre, dir) {
                        map.set(x, y, prims[i].label as u8);
                    }
                }
            }
            (im.id, map)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .collect();

    // Surface samples, kept when seen (unoccluded, and not on a label edge) by >= 2 images.
    let samples = sample_surfaces(&prims, config.points_per_m2, &mut rng);
    let observations: Vec<Vec<(ImageId, DVec2)>> = samples
        .par_iter()
        .map(|&(p, prim)| {
            let mut obs = Vec::new();
            for im in &image_list {
                let Some(px) = project(im, p) else { continue };
                let centre = im.centre();
                let to_p = p - centre;
                let dist = to_p.length();
                let visible = match cast(&prims, centre, to_p / dist) {
                    Some((t, i)) => i == prim || t >= dist - 1e-6,
                    None => true,
                };
                // An observation whose pixel shows another label straddles an occlusion or
                // object edge; real detectors rarely match there, and dropping it keeps
                // oracle back-projection exact.
                let pixel_label = label_images
                    .get(&im.id)
                    .and_then(|m| m.get(px.x.floor() as u32, px.y.floor() as u32));
                if visible && pixel_label == Some(prims[prim].label as u8) {
                    obs.push((im.id, px));
                }
            }
            obs
        })
        .collect();

    let mut points3d = IndexMap::new();
    let mut point_labels = Vec::new();
    for ((p, prim), obs) in samples.iter().zip(observations) {
        if obs.len() < 2 {
            continue;
        }
        let id = Point3DId(points3d.len() as u64 + 1);
        let base = prims[*prim].color;
        let jitter: i16 = rng.random_range(-12..=12);
        let rgb = base.map(|c| (c as i16 + jitter).clamp(0, 255) as u8);
        let mut track = Vec::with_capacity(obs.len());
        for (image_id, px) in obs {
            if let Some(im) = images.get_mut(&image_id) {
                track.push(TrackElement {
                    image_id,
                    point2d_idx: im.keypoints.len() as u32,
                });
                im.keypoints.push(Keypoint {
                    xy: px,
                    point3d_id: Some(id),
                });
            }
        }
        points3d.insert(
            id,
            Point3D {
                id,
                xyz: *p,
                rgb,
                error: 0.0,
                track,
            },
        );
        point_labels.push(prims[*prim].label);
    }

    // Unmatched keypoints, as a real detector leaves them.
    for im in images.values_mut() {
        let extra = (im.keypoints.len() as f64 * config.unmatched_keypoint_share).round() as usize;
        for _ in 0..extra {
            let xy = DVec2::new(
                rng.random_range(0.0..w as f64),
                rng.random_range(0.0..h as f64),
            );
            im.keypoints.push(Keypoint {
                xy,
                point3d_id: None,
            });
        }
    }

    let mut cameras = IndexMap::new();
    cameras.insert(camera.id, camera);
    SyntheticScene {
        reconstruction: Reconstruction {
            cameras,
            images,
            points3d,
        },
        point_labels,
        label_images,
        primitives: prims,
        table,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> SyntheticConfig {
        SyntheticConfig {
            num_images: 12,
            width: 160,
            height: 120,
            points_per_m2: 60.0,
            ..Default::default()
        }
    }

    #[test]
    fn deterministic_for_a_seed() {
        let a = generate(&small());
        let b = generate(&small());
        assert_eq!(a.reconstruction, b.reconstruction);
        assert_eq!(a.point_labels, b.point_labels);
        let c = generate(&SyntheticConfig { seed: 8, ..small() });
        assert_ne!(a.reconstruction, c.reconstruction);
    }

    #[test]
    fn tracks_and_keypoints_agree_and_project_exactly() {
        let s = generate(&small());
        let rec = &s.reconstruction;
        assert!(rec.points3d.len() > 500, "{} points", rec.points3d.len());
        for p in rec.points3d.values() {
            assert!(p.track.len() >= 2);
            for t in &p.track {
                let im = &rec.images[&t.image_id];
                let kp = im.keypoints[t.point2d_idx as usize];
                assert_eq!(kp.point3d_id, Some(p.id));
                let cam = &rec.cameras[&im.camera_id];
                let c = im.world_to_camera(p.xyz);
                let fxy = cam.focal();
                let pp = cam.principal_point();
                let px = DVec2::new(fxy.x * c.x / c.z + pp.x, fxy.y * c.y / c.z + pp.y);
                assert!((px - kp.xy).length() < 1e-9);
            }
        }
    }

    #[test]
    fn every_label_is_present_and_label_maps_match_points() {
        let s = generate(&small());
        for id in 0..=11 {
            assert!(s.point_labels.contains(&id), "label {id} has no points");
        }
        // Oracle lookup: each observation's pixel carries the point's label.
        let rec = &s.reconstruction;
        for (p, &label) in rec.points3d.values().zip(&s.point_labels) {
            for t in &p.track {
                let kp = rec.images[&t.image_id].keypoints[t.point2d_idx as usize];
                let m = &s.label_images[&t.image_id];
                assert_eq!(m.get(kp.xy.x as u32, kp.xy.y as u32), Some(label as u8));
            }
        }
    }

    #[test]
    fn camera_pose_looks_at_target() {
        let (q, t) = look_at(DVec3::new(2.0, 0.0, 1.5), DVec3::new(0.0, 0.0, 1.5));
        let c = q * DVec3::new(0.0, 0.0, 1.5) + t;
        assert!(c.x.abs() < 1e-12 && c.y.abs() < 1e-12 && (c.z - 2.0).abs() < 1e-12);
        // World up is image up (negative camera y).
        let up = q * DVec3::Z;
        assert!(up.y < -0.99);
    }
}

#[cfg(test)]
mod default_scene_tests {
    use super::*;

    #[test]
    fn default_scene_has_every_label_and_a_useful_size() {
        let s = generate(&SyntheticConfig::default());
        let stats = s.reconstruction.stats();
        eprintln!("default synthetic scene: {stats:?}");
        let mut counts = [0usize; 12];
        for &l in &s.point_labels {
            counts[l as usize] += 1;
        }
        eprintln!("label counts: {counts:?}");
        assert!(counts.iter().all(|&c| c >= 10), "{counts:?}");
        assert!(
            stats.points > 5_000 && stats.mean_track_length > 3.0,
            "{stats:?}"
        );
    }
}
