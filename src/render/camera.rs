//! Viewer cameras in pure glam (no GPU): an orbit/fly controller with fit-to-view, reset and a
//! choice of up axis, near/far planes chosen from the scene bounds, and views built from a COLMAP
//! image pose and intrinsics. The renderer and the CPU picking both project through [`CameraView`].

use glam::{DMat3, Mat3, Mat4, Vec2, Vec3, Vec4};

use crate::scene::{Camera, Image};

/// Which world axis points up on screen. COLMAP reconstructions are often -Y up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum UpAxis {
    PosX,
    NegX,
    PosY,
    #[default]
    NegY,
    PosZ,
    NegZ,
}

impl UpAxis {
    pub const ALL: [UpAxis; 6] = [
        UpAxis::PosX,
        UpAxis::NegX,
        UpAxis::PosY,
        UpAxis::NegY,
        UpAxis::PosZ,
        UpAxis::NegZ,
    ];

    pub fn vector(self) -> Vec3 {
        match self {
            UpAxis::PosX => Vec3::X,
            UpAxis::NegX => Vec3::NEG_X,
            UpAxis::PosY => Vec3::Y,
            UpAxis::NegY => Vec3::NEG_Y,
            UpAxis::PosZ => Vec3::Z,
            UpAxis::NegZ => Vec3::NEG_Z,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            UpAxis::PosX => "+X",
            UpAxis::NegX => "-X",
            UpAxis::PosY => "+Y",
            UpAxis::NegY => "-Y (COLMAP)",
            UpAxis::PosZ => "+Z",
            UpAxis::NegZ => "-Z",
        }
    }

    /// Two unit vectors that with `vector()` form a right-handed orthonormal basis
    /// (`a x b = up`): the horizontal plane the orbit yaw turns in.
    fn horizontal_basis(self) -> (Vec3, Vec3) {
        let up = self.vector();
        let helper = if up.x.abs() > 0.5 { Vec3::Y } else { Vec3::X };
        let a = helper.cross(up).normalize();
        let b = up.cross(a);
        (a, b)
    }
}

