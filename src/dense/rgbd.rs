//! Depth fusion for posed RGB-D tours: every frame's sensor depth is back-projected through its
//! known pose into a sparse voxel grid, and each voxel that enough frames saw becomes one point
//! (mean position, colour and normal). No COLMAP and no stereo: the sensor measured the depth.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::Instant;

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::{DenseCloud, DenseError};
use crate::posed::{
    read_depth, world_to_camera, BuildOptions, DepthMap, DepthView, PosedFrame, PosedFrames,
    DEPTH_UNITS_PER_METRE,
};
use crate::progress::Progress;
use crate::scene::{CameraId, Image, ImageId};

/// Settings of [`fuse_rgbd`] (`[settings.dense]` in tour.toml, flags of `tourlabel dense`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RgbdFusionOptions {
    /// Edge of a voxel in metres: the fused cloud has at most one point per voxel. 2 cm keeps
    /// chair legs and shelf edges and gives a few hundred thousand points for a room.
    pub voxel_m: f64,
    /// A voxel becomes a point only when at least this many frames put a depth sample in it:
    /// one frame's flying pixels and noise are seen by no other frame.
    pub min_frames: u32,
    /// Depth samples farther than this (metres) are dropped: structured-light depth noise grows
    /// with the square of the distance (about 1 cm at 2 m, 4 cm at 4 m for ScanNet's sensor).
    pub max_depth_m: f64,
    /// A depth pixel whose four neighbours differ from it by more than this share of its depth
    /// lies on an occlusion edge (a mix of foreground and background) and is dropped.
    pub max_edge_jump: f64,
    /// Free-space carving: a fused point is dropped when more than this many times as many
    /// frames saw *past* it (their depth there is beyond it by more than the depth tolerance:
    /// the point floats in space they looked through) as saw it on their depth; negative = off.
    /// Removes the scattered voxels of depth noise and ghosts that no frame count filter can.
    pub free_space_ratio: f64,
}

impl Default for RgbdFusionOptions {
    fn default() -> Self {
        RgbdFusionOptions {
            voxel_m: 0.02,
            min_frames: 2,
            max_depth_m: 4.0,
            max_edge_jump: 0.05,
            free_space_ratio: 0.5,
        }
    }
}

impl RgbdFusionOptions {
    /// Refuses settings that cannot work, naming the setting.
    pub fn check(&self) -> Result<(), DenseError> {
        let bad = |setting: &'static str, reason: String| DenseError::Settings { setting, reason };
        if !(self.voxel_m.is_finite() && self.voxel_m >= 0.001 && self.voxel_m <= 1.0) {
            return Err(bad(
                "voxel_m",
                format!("{} is not a voxel edge between 0.001 and 1 m", self.voxel_m),
            ));
        }
        if self.min_frames == 0 {
            return Err(bad("min_frames", "must be at least 1".into()));
        }
        if !(self.max_depth_m.is_finite() && self.max_depth_m > 0.0) {
            return Err(bad(
                "max_depth_m",
                format!("{} is not a positive distance", self.max_depth_m),
            ));
        }
        if self.free_space_ratio.is_nan() {
            return Err(bad(
                "free_space_ratio",
                "is not a number (a ratio, or negative for off)".into(),
            ));
        }
        if !(self.max_edge_jump.is_finite() && self.max_edge_jump > 0.0) {
            return Err(bad(
                "max_edge_jump",
                format!("{} is not a positive share", self.max_edge_jump),
            ));
        }
        Ok(())
    }
}

/// What [`fuse_rgbd`] did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RgbdFusionStats {
    pub frames: usize,
    /// Depth samples that reached the grid (valid depth, in range, not on an edge).
    pub samples: u64,
    /// Voxels that any sample reached.
    pub voxels: usize,
    /// Voxels kept as points (seen by `min_frames` frames or more, not carved away).
    pub points: usize,
    /// Voxels seen by enough frames that free-space carving removed.
    pub carved: usize,
    pub seconds: f64,
}

/// One voxel's running sums.
#[derive(Debug, Clone, Copy, Default)]
struct VoxelSum {
    position: [f64; 3],
    normal: [f32; 3],
    rgb: [u32; 3],
    samples: u32,
    frames: u32,
}

