//! Tours from known poses (RGB-D): read a folder of colour frames with depth maps and
//! camera-to-world poses (ScanNet layout) and build a COLMAP-format model whose points are a
//! given cloud's points, in its order, with tracks from a depth test. No reconstruction here.

mod narration;

pub(crate) use narration::{cues_from_counts, LabelCounts};
pub use narration::{narration_cues, narration_srt, NarrationOptions};

use std::path::{Path, PathBuf};

use glam::{DMat3, DMat4, DQuat, DVec2, DVec3, DVec4};
use indexmap::IndexMap;
use rayon::prelude::*;

use crate::scene::{
    Camera, CameraId, Image, ImageId, Keypoint, Point3D, Point3DId, PointCloud, Reconstruction,
    TrackElement,
};

/// File name of the colour intrinsics (4x4, OpenCV pixel convention).
pub const INTRINSICS_FILE: &str = "intrinsic_color.txt";
/// File name of the optional axis-alignment matrix (aligned = A * raw).
pub const AXIS_ALIGN_FILE: &str = "axis_align_matrix.txt";
/// Depth PNG units: millimetres.
pub const DEPTH_UNITS_PER_METRE: f64 = 1000.0;

/// How far a rotation may be from orthonormal (max |R^T R - I|) and still count as rigid.
const RIGID_TOLERANCE: f64 = 1e-3;

#[derive(Debug, thiserror::Error)]
pub enum PosedError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    Garbled { path: PathBuf, reason: String },
    #[error("{path}: not a rigid camera-to-world transform: {reason}")]
    NotRigid { path: PathBuf, reason: String },
    #[error("frame {frame} has no {what} file: {path} is missing")]
    Missing {
        path: PathBuf,
        frame: String,
        what: &'static str,
    },
    #[error("{dir}: no colour frames (.jpg) in this folder")]
    NoFrames { dir: PathBuf },
    #[error("{path}: {reason}")]
    Image { path: PathBuf, reason: String },
    #[error("{path}: point {index} of the cloud is not finite ({xyz:?})")]
    BadPoint {
        path: PathBuf,
        index: usize,
        xyz: [f32; 3],
    },
}

/// Pinhole intrinsics in OpenCV's pixel convention (the top-left pixel's centre is (0, 0)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// The COLMAP PINHOLE camera of these intrinsics: COLMAP puts the top-left pixel's centre
    /// at (0.5, 0.5), so its principal point is OpenCV's plus 0.5.
    pub fn colmap_camera(&self, id: CameraId, width: u32, height: u32) -> Camera {
        Camera::pinhole(
            id,
            width as u64,
            height as u64,
            self.fx,
            self.fy,
            self.cx + 0.5,
            self.cy + 0.5,
        )
    }
}

/// One posed RGB-D frame of the folder.
#[derive(Debug, Clone, PartialEq)]
pub struct PosedFrame {
    /// File name of the colour frame ("00000.jpg"): the model's image name.
    pub name: String,
    /// Position among all colour frames of the folder, in name order (before any subset), which
    /// is the position `tourlabel new FOLDER` gives it: timestamp = position / fps.
    pub position: usize,
    pub color: PathBuf,
    /// 16-bit grey PNG, millimetres, 0 = no depth, registered to the colour frame.
    pub depth: PathBuf,
    pub pose_path: PathBuf,
    /// Camera-to-world, OpenCV camera axes (x right, y down, z forward), metres.
    pub cam_to_world: DMat4,
}

/// A folder of posed RGB-D frames (see [`read_posed_folder`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PosedFrames {
    pub dir: PathBuf,
    pub frames: Vec<PosedFrame>,
    pub intrinsics: Intrinsics,
    /// Colour frame size in pixels (of the first frame; every frame is checked when built).
    pub width: u32,
    pub height: u32,
    /// `aligned = A * raw`; the poses live in the raw frame.
    pub axis_align: Option<DMat4>,
}

impl PosedFrames {
    /// Drop the first `n` frames (each keeps its position, so its timestamp stays the same).
    pub fn skip_first(&mut self, n: usize) {
        self.frames.drain(..n.min(self.frames.len()));
    }

    /// Keep the first `n` frames.
    pub fn keep_first(&mut self, n: usize) {
        self.frames.truncate(n);
    }

    /// Keep every `k`-th frame (the first, the k+1-th, ...); k = 0 counts as 1.
    pub fn keep_every(&mut self, k: usize) {
        let k = k.max(1);
        let frames = std::mem::take(&mut self.frames);
        self.frames = frames.into_iter().step_by(k).collect();
    }