/// Axis-aligned bounds of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl Bounds {
    /// Bounds of a set of points (`None` when empty or when no point is finite).
    pub fn from_points(points: &[[f32; 3]]) -> Option<Bounds> {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for p in points {
            let v = Vec3::from_array(*p);
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        (lo.x <= hi.x).then_some(Bounds { min: lo, max: hi })
    }

    pub fn union(self, other: Bounds) -> Bounds {
        Bounds {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    pub fn include_point(self, p: Vec3) -> Bounds {
        Bounds {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Radius of the bounding sphere around `centre()` (at least a tiny positive value).
    pub fn radius(&self) -> f32 {
        ((self.max - self.min).length() * 0.5).max(1e-6)
    }
}

/// Pinhole intrinsics in pixels; pixel (0, 0) is the top-left corner of the image, so the centre
/// of the top-left pixel is (0.5, 0.5) as in COLMAP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
    pub width: u32,
    pub height: u32,
}

impl Intrinsics {
    /// Symmetric intrinsics for a vertical field of view (radians).
    pub fn from_fov_y(fov_y: f32, width: u32, height: u32) -> Intrinsics {
        let w = width.max(1) as f32;
        let h = height.max(1) as f32;
        let f = 0.5 * h / (0.5 * fov_y).tan();
        Intrinsics {
            fx: f,
            fy: f,
            cx: 0.5 * w,
            cy: 0.5 * h,
            width: width.max(1),
            height: height.max(1),
        }
    }

    /// Projection matrix (right-handed view space looking down -Z, Y up) to wgpu clip space
    /// (NDC y up, depth 0 at `near` and 1 at `far`) that puts camera-space points where these
    /// intrinsics say.
    pub fn projection(&self, near: f32, far: f32) -> Mat4 {
        let w = self.width as f32;
        let h = self.height as f32;
        let a = far / (near - far);
        let b = far * near / (near - far);
        Mat4::from_cols(
            Vec4::new(2.0 * self.fx / w, 0.0, 0.0, 0.0),
            Vec4::new(0.0, 2.0 * self.fy / h, 0.0, 0.0),
            Vec4::new(1.0 - 2.0 * self.cx / w, -(1.0 - 2.0 * self.cy / h), a, -1.0),
            Vec4::new(0.0, 0.0, b, 0.0),
        )
    }
}

/// Everything needed to draw or pick one frame: world -> view (right-handed, -Z forward, Y up),
/// intrinsics and clip planes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraView {
    pub view: Mat4,
    pub intrinsics: Intrinsics,
    pub near: f32,
    pub far: f32,
}

/// A projected point: pixel position (top-left origin) and depth along the viewing direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projected {
    pub pixel: Vec2,
    pub depth: f32,
}

impl CameraView {
    pub fn projection(&self) -> Mat4 {
        self.intrinsics.projection(self.near, self.far)
    }

    /// World -> clip space, as uploaded to the shader.
    pub fn view_proj(&self) -> Mat4 {
        self.projection() * self.view
    }

    /// Camera centre in world coordinates.
    pub fn eye(&self) -> Vec3 {
        self.view.inverse().transform_point3(Vec3::ZERO)
    }

    /// Where a world point lands on screen, with the same matrix the GPU uses; `None` when the
    /// point is behind the camera or outside the near/far range.
    pub fn project(&self, world: Vec3) -> Option<Projected> {
        let clip = self.view_proj() * world.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        if !(0.0..=1.0).contains(&ndc.z) {
            return None;
        }
        let w = self.intrinsics.width as f32;
        let h = self.intrinsics.height as f32;
        let pixel = Vec2::new((ndc.x + 1.0) * 0.5 * w, (1.0 - ndc.y) * 0.5 * h);
        Some(Projected {
            pixel,
            depth: clip.w,
        })
    }

    /// The view of a COLMAP image: its world -> camera pose and its camera's focal length and
    /// principal point (distortion ignored), scaled to an output of `width` x `height` pixels.
    /// Near/far come from `bounds` so no scene point is clipped.
    pub fn from_colmap(
        image: &Image,
        camera: &Camera,
        width: u32,
        height: u32,
        bounds: Option<Bounds>,
    ) -> CameraView {
        let sx = width.max(1) as f64 / camera.width.max(1) as f64;
        let sy = height.max(1) as f64 / camera.height.max(1) as f64;
        let f = camera.focal();
        let c = camera.principal_point();
        let intrinsics = Intrinsics {
            fx: (f.x * sx) as f32,
            fy: (f.y * sy) as f32,
            cx: (c.x * sx) as f32,
            cy: (c.y * sy) as f32,
            width: width.max(1),
            height: height.max(1),
        };
        // COLMAP camera space is x right, y down, z forward; view space here is x right, y up,
        // z backward: flip y and z.
        let r = DMat3::from_quat(image.rotation);
        let flip = DMat3::from_diagonal(glam::DVec3::new(1.0, -1.0, -1.0));
        let rot = (flip * r).as_mat3();
        let t = (flip * image.translation).as_vec3();
        let view = Mat4::from_cols(
            rot.x_axis.extend(0.0),
            rot.y_axis.extend(0.0),
            rot.z_axis.extend(0.0),
            t.extend(1.0),
        );
        let eye = image.centre().as_vec3();
        let forward = -rot.row(2);
        let (near, far) = clip_planes(eye, forward, bounds);
        CameraView {
            view,
            intrinsics,
            near,
            far,
        }
    }
}

/// Near and far planes for a camera at `eye` looking along `forward` so that every point inside
/// `bounds` lies between them (with a margin); the near plane never goes below far / 10^5.
pub fn clip_planes(eye: Vec3, forward: Vec3, bounds: Option<Bounds>) -> (f32, f32) {
    let Some(b) = bounds else {
        return (0.01, 1000.0);
    };
    let forward = forward.normalize_or(Vec3::NEG_Z);
    // Depth range of the bounding box corners along the view direction.
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for i in 0..8 {
        let corner = Vec3::new(
            if i & 1 == 0 { b.min.x } else { b.max.x },
            if i & 2 == 0 { b.min.y } else { b.max.y },
            if i & 4 == 0 { b.min.z } else { b.max.z },
        );
        let d = (corner - eye).dot(forward);
        lo = lo.min(d);
        hi = hi.max(d);
    }
    let far = (hi * 1.05).max(b.radius() * 1e-3).max(1e-4);
    let near = (lo * 0.95).max(far * 1e-5);
    (near, far)
}

/// How mouse and keys move the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum NavigationMode {
    /// Drag rotates around a target, right/middle drag pans, wheel zooms at the cursor.
    #[default]
    Orbit,
    /// Drag looks around from the eye, WASD (QE for down/up) moves.
    Fly,
}