impl VoxelSum {
    fn add(&mut self, other: &VoxelSum) {
        for k in 0..3 {
            self.position[k] += other.position[k];
            self.normal[k] += other.normal[k];
            self.rgb[k] += other.rgb[k];
        }
        self.samples += other.samples;
        self.frames += other.frames;
    }
}

/// A multiply-and-fold hash for packed voxel keys: SipHash's resistance to chosen keys buys
/// nothing here and costs a third of the fusion time.
#[derive(Default)]
struct VoxelKeyHasher(u64);

impl Hasher for VoxelKeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
    fn write_u64(&mut self, key: u64) {
        let x = key.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.0 = x ^ (x >> 29);
    }
}

type VoxelMap = HashMap<u64, VoxelSum, BuildHasherDefault<VoxelKeyHasher>>;

/// 21 bits per axis, offset so that +-10 km at 1 cm voxels fit.
const KEY_OFFSET: i64 = 1 << 20;
const KEY_MASK: i64 = (1 << 21) - 1;

fn voxel_key(p: DVec3, voxel: f64) -> Option<u64> {
    let mut key = 0u64;
    for (axis, v) in [p.x, p.y, p.z].into_iter().enumerate() {
        let i = (v / voxel).floor() as i64 + KEY_OFFSET;
        if !(0..=KEY_MASK).contains(&i) {
            return None;
        }
        key |= (i as u64) << (21 * axis);
    }
    Some(key)
}

/// Frames fused at once: each holds its depth, colour and voxel map in memory, so the peak stays
/// at a few dozen MB whatever the walk's length.
const FRAMES_PER_BATCH: usize = 8;

/// Fuses the sensor depth of every frame into one cloud, in the frame of the folder's poses
/// (give [`PosedFrames::aligned`] to get the scene's axis-aligned frame). Points come in voxel
/// order (deterministic for the same frames and settings); `views` stays empty (the model's
/// depth test fills it).
pub fn fuse_rgbd(
    frames: &PosedFrames,
    options: &RgbdFusionOptions,
    progress: &Progress,
) -> Result<(DenseCloud, RgbdFusionStats), DenseError> {
    options.check()?;
    if frames.frames.is_empty() {
        return Err(DenseError::NoFrames {
            dir: frames.dir.clone(),
        });
    }
    let started = Instant::now();
    progress.stage("fusing sensor depth");
    let mut grid = VoxelMap::default();
    let mut samples = 0u64;
    let total = frames.frames.len();
    for (batch_index, batch) in frames.frames.chunks(FRAMES_PER_BATCH).enumerate() {
        progress.check()?;
        let maps = batch
            .par_iter()
            .map(|frame| frame_voxels(frames, frame, options))
            .collect::<Result<Vec<_>, DenseError>>()?;
        for (map, n) in maps {
            samples += n;
            for (key, sum) in map {
                grid.entry(key).or_default().add(&sum);
            }
        }
        progress.set_done(
            (batch_index * FRAMES_PER_BATCH + batch.len()).min(total),
            total,
        );
    }
    let voxels = grid.len();
    let mut kept: Vec<(u64, VoxelSum)> = grid
        .into_iter()
        .filter(|(_, s)| s.frames >= options.min_frames && s.samples > 0)
        .collect();
    kept.sort_unstable_by_key(|(key, _)| *key);
    let mut carved = 0;
    if options.free_space_ratio >= 0.0 {
        progress.stage("free-space carving");
        let centres: Vec<DVec3> = kept
            .iter()
            .map(|(_, s)| DVec3::from(s.position) / s.samples as f64)
            .collect();
        let keep = free_space_keep(frames, &centres, options, progress)?;
        let before = kept.len();
        let mut flags = keep.into_iter();
        kept.retain(|_| flags.next().unwrap_or(true));
        carved = before - kept.len();
    }
    let mut cloud = DenseCloud::with_capacity(kept.len());
    for (_, s) in &kept {
        let n = s.samples as f64;
        cloud.positions.push([
            (s.position[0] / n) as f32,
            (s.position[1] / n) as f32,
            (s.position[2] / n) as f32,
        ]);
        let rgb = |k: usize| ((s.rgb[k] as f64 / n).round() as u32).min(255) as u8;
        cloud.colors.push([rgb(0), rgb(1), rgb(2)]);
        let normal = glam::Vec3::from(s.normal).normalize_or_zero();
        cloud.normals.push(normal.to_array());
    }
    let stats = RgbdFusionStats {
        frames: total,
        samples,
        voxels,
        points: cloud.len(),
        carved,
        seconds: started.elapsed().as_secs_f64(),
    };
    Ok((cloud, stats))
}

