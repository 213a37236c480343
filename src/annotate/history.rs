//! Undo / redo of ground-truth edits. Each operation stores only the changed point indices, their
//! previous labels and the new label(s), never a copy of the cloud. Every apply / undo / redo
//! reports a `Change` (which points changed, from what, to what) for incremental consumers such
//! as live IoU and the autosave journal.

use std::time::SystemTime;

use super::layers::LabelLayers;
use super::AnnotateError;
use crate::labels::{Change, LabelId, LabelValues, NewLabels, UNLABELED};

/// Selections at least this large are sorted before painting.
const SORT_THRESHOLD: usize = 4096;

/// `v` sorted ascending (LSD radix sort, three 11-bit digits).
fn radix_sorted(v: &[u32]) -> Vec<u32> {
    let mut a = v.to_vec();
    let mut b = vec![0u32; v.len()];
    for shift in [0u32, 11, 22] {
        let mut count = [0usize; 2048];
        for &x in &a {
            count[((x >> shift) & 0x7FF) as usize] += 1;
        }
        let mut sum = 0;
        for c in count.iter_mut() {
            let n = *c;
            *c = sum;
            sum += n;
        }
        for &x in &a {
            let d = ((x >> shift) & 0x7FF) as usize;
            b[count[d]] = x;
            count[d] += 1;
        }
        std::mem::swap(&mut a, &mut b);
    }
    a
}

/// One recorded edit.
#[derive(Debug, Clone, PartialEq)]
pub struct Operation {
    pub name: String,
    pub time: SystemTime,
    /// Changed points, in the order they were written.
    pub indices: Vec<u32>,
    /// Their labels before the edit.
    pub old: Vec<LabelId>,
    pub new: NewLabels,
    /// A stroke still in progress may be extended by the next dab.
    mergeable: bool,
}

impl Operation {
    fn new_values(&self) -> LabelValues<'_> {
        match &self.new {
            NewLabels::Uniform(l) => LabelValues::Uniform(*l),
            NewLabels::PerPoint(v) => LabelValues::PerPoint(v),
        }
    }

    /// The change this operation made.
    pub fn forward(&self) -> Change<'_> {
        Change {
            indices: &self.indices,
            old: LabelValues::PerPoint(&self.old),
            new: self.new_values(),
        }
    }

    /// Approximate heap bytes held.
    pub fn memory_bytes(&self) -> usize {
        let per_point = match &self.new {
            NewLabels::Uniform(_) => 8,
            NewLabels::PerPoint(_) => 12,
        };
        self.indices.len() * per_point + self.name.len()
    }
}

/// One row of the history panel.
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryEntry {
    pub name: String,
    pub point_count: usize,
    pub time: SystemTime,
    /// False for undone operations that redo would re-apply.
    pub applied: bool,
}

/// How paint writes labels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PaintOptions {
    /// Do not overwrite points that already have another non-zero label.
    pub protect_labelled: bool,
    /// Extend the last operation if it is an unfinished stroke of the same label (one undo step
    /// per brush stroke); call `History::end_stroke` on mouse release.
    pub continue_stroke: bool,
}

/// The undo stack: `ops[..applied]` are applied, the rest can be redone.
///
/// It also knows where the labels were last saved, so that the unsaved count is the number of
/// undo / redo steps between the labels now and the saved ones: undoing back to the saved state
/// gives 0, redoing away from it counts again.
#[derive(Debug, Default)]
pub struct History {
    ops: Vec<Operation>,
    applied: usize,
    saved: SavedPosition,
}

/// Where the saved labels are, relative to the stack: `ops[..at]` applied, then `gone` more
/// steps along operations that are no longer in the stack (a new edit after undoing past the
/// save drops the redo tail that led to it: the saved state is then out of reach, and the
/// count never returns to 0 without saving again).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
struct SavedPosition {
    at: usize,
    gone: usize,
}

impl History {
    pub fn new() -> Self {
        Self::default()
    }