/// Orbit / fly camera controller. Both modes share one state (target, distance, yaw, pitch) so
/// switching modes never jumps: fly moves eye and target together and looks around the eye.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct OrbitCamera {
    pub target: Vec3,
    pub distance: f32,
    /// Angle around the up axis (radians).
    pub yaw: f32,
    /// Elevation above the horizontal plane (radians, within +-89 degrees).
    pub pitch: f32,
    pub up: UpAxis,
    /// Vertical field of view (radians).
    pub fov_y: f32,
    pub mode: NavigationMode,
    /// The state `reset()` returns to (set by `fit`).
    pub home: Option<(Vec3, f32, f32, f32)>,
}

impl Default for OrbitCamera {
    fn default() -> Self {
        OrbitCamera {
            target: Vec3::ZERO,
            distance: 5.0,
            yaw: 0.6,
            pitch: 0.5,
            up: UpAxis::default(),
            fov_y: 50f32.to_radians(),
            mode: NavigationMode::Orbit,
            home: None,
        }
    }
}

const MAX_PITCH: f32 = 89.0 * std::f32::consts::PI / 180.0;
/// Radians of rotation per pixel of mouse drag.
const ROTATE_PER_PIXEL: f32 = 0.006;

impl OrbitCamera {
    /// Unit vector from the target towards the eye.
    pub fn back_direction(&self) -> Vec3 {
        let (a, b) = self.up.horizontal_basis();
        let horizontal = a * self.yaw.cos() + b * self.yaw.sin();
        horizontal * self.pitch.cos() + self.up.vector() * self.pitch.sin()
    }

    pub fn eye(&self) -> Vec3 {
        self.target + self.back_direction() * self.distance
    }

    pub fn forward(&self) -> Vec3 {
        -self.back_direction()
    }

    /// Screen-right and screen-up directions in world space.
    pub fn right_and_up(&self) -> (Vec3, Vec3) {
        let f = self.forward();
        let right = f.cross(self.up.vector()).normalize_or(Vec3::X);
        (right, right.cross(f))
    }