    /// The same frames with poses in the scene's axis-aligned frame (`A * cam_to_world`, the
    /// frame of ScanNet's vertex files), and no axis alignment left; unchanged without one.
    pub fn aligned(&self) -> PosedFrames {
        let mut out = self.clone();
        if let Some(a) = out.axis_align.take() {
            for f in &mut out.frames {
                f.cam_to_world = a * f.cam_to_world;
            }
        }
        out
    }
}

/// Reads a posed folder: colour frames `NAME.jpg` (natural name order), each with its depth
/// `NAME.png` and camera-to-world pose `NAME.txt` (4x4), the intrinsics `intrinsic_color.txt`
/// and, if present, `axis_align_matrix.txt`. Errors name the file and what is wrong with it.
pub fn read_posed_folder(dir: &Path) -> Result<PosedFrames, PosedError> {
    let entries = std::fs::read_dir(dir).map_err(|source| PosedError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut colour: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg"))
        })
        .collect();
    colour.sort_by(|a, b| crate::video::natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()));
    let Some(first) = colour.first() else {
        return Err(PosedError::NoFrames {
            dir: dir.to_path_buf(),
        });
    };
    let intrinsics = read_intrinsics(&dir.join(INTRINSICS_FILE))?;
    let align_path = dir.join(AXIS_ALIGN_FILE);
    let axis_align = if align_path.is_file() {
        let a = read_matrix4(&align_path)?;
        if a.determinant().abs() < 1e-9 {
            return Err(PosedError::Garbled {
                path: align_path,
                reason: "the axis-alignment matrix is singular".into(),
            });
        }
        Some(a)
    } else {
        None
    };
    let (width, height) = image::image_dimensions(first).map_err(|e| PosedError::Image {
        path: first.clone(),
        reason: e.to_string(),
    })?;
    let mut frames = Vec::with_capacity(colour.len());
    for (position, color) in colour.into_iter().enumerate() {
        let name = color
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let pose_path = color.with_extension("txt");
        let depth = color.with_extension("png");
        for (path, what) in [(&pose_path, "pose"), (&depth, "depth")] {
            if !path.is_file() {
                return Err(PosedError::Missing {
                    path: path.clone(),
                    frame: name.clone(),
                    what,
                });
            }
        }
        let cam_to_world = read_matrix4(&pose_path)?;
        check_rigid(&cam_to_world, &pose_path)?;
        frames.push(PosedFrame {
            name,
            position,
            color,
            depth,
            pose_path,
            cam_to_world,
        });
    }
    Ok(PosedFrames {
        dir: dir.to_path_buf(),
        frames,
        intrinsics,
        width,
        height,
        axis_align,
    })
}

