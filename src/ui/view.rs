//! The central 3D view: one, two or four viewports side by side (cameras linked or not), each
//! drawing layers through the wgpu bridge; camera input, painting input, hover picking, and the
//! overlays (tool outline, selection, region-grow preview).

use egui::{Color32, Pos2, Rect, Sense};
use glam::{Vec2 as GVec2, Vec3, Vec4};

use super::app::{HoverInfo, TourlabelApp};
use super::bridge::{LayerId, ViewCallback, ViewId};
use super::paint::{PaintCommand, PaintTarget, Tool, ToolAction};
use super::viewports::{split_rect, Pane};
use crate::annotate::PaintOptions;
use crate::labels::UNLABELED;
use crate::render::pick_point;
use crate::render::{CameraView, ColorMode, DrawSettings, NavigationMode, OrbitCamera, Palette};

/// Seconds after the last camera change during which frames draw the LOD subsample.
const MOTION_SECONDS: f64 = 0.25;
/// Most selected / previewed points drawn as overlay dots (a stride subsample beyond).
const MAX_OVERLAY_POINTS: usize = 20_000;

impl TourlabelApp {
    /// Show `count` viewports; side-by-side panes start on the selected layer's ground truth,
    /// prediction, error view and RGB.
    pub fn set_viewport_count(&mut self, count: usize) {
        let count = match count {
            0 | 1 => 1,
            2 | 3 => 2,
            _ => 4,
        };
        if count == self.viewports.count {
            return;
        }
        self.viewports.count = count;
        let layer = self.session.selected;
        let has_pred = self.selected_layer().is_some_and(|l| l.has_prediction());
        let modes = if has_pred {
            [
                ColorMode::Overlay,
                ColorMode::Label,
                ColorMode::Error,
                ColorMode::Rgb,
            ]
        } else {
            [
                ColorMode::Overlay,
                ColorMode::Rgb,
                ColorMode::GroundTruth,
                ColorMode::Rgb,
            ]
        };
        for (k, pane) in self.viewports.panes.iter_mut().enumerate() {
            *pane = if count == 1 {
                Pane::default()
            } else {
                Pane {
                    layer,
                    color_mode: Some(modes[k]),
                }
            };
        }
        for c in &mut self.viewports.cameras {
            *c = self.viewports.camera;
        }
    }

    /// Link or unlink the viewport cameras (unlinking starts every camera at the main one).
    pub fn set_cameras_linked(&mut self, linked: bool) {
        if !linked && self.viewports.linked {
            for c in &mut self.viewports.cameras {
                *c = self.viewports.camera;
            }
        }
        self.viewports.linked = linked;
    }

    fn camera_of(&self, k: usize) -> OrbitCamera {
        if self.viewports.linked || k == 0 {
            self.viewports.camera
        } else {
            self.viewports.cameras[k]
        }
    }

    fn camera_of_mut(&mut self, k: usize) -> &mut OrbitCamera {
        if self.viewports.linked || k == 0 {
            &mut self.viewports.camera
        } else {
            &mut self.viewports.cameras[k]
        }
    }

    /// The layers pane `k` draws, with their colour modes.
    fn pane_layers(&self, k: usize) -> Vec<(LayerId, ColorMode)> {
        let pane = if self.viewports.count == 1 {
            Pane::default()
        } else {
            self.viewports.panes[k]
        };
        self.session
            .layers
            .iter()
            .filter(|l| match pane.layer {
                Some(id) => l.id == id,
                None => l.view.visible,
            })
            .map(|l| {
                let mode = pane
                    .color_mode
                    .filter(|m| l.color_modes().contains(m))
                    .unwrap_or(l.view.color_mode);
                (l.id, mode)
            })
            .collect()
    }

    /// The central area: every viewport.
    pub(crate) fn views(&mut self, ui: &mut egui::Ui) {
        let full = ui.available_rect_before_wrap();
        ui.allocate_rect(full, Sense::hover());
        let rects = split_rect(full, self.viewports.count);
        for (k, rect) in rects.into_iter().enumerate() {
            self.viewport(ui, k, rect);
        }
    }