    pub fn view_matrix(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye(), self.target, self.up.vector())
    }

    /// The frame's view for a viewport, with near/far from `bounds`.
    pub fn view(&self, width: u32, height: u32, bounds: Option<Bounds>) -> CameraView {
        let (near, far) = clip_planes(self.eye(), self.forward(), bounds);
        CameraView {
            view: self.view_matrix(),
            intrinsics: Intrinsics::from_fov_y(self.fov_y, width, height),
            near,
            far,
        }
    }

    /// Look at the whole of `bounds` from the current direction, and remember it for `reset`.
    pub fn fit(&mut self, bounds: Bounds, aspect: f32) {
        let half_fov = 0.5 * self.fov_y.min(self.fov_y * aspect.clamp(0.1, 10.0));
        self.target = bounds.centre();
        self.distance = bounds.radius() / half_fov.sin() * 1.05;
        self.home = Some((self.target, self.distance, self.yaw, self.pitch));
    }

    /// Back to the last fit (or the default view).
    pub fn reset(&mut self) {
        let (target, distance, yaw, pitch) = self.home.unwrap_or_else(|| {
            let d = OrbitCamera::default();
            (d.target, d.distance, d.yaw, d.pitch)
        });
        self.target = target;
        self.distance = distance;
        self.yaw = yaw;
        self.pitch = pitch;
    }

    /// Change the up axis; the target and distance stay.
    pub fn set_up(&mut self, up: UpAxis) {
        self.up = up;
    }

    /// Mouse drag by (dx, dy) pixels: orbit around the target, or (fly) look around the eye.
    pub fn rotate(&mut self, dx: f32, dy: f32) {
        let eye = self.eye();
        self.yaw -= dx * ROTATE_PER_PIXEL;
        self.pitch = (self.pitch + dy * ROTATE_PER_PIXEL).clamp(-MAX_PITCH, MAX_PITCH);
        if self.mode == NavigationMode::Fly {
            // keep the eye, move the target; pitch is mirrored as the view turns the other way
            self.target = eye - self.back_direction() * self.distance;
        }
    }

    /// World units per pixel at the target's depth for a viewport `height` pixels high.
    fn units_per_pixel(&self, height: f32) -> f32 {
        2.0 * self.distance * (0.5 * self.fov_y).tan() / height.max(1.0)
    }

    /// Drag by (dx, dy) pixels: move target and eye so the scene follows the cursor.
    pub fn pan(&mut self, dx: f32, dy: f32, viewport_height: f32) {
        let (right, up) = self.right_and_up();
        let s = self.units_per_pixel(viewport_height);
        self.target += (-right * dx + up * dy) * s;
    }

    /// Zoom by `factor` (< 1 closer) keeping the point under `cursor` (pixels, top-left origin,
    /// in a viewport of `size` pixels) fixed on screen, at the target's depth.
    pub fn zoom_at(&mut self, factor: f32, cursor: Vec2, size: Vec2) {
        let factor = factor.clamp(0.05, 20.0);
        let (right, up) = self.right_and_up();
        let s = self.units_per_pixel(size.y);
        let offset = right * (cursor.x - 0.5 * size.x) * s - up * (cursor.y - 0.5 * size.y) * s;
        self.target += offset * (1.0 - factor);
        self.distance = (self.distance * factor).max(1e-6);
    }

    /// Fly: move by (forward, right, up) in units of the current orbit distance per second.
    pub fn fly(&mut self, forward: f32, right: f32, up: f32, dt: f32) {
        let (r, _) = self.right_and_up();
        let step = self.distance.max(1e-3) * dt;
        self.target += (self.forward() * forward + r * right + self.up.vector() * up) * step;
    }

    /// Put the eye at `eye` looking along `forward` (e.g. a COLMAP image's pose), keeping the
    /// distance to the new target.
    pub fn look_from(&mut self, eye: Vec3, forward: Vec3) {
        let f = forward.normalize_or(Vec3::NEG_Z);
        let back = -f;
        let up = self.up.vector();
        let (a, b) = self.up.horizontal_basis();
        self.pitch = back
            .dot(up)
            .clamp(-1.0, 1.0)
            .asin()
            .clamp(-MAX_PITCH, MAX_PITCH);
        self.yaw = back.dot(b).atan2(back.dot(a));
        self.target = eye + f * self.distance;
    }
}

