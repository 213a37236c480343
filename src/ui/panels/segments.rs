//! The superpoints and planes panel of the selected layer: compute, level, colours, the planes
//! list and painting a plane with the active label.

use egui::RichText;

use super::UiEvent;
use crate::labels::LabelId;
use crate::ui::format::thousands;
use crate::ui::layer_view::Session;

/// The superpoints and planes of the selected layer (no state of its own; a running job's
/// Cancel goes straight to its shared progress flag).
#[derive(Debug, Default)]
pub struct SegmentsPanel;

impl SegmentsPanel {
    /// `label` is the label the tools paint with.
    pub fn show(&mut self, ui: &mut egui::Ui, session: &Session, label: LabelId) -> Vec<UiEvent> {
        let mut events = Vec::new();
        ui.heading("Superpoints & planes");
        let table = &session.table;
        let Some(layer) = session.selected_layer() else {
            ui.label("Select a layer.");
            return events;
        };
        let seg = &layer.view.segments;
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
            if level != seg.level {
                events.push(UiEvent::SetSegmentLevel(level));
            }
            ui.label(
                RichText::new(format!(
                    "{} segments at this level",
                    sp.segment_count(level)
                ))
                .small(),
            );
            let mut show = seg.show_colors;
            if ui.checkbox(&mut show, "Show superpoints").changed() {
                events.push(UiEvent::ShowSegmentColors(show));
            }
        } else if ui
            .button("Compute superpoints")
            .on_hover_text("Over-segment the cloud for the segment tool (key S)")
            .clicked()
        {
            events.push(UiEvent::ComputeSuperpoints);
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
            events.push(UiEvent::FindPlanes);
        }
        let mut hovered = None;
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
                        events.push(UiEvent::PaintPlane(k));
                    }
                });
                if row.response.contains_pointer() {
                    hovered = Some(k);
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
        if hovered != seg.hovered_plane {
            events.push(UiEvent::HoverPlane(hovered));
        }
        events
    }
}
