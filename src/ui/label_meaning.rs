//! The question a file whose label ids could mean several things asks before it opens (NYU40 or
//! final ids, ASPRS classes, a classes.txt's names; prediction or ground truth), and the answer
//! remembered per file in the viewer settings.

use egui::RichText;

use crate::io::cloud::LabelMapping;
use crate::ui::app::TourlabelApp;
use crate::ui::loader::{choice_key, FileLabelChoice, FileLabelsAs, LabelQuestion, LoadJob};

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

/// What the user did in the window this frame.
enum Answer {
    Open,
    WithoutLabels,
    Cancel,
}

impl TourlabelApp {
    /// Answer the first waiting question: `Some(choice)` opens the file with it (remembered when
    /// `remember`), `None` opens the cloud without its labels. A choice that cannot read every id
    /// keeps the question open with the reason. Returns whether the file went on loading.
    pub fn answer_label_question(
        &mut self,
        choice: Option<FileLabelChoice>,
        remember: bool,
        ctx: &egui::Context,
    ) -> bool {
        if self.label_questions.is_empty() {
            return false;
        }
        if let Some(c) = choice {
            if let Err(e) = self.label_questions[0].question.check(c.mapping) {
                self.label_questions[0].problem = Some(e);
                return false;
            }
        }
        let pending = self.label_questions.remove(0);
        if let (Some(c), true) = (choice, remember) {
            let key = choice_key(&pending.question.path).display().to_string();
            self.settings.label_meanings.insert(key, c);
        }
        let ctx = ctx.clone();
        let job = LoadJob::resume(pending.question, choice, self.gpu_target(), move || {
            ctx.request_repaint()
        });
        self.jobs.push(job);
        true
    }

    /// The window asking what the first waiting file's label ids mean.
    pub(crate) fn label_question_window(&mut self, ctx: &egui::Context) {
        let Some(p) = self.label_questions.first_mut() else {
            return;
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
            Some(Answer::Open) => {
                self.answer_label_question(Some(choice), remember, ctx);
            }
            Some(Answer::WithoutLabels) => {
                self.answer_label_question(None, false, ctx);
            }
            Some(Answer::Cancel) => {
                self.label_questions.remove(0);
            }
            None => {}
        }
    }
}

impl TourlabelApp {
    /// The remembered meaning of a file's ids, if the user answered for it.
    pub fn remembered_choice(&self, path: &std::path::Path) -> Option<FileLabelChoice> {
        let key = choice_key(path).display().to_string();
        self.settings.label_meanings.get(&key).copied()
    }

    /// Labels > Export ground truth > into the cloud file: the selected layer's ground truth
    /// written into its own file's points (LAS/LAZ classification, PCD `label`, PLY `label`;
    /// every other field kept) and saved as `out`, in the ids the file was read with (ASPRS
    /// classes for a file opened as ASPRS, else final ids). `out`'s meaning is remembered.
    pub fn export_into_cloud(&mut self, out: &std::path::Path) -> Result<String, String> {
        use crate::io::cloud::{write_labels_into, LabelMapper};
        let layer = self.selected_layer().ok_or("no layer selected")?;
        let src = layer
            .cloud_file()
            .ok_or("this layer has no cloud file to write into; use another export")?;
        let gt = layer.labels.layers.ground_truth().to_vec();
        let mapping = match self.remembered_choice(&src).map(|c| c.mapping) {
            Some(LabelMapping::Asprs) => LabelMapping::Asprs,
            _ => LabelMapping::Final,
        };
        let ids = LabelMapper::new(mapping, self.session.table.clone(), None)
            .and_then(|m| m.from_final(&gt, out))
            .map_err(|e| e.to_string())?;
        let n = write_labels_into(&src, out, &ids, &crate::progress::Progress::new())
            .map_err(|e| e.to_string())?;
        let key = choice_key(out).display().to_string();
        self.settings.label_meanings.insert(
            key,
            FileLabelChoice {
                mapping,
                layer: FileLabelsAs::GroundTruth,
            },
        );
        Ok(format!(
            "wrote {n} labels ({}) into {}",
            mapping.describe(),
            out.display()
        ))
    }

    /// The labels of a cloud file (LAS/LAZ, PCD, E57, PLY) as final ids for an import: read with
    /// the meaning remembered for it, or the one its ids leave no doubt about.
    pub fn cloud_file_labels(&self, path: &std::path::Path) -> Result<Vec<u32>, String> {
        use crate::io::cloud::{read_cloud_path, LabelMapper};
        use crate::io::label_meaning::{guess_meaning, MeaningGuess};
        let opened =
            read_cloud_path(path, &crate::progress::Progress::new()).map_err(|e| e.to_string())?;
        let ids = opened
            .cloud
            .labels
            .ok_or_else(|| format!("{}: holds no labels", path.display()))?;
        let mapping = match self.remembered_choice(path) {
            Some(c) => c.mapping,
            None => match guess_meaning(path, &ids, &self.session.table) {
                MeaningGuess::Sure(m) => m,
                MeaningGuess::Ask { reason, .. } => {
                    return Err(format!(
                        "{}: cannot tell what its label ids mean ({reason}); open it once with \
                         File > Open to answer, then import",
                        path.display()
                    ))
                }
            },
        };
        LabelMapper::new(mapping, self.session.table.clone(), None)
            .and_then(|m| m.for_file(path))
            .and_then(|m| m.to_final(&ids, path))
            .map_err(|e| e.to_string())
    }
}
