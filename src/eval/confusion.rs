//! Confusion matrices of ground truth x prediction over label ids `0..num_labels`, built in one
//! pass or kept up to date from changed points only (live IoU while painting). Counting only: the
//! IoU rules live in `iou`.

use super::{EvalError, Layer};
use crate::labels::{LabelId, LabelTable};

/// Counts of (ground-truth label, predicted label) pairs; row = ground truth, column = prediction.
/// Every label id must be `< num_labels` (ids outside the label table are rejected, not counted:
/// they mean a labelling that was not mapped to the final labels, and silently scoring it would
/// give meaningless numbers).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfusionMatrix {
    num_labels: usize,
    counts: Vec<u64>,
}

impl ConfusionMatrix {
    /// An all-zero matrix over ids `0..num_labels`.
    pub fn new(num_labels: usize) -> Self {
        Self {
            num_labels,
            counts: vec![0; num_labels * num_labels],
        }
    }

    /// An all-zero matrix over the ids of a label table (`0..=max_id`).
    pub fn for_table(table: &LabelTable) -> Self {
        Self::new(table.max_id() as usize + 1)
    }

    /// Count the pairs `(gt[i], pred[i])`. The slices must have the same length.
    pub fn from_labels(
        gt: &[LabelId],
        pred: &[LabelId],
        num_labels: usize,
    ) -> Result<Self, EvalError> {
        if gt.len() != pred.len() {
            return Err(EvalError::LengthMismatch {
                gt: gt.len(),
                pred: pred.len(),
            });
        }
        check_range(gt, num_labels, Layer::GroundTruth)?;
        check_range(pred, num_labels, Layer::Prediction)?;
        let mut m = Self::new(num_labels);
        for (&g, &p) in gt.iter().zip(pred) {
            m.counts[g as usize * num_labels + p as usize] += 1;
        }
        Ok(m)
    }

    /// Number of label ids (rows = columns).
    pub fn num_labels(&self) -> usize {
        self.num_labels
    }

    /// Count of points with ground truth `gt` predicted as `pred` (0 for ids outside the matrix).
    pub fn get(&self, gt: LabelId, pred: LabelId) -> u64 {
        self.index(gt, pred).map(|i| self.counts[i]).unwrap_or(0)
    }

    /// Row-major counts (`num_labels * num_labels`).
    pub fn counts(&self) -> &[u64] {
        &self.counts
    }

    /// Sum of a ground-truth row.
    pub fn row_sum(&self, gt: LabelId) -> u64 {
        let n = self.num_labels;
        let g = gt as usize;
        if g >= n {
            return 0;
        }
        self.counts[g * n..(g + 1) * n].iter().sum()
    }

    /// Total number of counted points.
    pub fn total(&self) -> u64 {
        self.counts.iter().sum()
    }

    fn index(&self, gt: LabelId, pred: LabelId) -> Option<usize> {
        let (g, p) = (gt as usize, pred as usize);
        (g < self.num_labels && p < self.num_labels).then_some(g * self.num_labels + p)
    }

    /// Add one (gt, pred) pair. Ids must be in range (checked by the callers in this module).
    fn add(&mut self, gt: LabelId, pred: LabelId) {
        self.counts[gt as usize * self.num_labels + pred as usize] += 1;
    }

    /// Remove one (gt, pred) pair that was counted before.
    fn remove(&mut self, gt: LabelId, pred: LabelId) {
        let c = &mut self.counts[gt as usize * self.num_labels + pred as usize];
        *c = c.saturating_sub(1);
    }
}

fn check_range(labels: &[LabelId], num_labels: usize, layer: Layer) -> Result<(), EvalError> {
    match labels.iter().position(|&l| l as usize >= num_labels) {
        Some(point) => Err(EvalError::LabelOutOfTable {
            layer,
            point,
            label: labels[point],
            max: num_labels.saturating_sub(1) as LabelId,
        }),
        None => Ok(()),
    }
}

/// One changed point: its index and its label before and after (what a paint stroke or an undo
/// step records).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LabelChange {
    pub point: usize,
    pub old: LabelId,
    pub new: LabelId,
}

/// A confusion matrix kept equal to `ConfusionMatrix::from_labels(gt, pred)` while either
/// labelling changes: each change moves one count, so a stroke of k points costs O(k), not
/// O(points). It owns copies of both label arrays so it can check each change's `old` label
/// (a mismatch means the caller missed an edit, and is reported instead of corrupting counts).
#[derive(Debug, Clone)]
pub struct IncrementalConfusion {
    matrix: ConfusionMatrix,
    gt: Vec<LabelId>,
    pred: Vec<LabelId>,
}

impl IncrementalConfusion {
    /// Start from two full labellings of the same points.
    pub fn new(gt: Vec<LabelId>, pred: Vec<LabelId>, num_labels: usize) -> Result<Self, EvalError> {
        let matrix = ConfusionMatrix::from_labels(&gt, &pred, num_labels)?;
        Ok(Self { matrix, gt, pred })
    }

    pub fn matrix(&self) -> &ConfusionMatrix {
        &self.matrix
    }

