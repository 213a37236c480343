//! The journal recovery window: offered on start when a layer has unsaved journaled edits.

use egui::RichText;

use crate::ui::app::TourlabelApp;

impl TourlabelApp {
    pub(crate) fn recovery_window(&mut self, ctx: &egui::Context) {
        let table = self.session.table.clone();
        let mut results = Vec::new();
        for layer in &mut self.session.layers {
            // Not the offer itself: it holds the replayed labels of the whole cloud.
            let Some((journal, edits, warning)) = layer
                .labels
                .recovery
                .as_ref()
                .map(|o| (o.journal.clone(), o.edits, o.warning.clone()))
            else {
                continue;
            };
            egui::Window::new(format!("Recover unsaved edits of {}", layer.name))
                .id(egui::Id::unique(("recovery", layer.id.0)))
                .collapsible(false)
                .show(ctx, |ui| {
                    ui.label(format!(
                        "The autosave journal {} holds {} edits that were never saved.",
                        journal.display(),
                        edits
                    ));
                    if let Some(w) = &warning {
                        ui.label(RichText::new(w).small());
                    }
                    ui.horizontal(|ui| {
                        let recover = ui.button("Recover them");
                        // The offer takes the keyboard once: Enter (or Space) recovers.
                        let asked = egui::Id::unique(("recovery focus", layer.id.0));
                        if !ui.data(|d| d.get_temp::<bool>(asked).unwrap_or(false)) {
                            ui.data_mut(|d| d.insert_temp(asked, true));
                            recover.request_focus();
                        }
                        if recover.clicked() {
                            results.push(layer.labels.accept_recovery(&table));
                        }
                        if ui
                            .button("Discard")
                            .on_hover_text("the journal is kept as .discarded")
                            .clicked()
                        {
                            results.push(layer.labels.discard_recovery());
                        }
                    });
                });
        }
        for r in results {
            self.report("recovery", r);
        }
    }
}
