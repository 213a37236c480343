//! Standard IoU from a confusion matrix: IoU = TP / (TP + FP + FN) per object label, with the
//! rules of [`IouRules`] for ground truth that is unannotated (0) or background (a point known to
//! be none of the labels). The ScanNet rule (`IouRules::scannet`) is ScanNet's
//! evaluate_semantic_label.py. No point matching here (see `paper`).

use serde::{Deserialize, Serialize};

use super::confusion::ConfusionMatrix;
use super::EvalError;
use crate::labels::{LabelId, LabelTable, UNLABELED};

/// How ground-truth 0 ("unlabeled") is read.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Unpainted {
    /// Not annotated: ignored (predictions there are neither right nor wrong).
    #[default]
    Ignore,
    /// Background: every ground-truth 0 point is read as background (for painted clouds that
    /// have no background labels at all: whatever is not painted is wall, floor, ...).
    Background,
}

impl Unpainted {
    pub fn name(self) -> &'static str {
        match self {
            Unpainted::Ignore => "ignore",
            Unpainted::Background => "background",
        }
    }
}

/// The rules of a standard IoU. Default: background counted, unpainted points ignored.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct IouRules {
    /// How ground-truth 0 is read.
    pub unpainted: Unpainted,
    /// The ScanNet rule: background ground truth is ignored exactly like 0 (a predicted label on
    /// a wall is no error); numbers comparable with ScanNet's script. `unpainted` does not matter.
    pub scannet: bool,
}

impl IouRules {
    /// ScanNet's evaluate_semantic_label.py: only object ground truth counts.
    pub fn scannet() -> Self {
        Self {
            unpainted: Unpainted::Ignore,
            scannet: true,
        }
    }

    /// The same rules with another reading of ground-truth 0.
    pub fn with_unpainted(self, unpainted: Unpainted) -> Self {
        Self { unpainted, ..self }
    }

    /// One line saying what these rules count.
    pub fn describe(&self) -> String {
        if self.scannet {
            return "ScanNet rule: ground-truth unlabeled and background ignored".into();
        }
        match self.unpainted {
            Unpainted::Ignore => {
                "background counted (a label on a background point is a false positive); \
                 unpainted points ignored"
                    .into()
            }
            Unpainted::Background => {
                "background counted (a label on a background point is a false positive); \
                 unpainted points read as background"
                    .into()
            }
        }
    }

