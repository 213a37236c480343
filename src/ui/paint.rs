//! Painting tools of the 3D view: which tool and mode is active (brush, rectangle, lasso,
//! polygon, region grow; paint / erase / select), turning mouse input into point selections
//! through the core's `annotate::select`, and drawing the tool outlines over the view.

use egui::{Color32, Pos2, Stroke};
use glam::{Mat4, Vec2};

use crate::annotate::{
    GrowParams, ProjectedView, ProjectionOptions, SelectMode, Shape, StrokeSelection,
};
use crate::labels::LabelId;

/// The active tool of the 3D view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Tool {
    /// Mouse moves the camera only.
    #[default]
    Navigate,
    Brush,
    Rect,
    Lasso,
    Polygon,
    /// Click a point: grow a region of similar colour from it (preview, then apply).
    Grow,
    /// Click or drag over superpoints: paint each touched segment whole (Shift: grow to
    /// neighbouring segments of similar colour).
    Segment,
}

impl Tool {
    pub const ALL: [Tool; 7] = [
        Tool::Navigate,
        Tool::Brush,
        Tool::Rect,
        Tool::Lasso,
        Tool::Polygon,
        Tool::Grow,
        Tool::Segment,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Tool::Navigate => "Navigate",
            Tool::Brush => "Brush",
            Tool::Rect => "Rectangle",
            Tool::Lasso => "Lasso",
            Tool::Polygon => "Polygon",
            Tool::Grow => "Region grow",
            Tool::Segment => "Segment",
        }
    }

    /// Keyboard shortcut.
    pub fn key(self) -> egui::Key {
        match self {
            Tool::Navigate => egui::Key::N,
            Tool::Brush => egui::Key::B,
            Tool::Rect => egui::Key::X,
            Tool::Lasso => egui::Key::L,
            Tool::Polygon => egui::Key::P,
            Tool::Grow => egui::Key::G,
            Tool::Segment => egui::Key::S,
        }
    }
}

/// What a shape does to the points it covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ToolAction {
    /// Write the active label into the ground truth.
    #[default]
    Paint,
    /// Set the ground truth back to unlabeled.
    Erase,
    /// Add the points to the selection (Ctrl: remove them).
    Select,
}

impl ToolAction {
    pub const ALL: [ToolAction; 3] = [ToolAction::Paint, ToolAction::Erase, ToolAction::Select];

    pub fn name(self) -> &'static str {
        match self {
            ToolAction::Paint => "paint",
            ToolAction::Erase => "erase",
            ToolAction::Select => "select",
        }
    }
}

/// Tool settings that survive restarts.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ToolSettings {
    pub tool: Tool,
    pub action: ToolAction,
    /// Brush radius in screen points.
    pub brush_radius: f32,
    /// Only the nearest surface under the shape (false: every point in the prism).
    pub visible_only: bool,
    /// Do not overwrite points that already carry another label.
    pub protect_labelled: bool,
    /// Region grow radius relative to the scene's bounding radius.
    pub grow_radius_relative: f32,
    pub grow_max_color_distance: f32,
    pub grow_max_count: usize,
}

impl Default for ToolSettings {
    fn default() -> Self {
        ToolSettings {
            tool: Tool::Navigate,
            action: ToolAction::Paint,
            brush_radius: 20.0,
            visible_only: true,
            protect_labelled: false,
            grow_radius_relative: 0.03,
            grow_max_color_distance: 40.0,
            grow_max_count: 1_000_000,
        }
    }
}

impl ToolSettings {
    pub fn select_mode(&self) -> SelectMode {
        if self.visible_only {
            SelectMode::VisibleOnly
        } else {
            SelectMode::Through
        }
    }

    /// Region-grow parameters for a scene of bounding radius `scene_radius`.
    pub fn grow_params(&self, scene_radius: f32) -> GrowParams {
        GrowParams {
            radius: (self.grow_radius_relative * scene_radius).max(1e-6),
            max_color_distance: self.grow_max_color_distance,
            max_count: self.grow_max_count,
        }
    }
}

