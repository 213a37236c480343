//! Scoring one labelled cloud against a ground-truth cloud end to end: pick how points are matched
//! (same points by index, or aligned and transferred by nearest neighbour), then standard or
//! paper IoU. What the CLI and the GUI's Table 1 button call; file reading is theirs.

use super::align::Sim3;
use super::confusion::ConfusionMatrix;
use super::iou::{IouRules, Scores};
use super::paper::{paper_iou, LabelSource, PaperCloud, PaperConfig, Proximity};
use super::report::EvalMode;
use super::transfer::{transfer_labels, DEFAULT_TRANSFER_FRACTION};
use super::{EvalError, Layer};
use crate::labels::LabelTable;
use crate::scene::PointCloud;

/// How points of the prediction are matched to ground-truth points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Matching {
    /// Same points in the same order (same reconstruction, or PLY line by line).
    ByIndex,
    /// Different point sets: move the prediction by `alignment` (identity when `None`: already in
    /// the ground truth's frame), then give each ground-truth point the label of its nearest
    /// predicted point within `threshold` (unmatched -> unlabeled -> false negative).
    Transfer {
        alignment: Option<Sim3>,
        threshold: Proximity,
    },
}

/// Everything that decides a score besides the two clouds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScoreOptions {
    pub mode: EvalMode,
    pub matching: Matching,
    /// Paper mode: proximity and cosine thresholds.
    pub paper: PaperConfig,
    /// Paper mode: where the prediction's labels come from (the ground truth's always come from
    /// its label property).
    pub pred_source: LabelSource,
    /// Standard mode: how unannotated and background ground truth count (paper mode keeps the
    /// paper's rules).
    pub rules: IouRules,
}

impl Default for ScoreOptions {
    fn default() -> Self {
        Self {
            mode: EvalMode::Standard,
            matching: Matching::ByIndex,
            paper: PaperConfig::default(),
            pred_source: LabelSource::Property,
            rules: IouRules::default(),
        }
    }
}

impl ScoreOptions {
    /// The default cross-reconstruction matching: transfer within 1% of the ground-truth diagonal.
    pub fn transfer(alignment: Option<Sim3>) -> Matching {
        Matching::Transfer {
            alignment,
            threshold: Proximity::RelativeToDiagonal(DEFAULT_TRANSFER_FRACTION),
        }
    }
}

/// The result of [`score_clouds`].
#[derive(Debug, Clone, PartialEq)]
pub struct Scored {
    pub scores: Scores,
    /// The confusion matrix (standard mode only; paper mode counts per class).
    pub matrix: Option<ConfusionMatrix>,
    /// Share of ground-truth points that found a partner (transfer matching only).
    pub coverage: Option<f64>,
}

/// Score `pred` against `gt`. Both need labels (`labels: Some`), except that in paper mode with a
/// colour label source the prediction's labels come from its colours.
pub fn score_clouds(
    gt: &PointCloud,
    pred: &PointCloud,
    options: &ScoreOptions,
    table: &LabelTable,
) -> Result<Scored, EvalError> {
    let gt_labels = gt.labels.as_ref().ok_or_else(|| EvalError::Invalid {
        what: format!("{} cloud", Layer::GroundTruth),
        reason: "has no labels".into(),
    })?;
    match options.mode {
        EvalMode::Standard => {
            let (pred_labels, coverage) = match options.matching {
                Matching::ByIndex => {
                    let labels = pred.labels.clone().ok_or_else(|| EvalError::Invalid {
                        what: format!("{} cloud", Layer::Prediction),
                        reason: "has no labels".into(),
                    })?;
                    (labels, None)
                }
                Matching::Transfer {
                    alignment,
                    threshold,
                } => {
                    let moved;
                    let aligned = match alignment {
                        Some(t) => {
                            moved = t.transform_cloud(pred);
                            &moved
                        }
                        None => pred,
                    };
                    let t = transfer_labels(gt, aligned, threshold)?;
                    (t.labels, Some(t.coverage))
                }
            };
            let matrix =
                ConfusionMatrix::from_labels(gt_labels, &pred_labels, table.max_id() as usize + 1)?;
            Ok(Scored {
                scores: Scores::from_confusion(&matrix, table, options.rules),
                matrix: Some(matrix),
                coverage,
            })
        }
        EvalMode::Paper => {
            let moved;
            let pred = match options.matching {
                Matching::Transfer {
                    alignment: Some(t), ..
                } => {
                    moved = t.transform_cloud(pred);
                    &moved
                }
                _ => pred,
            };
            let g = PaperCloud::from_cloud(gt, LabelSource::Property, table, Layer::GroundTruth)?;
            let p = PaperCloud::from_cloud(pred, options.pred_source, table, Layer::Prediction)?;
            Ok(Scored {
                scores: paper_iou(&g, &p, &options.paper, table)?,
                matrix: None,
                coverage: None,
            })
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    #[test]
    fn index_transfer_and_paper_agree_on_a_moved_copy() {
        let t = LabelTable::builtin();
        let gt = PointCloud {
            positions: (0..30).map(|i| [i as f32, (i % 4) as f32, 0.5]).collect(),
            colors: vec![[1, 2, 3]; 30],
            labels: Some((0..30).map(|i| i % 5).collect()),
            point_ids: None,
        };
        let by_index = score_clouds(&gt, &gt, &ScoreOptions::default(), &t).unwrap();
        assert_eq!(by_index.scores.miou, Some(1.0));
        assert_eq!(by_index.coverage, None);
        let sim3 = Sim3 {
            scale: 2.0,
            rotation: DQuat::from_rotation_y(0.7),
            translation: DVec3::new(1.0, 2.0, 3.0),
        };
        let moved = sim3.inverse().transform_cloud(&gt);
        let options = ScoreOptions {
            matching: ScoreOptions::transfer(Some(sim3)),
            ..ScoreOptions::default()
        };
        let transferred = score_clouds(&gt, &moved, &options, &t).unwrap();
        assert_eq!(transferred.scores, by_index.scores);
        assert_eq!(transferred.coverage, Some(1.0));
        let paper = ScoreOptions {
            mode: EvalMode::Paper,
            paper: PaperConfig {
                proximity: Proximity::RelativeToDiagonal(1e-5),
                ..PaperConfig::default()
            },
            ..options
        };
        let p = score_clouds(&gt, &moved, &paper, &t).unwrap();
        assert_eq!(p.scores.miou, Some(1.0));
        assert!(p.matrix.is_none());
        // unaligned, the transfer finds nothing: every labelled point is a false negative
        let lost = ScoreOptions {
            matching: ScoreOptions::transfer(None),
            ..ScoreOptions::default()
        };
        let s = score_clouds(&gt, &moved, &lost, &t).unwrap();
        assert!(s.coverage.unwrap() < 1.0);
    }
}
