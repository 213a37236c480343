//! The undo history panel: the operations of the edited layer, to undo or redo up to one.

use egui::RichText;

use crate::ui::app::{thousands, TourlabelApp};

impl TourlabelApp {
    pub(crate) fn history_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("History");
        let table = self.session.table.clone();
        let Some(layer) = self.selected_layer_mut() else {
            ui.label("Select a layer.");
            return;
        };
        let entries = layer.labels.history.entries();
        let mut go_to = None;
        let mut undo = false;
        let mut redo = false;
        ui.horizontal(|ui| {
            undo = ui
                .add_enabled(layer.labels.history.can_undo(), egui::Button::new("Undo"))
                .clicked();
            redo = ui
                .add_enabled(layer.labels.history.can_redo(), egui::Button::new("Redo"))
                .clicked();
            ui.label(
                RichText::new(format!(
                    "{} KiB",
                    layer.labels.history.memory_bytes() / 1024
                ))
                .small(),
            );
        });
        if ui
            .selectable_label(entries.iter().all(|e| !e.applied), "(start)")
            .clicked()
        {
            go_to = Some(0);
        }
        for (k, e) in entries.iter().enumerate().rev().take(50).rev() {
            let text = format!("{} - {} points", e.name, thousands(e.point_count));
            let text = if e.applied {
                RichText::new(text)
            } else {
                RichText::new(text).weak().italics()
            };
            if ui.selectable_label(false, text).clicked() {
                go_to = Some(k + 1);
            }
        }
        if undo {
            layer.labels.undo(&table);
        }
        if redo {
            layer.labels.redo(&table);
        }
        if let Some(n) = go_to {
            layer.labels.go_to(n, &table);
        }
        if undo || redo || go_to.is_some() {
            self.tools.invalidate();
        }
    }
}
