//! The labels of one layer while the user edits them: ground truth and prediction layers, the
//! undo history, live IoU kept by the incremental confusion matrix, the selection, the autosave
//! journal with its recovery offer, sidecar saving, and the runs of points whose drawn labels
//! must be rewritten. No window here: the app and the tests drive it alike.

mod saving;

use std::path::PathBuf;

pub use saving::{RecoveryOffer, SaveTarget};

use crate::annotate::{AnnotateError, Change, History, LabelLayers, LabelVisibility, PaintOptions};
use crate::eval::{ConfusionMatrix, IncrementalConfusion, IouRules, LabelChange, Scores};
use crate::io::label_files::{JournalWriter, LabelFileError};
use crate::labels::{LabelId, LabelTable};

/// Errors of editing a layer's labels.
#[derive(Debug, thiserror::Error)]
pub enum LabellingError {
    #[error("{0}")]
    Annotate(#[from] AnnotateError),
    #[error("{0}")]
    File(#[from] LabelFileError),
    #[error("live IoU: {0}")]
    Eval(#[from] crate::eval::EvalError),
    #[error("this layer has no file to save its labels beside; use Labels > Export")]
    NoSidecar,
    #[error(
        "{edits} unsaved edits from an earlier session wait in {}: recover or discard them before saving",
        journal.display()
    )]
    RecoveryPending { journal: PathBuf, edits: usize },
    /// Labels from another file that do not fit this layer.
    #[error("{0}")]
    Import(String),
}

/// One layer's editable labels.
pub struct LayerEdits {
    pub layers: LabelLayers,
    pub history: History,
    pub visibility: LabelVisibility,
    /// Bumped whenever `visibility` changes (selection caches key on it).
    pub visibility_generation: u64,
    /// Selected points, sorted, each once.
    pub selection: Vec<u32>,
    /// Region-grow result waiting for Apply.
    pub grow_preview: Option<Vec<u32>>,
    live: Option<IncrementalConfusion>,
    /// Standard IoU of the prediction against the ground truth, kept live.
    pub scores: Option<Scores>,
    /// The rules `scores` follow (the matrix counts every pair, so any rule is cheap).
    rules: IouRules,
    pub save: SaveTarget,
    journal: Option<JournalWriter>,
    /// The last save / journal problem, shown in the UI (labels in memory are kept).
    pub problem: Option<String>,
    pub recovery: Option<RecoveryOffer>,
    /// Points whose labels changed since the GPU was last updated.
    dirty: Vec<u32>,
    num_labels: usize,
}

impl std::fmt::Debug for LayerEdits {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LayerEdits")
            .field("points", &self.layers.len())
            .field("ops", &self.history.operations().len())
            .field("save", &self.save)
            .finish()
    }
}

/// The changed points of `change` as confusion-matrix updates.
fn label_changes(change: &Change<'_>) -> Vec<LabelChange> {
    change
        .iter()
        .map(|(i, old, new)| LabelChange {
            point: i as usize,
            old,
            new,
        })
        .collect()
}

/// Log target of the per-edit debug lines (`edit "NAME" at UNIX_MS POINT:LABEL ...`).
pub const EDIT_LOG_TARGET: &str = "tourlabel::edits";

/// Book-keeping after every applied change: journal, live confusion, GPU dirty list.
fn after_change(
    change: &Change<'_>,
    name: &str,
    journal: &mut Option<JournalWriter>,
    live: &mut Option<IncrementalConfusion>,
    dirty: &mut Vec<u32>,
    problem: &mut Option<String>,
) {
    // Every applied edit, point by point, for `RUST_LOG=tourlabel::edits=debug`: the crash test
    // (tests/crash_recovery.rs) compares what recovery restores with what the app really did.
    if log::log_enabled!(target: EDIT_LOG_TARGET, log::Level::Debug) {
        let unix_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis());
        let points: Vec<String> = change
            .iter()
            .map(|(i, _, new)| format!("{i}:{new}"))
            .collect();
        log::debug!(target: EDIT_LOG_TARGET, "edit {name:?} at {unix_ms} {}", points.join(" "));
    }
    if let Some(j) = journal {
        if let Err(e) = j.append(name, change) {
            *problem = Some(format!("autosave failed (labels kept in memory): {e}"));
        }
    }
    if let Some(l) = live {
        if let Err(e) = l.apply_gt_changes(&label_changes(change)) {
            *problem = Some(format!("live IoU stopped: {e}"));
            *live = None;
        }
    }
    dirty.extend_from_slice(change.indices);
}