/// One frame's samples summed per voxel (each voxel counts the frame once), and the number of
/// samples.
fn frame_voxels(
    frames: &PosedFrames,
    frame: &PosedFrame,
    options: &RgbdFusionOptions,
) -> Result<(VoxelMap, u64), DenseError> {
    let depth = read_depth(&frame.depth)?;
    let colour = read_colour(frame, frames.width, frames.height)?;
    let points = camera_points(frames, &depth, options);
    let rotation = DMat3::from_mat4(frame.cam_to_world);
    let centre = frame.cam_to_world.w_axis.truncate();
    let (dw, dh) = (depth.width as usize, depth.height as usize);
    let sx = frames.width as f64 / depth.width as f64;
    let sy = frames.height as f64 / depth.height as f64;
    let mut map = VoxelMap::with_capacity_and_hasher(dw * dh / 8, Default::default());
    let mut samples = 0u64;
    for y in 1..dh.saturating_sub(1) {
        for x in 1..dw.saturating_sub(1) {
            let Some(p) = points[y * dw + x] else {
                continue;
            };
            let Some(normal) = edge_free_normal(&points, dw, x, y, p, options.max_edge_jump) else {
                continue;
            };
            let world = rotation * p + centre;
            let Some(key) = voxel_key(world, options.voxel_m) else {
                continue;
            };
            let n_world = (rotation * normal).as_vec3();
            let cx = (((x as f64 + 0.5) * sx) as u32).min(frames.width - 1);
            let cy = (((y as f64 + 0.5) * sy) as u32).min(frames.height - 1);
            let c = colour.get_pixel(cx, cy).0;
            let sum = map.entry(key).or_insert(VoxelSum {
                frames: 1,
                ..VoxelSum::default()
            });
            sum.position[0] += world.x;
            sum.position[1] += world.y;
            sum.position[2] += world.z;
            sum.normal[0] += n_world.x;
            sum.normal[1] += n_world.y;
            sum.normal[2] += n_world.z;
            for (acc, v) in sum.rgb.iter_mut().zip(c) {
                *acc += v as u32;
            }
            sum.samples += 1;
            samples += 1;
        }
    }
    Ok((map, samples))
}

/// For every point, whether it survives free-space carving: per frame, a point that projects
/// onto a depth value within the tolerance is supported; one whose depth value lies beyond it
/// by more than the tolerance was seen through. Frames are read in batches, and each thread
/// sums into one pair of counters per point.
fn free_space_keep(
    frames: &PosedFrames,
    points: &[DVec3],
    options: &RgbdFusionOptions,
    progress: &Progress,
) -> Result<Vec<bool>, DenseError> {
    let counts = free_space_counts(frames, points, progress)?;
    Ok(counts
        .iter()
        .map(|c| c.through as f64 <= options.free_space_ratio * c.support as f64)
        .collect())
}

/// How many frames saw a point on their depth (`support`) and how many saw past it (`through`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FreeSpaceCount {
    pub support: u32,
    pub through: u32,
}

