//! The undo history panel: the operations of the edited layer, to undo or redo up to one.

use egui::RichText;

use super::UiEvent;
use crate::ui::format::thousands;
use crate::ui::layer_view::Session;

/// The undo history of the selected layer (no state of its own).
#[derive(Debug, Default)]
pub struct HistoryPanel;

impl HistoryPanel {
    pub fn show(&mut self, ui: &mut egui::Ui, session: &Session) -> Vec<UiEvent> {
        let mut events = Vec::new();
        ui.heading("History");
        let Some(layer) = session.selected_layer() else {
            ui.label("Select a layer.");
            return events;
        };
        let history = &layer.labels.history;
        let entries = history.entries();
        ui.horizontal(|ui| {
            if ui
                .add_enabled(history.can_undo(), egui::Button::new("Undo"))
                .clicked()
            {
                events.push(UiEvent::Undo);
            }
            if ui
                .add_enabled(history.can_redo(), egui::Button::new("Redo"))
                .clicked()
            {
                events.push(UiEvent::Redo);
            }
            ui.label(RichText::new(format!("{} KiB", history.memory_bytes() / 1024)).small());
        });
        if ui
            .selectable_label(entries.iter().all(|e| !e.applied), "(start)")
            .clicked()
        {
            events.push(UiEvent::GoToHistory(0));
        }
        for (k, e) in entries.iter().enumerate().rev().take(50).rev() {
            let text = format!("{} - {} points", e.name, thousands(e.point_count));
            let text = if e.applied {
                RichText::new(text)
            } else {
                RichText::new(text).weak().italics()
            };
            if ui.selectable_label(false, text).clicked() {
                events.push(UiEvent::GoToHistory(k + 1));
            }
        }
        events
    }
}
