//! COLMAP camera models: ids, names and parameter layouts, plus projection of camera-space
//! points to pixels and back (`project` / `unproject`), following COLMAP's src/colmap/sensor/models.h.

use glam::{DVec2, DVec3};

use super::CameraId;

/// Every camera model COLMAP knows, with COLMAP's numeric ids.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CameraModel {
    /// f, cx, cy.
    SimplePinhole,
    /// fx, fy, cx, cy.
    Pinhole,
    /// f, cx, cy, k.
    SimpleRadial,
    /// f, cx, cy, k1, k2.
    Radial,
    /// fx, fy, cx, cy, k1, k2, p1, p2.
    OpenCv,
    /// fx, fy, cx, cy, k1, k2, k3, k4.
    OpenCvFisheye,
    /// fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6.
    FullOpenCv,
    /// fx, fy, cx, cy, omega.
    Fov,
    /// f, cx, cy, k.
    SimpleRadialFisheye,
    /// f, cx, cy, k1, k2.
    RadialFisheye,
    /// fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1.
    ThinPrismFisheye,
}

impl CameraModel {
    /// Every model, in COLMAP's id order.
    pub const ALL: [CameraModel; 11] = [
        CameraModel::SimplePinhole,
        CameraModel::Pinhole,
        CameraModel::SimpleRadial,
        CameraModel::Radial,
        CameraModel::OpenCv,
        CameraModel::OpenCvFisheye,
        CameraModel::FullOpenCv,
        CameraModel::Fov,
        CameraModel::SimpleRadialFisheye,
        CameraModel::RadialFisheye,
        CameraModel::ThinPrismFisheye,
    ];

    /// COLMAP's model id (as stored in cameras.bin).
    pub fn id(self) -> i32 {
        match self {
            CameraModel::SimplePinhole => 0,
            CameraModel::Pinhole => 1,
            CameraModel::SimpleRadial => 2,
            CameraModel::Radial => 3,
            CameraModel::OpenCv => 4,
            CameraModel::OpenCvFisheye => 5,
            CameraModel::FullOpenCv => 6,
            CameraModel::Fov => 7,
            CameraModel::SimpleRadialFisheye => 8,
            CameraModel::RadialFisheye => 9,
            CameraModel::ThinPrismFisheye => 10,
        }
    }

    /// The model of a COLMAP model id, if tourlabel knows it.
    pub fn from_id(id: i32) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.id() == id)
    }

    /// COLMAP's model name (as in cameras.txt).
    pub fn name(self) -> &'static str {
        match self {
            CameraModel::SimplePinhole => "SIMPLE_PINHOLE",
            CameraModel::Pinhole => "PINHOLE",
            CameraModel::SimpleRadial => "SIMPLE_RADIAL",
            CameraModel::Radial => "RADIAL",
            CameraModel::OpenCv => "OPENCV",
            CameraModel::OpenCvFisheye => "OPENCV_FISHEYE",
            CameraModel::FullOpenCv => "FULL_OPENCV",
            CameraModel::Fov => "FOV",
            CameraModel::SimpleRadialFisheye => "SIMPLE_RADIAL_FISHEYE",
            CameraModel::RadialFisheye => "RADIAL_FISHEYE",
            CameraModel::ThinPrismFisheye => "THIN_PRISM_FISHEYE",
        }
    }

    /// The model of a COLMAP model name (`PINHOLE`, ...), if tourlabel knows it.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Number of parameters COLMAP stores for this model.
    pub fn num_params(self) -> usize {
        match self {
            CameraModel::SimplePinhole => 3,
            CameraModel::Pinhole => 4,
            CameraModel::SimpleRadial => 4,
            CameraModel::Radial => 5,
            CameraModel::OpenCv => 8,
            CameraModel::OpenCvFisheye => 8,
            CameraModel::FullOpenCv => 12,
            CameraModel::Fov => 5,
            CameraModel::SimpleRadialFisheye => 4,
            CameraModel::RadialFisheye => 5,
            CameraModel::ThinPrismFisheye => 12,
        }
    }
}

/// A camera whose parameters do not fit its model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("camera {camera}: model {model} takes {expected} parameters, got {got}")]
    /// The camera stores a different number of parameters than its model takes.
    ParamCount {
        /// The camera id.
        camera: u32,
        /// The model name.
        model: &'static str,
        /// Parameters the model takes.
        expected: usize,
        /// Parameters the camera has.
        got: usize,
    },
}

