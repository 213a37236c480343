//! Unsaved work on quitting and on closing a layer: the window title's `*`, and the save /
//! discard / cancel question that File > Quit, the window's close button and a layer's close
//! button go through whenever a layer has unsaved edits. The question itself is drawn by
//! `panels::close_question` (`CloseQuestionWindow`).
//!
//! What Save means: a layer with a sidecar saves it (as Ctrl+S). A layer with no file to save
//! beside (the demo room) cannot be saved: Save says so in the question and nothing closes; its
//! row offers Export..., and labels exported from such a layer count as kept (saved).

use super::TourlabelApp;
use crate::ui::bridge::LayerId;

pub use crate::ui::panels::{CloseAnswer, CloseQuestion, CloseScope};

impl TourlabelApp {
    /// Layers with edits that are not saved, in panel order.
    pub fn unsaved_layers(&self) -> Vec<LayerId> {
        self.session
            .layers
            .iter()
            .filter(|l| l.labels.has_unsaved_edits())
            .map(|l| l.id)
            .collect()
    }

    /// The window title: `tourlabel - <selected layer>`, with a leading `*` while any layer
    /// has unsaved edits.
    pub fn window_title(&self) -> String {
        let star = if self.unsaved_layers().is_empty() {
            ""
        } else {
            "* "
        };
        match self.selected_layer() {
            Some(l) => format!("{star}tourlabel - {}", l.name),
            None => format!("{star}tourlabel"),
        }
    }

    /// The layers the open question is about (those of its scope that still have unsaved
    /// edits).
    pub fn close_question_layers(&self) -> Vec<LayerId> {
        let Some(q) = &self.panels.close_question else {
            return Vec::new();
        };
        let unsaved = self.unsaved_layers();
        match q.scope {
            CloseScope::Quit => unsaved,
            CloseScope::Layer(id) => unsaved.into_iter().filter(|&l| l == id).collect(),
        }
    }

    /// File > Quit: quit at once when nothing is unsaved, else ask.
    pub fn request_quit(&mut self, ctx: &egui::Context) {
        if self.unsaved_layers().is_empty() {
            self.quit(ctx);
        } else {
            self.ask(CloseScope::Quit);
        }
    }

    /// A layer's close button: close it at once when it has nothing unsaved, else ask.
    pub fn request_close_layer(&mut self, id: LayerId) {
        if self.unsaved_layers().contains(&id) {
            self.ask(CloseScope::Layer(id));
        } else {
            self.remove_layer(id);
        }
    }

    fn ask(&mut self, scope: CloseScope) {
        // A second request (the close button clicked again) keeps the question that is open.
        if self
            .panels
            .close_question
            .as_ref()
            .is_some_and(|q| q.scope == scope)
        {
            return;
        }
        self.tools.cancel();
        self.panels.close_question = Some(CloseQuestion {
            scope,
            problem: None,
        });
    }

    /// The window's close button (or the OS closing the window): with unsaved edits the close
    /// is cancelled and the question asked; a close the user has already confirmed goes on.
    pub(crate) fn handle_close_request(&mut self, ctx: &egui::Context) {
        if !ctx.input(|i| i.viewport().close_requested()) || self.window.quit_confirmed {
            return;
        }
        if self.unsaved_layers().is_empty() {
            // Closing now: eframe then calls `on_exit`, which flushes the journals.
            self.flush_journals();
            self.window.quit_confirmed = true;
        } else {
            ctx.send_viewport_cmd(egui::ViewportCommand::CancelClose);
            self.ask(CloseScope::Quit);
        }
    }

    /// Close the window now (every journal flushed first).
    fn quit(&mut self, ctx: &egui::Context) {
        self.flush_journals();
        self.panels.close_question = None;
        self.window.quit_confirmed = true;
        ctx.send_viewport_cmd(egui::ViewportCommand::Close);
    }

    /// True once the app has decided to close (its close command is sent).
    pub fn is_quitting(&self) -> bool {
        self.window.quit_confirmed
    }

    /// Answer the open question (the question's buttons; tests call it directly too).
    pub fn answer_close_question(&mut self, answer: CloseAnswer, ctx: &egui::Context) {
        let Some(q) = self.panels.close_question.clone() else {
            return;
        };
        let layers = self.close_question_layers();
        match answer {
            CloseAnswer::Cancel => {
                self.panels.close_question = None;
            }
            CloseAnswer::Discard => {
                for id in &layers {
                    let Some(l) = self.session.layers.iter_mut().find(|l| l.id == *id) else {
                        continue;
                    };
                    // The edits stay in the renamed journal; a failed rename only means the
                    // next session offers them again, so say so and go on.
                    if let Err(e) = l.labels.discard_edits() {
                        let name = l.name.clone();
                        self.session.messages.push(format!("{name}: {e}"));
                    }
                }
                self.finish(q.scope, ctx);
            }
            CloseAnswer::Save => {
                let table = self.session.table.clone();
                let mut problems = Vec::new();
                for id in &layers {
                    let Some(l) = self.session.layers.iter_mut().find(|l| l.id == *id) else {
                        continue;
                    };
                    if l.labels.save.sidecar.is_none() {
                        problems.push(format!(
                            "{} has no file to save its labels beside: export them \
                             (Export labelled PLY... above), or Discard",
                            l.name
                        ));
                        continue;
                    }
                    match l.labels.save(&table) {
                        Ok(path) => {
                            let text = format!(
                                "saved the ground truth of {} to {}",
                                l.name,
                                path.display()
                            );
                            self.session.messages.push(text);
                        }
                        Err(e) => problems.push(format!("saving {} failed: {e}", l.name)),
                    }
                }
                if problems.is_empty() {
                    self.finish(q.scope, ctx);
                } else {
                    self.session.messages.extend(problems.iter().cloned());
                    if let Some(q) = &mut self.panels.close_question {
                        q.problem = Some(problems.join("\n"));
                    }
                }
            }
        }
    }

    /// Go on with what the question was asked for.
    fn finish(&mut self, scope: CloseScope, ctx: &egui::Context) {
        self.panels.close_question = None;
        match scope {
            CloseScope::Quit => self.quit(ctx),
            CloseScope::Layer(id) => self.remove_layer(id),
        }
    }

    /// Each frame while the question is open: once nothing it lists is unsaved any more (the
    /// labels were exported, or the edits undone elsewhere), go on as asked.
    pub(crate) fn close_question_settled(&mut self, ctx: &egui::Context) {
        if let Some(q) = &self.panels.close_question {
            let scope = q.scope;
            let gone = matches!(scope, CloseScope::Layer(id) if !self.session.layers.iter().any(|l| l.id == id));
            if gone {
                self.panels.close_question = None;
            } else if self.close_question_layers().is_empty() {
                self.finish(scope, ctx);
            }
        }
    }

    /// Send the window title when it changed.
    pub(crate) fn update_title(&mut self, ctx: &egui::Context) {
        let title = self.window_title();
        if title != self.window.sent_title {
            ctx.send_viewport_cmd(egui::ViewportCommand::Title(title.clone()));
            self.window.sent_title = title;
        }
    }
}
