//! Standard IoU from a confusion matrix, by the rules of ScanNet's evaluate_semantic_label.py and
//! SemanticKITTI's ioueval: ground-truth "unlabeled" ignored, predicted "unlabeled" on a labelled
//! point is a false negative, IoU = TP / (TP + FP + FN). No point matching here (see `paper`).

use serde::{Deserialize, Serialize};

use super::confusion::ConfusionMatrix;
use super::EvalError;
use crate::labels::{LabelId, LabelTable, UNLABELED};

/// Per-class counts and IoU.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassScore {
    pub name: String,
    pub id: LabelId,
    /// `None` when TP + FP + FN = 0 (the class is in neither labelling): shown "-", not averaged.
    pub iou: Option<f64>,
    pub tp: u64,
    pub fp: u64,
    #[serde(rename = "fn")]
    pub fn_: u64,
}

/// Scores of one evaluation: one entry per label id 1..num_labels, the mean IoU over the classes
/// with a non-empty denominator, and the overall accuracy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    pub classes: Vec<ClassScore>,
    /// Mean of the `Some` IoUs; `None` when no class has any point.
    pub miou: Option<f64>,
    /// Correctly predicted / ground-truth-labelled points; `None` when nothing is labelled.
    pub accuracy: Option<f64>,
}

impl Scores {
    /// Standard scores of a confusion matrix. For class c >= 1 (row = ground truth):
    /// TP = M[c][c]; FN = sum over all predictions j != c of M[c][j] (j = 0 "unlabeled" included);
    /// FP = sum over ground-truth rows i >= 1, i != c of M[i][c] (row 0 is ignored ground truth).
    /// Accuracy = sum of M[c][c] over c >= 1 / sum of rows 1.. .
    pub fn from_confusion(m: &ConfusionMatrix, table: &LabelTable) -> Self {
        let n = m.num_labels() as LabelId;
        let mut classes = Vec::with_capacity(n.saturating_sub(1) as usize);
        let mut correct = 0u64;
        let mut labelled = 0u64;
        for c in 1..n {
            let tp = m.get(c, c);
            let row = m.row_sum(c);
            let column: u64 = (1..n).map(|i| m.get(i, c)).sum();
            let fn_ = row - tp;
            let fp = column - tp;
            correct += tp;
            labelled += row;
            classes.push(ClassScore {
                name: table.name(c),
                id: c,
                iou: iou(tp, fp, fn_),
                tp,
                fp,
                fn_,
            });
        }
        let accuracy = (labelled > 0).then(|| correct as f64 / labelled as f64);
        Self {
            miou: mean_iou(&classes),
            classes,
            accuracy,
        }
    }

    /// The score of one class id.
    pub fn class(&self, id: LabelId) -> Option<&ClassScore> {
        self.classes.iter().find(|c| c.id == id)
    }
}

/// TP / (TP + FP + FN), `None` for an empty denominator.
pub fn iou(tp: u64, fp: u64, fn_: u64) -> Option<f64> {
    let d = tp + fp + fn_;
    (d > 0).then(|| tp as f64 / d as f64)
}

/// Mean of the defined IoUs.
pub fn mean_iou(classes: &[ClassScore]) -> Option<f64> {
    let defined: Vec<f64> = classes.iter().filter_map(|c| c.iou).collect();
    (!defined.is_empty()).then(|| defined.iter().sum::<f64>() / defined.len() as f64)
}

/// Standard IoU of two labellings of the same points (same order), over the table's ids.
pub fn standard_iou(
    gt: &[LabelId],
    pred: &[LabelId],
    table: &LabelTable,
) -> Result<Scores, EvalError> {
    let m = ConfusionMatrix::from_labels(gt, pred, table.max_id() as usize + 1)?;
    Ok(Scores::from_confusion(&m, table))
}

/// Whether a label counts (is not "unlabeled").
pub fn is_labelled(label: LabelId) -> bool {
    label != UNLABELED
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_case_by_hand() {
        let t = LabelTable::builtin();
        // gt:   0 1 1 1 2 2 3
        // pred: 2 1 1 0 2 1 3
        let s = standard_iou(&[0, 1, 1, 1, 2, 2, 3], &[2, 1, 1, 0, 2, 1, 3], &t).unwrap();
        let bed = s.class(1).unwrap();
        assert_eq!((bed.tp, bed.fp, bed.fn_), (2, 1, 1));
        assert_eq!(bed.iou, Some(0.5));
        let shelf = s.class(2).unwrap();
        // the prediction "shelf" on the ignored point is not a false positive
        assert_eq!((shelf.tp, shelf.fp, shelf.fn_), (1, 0, 1));
        assert_eq!(s.class(3).unwrap().iou, Some(1.0));
        assert_eq!(s.class(4).unwrap().iou, None);
        assert_eq!(s.miou, Some((0.5 + 0.5 + 1.0) / 3.0));
        assert_eq!(s.accuracy, Some(4.0 / 6.0));
        assert_eq!(s.classes.len(), 11);
    }
}
