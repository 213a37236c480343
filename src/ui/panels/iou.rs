//! The live IoU panel: per-class IoU of every layer against the ground truth, the rules it is
//! scored with and the class highlighted in the error view.

use egui::{Color32, RichText};

use super::chip;
use crate::eval::Unpainted;
use crate::labels::LabelId;
use crate::ui::app::{thousands, TourlabelApp};

impl TourlabelApp {
    pub(super) fn iou_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("IoU (live)");
        let Some(layer) = self.selected_layer() else {
            return;
        };
        let Some(scores) = layer.labels.scores.clone() else {
            ui.label("Needs a prediction on this layer (a method's result, or Labels > Import prediction).");
            return;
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
        let mut unpainted_background = self.session.iou_rules().unpainted == Unpainted::Background;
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
                    chip(ui, self.session.table.color(c.id), 12.0);
                    let name = if self.highlight == Some(c.id) {
                        RichText::new(&c.name).strong().underline()
                    } else {
                        RichText::new(&c.name)
                    };
                    if ui
                        .selectable_label(self.highlight == Some(c.id), name)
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
            self.highlight_class(Some(c).filter(|&c| self.highlight != Some(c)));
        }
        if toggled {
            let unpainted = if unpainted_background {
                Unpainted::Background
            } else {
                Unpainted::Ignore
            };
            self.set_iou_rules(self.session.iou_rules().with_unpainted(unpainted));
        }
        ui.horizontal(|ui| {
            if self.highlight.is_some() && ui.button("clear highlight").clicked() {
                self.highlight_class(None);
            }
            if ui.button("Evaluation...").clicked() {
                self.show_evaluation = true;
            }
        });
    }

    /// Score the live IoU of every layer (and Table 1) with these rules.
    pub fn set_iou_rules(&mut self, rules: crate::eval::IouRules) {
        self.session.set_iou_rules(rules);
    }

    /// Highlight one class's TP / FP / FN in the error view (`None`: all classes).
    pub fn highlight_class(&mut self, class: Option<LabelId>) {
        self.highlight = class;
        if class.is_some() {
            if let Some(l) = self.selected_layer_mut() {
                if l.has_prediction() {
                    l.view.color_mode = crate::render::ColorMode::Error;
                }
            }
        }
    }
}
