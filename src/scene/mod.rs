//! The scene model: a COLMAP reconstruction (cameras, images with keypoints, 3D points with
//! tracks) and a plain point cloud (positions, colours, optional labels) for any PLY.
//! Pure data plus geometry; reading and writing files lives in `io`.

mod camera;

use glam::{DQuat, DVec2, DVec3};
use indexmap::IndexMap;

pub use camera::{Camera, CameraError, CameraModel};

/// COLMAP camera id.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct CameraId(pub u32);

/// COLMAP image id.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct ImageId(pub u32);

/// COLMAP 3D point id.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct Point3DId(pub u64);

/// One 2D keypoint of an image; `point3d_id` is the 3D point it observes, if any.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Keypoint {
    /// Pixel position, COLMAP convention: the centre of the top-left pixel is (0.5, 0.5).
    pub xy: DVec2,
    /// The 3D point this keypoint observes, if it was triangulated.
    pub point3d_id: Option<Point3DId>,
}

/// A registered image: pose world -> camera (`x_cam = rotation * x_world + translation`).
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// COLMAP image id.
    pub id: ImageId,
    /// World-to-camera rotation (COLMAP stores it as w, x, y, z).
    pub rotation: DQuat,
    /// World-to-camera translation.
    pub translation: DVec3,
    /// The camera (intrinsics) this image was taken with.
    pub camera_id: CameraId,
    /// File name, relative to the images folder.
    pub name: String,
    /// 2D keypoints; a track refers to them by index.
    pub keypoints: Vec<Keypoint>,
}

impl Image {
    /// World point -> camera coordinates.
    pub fn world_to_camera(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    /// Camera centre in world coordinates.
    pub fn centre(&self) -> DVec3 {
        -(self.rotation.inverse() * self.translation)
    }
}

/// One observation of a 3D point: keypoint `point2d_idx` of image `image_id`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TrackElement {
    /// The observing image.
    pub image_id: ImageId,
    /// Index of the keypoint in that image's `keypoints`.
    pub point2d_idx: u32,
}

/// A triangulated 3D point.
#[derive(Debug, Clone, PartialEq)]
pub struct Point3D {
    /// COLMAP point3D id.
    pub id: Point3DId,
    /// Position in world coordinates.
    pub xyz: DVec3,
    /// Colour (sRGB).
    pub rgb: [u8; 3],
    /// Mean reprojection error in pixels.
    pub error: f64,
    /// The keypoints that observe this point.
    pub track: Vec<TrackElement>,
}

/// A COLMAP sparse model. Maps keep the order records were read (or inserted) in, so a model
/// written back out, or turned into a PLY, has its points in the same order as the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reconstruction {
    /// Cameras (intrinsics), by id.
    pub cameras: IndexMap<CameraId, Camera>,
    /// Registered images (poses and keypoints), by id.
    pub images: IndexMap<ImageId, Image>,
    /// Triangulated points, by id.
    pub points3d: IndexMap<Point3DId, Point3D>,
}

/// Summary counts of a reconstruction (what `tourlabel info` prints).
#[derive(Debug, Clone, PartialEq)]
pub struct ReconstructionStats {
    /// Number of cameras.
    pub cameras: usize,
    /// Number of registered images.
    pub images: usize,
    /// Number of 3D points.
    pub points: usize,
    /// Number of track elements over all points.
    pub observations: usize,
    /// Observations per point (0 without points).
    pub mean_track_length: f64,
}

impl Reconstruction {
    /// Count cameras, images, points and observations.
    pub fn stats(&self) -> ReconstructionStats {
        let observations: usize = self.points3d.values().map(|p| p.track.len()).sum();
        let points = self.points3d.len();
        ReconstructionStats {
            cameras: self.cameras.len(),
            images: self.images.len(),
            points,
            observations,
            mean_track_length: if points == 0 {
                0.0
            } else {
                observations as f64 / points as f64
            },
        }
    }

    /// The image with this file name, if registered.
    pub fn image_by_name(&self, name: &str) -> Option<&Image> {
        self.images.values().find(|im| im.name == name)
    }

    /// The points as a plain cloud, in model order, with their point3D ids kept.
    pub fn to_point_cloud(&self) -> PointCloud {
        let mut cloud = PointCloud::with_capacity(self.points3d.len());
        let mut ids = Vec::with_capacity(self.points3d.len());
        for p in self.points3d.values() {
            cloud.positions.push(p.xyz.as_vec3().to_array());
            cloud.colors.push(p.rgb);
            ids.push(p.id);
        }
        cloud.point_ids = Some(ids);
        cloud
    }
}

/// A point cloud with a stable point order: positions, colours, and optionally one label per
/// point and the COLMAP point3D id each point came from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Positions, one per point (relative to the file's display origin).
    pub positions: Vec<[f32; 3]>,
    /// Colours (sRGB), one per point.
    pub colors: Vec<[u8; 3]>,
    /// Label ids, one per point, when the cloud has labels.
    pub labels: Option<Vec<u32>>,
    /// The COLMAP point3D id of each point, when the cloud came from a model.
    pub point_ids: Option<Vec<Point3DId>>,
}

impl PointCloud {
    /// An empty cloud with room for `n` points.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            positions: Vec::with_capacity(n),
            colors: Vec::with_capacity(n),
            labels: None,
            point_ids: None,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Axis-aligned bounding box (min, max); `None` for an empty cloud.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.positions.first()?;
        let mut lo = first;
        let mut hi = first;
        for p in &self.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        Some((lo, hi))
    }

    /// Number of points per label value (empty when the cloud has no labels).
    pub fn label_histogram(&self) -> std::collections::BTreeMap<u32, usize> {
        let mut h = std::collections::BTreeMap::new();
        if let Some(labels) = &self.labels {
            for &l in labels {
                *h.entry(l).or_insert(0) += 1;
            }
        }
        h
    }
}

/// A per-pixel map of final label ids (row-major, `width * height` entries), e.g. one frame's
/// segmentation. Pixel (x, y) covers [x, x+1) x [y, y+1) in COLMAP pixel coordinates.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Label ids, row-major, `width * height` of them.
    pub labels: Vec<u8>,
}

impl LabelImage {
    /// A map of `width` x `height` pixels, all unlabeled (0).
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            labels: vec![0; width as usize * height as usize],
        }
    }

    /// The label at pixel (x, y), `None` outside the map.
    pub fn get(&self, x: u32, y: u32) -> Option<u8> {
        if x < self.width && y < self.height {
            self.labels
                .get(y as usize * self.width as usize + x as usize)
                .copied()
        } else {
            None
        }
    }

    /// Set the label at pixel (x, y); outside the map nothing happens.
    pub fn set(&mut self, x: u32, y: u32, label: u8) {
        if x < self.width && y < self.height {
            let i = y as usize * self.width as usize + x as usize;
            self.labels[i] = label;
        }
    }
}