/// [`FreeSpaceCount`] of every point (in the poses' frame) over every frame of `frames`.
pub fn free_space_counts(
    frames: &PosedFrames,
    points: &[DVec3],
    progress: &Progress,
) -> Result<Vec<FreeSpaceCount>, DenseError> {
    let n = points.len();
    let mut support = vec![0u32; n];
    let mut through = vec![0u32; n];
    let total = frames.frames.len();
    for (batch_index, batch) in frames.frames.chunks(FRAMES_PER_BATCH).enumerate() {
        progress.check()?;
        let depths = batch
            .par_iter()
            .map(|f| read_depth(&f.depth))
            .collect::<Result<Vec<_>, _>>()?;
        for (frame, depth) in batch.iter().zip(&depths) {
            let counts = frame_free_space(frames, frame, depth, points);
            counts
                .into_iter()
                .zip(support.iter_mut().zip(through.iter_mut()))
                .for_each(|(c, (s, t))| {
                    *s += (c == 1) as u32;
                    *t += (c == 2) as u32;
                });
        }
        progress.set_done(
            (batch_index * FRAMES_PER_BATCH + batch.len()).min(total),
            total,
        );
    }
    Ok(support
        .into_iter()
        .zip(through)
        .map(|(support, through)| FreeSpaceCount { support, through })
        .collect())
}

/// One frame's verdict per point: 0 not seen (outside, behind, no depth or occluded), 1 on the
/// frame's depth, 2 in front of it (seen through); the depth test and tolerance of the dense
/// model's tracks (`posed::build_model` at its default tolerance).
fn frame_free_space(
    frames: &PosedFrames,
    frame: &PosedFrame,
    depth: &DepthMap,
    points: &[DVec3],
) -> Vec<u8> {
    let (rotation, translation) = world_to_camera(&frame.cam_to_world);
    let image = Image {
        id: ImageId(0),
        rotation,
        translation,
        camera_id: CameraId(0),
        name: String::new(),
        keypoints: Vec::new(),
    };
    let camera = frames
        .intrinsics
        .colmap_camera(CameraId(0), frames.width, frames.height);
    let view = DepthView::new(&image, &camera, depth);
    let options = BuildOptions::default();
    points
        .par_iter()
        .with_min_len(4096)
        .map(|&p| match view.sample(p) {
            Some((z, d)) if (z - d).abs() <= options.tolerance(d) => 1,
            Some((z, d)) if d > z + options.tolerance(d) => 2,
            _ => 0,
        })
        .collect()
}

fn read_colour(frame: &PosedFrame, width: u32, height: u32) -> Result<image::RgbImage, DenseError> {
    let err = |reason: String| DenseError::Image {
        path: frame.color.clone(),
        reason,
    };
    let img = image::ImageReader::open(&frame.color)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?
        .decode()
        .map_err(|e| err(e.to_string()))?
        .into_rgb8();
    if img.dimensions() != (width, height) {
        return Err(err(format!(
            "is {}x{}, the folder's first frame {width}x{height}",
            img.width(),
            img.height()
        )));
    }
    Ok(img)
}

/// Every depth pixel as a camera-frame point (OpenCV axes, metres), `None` without a valid
/// depth. The depth map is registered to the colour frame at its own size, so its pixel
/// (x, y) centre is the colour pixel ((x + 0.5) * sx - 0.5, ...) in OpenCV's convention.
fn camera_points(
    frames: &PosedFrames,
    depth: &DepthMap,
    options: &RgbdFusionOptions,
) -> Vec<Option<DVec3>> {
    let k = frames.intrinsics;
    let sx = frames.width as f64 / depth.width as f64;
    let sy = frames.height as f64 / depth.height as f64;
    let w = depth.width as usize;
    depth
        .mm
        .iter()
        .enumerate()
        .map(|(i, &raw)| {
            if raw == 0 {
                return None;
            }
            let d = raw as f64 / DEPTH_UNITS_PER_METRE;
            if d > options.max_depth_m {
                return None;
            }
            let u = ((i % w) as f64 + 0.5) * sx - 0.5;
            let v = ((i / w) as f64 + 0.5) * sy - 0.5;
            Some(DVec3::new((u - k.cx) / k.fx * d, (v - k.cy) / k.fy * d, d))
        })
        .collect()
}

