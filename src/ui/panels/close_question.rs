//! The unsaved-edits question: one modal window listing the layers with unsaved edits, with
//! Save, Discard and Cancel (asked by File > Quit, the window's close button and a layer's close
//! button; see `app::closing`).

use egui::{Color32, RichText};

use super::UiEvent;
use crate::session::LayerId;
use crate::ui::format::edits_text;
use crate::ui::layer_view::Session;

/// What the unsaved-edits question was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloseScope {
    /// Quit the app (File > Quit or the window's close button).
    Quit,
    /// Close one layer.
    Layer(LayerId),
}

/// The open unsaved-edits question.
#[derive(Debug, Clone, PartialEq)]
pub struct CloseQuestion {
    pub scope: CloseScope,
    /// Why the last Save did not go through (shown in the question).
    pub problem: Option<String>,
}

/// The user's answer to the question.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CloseAnswer {
    /// Save every layer the question lists, then go on (stays when a save fails).
    Save,
    /// Drop the unsaved edits and go on.
    Discard,
    /// Keep everything open.
    Cancel,
}

/// The unsaved-edits question (no state of its own: the question is the app's, as the closing
/// flow in `app::closing` opens and settles it).
#[derive(Debug, Default)]
pub struct CloseQuestionWindow;

impl CloseQuestionWindow {
    /// `layers` are the layers the question lists (unsaved, in its scope).
    pub fn show(
        &mut self,
        ctx: &egui::Context,
        session: &Session,
        q: &CloseQuestion,
        layers: &[LayerId],
    ) -> Vec<UiEvent> {
        let mut events = Vec::new();
        let rows: Vec<_> = layers
            .iter()
            .filter_map(|&id| session.layer(id))
            .map(|l| {
                (
                    l.id,
                    l.name.clone(),
                    l.labels.unsaved_edits(),
                    l.labels.save.sidecar.clone(),
                )
            })
            .collect();
        if rows.is_empty() {
            return events;
        }
        let (heading, go_on) = match q.scope {
            CloseScope::Quit => ("Quit with unsaved edits?", "quitting"),
            CloseScope::Layer(_) => ("Close a layer with unsaved edits?", "closing it"),
        };
        let mut answer = None;
        let mut export = None;
        let id = egui::Id::unique("unsaved edits question");
        // Hung from the top, not centred: a save problem shown in it then grows it downwards
        // instead of moving the whole question (and its buttons) up.
        let area = egui::Modal::default_area(id).anchor(egui::Align2::CENTER_TOP, [0.0, 100.0]);
        let modal = egui::Modal::new(id).area(area).show(ctx, |ui| {
            ui.set_width(460.0);
            ui.heading(heading);
            ui.label(format!(
                "Save these labels before {go_on}? Discard drops the edits (their autosave \
                 journal is kept beside, renamed .discarded)."
            ));
            ui.add_space(4.0);
            // Plain rows, not a grid: a grid's column widths settle over frames, and the
            // centred question would move under the pointer meanwhile.
            for (id, name, n, sidecar) in &rows {
                ui.separator();
                ui.label(RichText::new(format!("{name} *  ({} unsaved)", edits_text(*n))).strong());
                match sidecar {
                    Some(p) => {
                        ui.label(RichText::new(format!("saves to {}", p.display())).small());
                    }
                    None => {
                        ui.horizontal(|ui| {
                            ui.label(
                                RichText::new("no file to save beside (demo): export to keep them")
                                    .small(),
                            );
                            if ui
                                .button("Export labelled PLY...")
                                .on_hover_text("exported labels count as kept; then this goes on")
                                .clicked()
                            {
                                export = Some(*id);
                            }
                        });
                    }
                }
            }
            ui.separator();
            if let Some(p) = &q.problem {
                ui.add_space(4.0);
                ui.colored_label(Color32::from_rgb(230, 90, 80), p);
            }
            ui.add_space(6.0);
            ui.horizontal(|ui| {
                let save = if rows.len() > 1 { "Save all" } else { "Save" };
                let save = ui.button(save);
                // The question takes the keyboard once: Enter saves.
                let asked = egui::Id::unique("unsaved edits question focus");
                if !ui.data(|d| d.get_temp::<bool>(asked).unwrap_or(false)) {
                    ui.data_mut(|d| d.insert_temp(asked, true));
                    save.request_focus();
                }
                if save.clicked() {
                    answer = Some(CloseAnswer::Save);
                }
                if ui.button("Discard").clicked() {
                    answer = Some(CloseAnswer::Discard);
                }
                if ui.button("Cancel").clicked() {
                    answer = Some(CloseAnswer::Cancel);
                }
            });
        });
        if modal.should_close() && answer.is_none() {
            // Escape or a click beside the question.
            answer = Some(CloseAnswer::Cancel);
        }
        if let Some(id) = export {
            events.push(UiEvent::ExportToKeep(id));
        }
        if let Some(a) = answer {
            ctx.data_mut(|d| d.remove::<bool>(egui::Id::unique("unsaved edits question focus")));
            events.push(UiEvent::AnswerClose(a));
        }
        events
    }
}
