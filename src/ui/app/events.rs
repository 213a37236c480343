//! The one place where the panels' events change the app: each [`UiEvent`] becomes a session
//! command, a tool or view change, and the tools' caches are dropped where labels changed.

use super::TourlabelApp;
use crate::labels::LabelId;
use crate::ui::panels::UiEvent;

impl TourlabelApp {
    /// Apply the events of a panel, in order.
    pub fn apply(&mut self, events: Vec<UiEvent>, ctx: &egui::Context) {
        for event in events {
            self.apply_one(event, ctx);
        }
    }

    fn apply_one(&mut self, event: UiEvent, ctx: &egui::Context) {
        match event {
            UiEvent::Undo => self.undo(),
            UiEvent::Redo => self.redo(),
            UiEvent::GoToHistory(applied) => {
                let table = self.session.table.clone();
                if let Some(l) = self.session.selected_layer_mut() {
                    l.labels.go_to(applied, &table);
                }
                self.tools.invalidate();
            }
            UiEvent::AcceptRecovery(id) => {
                let table = self.session.table.clone();
                if let Some(l) = self.session.layer_mut(id) {
                    let r = l.labels.accept_recovery(&table);
                    self.session.report("recovery", r);
                }
            }
            UiEvent::DiscardRecovery(id) => {
                if let Some(l) = self.session.layer_mut(id) {
                    let r = l.labels.discard_recovery();
                    self.session.report("recovery", r);
                }
            }
            UiEvent::PickLabel(label) => self.tools.label = label,
            UiEvent::SetVisibility(id, visibility) => {
                let changed = self.session.layer_mut(id).is_some_and(|l| {
                    let before = l.labels.visibility_generation;
                    l.labels.set_visibility(visibility);
                    before != l.labels.visibility_generation
                });
                if changed {
                    self.tools.invalidate();
                }
            }
            UiEvent::Highlight(class) => self.highlight_class(class),
            UiEvent::SetIouRules(rules) => self.set_iou_rules(rules),
            UiEvent::ShowEvaluation => self.panels.show_evaluation = true,
            UiEvent::AnswerLabelQuestion { choice, remember } => {
                self.answer_label_question(choice, remember, ctx);
            }
            UiEvent::CancelLabelQuestion => {
                if !self.panels.label_question.pending.is_empty() {
                    self.panels.label_question.pending.remove(0);
                }
            }
        }
    }

    /// Score the live IoU of every layer (and Table 1) with these rules.
    pub fn set_iou_rules(&mut self, rules: crate::eval::IouRules) {
        self.session.set_iou_rules(rules);
    }

    /// Highlight one class's TP / FP / FN in the error view (`None`: all classes).
    pub fn highlight_class(&mut self, class: Option<LabelId>) {
        self.viewports.highlight = class;
        if class.is_some() {
            if let Some(l) = self.selected_layer_mut() {
                if l.has_prediction() {
                    l.view.color_mode = crate::render::ColorMode::Error;
                }
            }
        }
    }
}