impl LayerEdits {
    /// Labels of an `n`-point layer: ground truth (all unlabeled when `None`) and prediction.
    pub fn new(
        n: usize,
        ground_truth: Option<Vec<LabelId>>,
        prediction: Option<Vec<LabelId>>,
        save: SaveTarget,
        table: &LabelTable,
    ) -> Result<LayerEdits, LabellingError> {
        let mut layers = match ground_truth {
            Some(gt) if gt.len() == n => LabelLayers::from_ground_truth(gt)?,
            Some(gt) => {
                return Err(AnnotateError::WrongLength {
                    expected: n,
                    actual: gt.len(),
                }
                .into())
            }
            None => LabelLayers::new(n),
        };
        layers.set_prediction(prediction)?;
        let num_labels = table.max_id() as usize + 1;
        let mut me = LayerEdits {
            layers,
            history: History::new(),
            visibility: LabelVisibility::all_visible(),
            visibility_generation: 0,
            selection: Vec::new(),
            grow_preview: None,
            live: None,
            scores: None,
            rules: IouRules::default(),
            save,
            journal: None,
            problem: None,
            recovery: None,
            dirty: Vec::new(),
            num_labels,
        };
        me.restart_live(table);
        me.find_recovery();
        Ok(me)
    }

    /// Rebuild the live confusion matrix from both layers (prediction set or replaced).
    pub fn restart_live(&mut self, table: &LabelTable) {
        self.live = self.layers.prediction().and_then(|p| {
            IncrementalConfusion::new(
                self.layers.ground_truth().to_vec(),
                p.to_vec(),
                self.num_labels.max(table.max_id() as usize + 1),
            )
            .ok()
        });
        self.refresh_scores(table);
    }

    /// Recompute the scores from the live matrix (cheap: labels x labels).
    pub fn refresh_scores(&mut self, table: &LabelTable) {
        self.scores = self
            .live
            .as_ref()
            .map(|l| Scores::from_confusion(l.matrix(), table, self.rules));
    }

    /// The IoU rules of the live scores.
    pub fn rules(&self) -> IouRules {
        self.rules
    }

    /// Score with other rules from now on (recomputed at once from the live matrix).
    pub fn set_rules(&mut self, rules: IouRules, table: &LabelTable) {
        self.rules = rules;
        self.refresh_scores(table);
    }

    /// The live confusion matrix, when there is a prediction.
    pub fn confusion(&self) -> Option<&ConfusionMatrix> {
        self.live.as_ref().map(|l| l.matrix())
    }

    pub fn len(&self) -> usize {
        self.layers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.layers.is_empty()
    }

    /// True when any point has a ground-truth label.
    pub fn has_ground_truth(&self) -> bool {
        self.layers
            .counts()
            .iter()
            .any(|&(l, c)| l != crate::labels::UNLABELED && c > 0)
    }

    /// True while edits must wait for the recovery offer to be answered.
    pub fn edits_blocked(&self) -> bool {
        self.recovery.is_some()
    }