    pub fn ground_truth(&self) -> &[LabelId] {
        &self.gt
    }

    pub fn prediction(&self) -> &[LabelId] {
        &self.pred
    }

    /// Apply ground-truth edits in order. On error nothing is changed.
    pub fn apply_gt_changes(&mut self, changes: &[LabelChange]) -> Result<(), EvalError> {
        self.apply(Layer::GroundTruth, changes)
    }

    /// Apply prediction edits (a user correcting a method's output) in order. On error nothing
    /// is changed.
    pub fn apply_pred_changes(&mut self, changes: &[LabelChange]) -> Result<(), EvalError> {
        self.apply(Layer::Prediction, changes)
    }

    /// Set one ground-truth label (old label taken from the stored array).
    pub fn set_gt(&mut self, point: usize, new: LabelId) -> Result<(), EvalError> {
        let old = *self.gt.get(point).ok_or(EvalError::PointOutOfRange {
            layer: Layer::GroundTruth,
            point,
            len: self.gt.len(),
        })?;
        self.apply_gt_changes(&[LabelChange { point, old, new }])
    }

    /// Set one predicted label (old label taken from the stored array).
    pub fn set_pred(&mut self, point: usize, new: LabelId) -> Result<(), EvalError> {
        let old = *self.pred.get(point).ok_or(EvalError::PointOutOfRange {
            layer: Layer::Prediction,
            point,
            len: self.pred.len(),
        })?;
        self.apply_pred_changes(&[LabelChange { point, old, new }])
    }

    fn apply(&mut self, layer: Layer, changes: &[LabelChange]) -> Result<(), EvalError> {
        for (done, change) in changes.iter().enumerate() {
            if let Err(e) = self.apply_one(layer, change) {
                // Undo what this batch already applied, newest first.
                for c in changes[..done].iter().rev() {
                    let back = LabelChange {
                        point: c.point,
                        old: c.new,
                        new: c.old,
                    };
                    // Reverting a change that was just applied cannot fail.
                    let _ = self.apply_one(layer, &back);
                }
                return Err(e);
            }
        }
        Ok(())
    }

    fn apply_one(&mut self, layer: Layer, change: &LabelChange) -> Result<(), EvalError> {
        let n = self.matrix.num_labels;
        let len = self.gt.len();
        let LabelChange { point, old, new } = *change;
        if point >= len {
            return Err(EvalError::PointOutOfRange { layer, point, len });
        }
        if new as usize >= n {
            return Err(EvalError::LabelOutOfTable {
                layer,
                point,
                label: new,
                max: n.saturating_sub(1) as LabelId,
            });
        }
        let (g, p) = (self.gt[point], self.pred[point]);
        let actual = match layer {
            Layer::GroundTruth => g,
            Layer::Prediction => p,
        };
        if actual != old {
            return Err(EvalError::StaleChange {
                layer,
                point,
                claimed: old,
                actual,
            });
        }
        self.matrix.remove(g, p);
        match layer {
            Layer::GroundTruth => {
                self.matrix.add(new, p);
                self.gt[point] = new;
            }
            Layer::Prediction => {
                self.matrix.add(g, new);
                self.pred[point] = new;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_pairs_and_rejects_bad_input() {
        let m = ConfusionMatrix::from_labels(&[0, 1, 1, 2], &[1, 1, 2, 2], 3).unwrap();
        assert_eq!(m.get(1, 1), 1);
        assert_eq!(m.get(1, 2), 1);
        assert_eq!(m.get(0, 1), 1);
        assert_eq!(m.row_sum(1), 2);
        assert_eq!(m.total(), 4);
        let e = ConfusionMatrix::from_labels(&[0, 5], &[0, 0], 3)
            .unwrap_err()
            .to_string();
        assert!(e.contains("ground truth point 1 has label 5"), "{e}");
        assert!(ConfusionMatrix::from_labels(&[0], &[0, 0], 3).is_err());
    }

    #[test]
    fn incremental_checks_old_labels_and_rolls_back() {
        let mut inc = IncrementalConfusion::new(vec![1, 1, 2], vec![1, 2, 2], 3).unwrap();
        let before = inc.matrix().clone();
        let e = inc
            .apply_gt_changes(&[
                LabelChange {
                    point: 0,
                    old: 1,
                    new: 2,
                },
                LabelChange {
                    point: 1,
                    old: 2,
                    new: 0,
                },
            ])
            .unwrap_err();
        assert!(
            matches!(
                e,
                EvalError::StaleChange {
                    point: 1,
                    claimed: 2,
                    actual: 1,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(inc.matrix(), &before);
        assert_eq!(inc.ground_truth(), &[1, 1, 2]);
        inc.set_pred(0, 0).unwrap();
        assert_eq!(
            inc.matrix(),
            &ConfusionMatrix::from_labels(&[1, 1, 2], &[0, 2, 2], 3).unwrap()
        );
        assert!(inc.set_gt(3, 1).is_err());
        assert!(inc.set_gt(0, 9).is_err());
    }
}
