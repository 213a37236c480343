//! A labelling session without a window: the loaded layers with their editable labels (ground
//! truth, prediction, undo history, autosave journal and recovery, live confusion and IoU), the
//! label table, the IoU rules, the selected layer and the messages for the user. The app owns one
//! and draws it; the tests drive it headless.

mod edits;

pub use edits::{LabellingError, LayerEdits, RecoveryOffer, SaveTarget, EDIT_LOG_TARGET};

use std::sync::Arc;

use crate::annotate::{AcceptScope, GrowParams, RegionGrower};
use crate::eval::IouRules;
use crate::labels::{LabelId, LabelTable};
use crate::scene::{PointCloud, Reconstruction};

/// Identifies a loaded layer across the session, the UI and its GPU data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct LayerId(pub u64);

/// One loaded cloud with its labels; `view` is what the viewer keeps beside it (colour mode,
/// bounds, background jobs), `()` for a session without a window.
pub struct Layer<V> {
    pub id: LayerId,
    pub name: String,
    pub cloud: Arc<PointCloud>,
    pub labels: LayerEdits,
    /// Per-label point counts of the prediction (index = label id).
    pub prediction_counts: Vec<usize>,
    pub reconstruction: Option<Arc<Reconstruction>>,
    /// KD-tree for region grow, built on first use.
    grower: Option<Arc<RegionGrower>>,
    pub view: V,
}

/// Label counts per id up to `max_id`.
pub fn label_counts(labels: Option<&[LabelId]>, max_id: LabelId) -> Vec<usize> {
    let mut c = vec![0usize; max_id as usize + 1];
    for &l in labels.unwrap_or(&[]) {
        if let Some(n) = c.get_mut(l as usize) {
            *n += 1;
        }
    }
    c
}

impl<V> Layer<V> {
    /// Region grow from `seed` (the neighbour grid is built on first use and kept); a cloud
    /// without colours grows by distance only.
    pub fn grow_region(
        &mut self,
        seed: u32,
        params: &GrowParams,
        mask: Option<&[bool]>,
    ) -> Result<Vec<u32>, String> {
        if self.grower.is_none() {
            let g = RegionGrower::new(&self.cloud.positions)
                .map_err(|e| format!("region grow: {e}"))?;
            self.grower = Some(Arc::new(g));
        }
        let Some(grower) = &self.grower else {
            return Ok(Vec::new());
        };
        let gray;
        let colors: &[[u8; 3]] = if self.cloud.colors.len() == self.cloud.len() {
            &self.cloud.colors
        } else {
            gray = vec![[128, 128, 128]; self.cloud.len()];
            &gray
        };
        grower
            .grow(&self.cloud.positions, colors, seed, params, mask)
            .map_err(|e| format!("region grow: {e}"))
    }

    pub fn has_prediction(&self) -> bool {
        self.labels.layers.prediction().is_some()
    }

    /// Per-class standard IoU of prediction vs ground truth (index = label id), live.
    pub fn iou(&self) -> Option<Vec<Option<f64>>> {
        let scores = self.labels.scores.as_ref()?;
        let top = scores.classes.iter().map(|c| c.id).max().unwrap_or(0) as usize;
        let mut v = vec![None; top + 1];
        for c in &scores.classes {
            v[c.id as usize] = c.iou;
        }
        Some(v)
    }

    /// Ground-truth points per label id (index = label id).
    pub fn ground_truth_counts(&self) -> Vec<u64> {
        let counts = self.labels.layers.counts();
        let top = counts.iter().map(|c| c.0).max().unwrap_or(0) as usize;
        let mut v = vec![0; top + 1];
        for (l, c) in counts {
            v[l as usize] = c;
        }
        v
    }
}

/// What a new layer brings: its cloud (with the prediction in `cloud.labels`), the ground
/// truth read beside it, where it saves, and the reconstruction it came with.
pub struct NewLayer {
    pub name: String,
    pub cloud: Arc<PointCloud>,
    pub ground_truth: Option<Vec<LabelId>>,
    pub save: SaveTarget,
    pub reconstruction: Option<Arc<Reconstruction>>,
}

/// The layers being labelled, the label table and IoU rules they are scored by, the selected
/// layer and the messages for the user.
pub struct Session<V> {
    pub layers: Vec<Layer<V>>,
    pub selected: Option<LayerId>,
    pub table: LabelTable,
    /// Rules of the live IoU of every layer (and of Table 1).
    iou_rules: IouRules,
    /// Problems and results to show the user, oldest first.
    pub messages: Vec<String>,
    next_id: u64,
}

