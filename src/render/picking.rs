//! CPU picking: which point is drawn at a screen position, found by projecting points with the
//! same matrices the GPU uses and keeping the nearest one whose square covers the cursor. So a
//! point hidden behind another is never picked.

use glam::{Vec2, Vec4Swizzles};
use rayon::prelude::*;

use super::camera::CameraView;

/// A picked point: its index in the cloud, its pixel and its depth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pick {
    pub index: usize,
    pub pixel: Vec2,
    pub depth: f32,
}

/// The nearest point whose `point_size`-pixel square (as drawn) covers `cursor` (pixels,
/// top-left origin), if any. `visible(i)` filters out points that are not drawn.
pub fn pick_point(
    positions: &[[f32; 3]],
    view: &CameraView,
    cursor: Vec2,
    point_size: f32,
    visible: impl Fn(usize) -> bool + Sync,
) -> Option<Pick> {
    let vp = view.view_proj();
    let size = Vec2::new(view.intrinsics.width as f32, view.intrinsics.height as f32);
    let half = 0.5 * point_size.max(1.0);
    positions
        .par_iter()
        .enumerate()
        .with_min_len(4096)
        .filter_map(|(i, p)| {
            let clip = vp * glam::Vec4::new(p[0], p[1], p[2], 1.0);
            if clip.w <= 0.0 {
                return None;
            }
            let ndc = clip.xyz() / clip.w;
            if !(0.0..=1.0).contains(&ndc.z) {
                return None;
            }
            let pixel = Vec2::new((ndc.x + 1.0) * 0.5 * size.x, (1.0 - ndc.y) * 0.5 * size.y);
            let d = (pixel - cursor).abs();
            (d.x <= half && d.y <= half && visible(i)).then_some(Pick {
                index: i,
                pixel,
                depth: ndc.z,
            })
        })
        .min_by(|a, b| a.depth.total_cmp(&b.depth).then(a.index.cmp(&b.index)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::camera::{OrbitCamera, UpAxis};
    use glam::Vec3;

    #[test]
    fn picks_the_nearest_point_under_the_cursor_not_a_hidden_one() {
        let cam = OrbitCamera {
            up: UpAxis::PosY,
            target: Vec3::ZERO,
            distance: 4.0,
            yaw: 0.0,
            pitch: 0.0,
            ..OrbitCamera::default()
        };
        let eye = cam.eye();
        let positions = [[0.0, 0.0, 0.0], (eye * 0.5).to_array(), [0.5, 0.0, 0.0]];
        let view = cam.view(200, 200, None);
        let centre = view.project(Vec3::ZERO).expect("visible").pixel;
        let pick = pick_point(&positions, &view, centre, 5.0, |_| true).expect("a point");
        assert_eq!(pick.index, 1, "the near point hides the far one");
        let pick = pick_point(&positions, &view, centre, 5.0, |i| i != 1).expect("a point");
        assert_eq!(pick.index, 0, "an invisible point is skipped");
        let side = view
            .project(Vec3::new(0.5, 0.0, 0.0))
            .expect("visible")
            .pixel;
        assert_eq!(
            pick_point(&positions, &view, side + Vec2::new(2.0, 0.0), 5.0, |_| true)
                .map(|p| p.index),
            Some(2)
        );
        assert_eq!(
            pick_point(&positions, &view, side + Vec2::new(3.0, 0.0), 5.0, |_| true),
            None,
            "outside the drawn square"
        );
    }
}