/// A 4x4 matrix as 16 numbers in row order (white space or line breaks between them; a
/// `name = ` prefix, as in ScanNet's scene files, is skipped).
pub fn read_matrix4(path: &Path) -> Result<DMat4, PosedError> {
    let text = std::fs::read_to_string(path).map_err(|source| PosedError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_matrix4(&text).map_err(|reason| PosedError::Garbled {
        path: path.to_path_buf(),
        reason,
    })
}

fn parse_matrix4(text: &str) -> Result<DMat4, String> {
    let body = text.split_once('=').map_or(text, |(_, rest)| rest);
    let mut values = Vec::with_capacity(16);
    for (k, word) in body.split_whitespace().enumerate() {
        let v: f64 = word
            .parse()
            .map_err(|_| format!("value {} ({word:?}) is not a number", k + 1))?;
        if !v.is_finite() {
            return Err(format!("value {} is {word} (not finite)", k + 1));
        }
        values.push(v);
    }
    if values.len() != 16 {
        return Err(format!(
            "expected a 4x4 matrix (16 numbers), found {} numbers",
            values.len()
        ));
    }
    let row = |r: usize| DVec4::from_slice(&values[4 * r..4 * r + 4]);
    Ok(DMat4::from_cols(row(0), row(1), row(2), row(3)).transpose())
}

fn read_intrinsics(path: &Path) -> Result<Intrinsics, PosedError> {
    if !path.is_file() {
        return Err(PosedError::Garbled {
            path: path.to_path_buf(),
            reason: "missing: the colour intrinsics (4x4: fx 0 cx 0 / 0 fy cy 0 / 0 0 1 0 / 0 0 0 1) are needed".into(),
        });
    }
    let k = read_matrix4(path)?;
    let (fx, fy, cx, cy) = (k.x_axis.x, k.y_axis.y, k.z_axis.x, k.z_axis.y);
    if !(fx > 0.0 && fy > 0.0) {
        return Err(PosedError::Garbled {
            path: path.to_path_buf(),
            reason: format!("focal lengths must be positive, got fx {fx}, fy {fy}"),
        });
    }
    Ok(Intrinsics { fx, fy, cx, cy })
}

fn check_rigid(m: &DMat4, path: &Path) -> Result<(), PosedError> {
    let bad = |reason: String| PosedError::NotRigid {
        path: path.to_path_buf(),
        reason,
    };
    let last = m.row(3);
    if (last - DVec4::W).abs().max_element() > 1e-6 {
        return Err(bad(format!("last row is {last:?}, not 0 0 0 1")));
    }
    let r = DMat3::from_mat4(*m);
    let rtr = r.transpose() * r;
    let err = (0..3)
        .map(|c| (rtr.col(c) - DMat3::IDENTITY.col(c)).abs().max_element())
        .fold(0.0, f64::max);
    if err > RIGID_TOLERANCE {
        return Err(bad(format!(
            "the rotation is not orthonormal (max |R^T R - I| = {err:.3e})"
        )));
    }
    if r.determinant() <= 0.0 {
        return Err(bad("the rotation is a reflection (determinant <= 0)".into()));
    }
    Ok(())
}

/// The depth test's tolerance: an observation is kept when
/// `|z_cam - depth| <= max(min_m, relative * depth)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuildOptions {
    pub depth_tolerance_m: f64,
    pub depth_tolerance_relative: f64,
    /// At most this many observations per point (0 = all), spread evenly over the frames that
    /// pass the depth test, in frame order: a dense cloud seen by every frame of a walk would
    /// otherwise store a keypoint per point and frame.
    pub max_track_length: usize,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            depth_tolerance_m: 0.05,
            depth_tolerance_relative: 0.03,
            max_track_length: 0,
        }
    }
}

/// What [`build_model`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildStats {
    pub frames: usize,
    pub points: usize,
    /// Points seen by at least one frame.
    pub points_observed: usize,
    /// Points seen by no frame (kept in points3D with an empty track).
    pub points_unobserved: usize,
    pub observations: usize,
    /// Mean track length over the observed points.
    pub mean_track_length: f64,
    /// Median |z_cam - depth| of the accepted observations, metres.
    pub median_depth_residual_m: f64,
    /// Observations per frame, in frame order.
    pub per_frame: Vec<usize>,
}

/// One accepted observation: point index, COLMAP pixel, |z - depth|.
struct Observation {
    point: u32,
    xy: DVec2,
    residual: f32,
}

/// A 16-bit depth map in millimetres.
pub struct DepthMap {
    pub width: u32,
    pub height: u32,
    pub mm: Vec<u16>,
}

/// Reads a depth map: a 16-bit grey PNG in millimetres (anything else is refused, naming it).
pub fn read_depth(path: &Path) -> Result<DepthMap, PosedError> {
    let err = |reason: String| PosedError::Image {
        path: path.to_path_buf(),
        reason,
    };
    // The bounded decoder: a small file claiming a huge image is an error, not an allocation.
    let img = crate::segment::labelmap::decode_image(path).map_err(|e| err(e.to_string()))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(err("the depth map is empty".into()));
    }
    let image::DynamicImage::ImageLuma16(grey) = img else {
        return Err(err(format!(
            "a depth map must be a 16-bit grey PNG (millimetres), this one is {:?}",
            img.color()
        )));
    };
    Ok(DepthMap {
        width: grey.width(),
        height: grey.height(),
        mm: grey.into_raw(),
    })
}

/// The COLMAP world-to-camera pose of a camera-to-world matrix.
pub fn world_to_camera(cam_to_world: &DMat4) -> (DQuat, DVec3) {
    let r_cw = DMat3::from_mat4(*cam_to_world);
    let rotation = DQuat::from_mat3(&r_cw.transpose()).normalize();
    let centre = cam_to_world.w_axis.truncate();
    (rotation, -(rotation * centre))
}

