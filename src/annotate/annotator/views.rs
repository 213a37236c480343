//! Where the annotator looks from: cameras on a ring around the cloud (and one from above), and
//! zoomed-in views of a spot, projected with the viewer's own selection code (a depth buffer
//! decides what is visible).

use glam::{Mat4, Vec3};

use super::AnnotatorSettings;
use crate::annotate::{ProjectedView, ProjectionOptions};

/// A perspective camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    /// Vertical field of view, radians.
    pub fov: f32,
    pub near: f32,
    pub far: f32,
}

impl Camera {
    fn view_proj(&self, viewport: [u32; 2]) -> Mat4 {
        let aspect = viewport[0] as f32 / viewport[1].max(1) as f32;
        let proj =
            glam::camera::rh::proj::directx::perspective(self.fov, aspect, self.near, self.far);
        let dir = (self.target - self.eye).normalize_or_zero();
        let up = if dir.dot(self.up).abs() > 0.99 {
            self.up.any_orthonormal_vector()
        } else {
            self.up
        };
        proj * glam::camera::rh::view::look_at_mat4(self.eye, self.target, up)
    }

    /// The same camera turned to `target` and zoomed in `magnification` times (a narrower field
    /// of view), as a person zooms on a spot to paint it precisely.
    pub fn zoomed(&self, target: Vec3, magnification: f32) -> Camera {
        let fov = 2.0 * ((self.fov * 0.5).tan() / magnification.max(1.0)).atan();
        Camera {
            target,
            fov,
            ..*self
        }
    }

    /// Project `positions` (leaving out points whose `mask` entry is false) for this camera.
    /// Points are drawn at `settings.point_size_px`, or larger where the cloud's point
    /// `spacing` would leave gaps between them at the target's distance (1.5 spacings): the
    /// point size a person sets so that surfaces look closed, not see-through.
    pub fn project(
        &self,
        positions: &[[f32; 3]],
        mask: Option<&[bool]>,
        spacing: f32,
        settings: &AnnotatorSettings,
    ) -> ProjectedView {
        let distance = (self.target - self.eye).length().max(1e-6);
        let px_per_unit = settings.viewport[1] as f32 / (2.0 * distance * (self.fov * 0.5).tan());
        let options = ProjectionOptions {
            point_size_px: settings.point_size_px.max(1.5 * spacing * px_per_unit),
            ..ProjectionOptions::default()
        };
        ProjectedView::new(
            positions,
            mask,
            self.view_proj(settings.viewport),
            settings.viewport,
            &options,
        )
    }
}

/// `settings.views` cameras on a ring around the cloud's centre, looking at it from 35 degrees
/// above, and one from straight above; the up axis is the one along which the cloud is
/// thinnest.
pub fn ring_cameras(positions: &[[f32; 3]], settings: &AnnotatorSettings) -> Vec<Camera> {
    if positions.is_empty() {
        return Vec::new();
    }
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in positions {
        lo = lo.min(Vec3::from(*p));
        hi = hi.max(Vec3::from(*p));
    }
    let centre = (lo + hi) * 0.5;
    let extent = hi - lo;
    let up_axis = if extent.z <= extent.x && extent.z <= extent.y {
        2
    } else if extent.y <= extent.x {
        1
    } else {
        0
    };
    let up = Vec3::AXES[up_axis];
    let (a, b) = (Vec3::AXES[(up_axis + 1) % 3], Vec3::AXES[(up_axis + 2) % 3]);
    let radius = extent.length().max(1e-6) * 0.5;
    let fov = 60f32.to_radians();
    let distance = radius / (fov * 0.5).sin() * 1.05;
    let mut eyes: Vec<Vec3> = (0..settings.views)
        .map(|k| {
            let t = std::f32::consts::TAU * k as f32 / settings.views.max(1) as f32;
            let dir = (a * t.cos() + b * t.sin()) * 35f32.to_radians().cos()
                + up * 35f32.to_radians().sin();
            centre + dir * distance
        })
        .collect();
    eyes.push(centre + up * distance);
    eyes.into_iter()
        .map(|eye| Camera {
            eye,
            target: centre,
            // the top view looks along `up`: its screen's up is then the first ground axis
            up: if (eye - centre).normalize().dot(up).abs() > 0.99 {
                a
            } else {
                up
            },
            fov,
            near: distance * 0.01,
            far: distance * 4.0,
        })
        .collect()
}

/// The ring views ([`ring_cameras`]) projected (see [`Camera::project`]); points whose `mask`
/// entry is false (hidden labels) are left out.
pub fn ring_views(
    positions: &[[f32; 3]],
    mask: Option<&[bool]>,
    spacing: f32,
    settings: &AnnotatorSettings,
) -> Vec<ProjectedView> {
    ring_cameras(positions, settings)
        .iter()
        .map(|c| c.project(positions, mask, spacing, settings))
        .collect()
}
