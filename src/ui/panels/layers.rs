//! The layers panel: every open cloud and its label layers, which is shown and edited.

use egui::{Color32, RichText};

use crate::ui::app::{edits_text, TourlabelApp};
use crate::ui::format::thousands;

/// The colour of unsaved state (the layer's `*` and its count).
const UNSAVED: Color32 = Color32::from_rgb(230, 170, 90);

impl TourlabelApp {
    pub(crate) fn layers_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Layers");
        let mut remove = None;
        for layer in &mut self.session.layers {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    ui.checkbox(&mut layer.view.visible, "").on_hover_text("visible");
                    if ui
                        .selectable_label(
                            self.session.selected == Some(layer.id),
                            RichText::new(&layer.name).strong(),
                        )
                        .clicked()
                    {
                        self.session.selected = Some(layer.id);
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
                        remove = Some(layer.id);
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
                egui::ComboBox::new(("colour", layer.id.0), "colours")
                    .selected_text(layer.view.color_mode.name())
                    .show_ui(ui, |ui| {
                        for m in modes {
                            ui.selectable_value(&mut layer.view.color_mode, m, m.name());
                        }
                    });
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
        if let Some(id) = remove {
            // Asks first when the layer has unsaved edits.
            self.request_close_layer(id);
        }
        if self.session.layers.is_empty() && self.loads.jobs.is_empty() {
            ui.label(
                "No clouds loaded. File > Open, or drop PLY files or COLMAP model folders here.",
            );
        }
        let mut cancel = Vec::new();
        for (i, job) in self.loads.jobs.iter().enumerate() {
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
                    cancel.push(i);
                }
            });
        }
        for i in cancel {
            self.loads.jobs[i].progress.cancel();
        }
        if !self.session.messages.is_empty() {
            ui.separator();
            for m in self.session.messages.iter().rev().take(6) {
                ui.label(
                    RichText::new(m)
                        .small()
                        .color(Color32::from_rgb(230, 170, 90)),
                );
            }
            if ui.small_button("dismiss").clicked() {
                self.session.messages.clear();
            }
        }
    }
}
