//! The live IoU panel: per-class IoU of every layer against the ground truth, the rules it is
//! scored with and the class highlighted in the error view.

use egui::{Color32, RichText};

use super::{chip, UiEvent};
use crate::eval::Unpainted;
use crate::labels::LabelId;
use crate::ui::format::thousands;
use crate::ui::layer_view::Session;

/// The live IoU of the selected layer (no state of its own).
#[derive(Debug, Default)]
pub struct IouPanel;

impl IouPanel {
    /// `highlight` is the class the error view highlights.
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        session: &Session,
        highlight: Option<LabelId>,
        scheme: crate::labels::ColourScheme,
    ) -> Vec<UiEvent> {
        let mut events = Vec::new();
        ui.heading("IoU (live)");
        let Some(layer) = session.selected_layer() else {
            return events;
        };
        let Some(scores) = &layer.labels.scores else {
            ui.label("Needs a prediction on this layer (a method's result, or Labels > Import prediction).");
            return events;
        };
        let labelled: u64 = layer.ground_truth_counts().iter().skip(1).sum();
        let n = layer.cloud.len().max(1);
        ui.label(
            RichText::new(format!(
                "prediction vs ground truth, TP / (TP + FP + FN); ground truth covers {} of {} points ({:.1} %)",
                thousands(labelled as usize),
                thousands(n),
                100.0 * labelled as f64 / n as f64
            ))
            .small(),
        );
        let mut unpainted_background = session.iou_rules().unpainted == Unpainted::Background;
        let toggled = ui
            .checkbox(&mut unpainted_background, "unpainted = background")
            .on_hover_text(
                "count every unpainted point as background: a label predicted there is a false \
                 positive (for a ground truth that paints objects only)",
            )
            .changed();
        if let Some(rule) = scores.rule_line() {
            ui.label(RichText::new(rule).small().weak());
        }
        if scores.no_background_warning().is_some() {
            ui.label(
                RichText::new(
                    "ground truth has no background points: labels predicted on unpainted \
                     points are not counted (paint background, or tick unpainted = background)",
                )
                .small()
                .color(Color32::from_rgb(220, 160, 60)),
            );
        }
        let mut clicked = None;
        egui::Grid::new("iou")
            .striped(true)
            .num_columns(3)
            .show(ui, |ui| {
                for c in &scores.classes {
                    chip(ui, scheme.color(&session.table, c.id), 12.0);
                    let name = if highlight == Some(c.id) {
                        RichText::new(&c.name).strong().underline()
                    } else {
                        RichText::new(&c.name)
                    };
                    if ui
                        .selectable_label(highlight == Some(c.id), name)
                        .on_hover_text(format!(
                            "TP {} FP {} FN {} - click to highlight its errors",
                            c.tp, c.fp, c.fn_
                        ))
                        .clicked()
                    {
                        clicked = Some(c.id);
                    }
                    match c.iou {
                        Some(x) => ui.add(
                            egui::ProgressBar::new(x as f32)
                                .desired_width(110.0)
                                .text(format!("{:.1} %", 100.0 * x)),
                        ),
                        None => ui.label("-"),
                    };
                    ui.end_row();
                }
            });
        match scores.miou {
            Some(m) => ui.label(RichText::new(format!("mIoU {:.1} %", 100.0 * m)).strong()),
            None => ui.label("mIoU -"),
        };
        ui.label(match scores.miou_scannet {
            Some(m) => format!("mIoU ScanNet rule (background ignored) {:.1} %", 100.0 * m),
            None => "mIoU ScanNet rule -".to_string(),
        });
        match scores.accuracy {
            Some(a) => ui.label(format!("accuracy {:.1} %", 100.0 * a)),
            None => ui.label("accuracy -"),
        };
        if let Some(c) = clicked {
            events.push(UiEvent::Highlight(
                Some(c).filter(|&c| highlight != Some(c)),
            ));
        }
        if toggled {
            let unpainted = if unpainted_background {
                Unpainted::Background
            } else {
                Unpainted::Ignore
            };
            events.push(UiEvent::SetIouRules(
                session.iou_rules().with_unpainted(unpainted),
            ));
        }
        ui.horizontal(|ui| {
            if highlight.is_some() && ui.button("clear highlight").clicked() {
                events.push(UiEvent::Highlight(None));
            }
            if ui.button("Evaluation...").clicked() {
                events.push(UiEvent::ShowEvaluation);
            }
        });
        events
    }
}
