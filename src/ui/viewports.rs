//! The state of the central view: how many viewports (1, 2 or 4), whether their cameras are
//! linked, what each shows, how the view's rect is split, and what they share (the main camera,
//! the hover, the highlighted class). App state, so the app holds it without the view code.

use egui::Rect;
use glam::Vec2 as GVec2;

use crate::labels::LabelId;
use crate::render::Pick;
use crate::render::{ColorMode, OrbitCamera};
use crate::session::LayerId;

/// What the hover tooltip shows.
#[derive(Debug, Clone, PartialEq)]
pub struct HoverInfo {
    pub layer: LayerId,
    pub pick: Pick,
}

/// What one viewport shows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pane {
    /// One layer, or every visible layer (`None`).
    pub layer: Option<LayerId>,
    /// Colour mode for this pane, or each layer's own (`None`).
    pub color_mode: Option<ColorMode>,
}

/// The viewports of the central view.
#[derive(Debug, Clone)]
pub struct Viewports {
    /// 1, 2 or 4.
    pub count: usize,
    /// All viewports use the main camera.
    pub linked: bool,
    /// Cameras of viewports 1.. when unlinked (index = viewport).
    pub cameras: Vec<OrbitCamera>,
    pub panes: Vec<Pane>,
    /// The main camera (every viewport's when linked).
    pub camera: OrbitCamera,
    /// The point under the pointer, for the tooltip.
    pub hover: Option<HoverInfo>,
    /// Error view: the class whose errors are highlighted (clicked in the IoU panel).
    pub highlight: Option<LabelId>,
    /// Time until which the camera counts as moving (fewer points are drawn).
    pub(crate) moving_until: f64,
    /// The camera was fitted to the first layer.
    pub(crate) fitted_once: bool,
    /// Pointer position and view of the last hover pick (not picked again while unchanged).
    pub(crate) last_hover_query: Option<(GVec2, glam::Mat4)>,
}

impl Default for Viewports {
    fn default() -> Self {
        Viewports {
            count: 1,
            linked: true,
            cameras: vec![OrbitCamera::default(); 4],
            panes: vec![Pane::default(); 4],
            camera: OrbitCamera::default(),
            hover: None,
            highlight: None,
            moving_until: 0.0,
            fitted_once: false,
            last_hover_query: None,
        }
    }
}

/// Split `full` into `count` viewports (1: whole, 2: left | right, 4: 2 x 2).
pub fn split_rect(full: Rect, count: usize) -> Vec<Rect> {
    let gap = 2.0;
    match count {
        2 => {
            let w = (full.width() - gap) / 2.0;
            vec![
                Rect::from_min_size(full.min, egui::vec2(w, full.height())),
                Rect::from_min_size(
                    full.min + egui::vec2(w + gap, 0.0),
                    egui::vec2(w, full.height()),
                ),
            ]
        }
        4 => {
            let w = (full.width() - gap) / 2.0;
            let h = (full.height() - gap) / 2.0;
            (0..4)
                .map(|k| {
                    let (c, r) = ((k % 2) as f32, (k / 2) as f32);
                    Rect::from_min_size(
                        full.min + egui::vec2(c * (w + gap), r * (h + gap)),
                        egui::vec2(w, h),
                    )
                })
                .collect()
        }
        _ => vec![full],
    }
}

#[cfg(test)]
mod tests {
    use egui::Pos2;

    use super::*;

    #[test]
    fn split_covers_the_view_without_overlap() {
        let full = Rect::from_min_size(Pos2::new(10.0, 20.0), egui::vec2(800.0, 600.0));
        for n in [1, 2, 4] {
            let rects = split_rect(full, n);
            assert_eq!(rects.len(), n);
            let area: f32 = rects.iter().map(|r| r.area()).sum();
            assert!(
                area <= full.area() && area > full.area() * 0.98,
                "{n}: {area}"
            );
            for (a, r) in rects.iter().enumerate() {
                assert!(full.contains_rect(*r));
                for s in rects.iter().skip(a + 1) {
                    assert!(r.intersect(*s).area() <= 0.0);
                }
            }
        }
    }
}