    fn handle_camera_input(
        &mut self,
        k: usize,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: Rect,
    ) -> bool {
        let painting = self.tools.is_painting_tool();
        let brush = self.tools.settings.tool == Tool::Brush;
        let busy = self.tools.busy();
        let size = GVec2::new(rect.width(), rect.height());
        let (drag, scroll, zoom, pointer, dt, keys, shift) = ui.input(|i| {
            let keys = [
                egui::Key::W,
                egui::Key::S,
                egui::Key::A,
                egui::Key::D,
                egui::Key::Q,
                egui::Key::E,
            ]
            .map(|k| i.key_down(k) && i.modifiers.is_none());
            (
                i.pointer.delta(),
                i.smooth_scroll_delta.y,
                i.zoom_delta(),
                i.pointer.hover_pos(),
                i.stable_dt.min(0.1),
                keys,
                i.modifiers.shift,
            )
        });
        let fit_key = ui.input(|i| i.key_pressed(egui::Key::F) && i.modifiers.is_none());
        let reset_key = ui.input(|i| i.key_pressed(egui::Key::R) && i.modifiers.is_none());
        let bounds = self.scene_bounds();
        let camera = self.camera_of_mut(k);
        let before = *camera;
        // With a painting tool the primary button paints: secondary rotates, middle pans.
        let (rotate_button, pan_ok) = if painting {
            (egui::PointerButton::Secondary, !busy)
        } else {
            (egui::PointerButton::Primary, true)
        };
        if !busy {
            if response.dragged_by(rotate_button) && !shift {
                camera.rotate(drag.x, drag.y);
            } else if pan_ok
                && (response.dragged_by(egui::PointerButton::Middle)
                    || (!painting && response.dragged_by(egui::PointerButton::Secondary))
                    || response.dragged_by(rotate_button))
            {
                camera.pan(drag.x, drag.y, size.y);
            }
        }
        if response.hovered() {
            if let Some(p) = pointer {
                let cursor = GVec2::new(p.x - rect.left(), p.y - rect.top());
                // The brush takes the plain wheel for its radius; Ctrl + wheel zooms.
                if !brush && scroll != 0.0 {
                    camera.zoom_at((-scroll * 0.002).exp(), cursor, size);
                }
                if zoom != 1.0 {
                    camera.zoom_at(1.0 / zoom, cursor, size);
                }
            }
        }
        if response.has_focus() || response.hovered() {
            let [w, s, a, d, q, e] = keys;
            let axis = |p: bool, n: bool| (p as i32 - n as i32) as f32;
            let (f, r, u) = (axis(w, s), axis(d, a), axis(e, q));
            if (f, r, u) != (0.0, 0.0, 0.0) && camera.mode == NavigationMode::Fly {
                camera.fly(f, r, u, dt);
            }
            if fit_key {
                if let Some(b) = bounds {
                    camera.fit(b, size.x / size.y.max(1.0));
                }
            }
            if reset_key {
                camera.reset();
            }
        }
        *camera != before
    }

