//! Images for stereo: read a registered image's file, downscale it to the working size with a
//! triangle filter and remap it to a pinhole camera of the same focal length and principal point
//! (COLMAP's camera models via `Camera::project`); grey f32 in 0..1 and, if asked, colours.

use std::path::Path;

use glam::{DVec2, DVec3, Mat3, Vec3};

use super::MvsError;
use crate::scene::{Camera, CameraModel, Image, ImageId, Reconstruction};

/// The working size of a `width` x `height` image whose long side may be at most `max_size`
/// (never upscaled; at least 1 x 1).
pub fn working_size(width: u32, height: u32, max_size: u32) -> (u32, u32) {
    let long = width.max(height);
    if long <= max_size || long == 0 {
        return (width.max(1), height.max(1));
    }
    let s = max_size as f64 / long as f64;
    let w = ((width as f64 * s).round() as u32).max(1);
    let h = ((height as f64 * s).round() as u32).max(1);
    (w, h)
}

/// World -> camera pose in f32 (`x_cam = r * x_world + t`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    pub r: Mat3,
    pub t: Vec3,
}

impl Pose {
    pub fn of(image: &Image) -> Self {
        Pose {
            r: Mat3::from_quat(image.rotation.as_quat().normalize()),
            t: image.translation.as_vec3(),
        }
    }
    pub fn to_cam(self, p: Vec3) -> Vec3 {
        self.r * p + self.t
    }
    pub fn to_world(self, p: Vec3) -> Vec3 {
        self.r.transpose() * (p - self.t)
    }
}

/// One image at the working resolution as a pinhole camera.
#[derive(Debug, Clone)]
pub(crate) struct PinholeImage {
    pub id: ImageId,
    pub width: u32,
    pub height: u32,
    /// COLMAP convention: pixel (x, y)'s centre is (x + 0.5, y + 0.5).
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub pose: Pose,
    /// Row-major grey 0..1.
    pub grey: Vec<f32>,
    /// False where the undistorted pixel falls outside the original image.
    pub valid: Vec<bool>,
    /// Row-major colours when loaded with colour.
    pub rgb: Vec<[u8; 3]>,
}

