//! The layers panel: every open cloud and its label layers, which is shown and edited.

use egui::{Color32, RichText};

use super::UiEvent;
use crate::ui::format::{edits_text, thousands};
use crate::ui::layer_view::Session;
use crate::ui::loader::LoadJob;

/// The colour of unsaved state (the layer's `*` and its count).
const UNSAVED: Color32 = Color32::from_rgb(230, 170, 90);

/// Every open layer, the loads in progress and the messages (no state of its own).
#[derive(Debug, Default)]
pub struct LayersPanel;

impl LayersPanel {
    pub fn show(&mut self, ui: &mut egui::Ui, session: &Session, jobs: &[LoadJob]) -> Vec<UiEvent> {
        let mut events = Vec::new();
        ui.heading("Layers");
        for layer in &session.layers {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    let mut visible = layer.view.visible;
                    if ui
                        .checkbox(&mut visible, "")
                        .on_hover_text("visible")
                        .changed()
                    {
                        events.push(UiEvent::SetLayerVisible(layer.id, visible));
                    }
                    if ui
                        .selectable_label(
                            session.selected == Some(layer.id),
                            RichText::new(&layer.name).strong(),
                        )
                        .clicked()
                    {
                        events.push(UiEvent::SelectLayer(layer.id));
                    }
                    if layer.labels.has_unsaved_edits() {
                        ui.label(RichText::new("*").strong().color(UNSAVED))
                            .on_hover_text("unsaved edits");
                    }
                    if ui
                        .small_button("close")
                        .on_hover_text("close layer")
                        .clicked()
                    {
                        // The app asks first when the layer has unsaved edits.
                        events.push(UiEvent::CloseLayer(layer.id));
                    }
                });
                ui.label(format!("{} points", thousands(layer.cloud.len())));
                if let Some(rec) = &layer.reconstruction {
                    ui.label(format!(
                        "{} images, {} cameras",
                        rec.images.len(),
                        rec.cameras.len()
                    ));
                }
                let modes = layer.color_modes();
                let mut mode = layer.view.color_mode;
                egui::ComboBox::new(("colour", layer.id.0), "colours")
                    .selected_text(mode.name())
                    .show_ui(ui, |ui| {
                        for m in modes {
                            ui.selectable_value(&mut mode, m, m.name());
                        }
                    });
                if mode != layer.view.color_mode {
                    events.push(UiEvent::SetColorMode(layer.id, mode));
                }
                let l = &layer.labels;
                let n = l.unsaved_edits();
                let status = match (&l.save.sidecar, n) {
                    (None, 0) => "no unsaved edits (demo: not saved to a file)".to_string(),
                    (None, n) => format!(
                        "{} unsaved; Labels > Export keeps them (demo)",
                        edits_text(n)
                    ),
                    (Some(_), 0) => "labels saved".to_string(),
                    (Some(_), n) => {
                        format!("{} unsaved (autosaved to the journal)", edits_text(n))
                    }
                };
                if n == 0 {
                    ui.label(RichText::new(status).small());
                } else {
                    ui.label(RichText::new(status).color(UNSAVED));
                }
                if let Some(p) = &l.problem {
                    ui.colored_label(Color32::from_rgb(230, 90, 80), p);
                }
            });
        }
        if session.layers.is_empty() && jobs.is_empty() {
            ui.label(
                "No clouds loaded. File > Open, or drop PLY files or COLMAP model folders here.",
            );
        }
        for (i, job) in jobs.iter().enumerate() {
            ui.separator();
            ui.label(format!("Loading {}", job.source.name()));
            ui.label(RichText::new(job.progress.stage_text()).small());
            ui.horizontal(|ui| {
                ui.add(
                    egui::ProgressBar::new(job.progress.fraction() as f32)
                        .desired_width(150.0)
                        .show_percentage(),
                );
                if ui.button("Cancel").clicked() {
                    events.push(UiEvent::CancelLoad(i));
                }
            });
        }
        if !session.messages.is_empty() {
            ui.separator();
            for m in session.messages.iter().rev().take(6) {
                ui.label(
                    RichText::new(m)
                        .small()
                        .color(Color32::from_rgb(230, 170, 90)),
                );
            }
            if ui.small_button("dismiss").clicked() {
                events.push(UiEvent::DismissMessages);
            }
        }
        events
    }
}