    /// How ground-truth row `gt` takes part under these rules.
    fn row_kind(&self, gt: LabelId, table: &LabelTable) -> RowKind {
        if table.is_scored(gt) {
            RowKind::Object
        } else if self.scannet {
            RowKind::Ignored
        } else if gt == UNLABELED {
            match self.unpainted {
                Unpainted::Ignore => RowKind::Ignored,
                Unpainted::Background => RowKind::Background,
            }
        } else if Some(gt) == table.background() {
            RowKind::Background
        } else {
            RowKind::Ignored
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum RowKind {
    Object,
    Background,
    Ignored,
}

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

/// Scores of one evaluation: one entry per object label (the table's scored labels; background
/// is never a class), the mean IoU over the classes with a non-empty denominator, the overall
/// accuracy, and the rules they were computed with.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scores {
    pub classes: Vec<ClassScore>,
    /// Mean of the `Some` IoUs; `None` when no class has any point.
    pub miou: Option<f64>,
    /// Correctly predicted / counted ground-truth points (object or background); `None` when
    /// nothing is counted. A background point is correct when predicted unlabeled or background.
    pub accuracy: Option<f64>,
    /// The standard rules these scores follow; `None` for the paper's IoU.
    #[serde(default)]
    pub rules: Option<IouRules>,
    /// mIoU of the same labellings by the ScanNet rule (standard IoU only; equal to `miou` when
    /// `rules` is the ScanNet rule).
    #[serde(default)]
    pub miou_scannet: Option<f64>,
    /// Ground-truth points read as background under `rules` (0 under the ScanNet rule and in
    /// paper mode).
    #[serde(default)]
    pub gt_background: u64,
}

impl Scores {
    /// Standard scores of a confusion matrix (row = ground truth, column = prediction). Rows are
    /// object labels, background (the background label; also 0 under `Unpainted::Background`) or
    /// ignored (0 under `Unpainted::Ignore`; background too under the ScanNet rule). For each
    /// object label c: TP = M[c][c]; FN = row c minus TP (a prediction of unlabeled or background
    /// on an object point is a miss); FP = sum over object and background rows i != c of M[i][c].
    /// Accuracy = (sum of M[c][c] + background rows predicted unlabeled or background) / points
    /// of object and background rows.
    pub fn from_confusion(m: &ConfusionMatrix, table: &LabelTable, rules: IouRules) -> Self {
        let mut scores = Self::counted(m, table, rules);
        scores.miou_scannet = if rules.scannet {
            scores.miou
        } else {
            Self::counted(m, table, IouRules::scannet()).miou
        };
        scores
    }

    fn counted(m: &ConfusionMatrix, table: &LabelTable, rules: IouRules) -> Self {
        let n = m.num_labels() as LabelId;
        let kinds: Vec<RowKind> = (0..n).map(|i| rules.row_kind(i, table)).collect();
        let counted_rows: Vec<LabelId> = (0..n)
            .filter(|&i| kinds[i as usize] != RowKind::Ignored)
            .collect();
        let mut classes = Vec::new();
        let mut correct = 0u64;
        let mut counted = 0u64;
        let mut gt_background = 0u64;
        for &i in &counted_rows {
            let row = m.row_sum(i);
            counted += row;
            if kinds[i as usize] == RowKind::Background {
                gt_background += row;
                correct += m.get(i, UNLABELED);
                if let Some(b) = table.background() {
                    correct += m.get(i, b);
                }
            }
        }
        for c in (1..n).filter(|&c| kinds[c as usize] == RowKind::Object) {
            let tp = m.get(c, c);
            let fn_ = m.row_sum(c) - tp;
            let fp: u64 = counted_rows
                .iter()
                .filter(|&&i| i != c)
                .map(|&i| m.get(i, c))
                .sum();
            correct += tp;
            classes.push(ClassScore {
                name: table.name(c),
                id: c,
                iou: iou(tp, fp, fn_),
                tp,
                fp,
                fn_,
            });
        }
        let accuracy = (counted > 0).then(|| correct as f64 / counted as f64);
        Self {
            miou: mean_iou(&classes),
            classes,
            accuracy,
            rules: Some(rules),
            miou_scannet: None,
            gt_background,
        }
    }

    /// The score of one class id.
    pub fn class(&self, id: LabelId) -> Option<&ClassScore> {
        self.classes.iter().find(|c| c.id == id)
    }

    /// One line saying which rule these scores follow (`None`: paper IoU).
    pub fn rule_line(&self) -> Option<String> {
        self.rules.map(|r| format!("rules: {}", r.describe()))
    }

    /// The warning for background-counted scores whose ground truth has no background point:
    /// then nothing can be a false positive on walls and floors.
    pub fn no_background_warning(&self) -> Option<&'static str> {
        let r = self.rules?;
        (!r.scannet && r.unpainted == Unpainted::Ignore && self.gt_background == 0).then_some(
            "ground truth has no background points: false positives on unpainted points are \
             not counted; use --unpainted background",
        )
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

/// Standard IoU of two labellings of the same points (same order) under `rules`.
pub fn standard_iou_rules(
    gt: &[LabelId],
    pred: &[LabelId],
    table: &LabelTable,
    rules: IouRules,
) -> Result<Scores, EvalError> {
    let m = ConfusionMatrix::from_labels(gt, pred, table.max_id() as usize + 1)?;
    Ok(Scores::from_confusion(&m, table, rules))
}

/// Standard IoU with the default rules (background counted, unpainted ignored).
pub fn standard_iou(
    gt: &[LabelId],
    pred: &[LabelId],
    table: &LabelTable,
) -> Result<Scores, EvalError> {
    standard_iou_rules(gt, pred, table, IouRules::default())
}

/// Whether a label counts (is not "unlabeled").
pub fn is_labelled(label: LabelId) -> bool {
    label != UNLABELED
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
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
