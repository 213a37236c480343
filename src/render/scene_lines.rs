//! Line geometry for a COLMAP model: a small frustum per registered image and the camera path
//! (image centres in file-name order). Pure CPU; the renderer uploads the vertices.

use glam::Vec3;

use super::camera::{image_corner_rays, image_rotation};
use super::gpu::LineVertex;
use crate::scene::Reconstruction;

pub const FRUSTUM_COLOR: [u8; 4] = [255, 200, 40, 255];
pub const PATH_COLOR: [u8; 4] = [80, 200, 255, 255];

/// Frustum edges (apex to the four image corners, and the image rectangle) at depth `size`
/// for every image whose camera is known.
pub fn camera_frustums(rec: &Reconstruction, size: f32) -> Vec<LineVertex> {
    let mut out = Vec::with_capacity(rec.images.len() * 16);
    for image in rec.images.values() {
        let Some(camera) = rec.cameras.get(&image.camera_id) else {
            continue;
        };
        let r_inv = image_rotation(image).transpose();
        let apex = image.centre().as_vec3();
        let corners = image_corner_rays(camera).map(|ray| apex + r_inv * (ray * size));
        let mut push = |a: Vec3, b: Vec3| {
            out.push(LineVertex {
                position: a.to_array(),
                color: FRUSTUM_COLOR,
            });
            out.push(LineVertex {
                position: b.to_array(),
                color: FRUSTUM_COLOR,
            });
        };
        for i in 0..4 {
            push(apex, corners[i]);
            push(corners[i], corners[(i + 1) % 4]);
        }
    }
    out
}

/// Segments joining the image centres, ordered by image name (frame order for extracted
/// video frames).
pub fn camera_path(rec: &Reconstruction) -> Vec<LineVertex> {
    let mut images: Vec<_> = rec.images.values().collect();
    images.sort_by(|a, b| a.name.cmp(&b.name));
    let mut out = Vec::new();
    for pair in images.windows(2) {
        for im in pair {
            out.push(LineVertex {
                position: im.centre().as_vec3().to_array(),
                color: PATH_COLOR,
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Camera, CameraId, Image, ImageId};
    use glam::{DQuat, DVec3};

    #[test]
    fn frustum_apex_is_the_camera_centre_and_corners_are_in_front() {
        let mut rec = Reconstruction::default();
        rec.cameras.insert(
            CameraId(1),
            Camera::pinhole(CameraId(1), 100, 80, 90.0, 90.0, 50.0, 40.0),
        );
        for (i, x) in [(1, 0.0), (2, 1.0)] {
            let image = Image {
                id: ImageId(i),
                rotation: DQuat::from_rotation_y(0.3 * i as f64),
                translation: DVec3::new(x, 0.5, 2.0),
                camera_id: CameraId(1),
                name: format!("frame{i}.jpg"),
                keypoints: vec![],
            };
            rec.images.insert(image.id, image);
        }
        let lines = camera_frustums(&rec, 0.5);
        assert_eq!(lines.len(), 2 * 16);
        let image = &rec.images[&ImageId(1)];
        assert!((Vec3::from_array(lines[0].position) - image.centre().as_vec3()).length() < 1e-5);
        let corner = image.world_to_camera(Vec3::from_array(lines[1].position).as_dvec3());
        assert!(
            (corner.z - 0.5).abs() < 1e-5,
            "corner at depth {}",
            corner.z
        );
        assert_eq!(camera_path(&rec).len(), 2);
    }
}