/// A camera: model, image size in pixels and the model's parameters in COLMAP order.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// COLMAP camera id.
    pub id: CameraId,
    /// The camera model, which fixes the meaning of `params`.
    pub model: CameraModel,
    /// Image width in pixels.
    pub width: u64,
    /// Image height in pixels.
    pub height: u64,
    /// The model's parameters in COLMAP's order (see [`CameraModel`]).
    pub params: Vec<f64>,
}

/// COLMAP's guard against dividing by a zero radius in the fisheye models.
const RADIUS_EPSILON: f64 = f64::EPSILON;

impl CameraModel {
    /// True for models with one focal length (f, cx, cy, ...), false for (fx, fy, cx, cy, ...).
    fn single_focal(self) -> bool {
        matches!(
            self,
            CameraModel::SimplePinhole
                | CameraModel::SimpleRadial
                | CameraModel::Radial
                | CameraModel::SimpleRadialFisheye
                | CameraModel::RadialFisheye
        )
    }

    /// The additive distortion (du, dv) of a normalised point (u, v), COLMAP's `Distortion`,
    /// for the models COLMAP undistorts iteratively. `extra` holds the model's extra parameters.
    fn distortion(self, extra: &[f64], u: f64, v: f64) -> DVec2 {
        let k = |i: usize| extra.get(i).copied().unwrap_or(0.0);
        match self {
            CameraModel::SimplePinhole | CameraModel::Pinhole | CameraModel::Fov => DVec2::ZERO,
            CameraModel::SimpleRadial => {
                let radial = k(0) * (u * u + v * v);
                DVec2::new(u * radial, v * radial)
            }
            CameraModel::Radial => {
                let r2 = u * u + v * v;
                let radial = k(0) * r2 + k(1) * r2 * r2;
                DVec2::new(u * radial, v * radial)
            }
            CameraModel::OpenCv => {
                let (k1, k2, p1, p2) = (k(0), k(1), k(2), k(3));
                let (u2, uv, v2) = (u * u, u * v, v * v);
                let r2 = u2 + v2;
                let radial = k1 * r2 + k2 * r2 * r2;
                DVec2::new(
                    u * radial + 2.0 * p1 * uv + p2 * (r2 + 2.0 * u2),
                    v * radial + 2.0 * p2 * uv + p1 * (r2 + 2.0 * v2),
                )
            }
            CameraModel::FullOpenCv => {
                let (k1, k2, p1, p2, k3, k4, k5, k6) =
                    (k(0), k(1), k(2), k(3), k(4), k(5), k(6), k(7));
                let (u2, uv, v2) = (u * u, u * v, v * v);
                let r2 = u2 + v2;
                let r4 = r2 * r2;
                let r6 = r4 * r2;
                let radial =
                    (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
                DVec2::new(
                    u * radial + 2.0 * p1 * uv + p2 * (r2 + 2.0 * u2) - u,
                    v * radial + 2.0 * p2 * uv + p1 * (r2 + 2.0 * v2) - v,
                )
            }
            CameraModel::OpenCvFisheye
            | CameraModel::SimpleRadialFisheye
            | CameraModel::RadialFisheye => {
                let r = (u * u + v * v).sqrt();
                if r > RADIUS_EPSILON {
                    let theta = r.atan();
                    let t2 = theta * theta;
                    let poly = match self {
                        CameraModel::SimpleRadialFisheye => 1.0 + k(0) * t2,
                        CameraModel::RadialFisheye => 1.0 + k(0) * t2 + k(1) * t2 * t2,
                        _ => {
                            let t4 = t2 * t2;
                            1.0 + k(0) * t2 + k(1) * t4 + k(2) * t4 * t2 + k(3) * t4 * t4
                        }
                    };
                    let thetad = theta * poly;
                    DVec2::new(u * thetad / r - u, v * thetad / r - v)
                } else {
                    DVec2::ZERO
                }
            }
            CameraModel::ThinPrismFisheye => {
                let (k1, k2, p1, p2, k3, k4, sx1, sy1) =
                    (k(0), k(1), k(2), k(3), k(4), k(5), k(6), k(7));
                let (u2, uv, v2) = (u * u, u * v, v * v);
                let r2 = u2 + v2;
                let r4 = r2 * r2;
                let r6 = r4 * r2;
                let r8 = r6 * r2;
                let radial = k1 * r2 + k2 * r4 + k3 * r6 + k4 * r8;
                DVec2::new(
                    u * radial + 2.0 * p1 * uv + p2 * (r2 + 2.0 * u2) + sx1 * r2,
                    v * radial + 2.0 * p2 * uv + p1 * (r2 + 2.0 * v2) + sy1 * r2,
                )
            }
        }
    }

    /// Inverts `x + distortion(x) = x0` by Newton's method with a central-difference Jacobian,
    /// COLMAP's `IterativeUndistortion` (same steps, same 100-iteration cap), except that it
    /// iterates until the step is at rounding level rather than stopping at COLMAP's
    /// squared-step bound of 1e-10, so that projecting the result gives back the pixel to ~1e-12.
    fn iterative_undistortion(self, extra: &[f64], x0: DVec2) -> DVec2 {
        const NUM_ITERATIONS: usize = 100;
        const REL_STEP_SIZE: f64 = 1e-6;
        let mut x = x0;
        for _ in 0..NUM_ITERATIONS {
            let step0 = f64::EPSILON.max((REL_STEP_SIZE * x.x).abs());
            let step1 = f64::EPSILON.max((REL_STEP_SIZE * x.y).abs());
            let dx = self.distortion(extra, x.x, x.y);
            let dx_0b = self.distortion(extra, x.x - step0, x.y);
            let dx_0f = self.distortion(extra, x.x + step0, x.y);
            let dx_1b = self.distortion(extra, x.x, x.y - step1);
            let dx_1f = self.distortion(extra, x.x, x.y + step1);
            let j00 = 1.0 + (dx_0f.x - dx_0b.x) / (2.0 * step0);
            let j01 = (dx_1f.x - dx_1b.x) / (2.0 * step1);
            let j10 = (dx_0f.y - dx_0b.y) / (2.0 * step0);
            let j11 = 1.0 + (dx_1f.y - dx_1b.y) / (2.0 * step1);
            let det = j00 * j11 - j01 * j10;
            if det == 0.0 || !det.is_finite() {
                break;
            }
            let r = x + dx - x0;
            let step = DVec2::new(j11 * r.x - j01 * r.y, -j10 * r.x + j00 * r.y) / det;
            if !step.is_finite() {
                break;
            }
            x -= step;
            if step.length_squared() <= 1e-30 * (1.0 + x.length_squared()) {
                break;
            }
        }
        x
    }
}

/// FOV model distortion factor: `atan(2 r tan(omega/2)) / (r omega)`, in closed form.
/// COLMAP switches to second-order Taylor series when omega² or r² is below 1e-4 (and its
/// omega series has the wrong signs); the exact form is well conditioned down to zero, so it is
/// used everywhere, with the exact limits at omega = 0 and r = 0.
fn fov_distortion_factor(omega: f64, r2: f64) -> f64 {
    if omega == 0.0 {
        1.0
    } else if r2 == 0.0 {
        2.0 * (omega / 2.0).tan() / omega
    } else {
        let r = r2.sqrt();
        (r * 2.0 * (omega / 2.0).tan()).atan() / (r * omega)
    }
}

/// FOV model undistortion factor: `tan(r omega) / (2 r tan(omega/2))`, the inverse of
/// [`fov_distortion_factor`] (same treatment of the small cases).
fn fov_undistortion_factor(omega: f64, r2: f64) -> f64 {
    if omega == 0.0 {
        1.0
    } else if r2 == 0.0 {
        omega / (2.0 * (omega / 2.0).tan())
    } else {
        let r = r2.sqrt();
        (r * omega).tan() / (r * 2.0 * (omega / 2.0).tan())
    }
}

impl Camera {
    /// A pinhole camera (fx, fy, cx, cy).
    pub fn pinhole(
        id: CameraId,
        width: u64,
        height: u64,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
    ) -> Self {
        Camera {
            id,
            model: CameraModel::Pinhole,
            width,
            height,
            params: vec![fx, fy, cx, cy],
        }
    }