    /// Paint `indices` with `label` (UNLABELED erases). Points already carrying `label`, and with
    /// `protect_labelled` points carrying another non-zero label, are skipped. Returns the
    /// change, or `None` when no point changed (nothing is recorded then).
    pub fn paint(
        &mut self,
        layers: &mut LabelLayers,
        indices: &[u32],
        label: LabelId,
        options: PaintOptions,
        name: &str,
    ) -> Result<Option<Change<'_>>, AnnotateError> {
        LabelLayers::check_label(label)?;
        layers.check_indices(indices)?;
        // Large selections are written in index order: memory is then touched sequentially by
        // the paint and by its undo / redo (a 1M-point fill undoes in a few ms).
        let sorted;
        let indices =
            if indices.len() >= SORT_THRESHOLD && !indices.windows(2).all(|w| w[0] <= w[1]) {
                sorted = radix_sorted(indices);
                &sorted[..]
            } else {
                indices
            };
        let mut changed = Vec::with_capacity(indices.len());
        let mut old = Vec::with_capacity(indices.len());
        for &i in indices {
            let current = layers.ground_truth()[i as usize];
            if current == label || (options.protect_labelled && current != UNLABELED) {
                continue;
            }
            layers.write(i as usize, label);
            changed.push(i);
            old.push(current);
        }
        if changed.is_empty() {
            return Ok(None);
        }
        let merge = options.continue_stroke
            && self.applied == self.ops.len()
            && self
                .ops
                .last()
                .is_some_and(|op| op.mergeable && op.new == NewLabels::Uniform(label));
        self.drop_redo_tail();
        let start = if merge {
            // `merge` implies a last operation exists.
            match self.ops.last_mut() {
                Some(op) => {
                    let start = op.indices.len();
                    op.indices.extend_from_slice(&changed);
                    op.old.extend_from_slice(&old);
                    start
                }
                None => 0,
            }
        } else {
            self.ops.push(Operation {
                name: name.to_string(),
                time: SystemTime::now(),
                indices: changed,
                old,
                new: NewLabels::Uniform(label),
                mergeable: options.continue_stroke,
            });
            self.applied = self.ops.len();
            0
        };
        Ok(self.ops.last().map(|op| Change {
            indices: &op.indices[start..],
            old: LabelValues::PerPoint(&op.old[start..]),
            new: LabelValues::Uniform(label),
        }))
    }

    /// Erase `indices` to unlabeled.
    pub fn erase(
        &mut self,
        layers: &mut LabelLayers,
        indices: &[u32],
        name: &str,
    ) -> Result<Option<Change<'_>>, AnnotateError> {
        self.paint(layers, indices, UNLABELED, PaintOptions::default(), name)
    }

    /// Finish the current brush stroke: the next paint starts a new operation.
    pub fn end_stroke(&mut self) {
        if let Some(op) = self.ops.last_mut() {
            op.mergeable = false;
        }
    }

    /// Set per-point labels (`labels[k]` for `indices[k]`) as one operation; with
    /// `protect_labelled`, points with a non-zero label are kept.
    pub fn set_labels(
        &mut self,
        layers: &mut LabelLayers,
        indices: &[u32],
        labels: &[LabelId],
        protect_labelled: bool,
        name: &str,
    ) -> Result<Option<Change<'_>>, AnnotateError> {
        if indices.len() != labels.len() {
            return Err(AnnotateError::WrongLength {
                expected: indices.len(),
                actual: labels.len(),
            });
        }
        layers.check_indices(indices)?;
        if let Some(&label) = labels.iter().max() {
            LabelLayers::check_label(label)?;
        }
        // A point listed twice takes its last label, so that each operation lists it once.
        let coalesced: Vec<(u32, LabelId)>;
        let (indices, labels): (Vec<u32>, Vec<LabelId>) = if indices.windows(2).all(|w| w[0] < w[1])
        {
            (indices.to_vec(), labels.to_vec())
        } else {
            let mut pairs: Vec<(u32, LabelId)> = indices
                .iter()
                .copied()
                .zip(labels.iter().copied())
                .collect();
            pairs.sort_by_key(|p| p.0);
            coalesced = pairs
                .chunk_by(|a, b| a.0 == b.0)
                .filter_map(|run| run.last().copied())
                .collect();
            coalesced.into_iter().unzip()
        };
        let mut changed = Vec::new();
        let mut old = Vec::new();
        let mut new = Vec::new();
        for (&i, &label) in indices.iter().zip(&labels) {
            let current = layers.ground_truth()[i as usize];
            if current == label || (protect_labelled && current != UNLABELED) {
                continue;
            }
            layers.write(i as usize, label);
            changed.push(i);
            old.push(current);
            new.push(label);
        }
        Ok(self.record(changed, old, NewLabels::PerPoint(new), name))
    }

    /// Replace the whole ground truth by `labels` (import) as one undoable operation.
    pub fn replace_all(
        &mut self,
        layers: &mut LabelLayers,
        labels: &[LabelId],
        name: &str,
    ) -> Result<Option<Change<'_>>, AnnotateError> {
        if labels.len() != layers.len() {
            return Err(AnnotateError::WrongLength {
                expected: layers.len(),
                actual: labels.len(),
            });
        }
        let indices: Vec<u32> = (0..labels.len() as u32).collect();
        self.set_labels(layers, &indices, labels, false, name)
    }

    /// Copy the prediction layer into ground truth as a starting point (one operation).
    pub fn copy_prediction(
        &mut self,
        layers: &mut LabelLayers,
        protect_labelled: bool,
    ) -> Result<Option<Change<'_>>, AnnotateError> {
        let prediction = layers
            .prediction()
            .ok_or(AnnotateError::NoPrediction)?
            .to_vec();
        let indices: Vec<u32> = (0..prediction.len() as u32).collect();
        self.set_labels(
            layers,
            &indices,
            &prediction,
            protect_labelled,
            "copy prediction",
        )
    }

    fn record(
        &mut self,
        indices: Vec<u32>,
        old: Vec<LabelId>,
        new: NewLabels,
        name: &str,
    ) -> Option<Change<'_>> {
        if indices.is_empty() {
            return None;
        }
        self.drop_redo_tail();
        self.ops.push(Operation {
            name: name.to_string(),
            time: SystemTime::now(),
            indices,
            old,
            new,
            mergeable: false,
        });
        self.applied = self.ops.len();
        self.ops.last().map(Operation::forward)
    }

    /// Undo the last applied operation; returns the change it made (old = the labels it
    /// removed, new = the restored ones), or `None` when there is nothing to undo.
    /// Undo and redo (even when there is nothing to do) end a stroke in progress.
    pub fn undo(&mut self, layers: &mut LabelLayers) -> Option<Change<'_>> {
        self.end_stroke();
        if self.applied == 0 {
            return None;
        }
        self.applied -= 1;
        let op = &mut self.ops[self.applied];
        op.mergeable = false;
        for (&i, &old) in op.indices.iter().zip(&op.old).rev() {
            layers.write(i as usize, old);
        }
        let op = &self.ops[self.applied];
        Some(Change {
            indices: &op.indices,
            old: op.new_values(),
            new: LabelValues::PerPoint(&op.old),
        })
    }

    /// Re-apply the next undone operation.
    pub fn redo(&mut self, layers: &mut LabelLayers) -> Option<Change<'_>> {
        self.end_stroke();
        let op = self.ops.get(self.applied)?;
        match &op.new {
            NewLabels::Uniform(l) => {
                for &i in &op.indices {
                    layers.write(i as usize, *l);
                }
            }
            NewLabels::PerPoint(v) => {
                for (&i, &l) in op.indices.iter().zip(v) {
                    layers.write(i as usize, l);
                }
            }
        }
        self.applied += 1;
        Some(op.forward())
    }

    pub fn can_undo(&self) -> bool {
        self.applied > 0
    }

    pub fn can_redo(&self) -> bool {
        self.applied < self.ops.len()
    }

    /// Operations, oldest first (applied and undone).
    pub fn operations(&self) -> &[Operation] {
        &self.ops
    }

    /// Rows for a history panel, oldest first.
    pub fn entries(&self) -> Vec<HistoryEntry> {
        self.ops
            .iter()
            .enumerate()
            .map(|(k, op)| HistoryEntry {
                name: op.name.clone(),
                point_count: op.indices.len(),
                time: op.time,
                applied: k < self.applied,
            })
            .collect()
    }

    /// Heap bytes held by all operations.
    pub fn memory_bytes(&self) -> usize {
        self.ops.iter().map(Operation::memory_bytes).sum()
    }

    /// Drop all operations (e.g. after loading another cloud). The labels stay as they are, so
    /// they stay as many edits away from the saved ones (with no way back but saving).
    pub fn clear(&mut self) {
        let unsaved = self.unsaved_edits();
        self.ops.clear();
        self.applied = 0;
        self.saved = SavedPosition {
            at: 0,
            gone: unsaved,
        };
    }

    /// Drop the undone operations before a new one is recorded; when the saved state was among
    /// them it moves out of reach (see [`SavedPosition`]).
    fn drop_redo_tail(&mut self) {
        if self.saved.at > self.applied {
            self.saved.gone += self.saved.at - self.applied;
            self.saved.at = self.applied;
        }
        self.ops.truncate(self.applied);
    }

    /// The labels as they are now were saved: the unsaved count restarts at 0. Ends a stroke
    /// in progress (a later dab must be a new, unsaved step).
    pub fn mark_saved(&mut self) {
        self.end_stroke();
        self.saved = SavedPosition {
            at: self.applied,
            gone: 0,
        };
    }

    /// Undo / redo steps between the labels now and the last saved ones (0: as saved; a new
    /// history counts from its start).
    pub fn unsaved_edits(&self) -> usize {
        self.applied.abs_diff(self.saved.at) + self.saved.gone
    }

    /// The labels are as they were last saved.
    pub fn is_saved(&self) -> bool {
        self.unsaved_edits() == 0
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn paint_undo_redo_restores_labels_and_counts() {
        let mut layers = LabelLayers::from_ground_truth(vec![0, 2, 0, 0, 5]).unwrap();
        let mut h = History::new();
        let ch = h
            .paint(&mut layers, &[0, 1, 2], 3, PaintOptions::default(), "brush")
            .unwrap()
            .unwrap();
        assert_eq!(
            ch.iter().collect::<Vec<_>>(),
            vec![(0, 0, 3), (1, 2, 3), (2, 0, 3)]
        );
        assert_eq!(layers.ground_truth(), &[3, 3, 3, 0, 5]);
        assert_eq!(layers.count(3), 3);
        let ch = h.undo(&mut layers).unwrap();
        assert_eq!(
            ch.iter().collect::<Vec<_>>(),
            vec![(0, 3, 0), (1, 3, 2), (2, 3, 0)]
        );
        assert_eq!(layers.ground_truth(), &[0, 2, 0, 0, 5]);
        assert_eq!(layers.counts(), vec![(0, 3), (2, 1), (5, 1)]);
        h.redo(&mut layers).unwrap();
        assert_eq!(layers.ground_truth(), &[3, 3, 3, 0, 5]);
        assert!(h.redo(&mut layers).is_none());
    }

    #[test]
    fn protect_labelled_keeps_other_labels() {
        let mut layers = LabelLayers::from_ground_truth(vec![0, 2, 0, 3]).unwrap();
        let mut h = History::new();
        let opts = PaintOptions {
            protect_labelled: true,
            ..Default::default()
        };
        let ch = h
            .paint(&mut layers, &[0, 1, 2, 3], 3, opts, "brush")
            .unwrap()
            .unwrap();
        assert_eq!(ch.indices, &[0, 2]);
        assert_eq!(layers.ground_truth(), &[3, 2, 3, 3]);
        h.erase(&mut layers, &[1, 3], "erase").unwrap();
        assert_eq!(layers.ground_truth(), &[3, 0, 3, 0]);
        assert_eq!(
            h.entries()
                .iter()
                .map(|e| e.point_count)
                .collect::<Vec<_>>(),
            vec![2, 2]
        );
    }

    #[test]
    fn stroke_dabs_merge_into_one_operation() {
        let mut layers = LabelLayers::new(6);
        let mut h = History::new();
        let opts = PaintOptions {
            continue_stroke: true,
            ..Default::default()
        };
        h.paint(&mut layers, &[0, 1], 4, opts, "brush").unwrap();
        let ch = h
            .paint(&mut layers, &[1, 2], 4, opts, "brush")
            .unwrap()
            .unwrap();
        assert_eq!(ch.indices, &[2]);
        h.end_stroke();
        h.paint(&mut layers, &[3], 4, opts, "brush").unwrap();
        assert_eq!(h.operations().len(), 2);
        h.undo(&mut layers);
        h.undo(&mut layers);
        assert_eq!(layers.ground_truth(), &[0; 6]);
    }

    #[test]
    fn new_edit_after_undo_drops_redo_tail() {
        let mut layers = LabelLayers::new(3);
        let mut h = History::new();
        h.paint(&mut layers, &[0], 1, PaintOptions::default(), "a")
            .unwrap();
        h.undo(&mut layers);
        h.paint(&mut layers, &[1], 2, PaintOptions::default(), "b")
            .unwrap();
        assert!(!h.can_redo());
        assert_eq!(h.entries().len(), 1);
        assert_eq!(layers.ground_truth(), &[0, 2, 0]);
    }

    #[test]
    fn copy_prediction_is_one_undoable_operation() {
        let mut layers = LabelLayers::from_ground_truth(vec![0, 0, 7]).unwrap();
        let mut h = History::new();
        assert!(matches!(
            h.copy_prediction(&mut layers, false),
            Err(AnnotateError::NoPrediction)
        ));
        layers.set_prediction(Some(vec![1, 2, 3])).unwrap();
        h.copy_prediction(&mut layers, true).unwrap();
        assert_eq!(layers.ground_truth(), &[1, 2, 7]);
        h.undo(&mut layers);
        assert_eq!(layers.ground_truth(), &[0, 0, 7]);
    }

    #[test]
    fn unsaved_edits_follow_undo_and_redo_back_to_the_saved_state() {
        let mut layers = LabelLayers::new(4);
        let mut h = History::new();
        let opts = PaintOptions::default();
        assert!(h.is_saved());
        h.paint(&mut layers, &[0], 1, opts, "a").unwrap();
        h.paint(&mut layers, &[1], 1, opts, "b").unwrap();
        assert_eq!(h.unsaved_edits(), 2);
        h.undo(&mut layers);
        h.undo(&mut layers);
        assert_eq!(h.unsaved_edits(), 0, "undone back to the start");
        assert!(h.is_saved());
        assert!(h.undo(&mut layers).is_none());
        assert_eq!(h.unsaved_edits(), 0, "nothing to undo changes nothing");
        h.redo(&mut layers);
        assert_eq!(h.unsaved_edits(), 1, "redo counts again");
        // Saved after "a": undoing it is one step away, as is redoing "b".
        h.mark_saved();
        assert!(h.is_saved());
        h.undo(&mut layers);
        assert_eq!(h.unsaved_edits(), 1);
        h.redo(&mut layers);
        h.redo(&mut layers);
        assert_eq!(h.unsaved_edits(), 1);
        h.undo(&mut layers);
        assert!(h.is_saved());
    }

    #[test]
    fn a_new_edit_after_undoing_past_the_save_never_counts_back_to_zero() {
        let mut layers = LabelLayers::new(4);
        let mut h = History::new();
        let opts = PaintOptions::default();
        h.paint(&mut layers, &[0], 1, opts, "a").unwrap();
        h.paint(&mut layers, &[1], 1, opts, "b").unwrap();
        h.mark_saved();
        h.undo(&mut layers);
        h.undo(&mut layers);
        // "c" drops "a" and "b", the way to the saved labels: 2 back, then 1 forward.
        h.paint(&mut layers, &[2], 2, opts, "c").unwrap();
        assert_eq!(h.unsaved_edits(), 3);
        h.undo(&mut layers);
        assert_eq!(h.unsaved_edits(), 2, "still the two saved edits away");
        h.mark_saved();
        assert_eq!(h.unsaved_edits(), 0);
        h.paint(&mut layers, &[3], 2, opts, "d").unwrap();
        h.clear();
        assert_eq!(
            h.unsaved_edits(),
            1,
            "clearing the history keeps the labels unsaved"
        );
    }

    #[test]
    fn saving_mid_stroke_makes_the_next_dab_a_new_unsaved_step() {
        let mut layers = LabelLayers::new(4);
        let mut h = History::new();
        let brush = PaintOptions {
            continue_stroke: true,
            ..Default::default()
        };
        h.paint(&mut layers, &[0], 1, brush, "brush").unwrap();
        h.paint(&mut layers, &[1], 1, brush, "brush").unwrap();
        assert_eq!(h.unsaved_edits(), 1, "one stroke is one edit");
        h.mark_saved();
        h.paint(&mut layers, &[2], 1, brush, "brush").unwrap();
        assert_eq!(h.operations().len(), 2);
        assert_eq!(h.unsaved_edits(), 1);
        h.undo(&mut layers);
        assert!(h.is_saved());
        assert_eq!(layers.ground_truth(), &[1, 1, 0, 0]);
    }

    #[test]
    fn radix_sort_sorts() {
        let v: Vec<u32> = (0..10_000u32)
            .map(|k| k.wrapping_mul(2_654_435_761))
            .collect();
        let mut want = v.clone();
        want.sort_unstable();
        assert_eq!(radix_sorted(&v), want);
    }

    #[test]
    fn large_paint_is_recorded_in_index_order_and_undoes() {
        let n = 50_000u32;
        let mut layers = LabelLayers::new(n as usize);
        let mut h = History::new();
        let idx: Vec<u32> = (0..10_000u32).map(|k| (k * 7919) % n).collect();
        let ch = h
            .paint(&mut layers, &idx, 2, PaintOptions::default(), "fill")
            .unwrap()
            .unwrap();
        assert!(ch.indices.windows(2).all(|w| w[0] < w[1]));
        assert_eq!(layers.count(2), 10_000);
        h.undo(&mut layers);
        assert_eq!(layers.count(0), n as u64);
    }

    #[test]
    fn bad_input_is_refused_without_change() {
        let mut layers = LabelLayers::new(2);
        let mut h = History::new();
        assert!(h
            .paint(&mut layers, &[0, 5], 1, PaintOptions::default(), "x")
            .is_err());
        assert!(h
            .paint(&mut layers, &[0], 70_000, PaintOptions::default(), "x")
            .is_err());
        assert_eq!(layers.ground_truth(), &[0, 0]);
        assert!(!h.can_undo());
    }
}