/// What the view asks the app to do with the selected layer's labels.
#[derive(Debug, Clone, PartialEq)]
pub enum PaintCommand {
    /// Points newly covered by the current brush stroke (one undo step per stroke).
    Stroke { indices: Vec<u32> },
    /// The brush stroke ended (mouse released).
    EndStroke,
    /// A closed shape (rectangle, lasso, polygon) covered these points.
    Shape {
        indices: Vec<u32>,
        name: &'static str,
    },
    /// Grow a region from this point (preview).
    GrowFrom { seed: u32 },
    /// Paint the superpoints of these points whole, as part of the current stroke (Shift-click:
    /// `grow_similar`, also the neighbouring segments of similar colour).
    Segments {
        points: Vec<u32>,
        grow_similar: bool,
    },
}

/// An in-progress gesture in the view.
#[derive(Debug, Clone)]
enum Gesture {
    Brush { last: Vec2, stroke: StrokeSelection },
    Rect { start: Pos2, current: Pos2 },
    Lasso { points: Vec<Pos2> },
    Segments { last: Vec2 },
}

/// The cached projection of one layer for the current camera (rebuilt when any input changes).
struct ProjectionCache {
    key: (u64, [u32; 2], [f32; 16], u64, u32),
    view: ProjectedView,
}

/// The painting state of the 3D view.
#[derive(Default)]
pub struct PaintTools {
    pub settings: ToolSettings,
    /// The label that paint writes.
    pub label: LabelId,
    gesture: Option<Gesture>,
    /// Polygon vertices placed so far (screen points).
    polygon: Vec<Pos2>,
    /// The viewport the gesture or polygon started in.
    viewport: usize,
    projection: Option<ProjectionCache>,
    /// The point under the mouse while the segment tool hovers (its segment is highlighted).
    pub hover_point: Option<u32>,
}

/// What the tools need to know about the layer being painted.
pub struct PaintTarget<'a> {
    /// Identifies the layer (cache key).
    pub layer_key: u64,
    pub positions: &'a [[f32; 3]],
    /// Selectable points (hidden labels are not; `None`: all), changes with `mask_generation`.
    /// Called only when the projection is rebuilt, not every frame.
    pub mask: &'a dyn Fn() -> Option<Vec<bool>>,
    pub mask_generation: u64,
}

impl PaintTools {
    /// True while a tool other than Navigate owns the primary mouse button.
    pub fn is_painting_tool(&self) -> bool {
        self.settings.tool != Tool::Navigate
    }

    /// True while a gesture is in progress (the camera must not move meanwhile).
    pub fn busy(&self) -> bool {
        self.gesture.is_some() || !self.polygon.is_empty()
    }

    /// True while a gesture is in progress in viewport `k`.
    pub fn busy_in(&self, k: usize) -> bool {
        self.busy() && self.viewport == k
    }

    /// Forget an in-progress gesture (tool switch, Esc).
    pub fn cancel(&mut self) {
        self.gesture = None;
        self.polygon.clear();
    }

    /// Forget the cached projection (labels hidden / shown, layer changed).
    pub fn invalidate(&mut self) {
        self.projection = None;
    }

    fn projected(
        &mut self,
        target: &PaintTarget<'_>,
        view_proj: Mat4,
        viewport_px: [u32; 2],
        point_size_px: f32,
    ) -> &ProjectedView {
        let key = (
            target.layer_key,
            viewport_px,
            view_proj.to_cols_array(),
            target.mask_generation,
            point_size_px.to_bits(),
        );
        if self.projection.as_ref().is_some_and(|c| c.key != key) {
            self.projection = None;
        }
        let cache = self.projection.get_or_insert_with(|| {
            let mask = (target.mask)();
            let options = ProjectionOptions {
                point_size_px,
                ..ProjectionOptions::default()
            };
            ProjectionCache {
                key,
                view: ProjectedView::new(
                    target.positions,
                    mask.as_deref(),
                    view_proj,
                    viewport_px,
                    &options,
                ),
            }
        });
        &cache.view
    }

