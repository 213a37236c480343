//! The journal recovery window: offered on start when a layer has unsaved journaled edits.

use egui::RichText;

use super::UiEvent;
use crate::ui::layer_view::Session;

/// One window per layer whose journal holds edits of an earlier session (no state of its own).
#[derive(Debug, Default)]
pub struct RecoveryWindow;

impl RecoveryWindow {
    pub fn show(&mut self, ctx: &egui::Context, session: &Session) -> Vec<UiEvent> {
        let mut events = Vec::new();
        for layer in &session.layers {
            let Some(offer) = &layer.labels.recovery else {
                continue;
            };
            egui::Window::new(format!("Recover unsaved edits of {}", layer.name))
                .id(egui::Id::unique(("recovery", layer.id.0)))
                .collapsible(false)
                .show(ctx, |ui| {
                    ui.label(format!(
                        "The autosave journal {} holds {} edits that were never saved.",
                        offer.journal.display(),
                        offer.edits
                    ));
                    if let Some(w) = &offer.warning {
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
                            events.push(UiEvent::AcceptRecovery(layer.id));
                        }
                        if ui
                            .button("Discard")
                            .on_hover_text("the journal is kept as .discarded")
                            .clicked()
                        {
                            events.push(UiEvent::DiscardRecovery(layer.id));
                        }
                    });
                });
        }
        events
    }
}