    /// Checks that the parameter vector has the length the model needs.
    pub fn validate(&self) -> Result<(), CameraError> {
        let expected = self.model.num_params();
        if self.params.len() != expected {
            return Err(CameraError::ParamCount {
                camera: self.id.0,
                model: self.model.name(),
                expected,
                got: self.params.len(),
            });
        }
        Ok(())
    }

    fn param(&self, i: usize) -> f64 {
        self.params.get(i).copied().unwrap_or(f64::NAN)
    }

    /// Focal lengths (fx, fy) whatever the model (NaN when the parameters are missing).
    pub fn focal(&self) -> DVec2 {
        if self.model.single_focal() {
            DVec2::splat(self.param(0))
        } else {
            DVec2::new(self.param(0), self.param(1))
        }
    }

    /// Principal point (cx, cy) whatever the model (NaN when the parameters are missing).
    pub fn principal_point(&self) -> DVec2 {
        if self.model.single_focal() {
            DVec2::new(self.param(1), self.param(2))
        } else {
            DVec2::new(self.param(2), self.param(3))
        }
    }

    /// The model's extra (distortion) parameters, after focal length(s) and principal point.
    pub fn extra_params(&self) -> &[f64] {
        let first = if self.model.single_focal() { 3 } else { 4 };
        self.params.get(first..).unwrap_or(&[])
    }