impl<V> Session<V> {
    /// An empty session scoring with `table`.
    pub fn new(table: LabelTable) -> Self {
        Session {
            layers: Vec::new(),
            selected: None,
            table,
            iou_rules: IouRules::default(),
            messages: Vec::new(),
            next_id: 1,
        }
    }

    /// Add a layer (selected when none is); `view` builds the viewer's part from the labels.
    /// Labels that do not fit the cloud become a message and no layer.
    pub fn add_layer(
        &mut self,
        new: NewLayer,
        view: impl FnOnce(&LayerEdits) -> V,
    ) -> Option<LayerId> {
        let NewLayer {
            name,
            cloud,
            ground_truth,
            save,
            reconstruction,
        } = new;
        let mut labels = match LayerEdits::new(
            cloud.len(),
            ground_truth,
            cloud.labels.clone(),
            save,
            &self.table,
        ) {
            Ok(l) => l,
            Err(e) => {
                self.messages.push(format!("{name}: {e}"));
                return None;
            }
        };
        if labels.rules() != self.iou_rules {
            labels.set_rules(self.iou_rules, &self.table);
        }
        let id = LayerId(self.next_id);
        self.next_id += 1;
        let prediction_counts = label_counts(cloud.labels.as_deref(), self.table.max_id());
        let view = view(&labels);
        self.layers.push(Layer {
            id,
            name,
            cloud,
            labels,
            prediction_counts,
            reconstruction,
            grower: None,
            view,
        });
        if self.selected.is_none() {
            self.selected = Some(id);
        }
        Some(id)
    }

    /// Close a layer (its journal flushed first); the selection moves to the first layer.
    pub fn remove_layer(&mut self, id: LayerId) {
        if let Some(l) = self.layers.iter().find(|l| l.id == id) {
            if let Err(e) = l.labels.flush_journal() {
                self.messages.push(format!("{}: {e}", l.name));
            }
        }
        self.layers.retain(|l| l.id != id);
        if self.selected == Some(id) {
            self.selected = self.layers.first().map(|l| l.id);
        }
    }

    pub fn layer(&self, id: LayerId) -> Option<&Layer<V>> {
        self.layers.iter().find(|l| l.id == id)
    }

    pub fn layer_mut(&mut self, id: LayerId) -> Option<&mut Layer<V>> {
        self.layers.iter_mut().find(|l| l.id == id)
    }

    pub fn selected_layer(&self) -> Option<&Layer<V>> {
        self.layer(self.selected?)
    }

    pub fn selected_layer_mut(&mut self) -> Option<&mut Layer<V>> {
        self.layer_mut(self.selected?)
    }

    /// The rules of every layer's live IoU.
    pub fn iou_rules(&self) -> IouRules {
        self.iou_rules
    }

    /// Score every layer with other rules from now on.
    pub fn set_iou_rules(&mut self, rules: IouRules) {
        self.iou_rules = rules;
        for l in &mut self.layers {
            l.labels.set_rules(rules, &self.table);
        }
    }

    /// Report the result of a labelling command in the messages list.
    pub fn report<T>(&mut self, what: &str, r: Result<T, LabellingError>) -> Option<T> {
        match r {
            Ok(v) => Some(v),
            Err(e) => {
                self.messages.push(format!("{what}: {e}"));
                None
            }
        }
    }

    /// Undo the last edit of the selected layer; returns its size (0: nothing to undo).
    pub fn undo(&mut self) -> usize {
        let table = &self.table;
        let Some(id) = self.selected else { return 0 };
        match self.layers.iter_mut().find(|l| l.id == id) {
            Some(l) => l.labels.undo(table),
            None => 0,
        }
    }

    /// Redo the last undone edit of the selected layer; returns its size (0: nothing to redo).
    pub fn redo(&mut self) -> usize {
        let table = &self.table;
        let Some(id) = self.selected else { return 0 };
        match self.layers.iter_mut().find(|l| l.id == id) {
            Some(l) => l.labels.redo(table),
            None => 0,
        }
    }

    /// Save the selected layer's ground truth to its sidecar (the result is a message).
    pub fn save_selected(&mut self) {
        let table = self.table.clone();
        let Some(l) = self.selected_layer_mut() else {
            return;
        };
        let name = l.name.clone();
        let r = l.labels.save(&table);
        if let Some(path) = self.report(&format!("saving {name}"), r) {
            self.messages.push(format!(
                "saved the ground truth of {name} to {}",
                path.display()
            ));
        }
    }

