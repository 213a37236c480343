//! The label palette: search, number keys, point counts, hide / show / isolate per label; the
//! selection and live IoU panels sit below it.

use egui::RichText;

use super::{chip, key_hint, UiEvent};
use crate::labels::{LabelId, UNLABELED};
use crate::ui::format::thousands;
use crate::ui::layer_view::Session;

/// The label palette of the selected layer, with its search text.
#[derive(Debug, Default)]
pub struct LabelPalette {
    /// Only labels whose name holds this (any case) are listed.
    pub search: String,
}

impl LabelPalette {
    /// `active` is the label the tools paint with; `scheme` how the viewer colours labels.
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        session: &Session,
        active: LabelId,
        scheme: crate::labels::ColourScheme,
    ) -> Vec<UiEvent> {
        let mut events = Vec::new();
        ui.heading("Labels");
        let table = &session.table;
        let search = self.search.to_lowercase();
        let Some(layer) = session.selected_layer() else {
            ui.label("Select a layer.");
            return events;
        };
        ui.label(RichText::new(&layer.name).weak());
        let gt_counts = layer.ground_truth_counts();
        let pred_counts = layer.prediction_counts.clone();
        let has_pred = layer.has_prediction();
        let mut visibility = layer.labels.visibility.clone();
        ui.horizontal(|ui| {
            let label = ui.label("Search");
            ui.add(egui::TextEdit::singleline(&mut self.search).desired_width(120.0))
                .labelled_by(label.id);
        });
        let mut picked = None;
        let mut isolate = None;
        egui::Grid::new("palette")
            .striped(true)
            .num_columns(6)
            .show(ui, |ui| {
                ui.label("");
                ui.label("key");
                ui.label("label");
                ui.label("truth");
                ui.label(if has_pred { "predicted" } else { "" });
                ui.label("");
                ui.end_row();
                let mut objects = 0usize;
                for l in table.labels() {
                    let key = if table.is_scored(l.id) {
                        objects += 1;
                        key_hint(objects - 1)
                    } else if Some(l.id) == table.background() {
                        Some("`")
                    } else {
                        None
                    };
                    if !search.is_empty() && !l.name.to_lowercase().contains(&search) {
                        continue;
                    }
                    if chip(ui, scheme.color(table, l.id), 14.0).clicked() && l.id != UNLABELED {
                        picked = Some(l.id);
                    }
                    ui.label(RichText::new(key.unwrap_or("")).monospace().weak());
                    let name = if l.id == active {
                        RichText::new(&l.name).strong().underline()
                    } else {
                        RichText::new(&l.name)
                    };
                    let hover = if l.background {
                        "paint with this label: known to be none of the labels (wall, floor, ...); \
                         a label predicted here is a false positive"
                    } else {
                        "paint with this label"
                    };
                    if ui
                        .selectable_label(l.id == active, name)
                        .on_hover_text(hover)
                        .clicked()
                        && l.id != UNLABELED
                    {
                        picked = Some(l.id);
                    }
                    ui.label(thousands(
                        gt_counts.get(l.id as usize).copied().unwrap_or(0) as usize,
                    ));
                    ui.label(if has_pred {
                        thousands(pred_counts.get(l.id as usize).copied().unwrap_or(0))
                    } else {
                        String::new()
                    });
                    ui.horizontal(|ui| {
                        let visible = visibility.is_visible(l.id);
                        if ui
                            .small_button(if visible { "hide" } else { "show" })
                            .clicked()
                        {
                            visibility.set_visible(l.id, !visible);
                        }
                        if ui
                            .small_button("only")
                            .on_hover_text("isolate: hide every other label")
                            .clicked()
                        {
                            isolate = Some(l.id);
                        }
                    });
                    ui.end_row();
                }
            });
        if ui.small_button("show all labels").clicked() {
            visibility.show_all();
        }
        if let Some(id) = isolate {
            visibility.isolate(&[id], table.max_id());
        }
        if let Some(id) = picked {
            events.push(UiEvent::PickLabel(id));
        }
        if visibility != layer.labels.visibility {
            events.push(UiEvent::SetVisibility(layer.id, visibility));
        }
        events
    }
}