/// Builds the model: one PINHOLE camera, one image per frame (named by its colour file, pose
/// world-to-camera), and the cloud's points as points3D with ids 1..=N in the cloud's order
/// (moved into the poses' frame by inv(axis_align) when the folder has one). Point i is observed
/// in a frame when it projects inside the colour image in front of the camera, the depth map has
/// a value at that pixel (nearest sample) and |z_cam - depth| is within the tolerance; each
/// observation adds a keypoint at the projection. Unobserved points keep an empty track.
pub fn build_model(
    frames: &PosedFrames,
    cloud: &PointCloud,
    options: &BuildOptions,
) -> Result<(Reconstruction, BuildStats), PosedError> {
    let to_raw = frames.axis_align.map(|a| a.inverse());
    let mut points = Vec::with_capacity(cloud.len());
    for (index, p) in cloud.positions.iter().enumerate() {
        let v = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
        if !v.is_finite() {
            return Err(PosedError::BadPoint {
                path: frames.dir.clone(),
                index,
                xyz: *p,
            });
        }
        points.push(to_raw.map_or(v, |m| m.transform_point3(v)));
    }
    let camera_id = CameraId(1);
    let camera = frames
        .intrinsics
        .colmap_camera(camera_id, frames.width, frames.height);
    let per_frame: Vec<(Image, Vec<Observation>)> = frames
        .frames
        .par_iter()
        .enumerate()
        .map(|(k, frame)| {
            let (rotation, translation) = world_to_camera(&frame.cam_to_world);
            let image = Image {
                id: ImageId(k as u32 + 1),
                rotation,
                translation,
                camera_id,
                name: frame.name.clone(),
                keypoints: Vec::new(),
            };
            let size = image::image_dimensions(&frame.color).map_err(|e| PosedError::Image {
                path: frame.color.clone(),
                reason: e.to_string(),
            })?;
            if size != (frames.width, frames.height) {
                return Err(PosedError::Image {
                    path: frame.color.clone(),
                    reason: format!(
                        "is {}x{}, the folder's first frame {}x{}",
                        size.0, size.1, frames.width, frames.height
                    ),
                });
            }
            let depth = read_depth(&frame.depth)?;
            let obs = observe(&image, &camera, &depth, &points, options);
            Ok((image, obs))
        })
        .collect::<Result<_, PosedError>>()?;

    // With a track cap, the i-th of a point's c observations is kept when floor(i * cap / c)
    // steps up: exactly `cap` of them, evenly spread.
    let cap = options.max_track_length;
    let mut seen_by = vec![0u32; if cap > 0 { points.len() } else { 0 }];
    if cap > 0 {
        for (_, obs) in &per_frame {
            for o in obs {
                seen_by[o.point as usize] += 1;
            }
        }
    }
    let mut taken = vec![0u32; seen_by.len()];
    let mut keep = |point: usize| -> bool {
        let Some(&c) = seen_by.get(point) else {
            return true;
        };
        let (c, i) = (c as usize, taken[point] as usize);
        taken[point] += 1;
        evenly_kept(i, c, cap)
    };
    let mut tracks: Vec<Vec<TrackElement>> = vec![Vec::new(); points.len()];
    let mut residuals = Vec::new();
    let mut images = IndexMap::with_capacity(per_frame.len());
    let mut per_frame_counts = Vec::with_capacity(per_frame.len());
    for (mut image, mut obs) in per_frame {
        obs.retain(|o| keep(o.point as usize));
        image.keypoints.reserve_exact(obs.len());
        per_frame_counts.push(obs.len());
        for o in obs {
            tracks[o.point as usize].push(TrackElement {
                image_id: image.id,
                point2d_idx: image.keypoints.len() as u32,
            });
            image.keypoints.push(Keypoint {
                xy: o.xy,
                point3d_id: Some(point_id(o.point as usize)),
            });
            residuals.push(o.residual);
        }
        images.insert(image.id, image);
    }
    let mut points3d = IndexMap::with_capacity(points.len());
    for (i, (xyz, track)) in points.into_iter().zip(tracks).enumerate() {
        let id = point_id(i);
        let rgb = cloud.colors.get(i).copied().unwrap_or([128, 128, 128]);
        points3d.insert(
            id,
            Point3D {
                id,
                xyz,
                rgb,
                error: 0.0,
                track,
            },
        );
    }
    let observations = residuals.len();
    let points_observed = points3d.values().filter(|p| !p.track.is_empty()).count();
    let stats = BuildStats {
        frames: images.len(),
        points: points3d.len(),
        points_observed,
        points_unobserved: points3d.len() - points_observed,
        observations,
        mean_track_length: if points_observed == 0 {
            0.0
        } else {
            observations as f64 / points_observed as f64
        },
        median_depth_residual_m: median(&mut residuals),
        per_frame: per_frame_counts,
    };
    let mut cameras = IndexMap::new();
    cameras.insert(camera_id, camera);
    Ok((
        Reconstruction {
            cameras,
            images,
            points3d,
        },
        stats,
    ))
}

