//! The app's side of the label-id questions: a file answered opens (its answer remembered when
//! asked to), the meanings remembered per file, and the exports and imports that use them.

use super::TourlabelApp;
use crate::io::label_meaning::LabelMapping;
use crate::ui::loader::{choice_key, FileLabelChoice, FileLabelsAs, LoadJob};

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
        if self.panels.label_question.pending.is_empty() {
            return false;
        }
        if let Some(c) = choice {
            if let Err(e) = self.panels.label_question.pending[0]
                .question
                .check(c.mapping)
            {
                self.panels.label_question.pending[0].problem = Some(e);
                return false;
            }
        }
        let pending = self.panels.label_question.pending.remove(0);
        if let (Some(c), true) = (choice, remember) {
            let key = choice_key(&pending.question.path).display().to_string();
            self.settings.label_meanings.insert(key, c);
        }
        let ctx = ctx.clone();
        let job = LoadJob::resume(pending.question, choice, self.gpu_target(), move || {
            ctx.request_repaint()
        });
        self.loads.jobs.push(job);
        true
    }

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
        use crate::io::cloud::write_labels_into;
        use crate::io::label_meaning::LabelMapper;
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
        use crate::io::cloud::read_cloud_path;
        use crate::io::label_meaning::LabelMapper;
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
