//! The selection panel: what is selected and the actions on it, and the region-grow preview
//! waiting to be applied.

use super::UiEvent;
use crate::ui::format::thousands;
use crate::ui::layer_view::Session;

/// The selection and region-grow preview of the selected layer (no state of its own).
#[derive(Debug, Default)]
pub struct SelectionPanel;

impl SelectionPanel {
    /// `label_name` is the name of the label the tools paint with.
    pub fn show(&mut self, ui: &mut egui::Ui, session: &Session, label_name: &str) -> Vec<UiEvent> {
        let mut events = Vec::new();
        let Some(layer) = session.selected_layer() else {
            return events;
        };
        if !layer.labels.selection.is_empty() {
            ui.separator();
            ui.label(format!(
                "{} points selected",
                thousands(layer.labels.selection.len())
            ));
            ui.horizontal(|ui| {
                if ui.button(format!("Fill with {label_name}")).clicked() {
                    events.push(UiEvent::FillSelection);
                }
                if ui.button("Erase").clicked() {
                    events.push(UiEvent::EraseSelection);
                }
                if ui.button("Clear").clicked() {
                    events.push(UiEvent::ClearSelection);
                }
            });
        }
        // The preview can hold millions of indices: only its length is read per frame.
        if let Some(n) = layer.labels.grow_preview.as_ref().map(Vec::len) {
            ui.separator();
            ui.label(format!("region grow: {} points", thousands(n)));
            ui.horizontal(|ui| {
                if ui.button(format!("Apply as {label_name}")).clicked() {
                    events.push(UiEvent::ApplyGrowPreview);
                }
                if ui.button("Select").clicked() {
                    events.push(UiEvent::SelectGrowPreview);
                }
                if ui.button("Discard").clicked() {
                    events.push(UiEvent::DiscardGrowPreview);
                }
            });
        }
        events
    }
}