    fn viewport(&mut self, ui: &mut egui::Ui, k: usize, rect: Rect) {
        let response = ui.interact(
            rect,
            egui::Id::unique(("viewport", k)),
            Sense::click_and_drag(),
        );
        if response.clicked() {
            response.request_focus();
        }
        let now = ui.input(|i| i.time);
        if self.handle_camera_input(k, ui, &response, rect) {
            self.viewports.moving_until = now + MOTION_SECONDS;
        }
        let moving = now < self.viewports.moving_until;
        if moving {
            ui.ctx().request_repaint();
        }
        let ppp = ui.ctx().pixels_per_point();
        let size_px = [
            (rect.width() * ppp).round().max(1.0) as u32,
            (rect.height() * ppp).round().max(1.0) as u32,
        ];
        let bounds = self.scene_bounds();
        let camera = self.camera_of(k);
        let view = camera.view(size_px[0], size_px[1], bounds);
        let point_size = self.settings.point_size * ppp;
        let drawn = self.pane_layers(k);

        // Painting: only on the selected layer, in a pane that draws it.
        let painted_here = self
            .session
            .selected
            .filter(|id| drawn.iter().any(|(l, _)| l == id));
        let hovered_here = response.hovered() || self.tools.busy_in(k);
        if self.tools.is_painting_tool() && hovered_here {
            self.paint_input(
                ui,
                &response,
                k,
                rect,
                ppp,
                &view,
                size_px,
                point_size,
                painted_here,
            );
        }

        let max_points = moving.then_some(self.settings.motion_points);
        let highlight = self.viewports.highlight.unwrap_or(0);
        let layers: Vec<(LayerId, DrawSettings)> = drawn
            .iter()
            .map(|&(id, color_mode)| {
                (
                    id,
                    DrawSettings {
                        color_mode,
                        point_size,
                        max_points,
                        highlight,
                    },
                )
            })
            .collect();
        let line_layers = if self.settings.show_cameras {
            self.session
                .layers
                .iter()
                .filter(|l| l.reconstruction.is_some() && drawn.iter().any(|(id, _)| *id == l.id))
                .map(|l| l.id)
                .collect()
        } else {
            Vec::new()
        };
        let hidden: Vec<u32> = self
            .selected_layer()
            .map(|l| {
                (0..=self.session.table.max_id())
                    .filter(|&id| !l.labels.visibility.is_visible(id))
                    .collect()
            })
            .unwrap_or_default();
        let callback = ViewCallback {
            view_id: ViewId(k as u32),
            view_proj: view.view_proj(),
            size_px,
            layers,
            line_layers,
            palette: Palette::from_scheme(
                &self.session.table,
                self.settings.label_colours,
                &hidden,
            ),
            background: [0.06, 0.06, 0.08, 1.0],
        };
        let painter = ui.painter_at(rect);
        painter.add(egui_wgpu::Callback::new_paint_callback(rect, callback));
        if self.session.layers.is_empty() {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                if self.is_loading() {
                    "Loading..."
                } else {
                    "Open a cloud (PLY, LAS/LAZ, PCD, E57), a COLMAP model or a tour: File > Open, or drop it here"
                },
                egui::FontId::proportional(18.0),
                Color32::GRAY,
            );
        }
        if painted_here.is_some() {
            self.draw_selection_overlay(&painter, rect, ppp, &view);
        }
        if response.hovered() || self.tools.busy_in(k) {
            let colour = self.label_color(self.tools.label);
            let colour = match self.tools.settings.action {
                ToolAction::Paint => super::format::color32(colour),
                ToolAction::Erase => Color32::WHITE,
                ToolAction::Select => Color32::from_rgb(255, 230, 80),
            };
            self.tools
                .draw_overlay(&painter, response.hover_pos(), colour);
        }
        if self.viewports.count > 1 {
            self.pane_header(ui, k, rect);
        }
        if !self.tools.is_painting_tool() || !response.hovered() {
            self.update_hover(ui, &response, rect, &view, point_size, moving, &drawn);
        } else {
            self.viewports.hover = None;
        }
        // pipeline panels: a click (no drag) on a point shows its vote provenance
        if let Some((source, index)) = self
            .viewports
            .hover
            .as_ref()
            .filter(|_| response.clicked())
            .and_then(|h| {
                let layer = self.session.layers.iter().find(|l| l.id == h.layer)?;
                Some((layer.view.source.clone(), h.pick.index))
            })
        {
            self.panels.pipeline.point_clicked(&source, index);
        }
        if response.hovered() {
            if let Some(h) = self.viewports.hover.clone() {
                response.on_hover_ui_at_pointer(|ui| self.hover_tooltip(ui, &h));
            }
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn paint_input(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        k: usize,
        rect: Rect,
        ppp: f32,
        view: &CameraView,
        size_px: [u32; 2],
        point_size: f32,
        painted_here: Option<LayerId>,
    ) {
        let layer = painted_here.and_then(|id| self.session.layers.iter().find(|l| l.id == id));
        let mask = || layer.and_then(|l| l.labels.point_mask());
        let target = layer.map(|l| PaintTarget {
            layer_key: l.id.0,
            positions: &l.cloud.positions,
            mask: &mask,
            mask_generation: l.labels.visibility_generation,
        });
        let commands = self.tools.handle_input(
            ui,
            response,
            rect,
            ppp,
            view.view_proj(),
            size_px,
            point_size,
            target,
            k,
        );
        if !commands.is_empty() {
            let remove = ui.input(|i| i.modifiers.command);
            self.apply_paint_commands(commands, remove);
        }
    }

    /// Apply what the tools produced to the selected layer.
    pub fn apply_paint_commands(
        &mut self,
        commands: Vec<PaintCommand>,
        remove_from_selection: bool,
    ) {
        let table = self.session.table.clone();
        let settings = self.tools.settings.clone();
        let label = self.tools.label;
        let scene_radius = self.scene_bounds().map_or(1.0, |b| b.radius());
        let Some(id) = self.session.selected else {
            return;
        };
        let Some(layer) = self.session.layers.iter_mut().find(|l| l.id == id) else {
            return;
        };
        let mut problems = Vec::new();
        for cmd in commands {
            let (indices, continue_stroke, name) = match cmd {
                PaintCommand::EndStroke => {
                    layer.labels.end_stroke();
                    continue;
                }
                PaintCommand::GrowFrom { seed } => {
                    let mask = layer.labels.point_mask();
                    match layer.grow_region(
                        seed,
                        &settings.grow_params(scene_radius),
                        mask.as_deref(),
                    ) {
                        Ok(region) => layer.labels.grow_preview = Some(region),
                        Err(e) => problems.push(e),
                    }
                    continue;
                }
                PaintCommand::Segments {
                    points,
                    grow_similar,
                } => match segment_points(layer, &points, grow_similar, &settings, scene_radius) {
                    Ok(indices) => (indices, true, "segment"),
                    Err(e) => {
                        problems.push(e);
                        continue;
                    }
                },
                PaintCommand::Stroke { indices } => (indices, true, "brush"),
                PaintCommand::Shape { indices, name } => (indices, false, name),
            };
            let options = PaintOptions {
                protect_labelled: settings.protect_labelled,
                continue_stroke,
            };
            let result = match settings.action {
                ToolAction::Paint => layer.labels.paint(&indices, label, options, name, &table),
                ToolAction::Erase => layer.labels.paint(
                    &indices,
                    UNLABELED,
                    PaintOptions {
                        protect_labelled: false,
                        continue_stroke,
                    },
                    &format!("erase ({name})"),
                    &table,
                ),
                ToolAction::Select => {
                    layer.labels.select(&indices, remove_from_selection);
                    Ok(0)
                }
            };
            if let Err(e) = result {
                problems.push(format!("{}: {e}", layer.name));
            }
        }
        self.session.messages.extend(problems);
    }

    /// Dots over the selected and region-grown points of the selected layer.
    fn draw_selection_overlay(
        &self,
        painter: &egui::Painter,
        rect: Rect,
        ppp: f32,
        view: &CameraView,
    ) {
        let Some(layer) = self.selected_layer() else {
            return;
        };
        let vp = view.view_proj();
        let (w, h) = (view.intrinsics.width as f32, view.intrinsics.height as f32);
        let dots = |indices: &[u32], colour: Color32| {
            let stride = indices.len().div_ceil(MAX_OVERLAY_POINTS).max(1);
            for &i in indices.iter().step_by(stride) {
                let Some(p) = layer.cloud.positions.get(i as usize) else {
                    continue;
                };
                let c = vp * Vec4::from((Vec3::from(*p), 1.0));
                if c.w <= 0.0 {
                    continue;
                }
                let (x, y) = (c.x / c.w, c.y / c.w);
                if !(-1.0..=1.0).contains(&x) || !(-1.0..=1.0).contains(&y) {
                    continue;
                }
                let px = Pos2::new(
                    rect.left() + (x + 1.0) * 0.5 * w / ppp,
                    rect.top() + (1.0 - y) * 0.5 * h / ppp,
                );
                painter.circle_filled(px, 1.5, colour);
            }
        };
        dots(&layer.labels.selection, Color32::from_rgb(255, 230, 80));
        if let Some(preview) = layer.view.segments.preview_points(self.tools.hover_point) {
            dots(&preview, Color32::from_rgb(255, 255, 255));
        }
        if let Some(g) = &layer.labels.grow_preview {
            dots(g, Color32::from_rgb(80, 230, 255));
        }
    }

    /// Layer and colour-mode pickers at the top of a side-by-side pane.
    fn pane_header(&mut self, ui: &mut egui::Ui, k: usize, rect: Rect) {
        let header = Rect::from_min_size(
            rect.min + egui::vec2(4.0, 4.0),
            egui::vec2(rect.width() - 8.0, 22.0),
        );
        let names: Vec<(LayerId, String)> = self
            .session
            .layers
            .iter()
            .map(|l| (l.id, l.name.clone()))
            .collect();
        let modes: Vec<ColorMode> = self.viewports.panes[k]
            .layer
            .and_then(|id| self.session.layers.iter().find(|l| l.id == id))
            .map(|l| l.color_modes())
            .unwrap_or_else(|| ColorMode::ALL.to_vec());
        let pane = &mut self.viewports.panes[k];
        ui.scope_builder(egui::UiBuilder::new().max_rect(header), |ui| {
            ui.horizontal(|ui| {
                let layer_name = pane
                    .layer
                    .and_then(|id| names.iter().find(|n| n.0 == id))
                    .map_or("all layers".to_string(), |n| n.1.clone());
                egui::ComboBox::new(("pane layer", k), "")
                    .selected_text(layer_name)
                    .show_ui(ui, |ui| {
                        ui.selectable_value(&mut pane.layer, None, "all layers");
                        for (id, name) in &names {
                            ui.selectable_value(&mut pane.layer, Some(*id), name);
                        }
                    });
                egui::ComboBox::new(("pane mode", k), "")
                    .selected_text(pane.color_mode.map_or("layer's own", |m| m.name()))
                    .show_ui(ui, |ui| {
                        ui.selectable_value(&mut pane.color_mode, None, "layer's own");
                        for m in modes {
                            ui.selectable_value(&mut pane.color_mode, Some(m), m.name());
                        }
                    });
            });
        });
    }

    #[allow(clippy::too_many_arguments)]
    fn update_hover(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: Rect,
        view: &CameraView,
        point_size: f32,
        moving: bool,
        drawn: &[(LayerId, ColorMode)],
    ) {
        if !response.hovered() {
            return;
        }
        let Some(pos) = response
            .hover_pos()
            .filter(|_| !moving && !response.dragged())
        else {
            self.viewports.hover = None;
            self.viewports.last_hover_query = None;
            return;
        };
        let ppp = ui.ctx().pixels_per_point();
        let cursor = GVec2::new((pos.x - rect.left()) * ppp, (pos.y - rect.top()) * ppp);
        let key = (cursor, view.view_proj());
        if self.viewports.last_hover_query == Some(key) {
            return;
        }
        self.viewports.last_hover_query = Some(key);
        self.viewports.hover = self
            .session
            .layers
            .iter()
            .filter(|l| drawn.iter().any(|(id, _)| *id == l.id))
            .filter_map(|l| {
                let mask = l.labels.point_mask();
                pick_point(&l.cloud.positions, view, cursor, point_size, |i| {
                    mask.as_ref().is_none_or(|m| m[i])
                })
                .map(|p| HoverInfo {
                    layer: l.id,
                    pick: p,
                })
            })
            .min_by(|a, b| a.pick.depth.total_cmp(&b.pick.depth));
    }

    fn hover_tooltip(&self, ui: &mut egui::Ui, h: &HoverInfo) {
        let Some(layer) = self.session.layers.iter().find(|l| l.id == h.layer) else {
            return;
        };
        let i = h.pick.index;
        let p = layer.cloud.positions[i];
        let c = layer.cloud.colors.get(i).copied().unwrap_or([0; 3]);
        ui.label(egui::RichText::new(format!("{} - point {}", layer.name, i)).strong());
        if let Some(id) = layer.cloud.point_ids.as_ref().and_then(|ids| ids.get(i)) {
            ui.label(format!("point3D id {}", id.0));
        }
        ui.label(format!("xyz {:.3}, {:.3}, {:.3}", p[0], p[1], p[2]));
        ui.horizontal(|ui| {
            let (rect, _) = ui.allocate_exact_size(egui::Vec2::splat(12.0), Sense::hover());
            ui.painter()
                .rect_filled(rect, 2.0, super::format::color32(c));
            ui.label(format!("rgb {} {} {}", c[0], c[1], c[2]));
        });
        if let Some(l) = layer.labels.layers.prediction().and_then(|v| v.get(i)) {
            ui.label(format!("predicted: {}", self.session.table.name(*l)));
        }
        if let Some(l) = layer.labels.layers.ground_truth().get(i) {
            ui.label(format!("ground truth: {}", self.session.table.name(*l)));
        }
    }
}

/// The points the segment tool paints for `points` (picked under the cursor): their whole
/// superpoints at the current level, with `grow_similar` also the segments that a colour region
/// grow from the first point covers at least half of; hidden labels are left out.
fn segment_points(
    layer: &mut crate::ui::app::Layer,
    points: &[u32],
    grow_similar: bool,
    settings: &super::paint::ToolSettings,
    scene_radius: f32,
) -> Result<Vec<u32>, String> {
    let (Some(sp), Some(members)) = (
        layer.view.segments.superpoints.clone(),
        layer.view.segments.members(),
    ) else {
        let (cloud, file) = (layer.cloud.clone(), layer.cloud_file());
        layer.view.segments.ensure(&cloud, file);
        return Err(format!(
            "{}: the superpoints are still being computed; the segment tool paints once they are ready",
            layer.name
        ));
    };
    let level = layer.view.segments.level;
    let mut segments: Vec<u32> = points
        .iter()
        .filter_map(|&p| sp.segment_of(level, p as usize))
        .collect();
    if let (true, Some(&seed)) = (grow_similar, points.first()) {
        let region = layer.grow_region(seed, &settings.grow_params(scene_radius), None)?;
        segments.extend(crate::annotate::superpoints::segments_covered(
            &sp, level, &members, &region, 0.5,
        ));
    }
    segments.sort_unstable();
    segments.dedup();
    let mask = layer.labels.point_mask();
    Ok(segments
        .iter()
        .flat_map(|&s| members.points(s).iter().copied())
        .filter(|&i| mask.as_ref().is_none_or(|m| m[i as usize]))
        .collect())
}
