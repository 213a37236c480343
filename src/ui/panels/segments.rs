//! The superpoints and planes panel of the selected layer: compute, level, colours, the planes
//! list and painting a plane with the active label.

use crate::ui::app::TourlabelApp;
use crate::ui::format::thousands;

impl TourlabelApp {
    /// The superpoints and planes of the selected layer: compute, level, colours, planes list.
    pub(crate) fn segments_panel(&mut self, ui: &mut egui::Ui) {
        use egui::RichText;
        ui.heading("Superpoints & planes");
        let up = self.viewports.camera.up.vector().to_array();
        let label = self.tools.label;
        let protect = self.tools.settings.protect_labelled;
        let table = self.session.table.clone();
        let Some(layer) = self.selected_layer_mut() else {
            ui.label("Select a layer.");
            return;
        };
        let mut start = false;
        let mut apply_plane = None;
        let seg = &mut layer.view.segments;
        if let Some(p) = seg.computing() {
            ui.horizontal(|ui| {
                // A fixed width: a bar that fills the row would push Cancel out and widen the panel.
                let width = (ui.available_width() - 70.0).max(60.0);
                ui.add(
                    egui::ProgressBar::new(p.fraction() as f32)
                        .desired_width(width)
                        .text(p.stage_text()),
                );
                if ui.button("Cancel").clicked() {
                    p.cancel();
                }
            });
        } else if let Some(sp) = seg.superpoints.clone() {
            let mut level = seg.level;
            ui.add(
                egui::Slider::new(&mut level, 0..=sp.levels().saturating_sub(1))
                    .text("level (coarser ->)"),
            );
            seg.set_level(level);
            ui.label(
                RichText::new(format!(
                    "{} segments at this level",
                    sp.segment_count(level)
                ))
                .small(),
            );
            if ui
                .checkbox(&mut seg.show_colors, "Show superpoints")
                .changed()
            {
                seg.colors_dirty = true;
            }
        } else if ui
            .button("Compute superpoints")
            .on_hover_text("Over-segment the cloud for the segment tool (key S)")
            .clicked()
        {
            start = true;
        }
        if let Some(s) = &seg.status {
            ui.label(RichText::new(s).small());
        }
        ui.separator();
        if let Some(p) = seg.detecting_planes() {
            ui.horizontal(|ui| {
                let width = (ui.available_width() - 70.0).max(60.0);
                ui.add(
                    egui::ProgressBar::new(p.fraction() as f32)
                        .desired_width(width)
                        .text("finding planes"),
                );
                if ui.button("Cancel").clicked() {
                    p.cancel();
                }
            });
        } else if ui
            .button("Find planes")
            .on_hover_text("Floor, walls, ceiling, table tops (RANSAC), largest first")
            .clicked()
        {
            let cloud = layer.cloud.clone();
            seg.detect_planes(&cloud, up);
        }
        seg.hovered_plane = None;
        if let Some(planes) = &seg.planes {
            let name = table.name(label);
            for (k, plane) in planes.iter().enumerate() {
                let row = ui.horizontal_wrapped(|ui| {
                    ui.label(format!(
                        "{} {}, {} points",
                        k + 1,
                        plane.orientation.name(),
                        thousands(plane.points.len())
                    ));
                    if ui
                        .small_button(format!("label {name}"))
                        .on_hover_text("Paint every point of this plane with the active label")
                        .clicked()
                    {
                        apply_plane = Some(k);
                    }
                });
                if row.response.contains_pointer() {
                    seg.hovered_plane = Some(k);
                }
            }
        }
        if let Some(problem) = &seg.problem {
            ui.label(
                RichText::new(problem)
                    .small()
                    .color(egui::Color32::from_rgb(230, 170, 90)),
            );
        }
        if let Some(k) = apply_plane {
            let points = seg
                .planes
                .as_ref()
                .and_then(|p| p.get(k))
                .map(|p| p.points.clone())
                .unwrap_or_default();
            let options = crate::annotate::PaintOptions {
                protect_labelled: protect,
                continue_stroke: false,
            };
            let mask = layer.labels.point_mask();
            let points: Vec<u32> = match &mask {
                Some(m) => points.into_iter().filter(|&i| m[i as usize]).collect(),
                None => points,
            };
            let r =
                layer
                    .labels
                    .paint(&points, label, options, &format!("plane {}", k + 1), &table);
            self.report("plane", r);
        }
        if start {
            self.ensure_superpoints();
        }
    }
}