    /// Turn this frame's mouse input over the view into commands. `rect` is the view in screen
    /// points, `ppp` pixels per point; `view_proj` and `viewport_px` are the frame's camera.
    #[allow(clippy::too_many_arguments)]
    pub fn handle_input(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: egui::Rect,
        ppp: f32,
        view_proj: Mat4,
        viewport_px: [u32; 2],
        point_size_px: f32,
        target: Option<PaintTarget<'_>>,
        viewport: usize,
    ) -> Vec<PaintCommand> {
        let mut out = Vec::new();
        if self.busy() && self.viewport != viewport {
            return out;
        }
        if !self.busy() {
            self.viewport = viewport;
        }
        let (pressed, released, down, pointer, double, escape, enter, scroll) = ui.input(|i| {
            (
                i.pointer.primary_pressed(),
                i.pointer.primary_released(),
                i.pointer.primary_down(),
                i.pointer.interact_pos(),
                i.pointer
                    .button_double_clicked(egui::PointerButton::Primary),
                i.key_pressed(egui::Key::Escape),
                i.key_pressed(egui::Key::Enter),
                i.smooth_scroll_delta.y,
            )
        });
        if escape {
            self.cancel();
        }
        if self.settings.tool == Tool::Brush && response.hovered() && scroll != 0.0 {
            self.settings.brush_radius =
                (self.settings.brush_radius * (scroll * 0.004).exp()).clamp(2.0, 400.0);
        }
        let Some(target) = target else {
            self.cancel();
            return out;
        };
        let to_px = |p: Pos2| Vec2::new((p.x - rect.left()) * ppp, (p.y - rect.top()) * ppp);
        let mode = self.settings.select_mode();
        let radius_px = self.settings.brush_radius * ppp;
        let inside = pointer.filter(|p| rect.contains(*p));
        if self.settings.tool != Tool::Segment || !response.hovered() {
            self.hover_point = None;
        }
        match self.settings.tool {
            Tool::Navigate => {}
            Tool::Brush => {
                if pressed && inside.is_some() && response.hovered() {
                    let at = to_px(inside.unwrap_or_default());
                    let view = self.projected(&target, view_proj, viewport_px, point_size_px);
                    let mut stroke = StrokeSelection::new(target.positions.len());
                    let added = stroke.add_dab(view, at, radius_px, mode).to_vec();
                    self.gesture = Some(Gesture::Brush { last: at, stroke });
                    if !added.is_empty() {
                        out.push(PaintCommand::Stroke { indices: added });
                    }
                } else if let Some(Gesture::Brush {
                    mut last,
                    mut stroke,
                }) = self.gesture.take_if(|g| matches!(g, Gesture::Brush { .. }))
                {
                    if let Some(at) = pointer.filter(|_| down).map(to_px) {
                        if at != last {
                            let view =
                                self.projected(&target, view_proj, viewport_px, point_size_px);
                            let added = stroke.add_segment(view, last, at, radius_px, mode);
                            if !added.is_empty() {
                                out.push(PaintCommand::Stroke {
                                    indices: added.to_vec(),
                                });
                            }
                            last = at;
                        }
                    }
                    if released || !down {
                        out.push(PaintCommand::EndStroke);
                    } else {
                        self.gesture = Some(Gesture::Brush { last, stroke });
                    }
                }
            }
            Tool::Rect => {
                if pressed && inside.is_some() && response.hovered() {
                    self.gesture = inside.map(|start| Gesture::Rect {
                        start,
                        current: start,
                    });
                } else if let Some(Gesture::Rect { start, current }) = &mut self.gesture {
                    if let Some(p) = pointer {
                        *current = p;
                    }
                    if released || !down {
                        let shape = Shape::Rect {
                            a: to_px(*start),
                            b: to_px(*current),
                        };
                        self.gesture = None;
                        let view = self.projected(&target, view_proj, viewport_px, point_size_px);
                        out.push(PaintCommand::Shape {
                            indices: view.select(&shape, mode),
                            name: "rectangle",
                        });
                    }
                }
            }
            Tool::Lasso => {
                if pressed && inside.is_some() && response.hovered() {
                    self.gesture = inside.map(|p| Gesture::Lasso { points: vec![p] });
                } else if let Some(Gesture::Lasso { points }) = &mut self.gesture {
                    if let Some(p) = pointer {
                        if points.last().is_none_or(|l| l.distance(p) >= 2.0) {
                            points.push(p);
                        }
                    }
                    if released || !down {
                        let points = std::mem::take(points);
                        self.gesture = None;
                        if points.len() >= 3 {
                            let shape = Shape::Polygon(points.iter().map(|p| to_px(*p)).collect());
                            let view =
                                self.projected(&target, view_proj, viewport_px, point_size_px);
                            out.push(PaintCommand::Shape {
                                indices: view.select(&shape, mode),
                                name: "lasso",
                            });
                        }
                    }
                }
            }
            Tool::Polygon => {
                let close = (double || enter) && self.polygon.len() >= 3;
                if close {
                    let shape = Shape::Polygon(self.polygon.iter().map(|p| to_px(*p)).collect());
                    self.polygon.clear();
                    let view = self.projected(&target, view_proj, viewport_px, point_size_px);
                    out.push(PaintCommand::Shape {
                        indices: view.select(&shape, mode),
                        name: "polygon",
                    });
                } else if response.clicked() {
                    if let Some(p) = inside {
                        self.polygon.push(p);
                    }
                }
            }
            Tool::Grow => {
                if response.clicked() {
                    if let Some(p) = inside {
                        let at = to_px(p);
                        let view = self.projected(&target, view_proj, viewport_px, point_size_px);
                        if let Some(seed) = view.pick(at, (point_size_px * 2.0).max(6.0)) {
                            out.push(PaintCommand::GrowFrom { seed });
                        }
                    }
                }
            }
            Tool::Segment => {
                let pick_radius = (point_size_px * 2.0).max(6.0);
                let shift = ui.input(|i| i.modifiers.shift);
                if pressed && inside.is_some() && response.hovered() {
                    let at = to_px(inside.unwrap_or_default());
                    let view = self.projected(&target, view_proj, viewport_px, point_size_px);
                    let picked = view.pick(at, pick_radius);
                    self.gesture = Some(Gesture::Segments { last: at });
                    if let Some(p) = picked {
                        out.push(PaintCommand::Segments {
                            points: vec![p],
                            grow_similar: shift,
                        });
                    }
                } else if let Some(Gesture::Segments { last }) = self
                    .gesture
                    .take_if(|g| matches!(g, Gesture::Segments { .. }))
                {
                    let mut last = last;
                    if let Some(at) = pointer.filter(|_| down).map(to_px) {
                        if at != last {
                            // Pick along the drag every few pixels, so a fast stroke skips none.
                            let view =
                                self.projected(&target, view_proj, viewport_px, point_size_px);
                            let steps =
                                ((at - last).length() / (pick_radius * 0.5)).ceil().max(1.0);
                            let mut points = Vec::new();
                            for k in 1..=steps as usize {
                                let q = last + (at - last) * (k as f32 / steps);
                                if let Some(p) = view.pick(q, pick_radius) {
                                    points.push(p);
                                }
                            }
                            points.dedup();
                            if !points.is_empty() {
                                out.push(PaintCommand::Segments {
                                    points,
                                    grow_similar: false,
                                });
                            }
                            last = at;
                        }
                    }
                    if released || !down {
                        out.push(PaintCommand::EndStroke);
                    } else {
                        self.gesture = Some(Gesture::Segments { last });
                    }
                } else if let Some(p) = inside.filter(|_| response.hovered()) {
                    let at = to_px(p);
                    let view = self.projected(&target, view_proj, viewport_px, point_size_px);
                    self.hover_point = view.pick(at, pick_radius);
                }
            }
        }
        out
    }

