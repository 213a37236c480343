//! The selection panel: what is selected and the actions on it.

use crate::labels::UNLABELED;
use crate::ui::app::TourlabelApp;
use crate::ui::format::thousands;

impl TourlabelApp {
    pub(crate) fn selection_panel(&mut self, ui: &mut egui::Ui) {
        let table = self.session.table.clone();
        let label = self.tools.label;
        let fill = crate::annotate::PaintOptions {
            protect_labelled: self.tools.settings.protect_labelled,
            continue_stroke: false,
        };
        let label_name = table.name(label);
        let Some(layer) = self.selected_layer_mut() else {
            return;
        };
        let mut result = None;
        if !layer.labels.selection.is_empty() {
            ui.separator();
            ui.label(format!(
                "{} points selected",
                thousands(layer.labels.selection.len())
            ));
            ui.horizontal(|ui| {
                if ui.button(format!("Fill with {label_name}")).clicked() {
                    let sel = std::mem::take(&mut layer.labels.selection);
                    result = Some(
                        layer
                            .labels
                            .paint(&sel, label, fill, "fill selection", &table),
                    );
                }
                if ui.button("Erase").clicked() {
                    let sel = std::mem::take(&mut layer.labels.selection);
                    result = Some(layer.labels.paint(
                        &sel,
                        UNLABELED,
                        Default::default(),
                        "erase selection",
                        &table,
                    ));
                }
                if ui.button("Clear").clicked() {
                    layer.labels.selection.clear();
                }
            });
        }
        // The preview can hold millions of indices: only its length is read per frame.
        if let Some(n) = layer.labels.grow_preview.as_ref().map(Vec::len) {
            ui.separator();
            ui.label(format!("region grow: {} points", thousands(n)));
            ui.horizontal(|ui| {
                if ui.button(format!("Apply as {label_name}")).clicked() {
                    let region = layer.labels.grow_preview.take().unwrap_or_default();
                    result = Some(
                        layer
                            .labels
                            .paint(&region, label, fill, "region grow", &table),
                    );
                }
                if ui.button("Select").clicked() {
                    let region = layer.labels.grow_preview.take().unwrap_or_default();
                    layer.labels.select(&region, false);
                }
                if ui.button("Discard").clicked() {
                    layer.labels.grow_preview = None;
                }
            });
        }
        if let Some(r) = result {
            self.report("fill", r);
        }
    }
}