/// The surface normal at (x, y) from its four neighbours (facing the camera), or `None` when a
/// neighbour is missing or jumps by more than `max_jump` of the depth (an occlusion edge).
fn edge_free_normal(
    points: &[Option<DVec3>],
    width: usize,
    x: usize,
    y: usize,
    p: DVec3,
    max_jump: f64,
) -> Option<DVec3> {
    let near = |q: Option<DVec3>| q.filter(|q| (q.z - p.z).abs() <= max_jump * p.z);
    let left = near(points[y * width + x - 1])?;
    let right = near(points[y * width + x + 1])?;
    let up = near(points[(y - 1) * width + x])?;
    let down = near(points[(y + 1) * width + x])?;
    let n = (right - left).cross(down - up);
    let n = n.try_normalize()?;
    Some(if n.dot(p) > 0.0 { -n } else { n })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::posed::read_posed_folder;

    /// A posed folder of `poses` looking down +z at a flat wall 2 m away (64x48 colour,
    /// 32x24 depth, OpenCV intrinsics 100 px, centre (31.5, 23.5)).
    fn wall_folder(poses: &[&str], depth_mm: u16) -> tempfile::TempDir {
        let dir = tempfile::tempdir().expect("tempdir");
        let d = dir.path();
        std::fs::write(
            d.join(crate::posed::INTRINSICS_FILE),
            "100 0 31.5 0\n0 100 23.5 0\n0 0 1 0\n0 0 0 1\n",
        )
        .expect("intrinsics");
        for (k, pose) in poses.iter().enumerate() {
            let name = format!("{k:05}");
            image::RgbImage::from_pixel(64, 48, image::Rgb([200, 100, 50]))
                .save(d.join(format!("{name}.jpg")))
                .expect("jpg");
            std::fs::write(d.join(format!("{name}.txt")), pose).expect("pose");
            let mm = vec![depth_mm; 32 * 24];
            image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(32, 24, mm)
                .expect("depth")
                .save(d.join(format!("{name}.png")))
                .expect("png");
        }
        dir
    }

    const IDENTITY: &str = "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";
    const SHIFTED: &str = "1 0 0 0.1\n0 1 0 0\n0 0 1 0\n0 0 0 1\n";

    #[test]
    fn a_wall_seen_twice_fuses_onto_its_plane_with_normals_facing_the_cameras() {
        let dir = wall_folder(&[IDENTITY, SHIFTED], 2000);
        let frames = read_posed_folder(dir.path()).expect("folder");
        let options = RgbdFusionOptions {
            voxel_m: 0.05,
            ..RgbdFusionOptions::default()
        };
        let (cloud, stats) = fuse_rgbd(&frames, &options, &Progress::new()).expect("fuse");
        assert!(stats.points > 50, "{stats:?}");
        assert_eq!(stats.frames, 2);
        for (p, n) in cloud.positions.iter().zip(&cloud.normals) {
            assert!((p[2] - 2.0).abs() < 1e-4, "point off the wall: {p:?}");
            assert!(n[2] < -0.999, "normal not facing the cameras: {n:?}");
        }
        // The colour of every point is the frames' colour (JPEG rounds a little).
        for c in &cloud.colors {
            assert!(
                (c[0] as i32 - 200).abs() < 8 && (c[2] as i32 - 50).abs() < 8,
                "{c:?}"
            );
        }
        // Only the overlap of the two frames (shifted 10 cm on a 2.6 m wide view) is kept with
        // min_frames 2; with 1, the union.
        let one = RgbdFusionOptions {
            min_frames: 1,
            ..options
        };
        let (union, _) = fuse_rgbd(&frames, &one, &Progress::new()).expect("fuse");
        assert!(
            union.len() > cloud.len(),
            "{} vs {}",
            union.len(),
            cloud.len()
        );
        let max_x = |c: &DenseCloud| c.positions.iter().map(|p| p[0]).fold(f32::MIN, f32::max);
        assert!(max_x(&union) > max_x(&cloud) + 0.05);
    }

    #[test]
    fn free_space_carving_drops_a_ghost_that_other_frames_see_through() {
        let dir = wall_folder(&[IDENTITY, IDENTITY, IDENTITY], 2000);
        // Frame 2 sees a ghost 1 m away in the middle of its view (one frame's noise).
        let mut mm = vec![2000u16; 32 * 24];
        for y in 8..16 {
            for x in 12..20 {
                mm[y * 32 + x] = 1000;
            }
        }
        image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_raw(32, 24, mm)
            .expect("depth")
            .save(dir.path().join("00002.png"))
            .expect("png");
        let frames = read_posed_folder(dir.path()).expect("folder");
        let options = RgbdFusionOptions {
            voxel_m: 0.05,
            min_frames: 1,
            free_space_ratio: -1.0,
            ..RgbdFusionOptions::default()
        };
        let near = |c: &DenseCloud| c.positions.iter().filter(|p| p[2] < 1.5).count();
        let (uncarved, _) = fuse_rgbd(&frames, &options, &Progress::new()).expect("fuse");
        assert!(near(&uncarved) > 0, "the ghost is fused without carving");
        let carving = RgbdFusionOptions {
            free_space_ratio: 0.5,
            ..options
        };
        let (carved, stats) = fuse_rgbd(&frames, &carving, &Progress::new()).expect("fuse");
        assert_eq!(
            near(&carved),
            0,
            "two frames saw through the ghost, one saw it"
        );
        assert_eq!(stats.carved, near(&uncarved));
        // The wall, which frame 2 cannot see behind its ghost, stays.
        assert!(carved.positions.iter().filter(|p| p[2] > 1.9).count() > 50);
    }

    #[test]
    fn depth_beyond_the_range_and_occlusion_edges_are_dropped() {
        let dir = wall_folder(&[IDENTITY, IDENTITY], 5000);
        let frames = read_posed_folder(dir.path()).expect("folder");
        let (cloud, stats) =
            fuse_rgbd(&frames, &RgbdFusionOptions::default(), &Progress::new()).expect("fuse");
        assert_eq!(
            (cloud.len(), stats.samples),
            (0, 0),
            "5 m is past max_depth_m"
        );

        // A 3x3 patch of a wall 2 m away, 1 cm apart; then a step in depth at its right pixel.
        let at =
            |i: usize, z: f64| Some(DVec3::new((i % 3) as f64 * 0.01, (i / 3) as f64 * 0.01, z));
        let mut points: Vec<_> = (0..9).map(|i| at(i, 2.0)).collect();
        let centre = DVec3::new(0.01, 0.01, 2.0);
        let n = edge_free_normal(&points, 3, 1, 1, centre, 0.05).expect("a normal");
        assert!((n - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-9, "{n:?}");
        points[5] = at(5, 3.0);
        assert!(edge_free_normal(&points, 3, 1, 1, centre, 0.05).is_none());
        points[5] = None;
        assert!(edge_free_normal(&points, 3, 1, 1, centre, 0.05).is_none());
    }

    #[test]
    fn bad_settings_and_bad_depth_are_errors_naming_them() {
        let dir = wall_folder(&[IDENTITY], 2000);
        let frames = read_posed_folder(dir.path()).expect("folder");
        let bad = RgbdFusionOptions {
            voxel_m: 0.0,
            ..RgbdFusionOptions::default()
        };
        let e = fuse_rgbd(&frames, &bad, &Progress::new()).expect_err("voxel 0");
        assert!(e.to_string().contains("voxel_m"), "{e}");
        // A colour PNG where the 16-bit depth should be.
        image::RgbImage::new(32, 24)
            .save(dir.path().join("00000.png"))
            .expect("png");
        let e = fuse_rgbd(&frames, &RgbdFusionOptions::default(), &Progress::new())
            .expect_err("colour depth");
        let text = e.to_string();
        assert!(
            text.contains("00000.png") && text.contains("16-bit"),
            "{text}"
        );
    }

    #[test]
    fn voxel_keys_separate_neighbours_and_refuse_far_points() {
        let a = voxel_key(DVec3::new(0.01, 0.0, 0.0), 0.02);
        let b = voxel_key(DVec3::new(0.03, 0.0, 0.0), 0.02);
        let c = voxel_key(DVec3::new(-0.01, 0.0, 0.0), 0.02);
        assert!(a.is_some() && a != b && a != c && b != c);
        assert_eq!(voxel_key(DVec3::new(1e6, 0.0, 0.0), 0.02), None);
    }
}