    /// Draw the tool outline (brush circle, rubber band, lasso path, polygon) over the view.
    pub fn draw_overlay(&self, painter: &egui::Painter, pointer: Option<Pos2>, colour: Color32) {
        let stroke = Stroke::new(1.5, colour);
        let shadow = Stroke::new(3.0, Color32::from_black_alpha(160));
        match (&self.gesture, self.settings.tool) {
            (Some(Gesture::Rect { start, current }), _) => {
                let r = egui::Rect::from_two_pos(*start, pointer.unwrap_or(*current));
                painter.rect_stroke(r, 0.0, shadow, egui::StrokeKind::Middle);
                painter.rect_stroke(r, 0.0, stroke, egui::StrokeKind::Middle);
            }
            (Some(Gesture::Lasso { points }), _) => {
                painter.add(egui::Shape::line(points.clone(), shadow));
                painter.add(egui::Shape::line(points.clone(), stroke));
            }
            (_, Tool::Polygon) if !self.polygon.is_empty() => {
                let mut pts = self.polygon.clone();
                if let Some(p) = pointer {
                    pts.push(p);
                }
                painter.add(egui::Shape::line(pts.clone(), shadow));
                painter.add(egui::Shape::line(pts, stroke));
                for p in &self.polygon {
                    painter.circle_filled(*p, 3.0, colour);
                }
            }
            _ => {}
        }
        if self.settings.tool == Tool::Brush {
            if let Some(p) = pointer {
                painter.circle_stroke(p, self.settings.brush_radius, shadow);
                painter.circle_stroke(p, self.settings.brush_radius, stroke);
            }
        }
    }
}