impl PinholeImage {
    /// Camera coordinates -> continuous pixel position (COLMAP convention).
    #[inline]
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        if p.z <= 1e-6 {
            return None;
        }
        Some((self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// The ray (z = 1) through continuous pixel position (`u`, `v`).
    #[inline]
    pub fn ray(&self, u: f32, v: f32) -> Vec3 {
        Vec3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0)
    }

    /// Bilinear grey at continuous pixel position (`u`, `v`), clamped at the border.
    #[inline]
    pub fn sample(&self, u: f32, v: f32) -> f32 {
        bilinear(&self.grey, self.width, self.height, u, v)
    }
}

/// Bilinear sample of a row-major f32 image at COLMAP pixel position (u, v), clamped.
#[inline]
pub(crate) fn bilinear(img: &[f32], width: u32, height: u32, u: f32, v: f32) -> f32 {
    let (w, h) = (width as usize, height as usize);
    let x = (u - 0.5).clamp(0.0, (w - 1) as f32);
    let y = (v - 0.5).clamp(0.0, (h - 1) as f32);
    let x0 = x as usize;
    let y0 = y as usize;
    let x1 = (x0 + 1).min(w - 1);
    let y1 = (y0 + 1).min(h - 1);
    let fx = x - x0 as f32;
    let fy = y - y0 as f32;
    let a = img[y0 * w + x0];
    let b = img[y0 * w + x1];
    let c = img[y1 * w + x0];
    let d = img[y1 * w + x1];
    let top = a + (b - a) * fx;
    let bottom = c + (d - c) * fx;
    top + (bottom - top) * fy
}

/// The camera scaled to a `w` x `h` image (pixel coordinates scale exactly in COLMAP's
/// convention; distortion parameters are in normalised coordinates and stay).
fn scaled_camera(camera: &Camera, w: u32, h: u32) -> Camera {
    let sx = w as f64 / camera.width as f64;
    let sy = h as f64 / camera.height as f64;
    let mut c = camera.clone();
    c.width = w as u64;
    c.height = h as u64;
    // `extra_params` starts after the focal length(s) and principal point: 3 or 4 values.
    if camera.params.len() - camera.extra_params().len() == 3 {
        // One focal length: the working size keeps the aspect ratio to within a pixel.
        c.params[0] *= (sx + sy) / 2.0;
        c.params[1] *= sx;
        c.params[2] *= sy;
    } else {
        c.params[0] *= sx;
        c.params[1] *= sy;
        c.params[2] *= sx;
        c.params[3] *= sy;
    }
    c
}

/// Reads and undistorts `image` of `model` from `dir` at a long side of at most `max_size`.
pub(crate) fn load(
    model: &Reconstruction,
    image: &Image,
    dir: &Path,
    max_size: u32,
    with_colour: bool,
) -> Result<PinholeImage, MvsError> {
    let bad_camera = |reason: String| MvsError::BadCamera {
        id: image.id.0,
        name: image.name.clone(),
        camera: image.camera_id.0,
        reason,
    };
    let camera = model
        .cameras
        .get(&image.camera_id)
        .ok_or_else(|| bad_camera("not in the model".into()))?;
    camera.validate().map_err(|e| bad_camera(e.to_string()))?;
    let f = camera.focal();
    let pp = camera.principal_point();
    if !(f.is_finite() && f.x > 0.0 && f.y > 0.0 && pp.is_finite()) || camera.width == 0 {
        return Err(bad_camera(format!(
            "focal {f} and principal point {pp} do not make a camera"
        )));
    }
    let path = dir.join(&image.name);
    let read_err = |reason: String| MvsError::ImageRead {
        id: image.id.0,
        name: image.name.clone(),
        path: path.clone(),
        reason,
    };
    let decoded = image::ImageReader::open(&path)
        .map_err(|e| read_err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| read_err(e.to_string()))?
        .decode()
        .map_err(|e| read_err(e.to_string()))?
        .to_rgb8();
    if decoded.width() as u64 != camera.width || decoded.height() as u64 != camera.height {
        return Err(MvsError::ImageSize {
            id: image.id.0,
            name: image.name.clone(),
            path: path.clone(),
            width: decoded.width(),
            height: decoded.height(),
            camera: camera.id.0,
            camera_width: camera.width,
            camera_height: camera.height,
        });
    }
    let (w, h) = working_size(decoded.width(), decoded.height(), max_size);
    let small = if (w, h) == decoded.dimensions() {
        decoded
    } else {
        image::imageops::resize(&decoded, w, h, image::imageops::FilterType::Triangle)
    };
    let cam = scaled_camera(camera, w, h);
    let (fx, fy) = (cam.focal().x, cam.focal().y);
    let (cx, cy) = (cam.principal_point().x, cam.principal_point().y);
    let n = w as usize * h as usize;
    let raw: Vec<[f32; 3]> = small
        .pixels()
        .map(|p| [p[0] as f32, p[1] as f32, p[2] as f32])
        .collect();
    let pinhole = matches!(
        camera.model,
        CameraModel::Pinhole | CameraModel::SimplePinhole
    );
    let mut rgbf = Vec::with_capacity(n);
    let mut valid = Vec::with_capacity(n);
    for y in 0..h {
        for x in 0..w {
            if pinhole {
                rgbf.push(raw[y as usize * w as usize + x as usize]);
                valid.push(true);
                continue;
            }
            let ray = DVec3::new((x as f64 + 0.5 - cx) / fx, (y as f64 + 0.5 - cy) / fy, 1.0);
            let src = cam.project(ray).unwrap_or(DVec2::splat(-1.0));
            let inside = src.x >= 0.0 && src.y >= 0.0 && src.x < w as f64 && src.y < h as f64;
            valid.push(inside);
            rgbf.push(if inside {
                let mut c = [0.0; 3];
                for (k, ck) in c.iter_mut().enumerate() {
                    *ck = bilinear_channel(&raw, w, h, k, src.x as f32, src.y as f32);
                }
                c
            } else {
                [0.0; 3]
            });
        }
    }
    let grey = rgbf
        .iter()
        .map(|c| (0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]) / 255.0)
        .collect();
    let rgb = if with_colour {
        rgbf.iter()
            .map(|c| c.map(|v| v.round().clamp(0.0, 255.0) as u8))
            .collect()
    } else {
        Vec::new()
    };
    Ok(PinholeImage {
        id: image.id,
        width: w,
        height: h,
        fx: fx as f32,
        fy: fy as f32,
        cx: cx as f32,
        cy: cy as f32,
        pose: Pose::of(image),
        grey,
        valid,
        rgb,
    })
}