    /// Camera coordinates -> pixel (COLMAP's `ImgFromCam` / `CamToImg`). `None` when the point
    /// is not in front of the camera (z <= 0, also for the fisheye models), when the parameters
    /// do not fit the model, or when the result is not finite.
    pub fn project(&self, p_cam: DVec3) -> Option<DVec2> {
        if p_cam.z.is_nan() || p_cam.z <= 0.0 || self.validate().is_err() {
            return None;
        }
        let u = p_cam.x / p_cam.z;
        let v = p_cam.y / p_cam.z;
        let extra = self.extra_params();
        let distorted = match self.model {
            CameraModel::SimplePinhole | CameraModel::Pinhole => DVec2::new(u, v),
            CameraModel::Fov => {
                let factor = fov_distortion_factor(extra[0], u * u + v * v);
                DVec2::new(u * factor, v * factor)
            }
            CameraModel::ThinPrismFisheye => {
                let r = (u * u + v * v).sqrt();
                let uv = if r > RADIUS_EPSILON {
                    let theta = r.atan();
                    DVec2::new(theta * u / r, theta * v / r)
                } else {
                    DVec2::new(u, v)
                };
                uv + self.model.distortion(extra, uv.x, uv.y)
            }
            _ => DVec2::new(u, v) + self.model.distortion(extra, u, v),
        };
        let pixel = self.focal() * distorted + self.principal_point();
        pixel.is_finite().then_some(pixel)
    }

