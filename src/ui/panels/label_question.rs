//! The window a file whose label ids could mean several things asks from before it opens
//! (NYU40 or final ids, ASPRS classes, a classes.txt's names; prediction or ground truth); the
//! app applies the answer and remembers it per file in the viewer settings.

use egui::RichText;

use super::UiEvent;
use crate::io::label_meaning::LabelMapping;
use crate::ui::loader::{FileLabelChoice, FileLabelsAs, LabelQuestion};

/// A file waiting for the user's answer, with the answer being chosen.
pub struct PendingQuestion {
    pub question: LabelQuestion,
    pub mapping: LabelMapping,
    pub layer: FileLabelsAs,
    pub remember: bool,
    /// Why the last choice could not read the file (shown in the window).
    pub problem: Option<String>,
}

impl PendingQuestion {
    pub fn new(question: LabelQuestion) -> Self {
        Self {
            mapping: question.suggested,
            layer: FileLabelsAs::Prediction,
            remember: true,
            problem: None,
            question,
        }
    }
}

/// The files waiting for the user's word on their label ids, first shown first.
#[derive(Default)]
pub struct LabelQuestionWindow {
    pub pending: Vec<PendingQuestion>,
}

/// What the user did in the window this frame.
enum Answer {
    Open,
    WithoutLabels,
    Cancel,
}

impl LabelQuestionWindow {
    /// The window asking what the first waiting file's label ids mean.
    pub fn show(&mut self, ctx: &egui::Context) -> Vec<UiEvent> {
        let Some(p) = self.pending.first_mut() else {
            return Vec::new();
        };
        let q = &p.question;
        let name = q.path.file_name().map_or_else(
            || q.path.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let mut answer = None;
        egui::Window::new("What do these labels mean?")
            .id(egui::Id::unique("label meaning question"))
            .collapsible(false)
            .resizable(false)
            // Placed once near the middle, growing downwards: the choices do not move when a
            // problem line appears under them.
            .default_pos(ctx.content_rect().center() - egui::vec2(220.0, 160.0))
            .show(ctx, |ui| {
                ui.label(RichText::new(&name).strong());
                ui.label(format!(
                    "tourlabel cannot tell what this file's label ids mean: {}. It holds {} \
                     different ids, up to {}.",
                    q.reason, q.distinct_ids, q.max_id
                ));
                ui.add_space(4.0);
                ui.label(RichText::new("The ids are").strong());
                for m in LabelMapping::ALL {
                    let enabled = m != LabelMapping::Names || q.has_names;
                    let mut text = m.describe().to_string();
                    if m == q.suggested {
                        text.push_str("  (likeliest)");
                    }
                    ui.add_enabled_ui(enabled, |ui| {
                        if ui.radio_value(&mut p.mapping, m, text).changed() {
                            p.problem = None;
                        }
                    });
                }
                ui.add_space(4.0);
                ui.label(RichText::new("Open them as").strong());
                ui.horizontal(|ui| {
                    ui.radio_value(&mut p.layer, FileLabelsAs::Prediction, "Prediction");
                    ui.radio_value(&mut p.layer, FileLabelsAs::GroundTruth, "Ground truth");
                });
                ui.checkbox(&mut p.remember, "Remember for this file");
                if let Some(problem) = &p.problem {
                    ui.colored_label(ui.visuals().error_fg_color, problem);
                }
                ui.horizontal(|ui| {
                    if ui.button("Open").clicked() {
                        answer = Some(Answer::Open);
                    }
                    if ui
                        .button("Open without labels")
                        .on_hover_text("the cloud opens; its label ids are not read")
                        .clicked()
                    {
                        answer = Some(Answer::WithoutLabels);
                    }
                    if ui.button("Cancel").clicked() {
                        answer = Some(Answer::Cancel);
                    }
                });
            });
        let (choice, remember) = (
            FileLabelChoice {
                mapping: p.mapping,
                layer: p.layer,
            },
            p.remember,
        );
        match answer {
            Some(Answer::Open) => vec![UiEvent::AnswerLabelQuestion {
                choice: Some(choice),
                remember,
            }],
            Some(Answer::WithoutLabels) => vec![UiEvent::AnswerLabelQuestion {
                choice: None,
                remember: false,
            }],
            Some(Answer::Cancel) => vec![UiEvent::CancelLabelQuestion],
            None => Vec::new(),
        }
    }
}