/// Whether the `i`-th of `count` observations is kept when at most `cap` may stay, spread
/// evenly: when floor(i * cap / count) steps up (exactly `cap` of them; all when count <= cap).
pub(crate) fn evenly_kept(i: usize, count: usize, cap: usize) -> bool {
    count <= cap || i == 0 || (i * cap) / count != ((i - 1) * cap) / count
}

/// The point3D id of cloud point `index`.
pub fn point_id(index: usize) -> Point3DId {
    Point3DId(index as u64 + 1)
}

fn median(values: &mut [f32]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    *m as f64
}

/// One frame's depth map seen from its camera: where a world point lands in it (the shared
/// lookup of the model's depth test and of the dense step's free-space carving).
pub(crate) struct DepthView<'a> {
    rows: [DVec3; 3],
    translation: DVec3,
    focal: DVec2,
    principal: DVec2,
    width: f64,
    height: f64,
    depth: &'a DepthMap,
    sx: f64,
    sy: f64,
}

impl<'a> DepthView<'a> {
    pub(crate) fn new(image: &Image, camera: &Camera, depth: &'a DepthMap) -> Self {
        let (width, height) = (camera.width as f64, camera.height as f64);
        let r = DMat3::from_quat(image.rotation).transpose();
        DepthView {
            rows: [r.x_axis, r.y_axis, r.z_axis],
            translation: image.translation,
            focal: camera.focal(),
            principal: camera.principal_point(),
            width,
            height,
            depth,
            // COLMAP pixel coordinates scale between resolutions as they are (edges at integers).
            sx: depth.width as f64 / width,
            sy: depth.height as f64 / height,
        }
    }

    /// The point's camera depth and the depth map's value (metres, nearest sample) where it
    /// projects, or `None` behind the camera, outside the image or without a depth value.
    #[inline]
    pub(crate) fn sample(&self, p: DVec3) -> Option<(f64, f64)> {
        let [rx, ry, rz] = self.rows;
        let t = self.translation;
        let z = rz.dot(p) + t.z;
        if z <= 0.0 {
            return None;
        }
        let x = self.focal.x * (rx.dot(p) + t.x) / z + self.principal.x;
        let y = self.focal.y * (ry.dot(p) + t.y) / z + self.principal.y;
        if !(x >= 0.0 && x < self.width && y >= 0.0 && y < self.height) {
            return None;
        }
        let d = self.depth;
        let dx = ((x * self.sx) as u32).min(d.width - 1);
        let dy = ((y * self.sy) as u32).min(d.height - 1);
        let raw = d.mm[dy as usize * d.width as usize + dx as usize];
        (raw != 0).then(|| (z, raw as f64 / DEPTH_UNITS_PER_METRE))
    }
}

impl BuildOptions {
    /// The depth test's tolerance at depth `d` metres.
    pub(crate) fn tolerance(&self, d: f64) -> f64 {
        self.depth_tolerance_m
            .max(self.depth_tolerance_relative * d)
    }
}

/// The depth test of one frame over every point.
fn observe(
    image: &Image,
    camera: &Camera,
    depth: &DepthMap,
    points: &[DVec3],
    options: &BuildOptions,
) -> Vec<Observation> {
    let view = DepthView::new(image, camera, depth);
    let (w, h) = (camera.width as f64, camera.height as f64);
    let mut out = Vec::new();
    for (i, &p) in points.iter().enumerate() {
        // The test runs on the matrix form of the pose; an accepted point's keypoint is then
        // computed with the image's own pose and camera, so it is exactly their reprojection.
        let Some((z, d)) = view.sample(p) else {
            continue;
        };
        let residual = (z - d).abs();
        if residual > options.tolerance(d) {
            continue;
        }
        let Some(xy) = camera.project(image.world_to_camera(p)) else {
            continue;
        };
        if xy.x >= 0.0 && xy.x < w && xy.y >= 0.0 && xy.y < h {
            out.push(Observation {
                point: i as u32,
                xy,
                residual: residual as f32,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests;