    /// Copy the selected layer's prediction into its ground truth.
    pub fn copy_prediction(&mut self, protect_labelled: bool) {
        let table = self.table.clone();
        let Some(l) = self.selected_layer_mut() else {
            return;
        };
        let r = l.labels.copy_prediction(protect_labelled, &table);
        self.report("copy prediction", r);
    }

    /// Accept the selected layer's prediction for `scope` into its ground truth.
    pub fn accept_prediction(&mut self, scope: AcceptScope<'_>, protect_labelled: bool) {
        let table = self.table.clone();
        let Some(l) = self.selected_layer_mut() else {
            return;
        };
        let r = l.labels.accept_prediction(scope, protect_labelled, &table);
        if let Some(0) = self.report("accept prediction", r) {
            self.messages.push(
                "accept prediction: no point changed (nothing predicted there, or all protected)"
                    .into(),
            );
        }
    }

    /// Flush every journal (quitting, or the GPU was lost); problems become messages.
    pub fn flush_journals(&mut self) {
        let mut problems = Vec::new();
        for l in &self.layers {
            if let Err(e) = l.labels.flush_journal() {
                problems.push(format!("{}: {e}", l.name));
            }
        }
        self.messages.extend(problems);
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::annotate::PaintOptions;
    use crate::eval::standard_iou;

    fn cloud(n: usize, prediction: Option<Vec<LabelId>>) -> Arc<PointCloud> {
        Arc::new(PointCloud {
            positions: (0..n).map(|i| [i as f32, 0.0, 0.0]).collect(),
            colors: vec![[128, 128, 128]; n],
            labels: prediction,
            point_ids: None,
        })
    }

    fn new_layer(n: usize, prediction: Option<Vec<LabelId>>, save: SaveTarget) -> NewLayer {
        NewLayer {
            name: "room".into(),
            cloud: cloud(n, prediction),
            ground_truth: None,
            save,
            reconstruction: None,
        }
    }

    fn paint(s: &mut Session<()>, points: &[u32], label: LabelId) -> usize {
        let table = s.table.clone();
        let l = s.selected_layer_mut().unwrap();
        let n = l
            .labels
            .paint(points, label, PaintOptions::default(), "brush", &table)
            .unwrap();
        l.labels.end_stroke();
        n
    }

    #[test]
    fn paint_undo_redo_through_the_session() {
        let mut s = Session::new(LabelTable::builtin());
        let id = s
            .add_layer(new_layer(6, None, SaveTarget::default()), |_| ())
            .unwrap();
        assert_eq!(s.selected, Some(id), "the first layer is selected");
        assert_eq!(paint(&mut s, &[0, 1, 2], 3), 3);
        assert_eq!(s.selected_layer().unwrap().labels.layers.count(3), 3);
        assert_eq!(s.undo(), 3);
        assert_eq!(s.selected_layer().unwrap().labels.layers.count(3), 0);
        assert_eq!(s.undo(), 0, "nothing left to undo");
        assert_eq!(s.redo(), 3);
        assert_eq!(s.selected_layer().unwrap().labels.unsaved_edits(), 1);
        s.remove_layer(id);
        assert!(s.layers.is_empty() && s.selected.is_none());
    }

    #[test]
    fn live_confusion_follows_paint_and_the_rules() {
        let mut s = Session::new(LabelTable::builtin());
        let pred = vec![1, 1, 2, 2, 3, 0];
        s.add_layer(
            new_layer(6, Some(pred.clone()), SaveTarget::default()),
            |_| (),
        )
        .unwrap();
        paint(&mut s, &[0, 1, 2], 1);
        let l = s.selected_layer().unwrap();
        let full = standard_iou(l.labels.layers.ground_truth(), &pred, &s.table).unwrap();
        assert_eq!(l.labels.scores.as_ref(), Some(&full));
        let m = l.labels.confusion().unwrap();
        assert_eq!(m.get(1, 1), 2, "two bed points predicted bed");
        assert_eq!(m.get(1, 2), 1, "one bed point predicted as label 2");
        assert_eq!(l.iou().unwrap()[1], Some(2.0 / 3.0));
        let rules = IouRules::default().with_unpainted(crate::eval::Unpainted::Background);
        s.set_iou_rules(rules);
        assert_eq!(s.selected_layer().unwrap().labels.rules(), rules);
        s.undo();
        let l = s.selected_layer().unwrap();
        assert_eq!(l.labels.confusion().unwrap().get(1, 1), 0);
    }

    #[test]
    fn journal_written_by_one_session_is_recovered_by_the_next() {
        let dir = std::env::temp_dir().join(format!("tl-session-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let save = SaveTarget {
            sidecar: Some(dir.join("cloud.ply.labels")),
            generation: 0,
            point_ids: None,
        };
        let mut first = Session::new(LabelTable::builtin());
        first
            .add_layer(new_layer(8, None, save.clone()), |_| ())
            .unwrap();
        paint(&mut first, &[1, 2], 3);
        paint(&mut first, &[5], 4);
        first.flush_journals();
        assert!(first.messages.is_empty(), "{:?}", first.messages);
        assert_eq!(
            first.selected_layer().unwrap().labels.journal_records(),
            Some(2)
        );
        drop(first);
        // The app ended without saving: the next session offers the edits.
        let mut next = Session::new(LabelTable::builtin());
        next.add_layer(new_layer(8, None, save), |_| ()).unwrap();
        let table = next.table.clone();
        let l = next.selected_layer_mut().unwrap();
        assert_eq!(l.labels.recovery.as_ref().map(|o| o.edits), Some(2));
        assert_eq!(paint(&mut next, &[0], 2), 0, "edits wait for the answer");
        let l = next.selected_layer_mut().unwrap();
        l.labels.accept_recovery(&table).unwrap();
        assert_eq!(l.labels.layers.ground_truth(), &[0, 3, 3, 0, 0, 4, 0, 0]);
        assert_eq!(
            l.labels.unsaved_edits(),
            0,
            "recovered edits are saved at once"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn labels_that_do_not_fit_become_a_message() {
        let mut s: Session<()> = Session::new(LabelTable::builtin());
        let mut new = new_layer(4, None, SaveTarget::default());
        new.ground_truth = Some(vec![1, 2]);
        assert!(s.add_layer(new, |_| ()).is_none());
        assert!(s.layers.is_empty());
        assert_eq!(s.messages.len(), 1, "{:?}", s.messages);
    }

    #[test]
    fn save_accept_and_rules_reach_every_layer() {
        let dir = std::env::temp_dir().join(format!("tl-session-save-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let sidecar = dir.join("cloud.ply.labels");
        let save = SaveTarget {
            sidecar: Some(sidecar.clone()),
            generation: 0,
            point_ids: None,
        };
        let mut s = Session::new(LabelTable::builtin());
        let first = s
            .add_layer(new_layer(4, Some(vec![2, 2, 3, 0]), save), |_| ())
            .unwrap();
        let second = s
            .add_layer(
                new_layer(3, Some(vec![1, 1, 1]), SaveTarget::default()),
                |_| (),
            )
            .unwrap();
        assert_eq!(
            s.selected,
            Some(first),
            "adding a layer keeps the selection"
        );
        // Accept the prediction for one class: only its points change, as one operation.
        s.accept_prediction(AcceptScope::Class(2), false);
        let l = s.selected_layer().unwrap();
        assert_eq!(l.labels.layers.ground_truth(), &[2, 2, 0, 0]);
        assert_eq!(l.labels.history.entries().len(), 1);
        s.save_selected();
        assert!(sidecar.is_file(), "{:?}", s.messages);
        assert!(s
            .messages
            .last()
            .unwrap()
            .starts_with("saved the ground truth of room"));
        assert_eq!(s.selected_layer().unwrap().labels.unsaved_edits(), 0);
        // The rules apply to every layer, the ones added later too.
        let rules = IouRules::default().with_unpainted(crate::eval::Unpainted::Background);
        s.set_iou_rules(rules);
        assert!(s.layers.iter().all(|l| l.labels.rules() == rules));
        s.add_layer(
            new_layer(2, Some(vec![1, 1]), SaveTarget::default()),
            |_| (),
        )
        .unwrap();
        assert_eq!(s.layers[2].labels.rules(), rules);
        // A layer without a sidecar cannot be saved: a message, nothing else.
        s.selected = Some(second);
        s.copy_prediction(false);
        let before = s.messages.len();
        s.save_selected();
        assert_eq!(s.messages.len(), before + 1);
        assert!(
            s.messages.last().unwrap().contains("Export"),
            "{:?}",
            s.messages
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