    /// Run one history edit and its book-keeping (journal, live IoU, GPU list, scores); returns
    /// the number of changed points. Edits wait while a recovery offer is unanswered.
    fn edit(
        &mut self,
        name: &str,
        table: &LabelTable,
        apply: impl for<'h> FnOnce(
            &'h mut History,
            &mut LabelLayers,
        ) -> Result<Option<Change<'h>>, AnnotateError>,
    ) -> Result<usize, LabellingError> {
        if self.edits_blocked() {
            return Ok(0);
        }
        self.ensure_journal();
        let LayerEdits {
            layers,
            history,
            journal,
            live,
            dirty,
            problem,
            ..
        } = self;
        let n = match apply(history, layers)? {
            Some(change) => {
                after_change(&change, name, journal, live, dirty, problem);
                change.len()
            }
            None => 0,
        };
        self.refresh_scores(table);
        Ok(n)
    }

    /// Paint (or erase, with `UNLABELED`) `indices`. Returns the number of changed points.
    pub fn paint(
        &mut self,
        indices: &[u32],
        label: LabelId,
        options: PaintOptions,
        name: &str,
        table: &LabelTable,
    ) -> Result<usize, LabellingError> {
        if indices.is_empty() {
            return Ok(0);
        }
        self.edit(name, table, |h, l| {
            h.paint(l, indices, label, options, name)
        })
    }

    /// The brush stroke ended: the next paint is a new undo step.
    pub fn end_stroke(&mut self) {
        self.history.end_stroke();
    }

    /// Undo / redo steps between these labels and the saved ones (0: as saved, or as loaded
    /// when never saved); a brush stroke is one. Undoing back to the saved labels gives 0.
    pub fn unsaved_edits(&self) -> usize {
        self.history.unsaved_edits()
    }

    /// Edits that saving (or, without a sidecar, exporting) would keep.
    pub fn has_unsaved_edits(&self) -> bool {
        !self.history.is_saved()
    }

    /// The labels as they are now were written to a file (an export of a layer that has no
    /// sidecar): they count as saved.
    pub fn mark_kept(&mut self) {
        self.history.mark_saved();
    }

    /// Copy the prediction into the ground truth (as one operation).
    pub fn copy_prediction(
        &mut self,
        protect_labelled: bool,
        table: &LabelTable,
    ) -> Result<usize, LabellingError> {
        self.edit("copy prediction", table, |h, l| {
            h.copy_prediction(l, protect_labelled)
        })
    }

    /// Accept the prediction for `scope` into the ground truth (as one operation).
    pub fn accept_prediction(
        &mut self,
        scope: crate::annotate::AcceptScope<'_>,
        protect_labelled: bool,
        table: &LabelTable,
    ) -> Result<usize, LabellingError> {
        self.edit("accept prediction", table, |h, l| {
            h.accept_prediction(l, scope, protect_labelled)
        })
    }

    /// Replace the whole ground truth (import) as one operation.
    pub fn replace_ground_truth(
        &mut self,
        labels: &[LabelId],
        name: &str,
        table: &LabelTable,
    ) -> Result<usize, LabellingError> {
        self.edit(name, table, |h, l| h.replace_all(l, labels, name))
    }

    /// Replace the prediction layer (import, a method's result); live IoU restarts.
    pub fn set_prediction(
        &mut self,
        prediction: Vec<LabelId>,
        table: &LabelTable,
    ) -> Result<(), LabellingError> {
        self.layers.set_prediction(Some(prediction))?;
        self.dirty.extend(0..self.layers.len() as u32);
        self.restart_live(table);
        Ok(())
    }

    /// Undo the last operation; returns its size (0: nothing to undo).
    pub fn undo(&mut self, table: &LabelTable) -> usize {
        self.step(true, table)
    }

    /// Redo the last undone operation; returns its size (0: nothing to redo).
    pub fn redo(&mut self, table: &LabelTable) -> usize {
        self.step(false, table)
    }

    fn step(&mut self, undo: bool, table: &LabelTable) -> usize {
        self.history.end_stroke();
        let name = if undo { "undo" } else { "redo" };
        self.edit(name, table, |h, l| {
            Ok(if undo { h.undo(l) } else { h.redo(l) })
        })
        .unwrap_or(0)
    }

    /// Undo or redo until exactly `applied` operations are applied (history panel click).
    pub fn go_to(&mut self, applied: usize, table: &LabelTable) {
        loop {
            let now = self.history.entries().iter().filter(|e| e.applied).count();
            let moved = if now > applied {
                self.undo(table)
            } else if now < applied {
                self.redo(table)
            } else {
                break;
            };
            if moved == 0 {
                break;
            }
        }
    }

    /// Add (or with `remove`, take away) points from the selection.
    pub fn select(&mut self, indices: &[u32], remove: bool) {
        let mut add: Vec<u32> = indices.to_vec();
        add.sort_unstable();
        add.dedup();
        if remove {
            self.selection.retain(|i| add.binary_search(i).is_err());
        } else {
            let mut merged = Vec::with_capacity(self.selection.len() + add.len());
            let (mut a, mut b) = (0, 0);
            let (s, t) = (&self.selection, &add);
            while a < s.len() || b < t.len() {
                let next = match (s.get(a), t.get(b)) {
                    (Some(&x), Some(&y)) if x < y => {
                        a += 1;
                        x
                    }
                    (Some(&x), Some(&y)) if x > y => {
                        b += 1;
                        y
                    }
                    (Some(&x), Some(_)) => {
                        a += 1;
                        b += 1;
                        x
                    }
                    (Some(&x), None) => {
                        a += 1;
                        x
                    }
                    (None, Some(&y)) => {
                        b += 1;
                        y
                    }
                    (None, None) => break,
                };
                merged.push(next);
            }
            self.selection = merged;
        }
    }

    /// Change label visibility (and invalidate selection caches).
    pub fn set_visibility(&mut self, visibility: LabelVisibility) {
        if visibility != self.visibility {
            self.visibility = visibility;
            self.visibility_generation += 1;
        }
    }

    /// Per-point selectable mask from label visibility (`None`: everything visible).
    pub fn point_mask(&self) -> Option<Vec<bool>> {
        (!self.visibility.everything_visible())
            .then(|| self.visibility.point_mask(self.layers.ground_truth()))
    }

    /// The points whose labels changed since the last call, as runs of indices (nearby changes
    /// share a run, so a stroke is a few writes); the viewer packs and uploads each run.
    pub fn take_changed_runs(&mut self) -> Vec<std::ops::Range<usize>> {
        if self.dirty.is_empty() {
            return Vec::new();
        }
        let mut dirty = std::mem::take(&mut self.dirty);
        dirty.sort_unstable();
        dirty.dedup();
        let n = self.layers.len();
        let mut runs = Vec::new();
        let mut k = 0;
        while k < dirty.len() {
            let first = dirty[k] as usize;
            let mut last = first;
            while k + 1 < dirty.len() && (dirty[k + 1] as usize) <= last + 1024 {
                k += 1;
                last = dirty[k] as usize;
            }
            k += 1;
            let end = (last + 1).min(n);
            if first < end {
                runs.push(first..end);
            }
        }
        runs
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::eval::standard_iou;

    fn table() -> LabelTable {
        LabelTable::builtin()
    }

    #[test]
    fn live_scores_follow_paint_and_undo() {
        let t = table();
        let pred = vec![1, 1, 2, 2, 3, 0];
        let mut l =
            LayerEdits::new(6, None, Some(pred.clone()), SaveTarget::default(), &t).unwrap();
        assert_eq!(
            l.paint(&[0, 1, 2], 1, PaintOptions::default(), "b", &t)
                .unwrap(),
            3
        );
        let full = standard_iou(l.layers.ground_truth(), &pred, &t).unwrap();
        assert_eq!(l.scores.as_ref().unwrap(), &full);
        assert_eq!(l.undo(&t), 3);
        let full = standard_iou(l.layers.ground_truth(), &pred, &t).unwrap();
        assert_eq!(l.scores.as_ref().unwrap(), &full);
        assert!(l.scores.as_ref().unwrap().miou.is_none());
    }

    #[test]
    fn live_scores_follow_the_rules_and_background_paint() {
        use crate::eval::{standard_iou_rules, Unpainted};
        use crate::labels::BACKGROUND;
        let t = table();
        // a method that calls every point bed; ground truth: two beds, the rest unpainted
        let pred = vec![1; 6];
        let mut l =
            LayerEdits::new(6, None, Some(pred.clone()), SaveTarget::default(), &t).unwrap();
        l.paint(&[0, 1], 1, PaintOptions::default(), "bed", &t)
            .unwrap();
        assert_eq!(l.scores.as_ref().unwrap().miou, Some(1.0));
        let unpainted_bg = IouRules::default().with_unpainted(Unpainted::Background);
        l.set_rules(unpainted_bg, &t);
        assert_eq!(l.rules(), unpainted_bg);
        let full = standard_iou_rules(l.layers.ground_truth(), &pred, &t, unpainted_bg).unwrap();
        assert_eq!(l.scores.as_ref().unwrap(), &full);
        assert_eq!(full.miou, Some(2.0 / 6.0));
        assert_eq!(full.miou_scannet, Some(1.0));
        // painting the walls background counts them under the default rules as well
        l.set_rules(IouRules::default(), &t);
        l.paint(
            &[2, 3, 4, 5],
            BACKGROUND,
            PaintOptions::default(),
            "wall",
            &t,
        )
        .unwrap();
        let s = l.scores.as_ref().unwrap();
        assert_eq!(s.miou, Some(2.0 / 6.0));
        assert_eq!(s.gt_background, 4);
        assert!(s.class(BACKGROUND).is_none());
    }

    #[test]
    fn selection_merges_and_removes() {
        let t = table();
        let mut l = LayerEdits::new(10, None, None, SaveTarget::default(), &t).unwrap();
        l.select(&[5, 1, 3], false);
        l.select(&[3, 4, 9], false);
        assert_eq!(l.selection, vec![1, 3, 4, 5, 9]);
        l.select(&[4, 1], true);
        assert_eq!(l.selection, vec![3, 5, 9]);
    }

    #[test]
    fn changed_runs_cover_every_changed_point() {
        let t = table();
        let mut l = LayerEdits::new(5000, None, None, SaveTarget::default(), &t).unwrap();
        l.paint(&[3, 4000, 10], 2, PaintOptions::default(), "b", &t)
            .unwrap();
        let runs = l.take_changed_runs();
        assert_eq!(runs.len(), 2, "3 and 10 share a run, 4000 has its own");
        for i in [3, 10, 4000] {
            assert!(runs.iter().any(|r| r.contains(&i)));
        }
        assert_eq!(runs[1], 4000..4001);
        assert!(l.take_changed_runs().is_empty());
    }

    #[test]
    fn journal_survives_and_is_offered_for_recovery() {
        let t = table();
        let dir = std::env::temp_dir().join(format!("tl-labelling-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let sidecar = dir.join("cloud.ply.labels");
        let save = SaveTarget {
            sidecar: Some(sidecar.clone()),
            generation: 0,
            point_ids: None,
        };
        let mut l = LayerEdits::new(8, None, None, save.clone(), &t).unwrap();
        l.paint(&[1, 2], 3, PaintOptions::default(), "brush", &t)
            .unwrap();
        l.flush_journal().unwrap();
        drop(l);
        // A new session on the same (never saved) cloud finds the edits.
        let mut again = LayerEdits::new(8, None, None, save, &t).unwrap();
        let offer = again.recovery.clone().expect("recovery offered");
        assert_eq!(offer.edits, 1);
        assert!(again.edits_blocked());
        // Ctrl+S before answering the offer would orphan the journal's edits: refused.
        let err = again.save(&t).unwrap_err();
        assert!(
            matches!(err, LabellingError::RecoveryPending { edits: 1, .. }),
            "{err}"
        );
        assert!(!sidecar.exists(), "nothing was saved");
        assert!(again.recovery.is_some(), "the offer still stands");
        again.accept_recovery(&t).unwrap();
        assert_eq!(again.layers.ground_truth()[1..3], [3, 3]);
        assert!(sidecar.exists(), "recovered labels are saved at once");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_brush_stroke_counts_as_one_unsaved_edit() {
        let t = table();
        let mut l = LayerEdits::new(10, None, None, SaveTarget::default(), &t).unwrap();
        let brush = PaintOptions {
            protect_labelled: false,
            continue_stroke: true,
        };
        // Every dab of a brush stroke continues it (as the view sends them).
        for dab in [[0u32, 1], [1, 2], [3, 4]] {
            l.paint(&dab, 2, brush, "brush", &t).unwrap();
        }
        l.end_stroke();
        assert_eq!(
            l.unsaved_edits(),
            1,
            "a brush-only stroke is one unsaved edit"
        );
        // A stroke that changes nothing is not an edit.
        l.paint(&[0, 1], 2, brush, "brush", &t).unwrap();
        l.end_stroke();
        assert_eq!(l.unsaved_edits(), 1);
        // Undo back to the loaded labels: nothing is unsaved.
        l.undo(&t);
        assert_eq!(l.unsaved_edits(), 0);
        assert!(!l.has_unsaved_edits());
    }

    #[test]
    fn saving_zeroes_the_count_and_undo_past_the_save_counts_again() {
        let t = table();
        let dir = std::env::temp_dir().join(format!("tl-labelling-saved-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let save = SaveTarget {
            sidecar: Some(dir.join("cloud.ply.labels")),
            generation: 0,
            point_ids: None,
        };
        let mut l = LayerEdits::new(6, None, None, save, &t).unwrap();
        let opts = PaintOptions::default();
        l.paint(&[0], 2, opts, "a", &t).unwrap();
        l.paint(&[1], 2, opts, "b", &t).unwrap();
        assert_eq!(l.unsaved_edits(), 2);
        l.save(&t).unwrap();
        assert_eq!(l.unsaved_edits(), 0);
        l.undo(&t);
        assert_eq!(l.unsaved_edits(), 1, "the saved file still has b");
        l.redo(&t);
        assert_eq!(l.unsaved_edits(), 0, "redo is back at the saved labels");
        std::fs::remove_dir_all(&dir).ok();
    }
}