    /// Pixel -> the point on its viewing ray with z = 1 (COLMAP's `CamFromImg` / `ImgToCam`):
    /// iterative Newton undistortion for the distorted models, the closed form for FOV.
    /// All components are NaN when the parameters do not fit the model.
    pub fn unproject(&self, pixel: DVec2) -> DVec3 {
        if self.validate().is_err() {
            return DVec3::splat(f64::NAN);
        }
        let normalised = (pixel - self.principal_point()) / self.focal();
        let extra = self.extra_params();
        let uv = match self.model {
            CameraModel::SimplePinhole | CameraModel::Pinhole => normalised,
            CameraModel::Fov => {
                normalised * fov_undistortion_factor(extra[0], normalised.length_squared())
            }
            CameraModel::ThinPrismFisheye => {
                let mut uv = self.model.iterative_undistortion(extra, normalised);
                let theta = uv.length();
                let theta_cos_theta = theta * theta.cos();
                if theta_cos_theta > RADIUS_EPSILON {
                    uv *= theta.sin() / theta_cos_theta;
                }
                uv
            }
            _ => self.model.iterative_undistortion(extra, normalised),
        };
        DVec3::new(uv.x, uv.y, 1.0)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const W: u64 = 640;
    const H: u64 = 480;

    /// A camera of `model` with plausible distortion for a 640x480 image.
    fn camera(model: CameraModel) -> Camera {
        let params = match model {
            CameraModel::SimplePinhole => vec![500.0, 320.0, 240.0],
            CameraModel::Pinhole => vec![510.0, 490.0, 321.5, 239.0],
            CameraModel::SimpleRadial => vec![500.0, 320.0, 240.0, -0.08],
            CameraModel::Radial => vec![500.0, 318.0, 243.0, -0.1, 0.02],
            CameraModel::OpenCv => vec![505.0, 498.0, 322.0, 238.0, -0.1, 0.02, 0.001, -0.0008],
            CameraModel::OpenCvFisheye => {
                vec![300.0, 301.0, 320.0, 240.0, 0.05, -0.01, 0.002, -0.0005]
            }
            CameraModel::FullOpenCv => vec![
                505.0, 498.0, 322.0, 238.0, -0.1, 0.02, 0.001, -0.0008, 0.003, 0.01, -0.004, 0.001,
            ],
            CameraModel::Fov => vec![400.0, 402.0, 320.0, 240.0, 0.9],
            CameraModel::SimpleRadialFisheye => vec![300.0, 320.0, 240.0, 0.04],
            CameraModel::RadialFisheye => vec![300.0, 320.0, 240.0, 0.04, -0.01],
            CameraModel::ThinPrismFisheye => vec![
                300.0, 302.0, 319.0, 241.0, 0.03, -0.01, 0.0005, -0.0004, 0.001, -0.0002, 0.0003,
                -0.0002,
            ],
        };
        let cam = Camera {
            id: CameraId(model.id() as u32 + 1),
            model,
            width: W,
            height: H,
            params,
        };
        cam.validate().unwrap();
        cam
    }

    fn pixels() -> impl Iterator<Item = DVec2> {
        (0..=40).flat_map(|i| (0..=30).map(move |j| DVec2::new(i as f64 * 16.0, j as f64 * 16.0)))
    }

    #[test]
    fn project_inverts_unproject_for_every_model() {
        for model in CameraModel::ALL {
            let cam = camera(model);
            let mut worst = 0.0f64;
            for px in pixels() {
                let ray = cam.unproject(px);
                assert!(ray.is_finite(), "{}: unproject({px}) = {ray}", model.name());
                assert_eq!(ray.z, 1.0);
                for scale in [1.0, 0.25, 7.5] {
                    let back = cam
                        .project(ray * scale)
                        .unwrap_or_else(|| panic!("{}: {px} projects to nothing", model.name()));
                    worst = worst.max((back - px).length());
                }
            }
            assert!(
                worst < 1e-9,
                "{}: worst round-trip error {worst:e} px",
                model.name()
            );
        }
    }

    #[test]
    fn unproject_inverts_project_for_every_model() {
        // Points in front of the camera, well inside the field of view: the ray through the
        // projected pixel is the direction of the point.
        for model in CameraModel::ALL {
            let cam = camera(model);
            for i in -5..=5 {
                for j in -4..=4 {
                    let p = DVec3::new(i as f64 * 0.11, j as f64 * 0.09, 1.7);
                    let px = cam.project(p).unwrap();
                    let ray = cam.unproject(px);
                    let expected = p / p.z;
                    assert!(
                        (ray - expected).length() < 1e-11,
                        "{}: {p} -> {px} -> {ray}",
                        model.name()
                    );
                }
            }
        }
    }

    #[test]
    fn principal_point_is_the_optical_axis() {
        for model in CameraModel::ALL {
            let cam = camera(model);
            let c = cam.principal_point();
            assert!((cam.project(DVec3::new(0.0, 0.0, 3.0)).unwrap() - c).length() < 1e-12);
            assert!(
                (cam.unproject(c) - DVec3::Z).length() < 1e-12,
                "{}",
                model.name()
            );
        }
    }

    #[test]
    fn points_behind_or_on_the_camera_plane_do_not_project() {
        for model in CameraModel::ALL {
            let cam = camera(model);
            assert_eq!(cam.project(DVec3::new(0.1, 0.2, 0.0)), None);
            assert_eq!(cam.project(DVec3::new(0.1, 0.2, -1.0)), None);
            assert_eq!(cam.project(DVec3::new(0.1, f64::NAN, 1.0)), None);
            assert_eq!(cam.project(DVec3::new(0.1, 0.2, f64::NAN)), None);
        }
    }

    #[test]
    fn pinhole_known_values() {
        let cam = Camera::pinhole(CameraId(1), 640, 480, 500.0, 400.0, 320.0, 240.0);
        assert_eq!(
            cam.project(DVec3::new(1.0, 2.0, 4.0)),
            Some(DVec2::new(445.0, 440.0))
        );
        assert_eq!(
            cam.unproject(DVec2::new(445.0, 440.0)),
            DVec3::new(0.25, 0.5, 1.0)
        );
        let simple = Camera {
            id: CameraId(2),
            model: CameraModel::SimplePinhole,
            width: 640,
            height: 480,
            params: vec![500.0, 320.0, 240.0],
        };
        assert_eq!(
            simple.project(DVec3::new(-1.0, 2.0, 4.0)),
            Some(DVec2::new(195.0, 490.0))
        );
    }

    #[test]
    fn distorted_models_known_values() {
        let (u, v) = (0.25f64, 0.5f64);
        let r2 = u * u + v * v;
        let p = DVec3::new(u * 2.0, v * 2.0, 2.0);
        let with = |model, params: Vec<f64>| Camera {
            id: CameraId(1),
            model,
            width: W,
            height: H,
            params,
        };
        let close = |a: DVec2, b: DVec2| (a - b).length() < 1e-12;

        // SIMPLE_RADIAL: x = f u (1 + k r²) + c.
        let cam = with(CameraModel::SimpleRadial, vec![500.0, 320.0, 240.0, 0.1]);
        let s = 1.0 + 0.1 * r2;
        assert!(close(
            cam.project(p).unwrap(),
            DVec2::new(500.0 * u * s + 320.0, 500.0 * v * s + 240.0)
        ));

        // OPENCV with only tangential terms.
        let cam = with(
            CameraModel::OpenCv,
            vec![500.0, 400.0, 320.0, 240.0, 0.0, 0.0, 0.01, 0.02],
        );
        let x = u + 2.0 * 0.01 * u * v + 0.02 * (r2 + 2.0 * u * u);
        let y = v + 2.0 * 0.02 * u * v + 0.01 * (r2 + 2.0 * v * v);
        assert!(close(
            cam.project(p).unwrap(),
            DVec2::new(500.0 * x + 320.0, 400.0 * y + 240.0)
        ));

        // OPENCV_FISHEYE without distortion is the equidistant model: radius f * theta.
        let cam = with(
            CameraModel::OpenCvFisheye,
            vec![300.0, 300.0, 320.0, 240.0, 0.0, 0.0, 0.0, 0.0],
        );
        let r = r2.sqrt();
        let theta = r.atan();
        let expected = DVec2::new(300.0 * theta * u / r + 320.0, 300.0 * theta * v / r + 240.0);
        assert!(close(cam.project(p).unwrap(), expected));

        // THIN_PRISM_FISHEYE without distortion: the same equidistant mapping.
        let cam = with(CameraModel::ThinPrismFisheye, {
            let mut params = vec![300.0, 300.0, 320.0, 240.0];
            params.extend([0.0; 8]);
            params
        });
        assert!(close(cam.project(p).unwrap(), expected));

        // FOV: radius scaled by atan(2 r tan(w/2)) / (r w).
        let omega = 0.7f64;
        let cam = with(CameraModel::Fov, vec![300.0, 300.0, 320.0, 240.0, omega]);
        let factor = (2.0 * r * (omega / 2.0).tan()).atan() / (r * omega);
        let expected = DVec2::new(300.0 * u * factor + 320.0, 300.0 * v * factor + 240.0);
        assert!(close(cam.project(p).unwrap(), expected));
    }

    #[test]
    fn fov_small_omega_and_radius_are_continuous() {
        // The exact forms used near zero agree with their limits (no Taylor switch, no jump).
        for omega in [0.0, 1e-9, 1e-3, 0.5] {
            let cam = Camera {
                id: CameraId(1),
                model: CameraModel::Fov,
                width: W,
                height: H,
                params: vec![400.0, 400.0, 320.0, 240.0, omega],
            };
            for px in [
                DVec2::new(320.0, 240.0),
                DVec2::new(320.0 + 1e-6, 240.0),
                DVec2::new(600.0, 20.0),
            ] {
                let back = cam.project(cam.unproject(px)).unwrap();
                assert!((back - px).length() < 1e-9, "omega {omega}: {px} -> {back}");
            }
        }
    }

    #[test]
    fn wrong_parameter_count_is_an_error_not_a_panic() {
        let cam = Camera {
            id: CameraId(9),
            model: CameraModel::OpenCv,
            width: W,
            height: H,
            params: vec![1.0; 3],
        };
        let err = cam.validate().unwrap_err();
        assert_eq!(
            err,
            CameraError::ParamCount {
                camera: 9,
                model: "OPENCV",
                expected: 8,
                got: 3
            }
        );
        assert!(err.to_string().contains("camera 9"), "{err}");
        assert_eq!(cam.project(DVec3::new(0.0, 0.0, 1.0)), None);
        assert!(cam.unproject(DVec2::new(1.0, 1.0)).is_nan());
        assert!(cam.focal().is_finite());
        let empty = Camera {
            params: vec![],
            ..cam
        };
        assert!(empty.focal().is_nan() && empty.principal_point().is_nan());
    }

    #[test]
    fn model_ids_and_names_round_trip() {
        for model in CameraModel::ALL {
            assert_eq!(CameraModel::from_id(model.id()), Some(model));
            assert_eq!(CameraModel::from_name(model.name()), Some(model));
        }
        assert_eq!(CameraModel::from_id(11), None);
        assert_eq!(CameraModel::from_id(-1), None);
    }
}