fn bilinear_channel(raw: &[[f32; 3]], width: u32, height: u32, k: usize, u: f32, v: f32) -> f32 {
    let (w, h) = (width as usize, height as usize);
    let x = (u - 0.5).clamp(0.0, (w - 1) as f32);
    let y = (v - 0.5).clamp(0.0, (h - 1) as f32);
    let (x0, y0) = (x as usize, y as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f32, y - y0 as f32);
    let a = raw[y0 * w + x0][k];
    let b = raw[y0 * w + x1][k];
    let c = raw[y1 * w + x0][k];
    let d = raw[y1 * w + x1][k];
    let top = a + (b - a) * fx;
    top + (c + (d - c) * fx - top) * fy
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn working_size_keeps_the_aspect_and_never_upscales() {
        assert_eq!(working_size(1296, 968, 640), (640, 478));
        assert_eq!(working_size(320, 240, 640), (320, 240));
        assert_eq!(working_size(968, 1296, 640), (478, 640));
    }

    #[test]
    fn bilinear_hits_pixel_centres_and_interpolates() {
        let img = [0.0, 1.0, 2.0, 3.0];
        assert_eq!(bilinear(&img, 2, 2, 0.5, 0.5), 0.0);
        assert_eq!(bilinear(&img, 2, 2, 1.5, 1.5), 3.0);
        assert!((bilinear(&img, 2, 2, 1.0, 0.5) - 0.5).abs() < 1e-6);
        // Clamped outside.
        assert_eq!(bilinear(&img, 2, 2, -4.0, 0.5), 0.0);
    }

    /// A smooth pattern of normalised camera coordinates.
    fn pattern(x: f64, y: f64) -> f64 {
        0.5 + 0.4 * (6.0 * x).sin() * (5.0 * y).cos()
    }

    #[test]
    fn a_simple_radial_frame_is_remapped_to_the_pinhole_view() {
        use crate::scene::{CameraId, Image, ImageId};
        let (w, h) = (160u32, 120u32);
        let cid = CameraId(1);
        let camera = Camera {
            id: cid,
            model: CameraModel::SimpleRadial,
            width: w as u64,
            height: h as u64,
            params: vec![120.0, 80.0, 60.0, -0.25],
        };
        // The distorted frame: each pixel shows the pattern at its undistorted ray.
        let mut frame = image::RgbImage::new(w, h);
        for (x, y, px) in frame.enumerate_pixels_mut() {
            let ray = camera.unproject(DVec2::new(x as f64 + 0.5, y as f64 + 0.5));
            let g = (pattern(ray.x, ray.y) * 255.0).round() as u8;
            *px = image::Rgb([g, g, g]);
        }
        let dir = tempfile::tempdir().unwrap();
        frame.save(dir.path().join("d.png")).unwrap();
        let mut model = Reconstruction::default();
        model.cameras.insert(cid, camera);
        let image = Image {
            id: ImageId(1),
            rotation: glam::DQuat::IDENTITY,
            translation: glam::DVec3::ZERO,
            camera_id: cid,
            name: "d.png".into(),
            keypoints: Vec::new(),
        };
        let img = load(&model, &image, dir.path(), 160, false).unwrap();
        let (mut err, mut raw_err, mut n) = (0.0, 0.0, 0usize);
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) as usize;
                if !img.valid[i] {
                    continue;
                }
                let ray = img.ray(x as f32 + 0.5, y as f32 + 0.5);
                let want = pattern(ray.x as f64, ray.y as f64) as f32;
                err += (img.grey[i] - want).abs();
                raw_err += (frame.get_pixel(x, y)[0] as f32 / 255.0 - want).abs();
                n += 1;
            }
        }
        let (err, raw_err) = (err / n as f32, raw_err / n as f32);
        assert!(n > (w * h) as usize / 2, "{n} valid pixels");
        assert!(err < 0.01, "mean error {err} after undistortion");
        assert!(raw_err > 3.0 * err, "the distorted frame itself: {raw_err}");
    }
}