/// Camera-space (COLMAP: x right, y down, z forward) directions of the four corners of an image,
/// at depth 1, used to draw camera frustums.
pub fn image_corner_rays(camera: &Camera) -> [Vec3; 4] {
    let f = camera.focal();
    let c = camera.principal_point();
    let (w, h) = (camera.width as f64, camera.height as f64);
    [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
        .map(|(u, v)| Vec3::new(((u - c.x) / f.x) as f32, ((v - c.y) / f.y) as f32, 1.0))
}

/// World -> camera rotation of an image as a single-precision matrix.
pub fn image_rotation(image: &Image) -> Mat3 {
    DMat3::from_quat(image.rotation).as_mat3()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{CameraId, ImageId};
    use glam::{DQuat, DVec3};

    fn close(a: Vec2, b: Vec2, tol: f32) -> bool {
        (a - b).abs().max_element() <= tol
    }

    #[test]
    fn looking_down_minus_z_puts_the_target_in_the_image_centre() {
        let cam = OrbitCamera {
            target: Vec3::new(1.0, 2.0, 3.0),
            ..OrbitCamera::default()
        };
        let view = cam.view(640, 480, None);
        let p = view.project(cam.target).expect("target visible");
        assert!(
            close(p.pixel, Vec2::new(320.0, 240.0), 1e-3),
            "{:?}",
            p.pixel
        );
        assert!((p.depth - cam.distance).abs() < 1e-4);
    }

    #[test]
    fn intrinsics_projection_matches_the_pinhole_formula() {
        let intr = Intrinsics {
            fx: 300.0,
            fy: 310.0,
            cx: 150.0,
            cy: 110.0,
            width: 320,
            height: 240,
        };
        let view = CameraView {
            view: Mat4::IDENTITY,
            intrinsics: intr,
            near: 0.1,
            far: 100.0,
        };
        // view space: x right, y up, -z forward
        for p in [
            Vec3::new(0.3, -0.2, -2.0),
            Vec3::new(-1.0, 0.5, -5.0),
            Vec3::new(0.0, 0.0, -0.5),
        ] {
            let z = -p.z;
            let expected = Vec2::new(intr.fx * p.x / z + intr.cx, intr.fy * (-p.y) / z + intr.cy);
            let got = view.project(p).expect("in front");
            assert!(
                close(got.pixel, expected, 1e-3),
                "{p}: {:?} vs {expected}",
                got.pixel
            );
            assert!((got.depth - z).abs() < 1e-4);
        }
        assert!(
            view.project(Vec3::new(0.0, 0.0, 1.0)).is_none(),
            "behind the camera"
        );
    }

    #[test]
    fn colmap_view_projects_like_the_pinhole_model() {
        let camera = Camera::pinhole(CameraId(1), 320, 240, 280.0, 290.0, 161.0, 118.0);
        let rotation = DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 0.2);
        let image = Image {
            id: ImageId(1),
            rotation,
            translation: DVec3::new(0.2, -0.1, 3.0),
            camera_id: camera.id,
            name: "a.jpg".into(),
            keypoints: vec![],
        };
        let pts = [
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(-0.5, 0.4, 0.1),
            DVec3::new(0.6, -0.3, -0.2),
        ];
        let bounds = Bounds::from_points(&pts.map(|p| p.as_vec3().to_array()));
        let view = CameraView::from_colmap(&image, &camera, 320, 240, bounds);
        for p in pts {
            let c = image.world_to_camera(p);
            let expected = Vec2::new(
                (280.0 * c.x / c.z + 161.0) as f32,
                (290.0 * c.y / c.z + 118.0) as f32,
            );
            let got = view.project(p.as_vec3()).expect("visible and not clipped");
            assert!(
                close(got.pixel, expected, 1e-2),
                "{:?} vs {expected}",
                got.pixel
            );
        }
        assert!((view.eye() - image.centre().as_vec3()).length() < 1e-4);
        // scaled output keeps relative positions
        let half = CameraView::from_colmap(&image, &camera, 160, 120, bounds);
        let a = half.project(pts[0].as_vec3()).expect("visible").pixel;
        let b = view.project(pts[0].as_vec3()).expect("visible").pixel;
        assert!(close(a * 2.0, b, 1e-2));
    }

    #[test]
    fn near_and_far_enclose_the_whole_scene_from_any_eye() {
        let bounds = Bounds {
            min: Vec3::new(-3.0, -1.0, -2.5),
            max: Vec3::new(3.0, 1.5, 2.5),
        };
        for (eye, target) in [
            (Vec3::new(0.0, 0.0, 20.0), Vec3::ZERO),
            (Vec3::new(0.5, 0.2, 0.1), Vec3::new(3.0, 0.0, 0.0)),
            (Vec3::new(100.0, 50.0, -80.0), Vec3::ZERO),
        ] {
            let (near, far) = clip_planes(eye, target - eye, Some(bounds));
            assert!(near > 0.0 && near < far);
            let f = (target - eye).normalize();
            for i in 0..8 {
                let c = Vec3::new(
                    if i & 1 == 0 {
                        bounds.min.x
                    } else {
                        bounds.max.x
                    },
                    if i & 2 == 0 {
                        bounds.min.y
                    } else {
                        bounds.max.y
                    },
                    if i & 4 == 0 {
                        bounds.min.z
                    } else {
                        bounds.max.z
                    },
                );
                let d = (c - eye).dot(f);
                assert!(d <= far, "corner at depth {d} beyond far {far}");
                assert!(
                    d < 0.0 || d >= near,
                    "corner at depth {d} before near {near}"
                );
            }
        }
    }

    #[test]
    fn fit_shows_every_corner_and_reset_returns_to_it() {
        let bounds = Bounds {
            min: Vec3::new(-3.0, -1.0, -2.5),
            max: Vec3::new(3.0, 1.5, 2.5),
        };
        for up in UpAxis::ALL {
            let mut cam = OrbitCamera {
                up,
                ..OrbitCamera::default()
            };
            cam.fit(bounds, 640.0 / 480.0);
            let view = cam.view(640, 480, Some(bounds));
            for i in 0..8 {
                let c = Vec3::new(
                    if i & 1 == 0 {
                        bounds.min.x
                    } else {
                        bounds.max.x
                    },
                    if i & 2 == 0 {
                        bounds.min.y
                    } else {
                        bounds.max.y
                    },
                    if i & 4 == 0 {
                        bounds.min.z
                    } else {
                        bounds.max.z
                    },
                );
                let p = view.project(c).expect("corner not clipped");
                assert!(
                    p.pixel.x >= 0.0
                        && p.pixel.x <= 640.0
                        && p.pixel.y >= 0.0
                        && p.pixel.y <= 480.0,
                    "{up:?} {c} at {:?}",
                    p.pixel
                );
            }
            let fitted = cam;
            cam.rotate(100.0, 40.0);
            cam.pan(10.0, 5.0, 480.0);
            cam.zoom_at(0.5, Vec2::new(10.0, 10.0), Vec2::new(640.0, 480.0));
            assert_ne!(cam, fitted);
            cam.reset();
            assert_eq!(cam, fitted);
        }
    }

    #[test]
    fn up_axis_is_up_on_screen() {
        for up in UpAxis::ALL {
            let cam = OrbitCamera {
                up,
                pitch: 0.0,
                ..OrbitCamera::default()
            };
            let view = cam.view(100, 100, None);
            let above = view
                .project(cam.target + up.vector() * 0.5)
                .expect("visible")
                .pixel;
            let centre = view.project(cam.target).expect("visible").pixel;
            assert!(above.y < centre.y - 1.0, "{up:?}: {above} vs {centre}");
            assert!((above.x - centre.x).abs() < 1e-3);
        }
    }

    #[test]
    fn zoom_keeps_the_point_under_the_cursor() {
        let mut cam = OrbitCamera::default();
        let size = Vec2::new(800.0, 600.0);
        let cursor = Vec2::new(650.0, 120.0);
        let (right, up) = cam.right_and_up();
        let s = 2.0 * cam.distance * (0.5 * cam.fov_y).tan() / size.y;
        let world = cam.target + right * (cursor.x - 400.0) * s - up * (cursor.y - 300.0) * s;
        let before = cam
            .view(800, 600, None)
            .project(world)
            .expect("visible")
            .pixel;
        assert!(close(before, cursor, 1e-2), "{before}");
        cam.zoom_at(0.6, cursor, size);
        let after = cam
            .view(800, 600, None)
            .project(world)
            .expect("visible")
            .pixel;
        assert!(close(after, cursor, 1e-2), "{after}");
        assert!((cam.distance - 3.0).abs() < 1e-5);
    }

    #[test]
    fn pan_moves_the_scene_with_the_cursor() {
        let mut cam = OrbitCamera::default();
        let world = cam.target;
        cam.pan(30.0, -20.0, 600.0);
        let p = cam
            .view(800, 600, None)
            .project(world)
            .expect("visible")
            .pixel;
        assert!(close(p, Vec2::new(430.0, 280.0), 1e-2), "{p}");
    }

    #[test]
    fn fly_moves_forward_and_looks_around_the_eye() {
        let mut cam = OrbitCamera {
            mode: NavigationMode::Fly,
            ..OrbitCamera::default()
        };
        let eye = cam.eye();
        cam.rotate(50.0, 20.0);
        assert!(
            (cam.eye() - eye).length() < 1e-4,
            "looking around keeps the eye"
        );
        let eye = cam.eye();
        let f = cam.forward();
        cam.fly(1.0, 0.0, 0.0, 0.5);
        assert!((cam.eye() - (eye + f * cam.distance * 0.5)).length() < 1e-4);
    }

    #[test]
    fn look_from_reproduces_eye_and_direction() {
        let mut cam = OrbitCamera {
            up: UpAxis::PosZ,
            ..OrbitCamera::default()
        };
        let eye = Vec3::new(1.0, -2.0, 0.5);
        let dir = Vec3::new(0.3, 1.0, -0.2).normalize();
        cam.look_from(eye, dir);
        assert!((cam.eye() - eye).length() < 1e-4);
        assert!((cam.forward() - dir).length() < 1e-4);
    }
}
