//! The paper's IoU (section 4.1): labels read from point colours, ground-truth and segmented
//! points "intersect" when they are close in space AND similar in colour; per-label IoU from those
//! intersections. Works on two different point sets; for the same point set prefer `iou`.
//!
//! Exact procedure, for every object label c (unlabeled and background points take part in no
//! class, as in the paper, where both are black):
//! - G_c = ground-truth points labelled c, P_c = predicted points labelled c;
//! - a pair (g in G_c, p in P_c) intersects when |g - p| <= r (Euclidean, inclusive) and
//!   cos(colour(g), colour(p)) > `min_cosine` (paper: 0.9);
//! - TP_c = number of g in G_c with at least one intersecting p (each ground-truth point counts
//!   once, however many partners it has); FN_c = |G_c| - TP_c;
//! - FP_c = number of p in P_c with no intersecting g;
//! - IoU_c = TP_c / (TP_c + FP_c + FN_c), `None` when G_c and P_c are both empty;
//!   mIoU = mean of the defined IoU_c; accuracy = sum TP_c / sum |G_c|.
//!
//! Differences from the standard IoU: points are matched by proximity instead of identity (so
//! two reconstructions can be compared without alignment bookkeeping, but a point of P_c with
//! two ground-truth neighbours can make both TP), a predicted point that lies on ground truth of
//! another class is an FP of its own class only if no ground truth of its class is within r, and
//! a ground-truth point with no prediction nearby is simply an FN. With r = 0.0001 scene units
//! the result depends on the scene scale (hence the relative variant) and on the two clouds
//! sharing point positions, which holds for the back-projection methods (same reconstruction)
//! and hardly at all for COLMAP-on-overlay reconstructions.

use std::sync::atomic::{AtomicBool, Ordering};

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::color::{cosine_similarity, CosineClassifier};
use super::iou::{iou, mean_iou, ClassScore, Scores};
use super::{EvalError, Layer};
use crate::labels::{LabelId, LabelTable, UNLABELED};
use crate::scene::PointCloud;

/// The paper's proximity threshold, in scene units.
pub const PAPER_PROXIMITY: f64 = 1e-4;
/// The paper's colour cosine-similarity threshold (strictly greater).
pub const PAPER_MIN_COSINE: f32 = 0.9;

/// The proximity threshold r.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Proximity {
    /// r in scene units (the paper: 0.0001).
    Absolute(f64),
    /// r as a fraction of the ground truth's bounding-box diagonal.
    RelativeToDiagonal(f64),
}

impl Proximity {
    /// r for a ground truth with this bounding-box diagonal.
    pub fn radius(&self, gt_diagonal: f64) -> f64 {
        match *self {
            Proximity::Absolute(r) => r,
            Proximity::RelativeToDiagonal(f) => f * gt_diagonal,
        }
    }
}

/// Settings of the paper IoU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperConfig {
    pub proximity: Proximity,
    pub min_cosine: f32,
}

impl Default for PaperConfig {
    /// The paper's settings.
    fn default() -> Self {
        Self {
            proximity: Proximity::Absolute(PAPER_PROXIMITY),
            min_cosine: PAPER_MIN_COSINE,
        }
    }
}

/// Where a cloud's labels come from in paper mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelSource {
    /// The cloud's label property; the colour compared is the label's table colour.
    Property,
    /// The label whose colour equals the point's RGB exactly (back-projection results), else
    /// unlabeled; the colour compared is the point's RGB.
    ExactColor,
    /// Highest cosine similarity to the label colours (COLMAP-on-overlay results), black ->
    /// unlabeled; the colour compared is the point's RGB.
    CosineColor,
}

/// A cloud prepared for paper IoU: positions, the colour the cosine test uses, and labels.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PaperCloud {
    pub positions: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    pub labels: Vec<LabelId>,
}

impl PaperCloud {
    /// Prepare a cloud; `layer` only names it in errors.
    pub fn from_cloud(
        cloud: &PointCloud,
        source: LabelSource,
        table: &LabelTable,
        layer: Layer,
    ) -> Result<Self, EvalError> {
        if cloud.colors.len() != cloud.positions.len() {
            return Err(EvalError::Invalid {
                what: format!("{layer} cloud"),
                reason: format!(
                    "{} positions but {} colours",
                    cloud.positions.len(),
                    cloud.colors.len()
                ),
            });
        }
        let (labels, colors) = match source {
            LabelSource::Property => {
                let labels = cloud.labels.clone().ok_or_else(|| EvalError::Invalid {
                    what: format!("{layer} cloud"),
                    reason: "has no label property (use a colour label source)".into(),
                })?;
                if labels.len() != cloud.positions.len() {
                    return Err(EvalError::Invalid {
                        what: format!("{layer} cloud"),
                        reason: format!(
                            "{} positions but {} labels",
                            cloud.positions.len(),
                            labels.len()
                        ),
                    });
                }
                let max = table.max_id();
                if let Some(point) = labels.iter().position(|&l| l > max) {
                    return Err(EvalError::LabelOutOfTable {
                        layer,
                        point,
                        label: labels[point],
                        max,
                    });
                }
                let colors = labels.iter().map(|&l| table.color(l)).collect();
                (labels, colors)
            }
            LabelSource::ExactColor => {
                let by_color: std::collections::HashMap<[u8; 3], LabelId> = table
                    .labels()
                    .iter()
                    .filter(|l| !l.background)
                    .rev()
                    .map(|l| (l.color, l.id))
                    .collect();
                let labels = cloud
                    .colors
                    .par_iter()
                    .map(|c| by_color.get(c).copied().unwrap_or(UNLABELED))
                    .collect();
                (labels, cloud.colors.clone())
            }
            LabelSource::CosineColor => {
                let classifier = CosineClassifier::new(table);
                let labels = cloud
                    .colors
                    .par_iter()
                    .map(|&c| classifier.classify(c))
                    .collect();
                (labels, cloud.colors.clone())
            }
        };
        Ok(Self {
            positions: cloud.positions.clone(),
            colors,
            labels,
        })
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Length of the bounding-box diagonal (0 for an empty cloud).
    pub fn diagonal(&self) -> f64 {
        bbox_diagonal(&self.positions)
    }

    fn check(&self, layer: Layer) -> Result<(), EvalError> {
        if self.colors.len() != self.positions.len() || self.labels.len() != self.positions.len() {
            return Err(EvalError::Invalid {
                what: format!("{layer} cloud"),
                reason: format!(
                    "{} positions, {} colours, {} labels",
                    self.positions.len(),
                    self.colors.len(),
                    self.labels.len()
                ),
            });
        }
        Ok(())
    }
}

/// Length of the axis-aligned bounding-box diagonal of some positions (0 when empty).
pub fn bbox_diagonal(positions: &[[f32; 3]]) -> f64 {
    let Some(first) = positions.first() else {
        return 0.0;
    };
    let mut lo = first.map(f64::from);
    let mut hi = lo;
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(f64::from(p[k]));
            hi[k] = hi[k].max(f64::from(p[k]));
        }
    }
    ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2)).sqrt()
}

/// Paper IoU of a prediction against a ground truth (see the module doc for the procedure).
pub fn paper_iou(
    gt: &PaperCloud,
    pred: &PaperCloud,
    config: &PaperConfig,
    table: &LabelTable,
) -> Result<Scores, EvalError> {
    gt.check(Layer::GroundTruth)?;
    pred.check(Layer::Prediction)?;
    let max = table.max_id();
    for (cloud, layer) in [(gt, Layer::GroundTruth), (pred, Layer::Prediction)] {
        if let Some(point) = cloud.labels.iter().position(|&l| l > max) {
            return Err(EvalError::LabelOutOfTable {
                layer,
                point,
                label: cloud.labels[point],
                max,
            });
        }
    }
    let radius = config.proximity.radius(gt.diagonal());
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(EvalError::Invalid {
            what: "proximity threshold".into(),
            reason: format!("{radius} is not >= 0"),
        });
    }
    let radius_sq = (radius * radius) as f32;
    let gt_by_class = indices_by_class(&gt.labels, max);
    let pred_by_class = indices_by_class(&pred.labels, max);
    let ids: Vec<LabelId> = (1..=max).filter(|&id| table.is_scored(id)).collect();
    let counts: Vec<Result<(u64, u64, u64), EvalError>> = ids
        .par_iter()
        .map(|&c| {
            let c = c as usize;
            class_counts(
                gt,
                &gt_by_class[c],
                pred,
                &pred_by_class[c],
                radius_sq,
                config.min_cosine,
            )
        })
        .collect();
    let mut classes = Vec::with_capacity(ids.len());
    let mut tp_sum = 0u64;
    let mut gt_sum = 0u64;
    for (&id, r) in ids.iter().zip(counts) {
        let (tp, fp, fn_) = r?;
        tp_sum += tp;
        gt_sum += tp + fn_;
        classes.push(ClassScore {
            name: table.name(id),
            id,
            iou: iou(tp, fp, fn_),
            tp,
            fp,
            fn_,
        });
    }
    let accuracy = (gt_sum > 0).then(|| tp_sum as f64 / gt_sum as f64);
    Ok(Scores {
        miou: mean_iou(&classes),
        classes,
        accuracy,
        rules: None,
        miou_scannet: None,
        gt_background: 0,
    })
}

fn indices_by_class(labels: &[LabelId], max: LabelId) -> Vec<Vec<u32>> {
    let mut by = vec![Vec::new(); max as usize + 1];
    for (i, &l) in labels.iter().enumerate() {
        by[l as usize].push(i as u32);
    }
    by
}

/// (TP, FP, FN) of one class.
fn class_counts(
    gt: &PaperCloud,
    gt_idx: &[u32],
    pred: &PaperCloud,
    pred_idx: &[u32],
    radius_sq: f32,
    min_cosine: f32,
) -> Result<(u64, u64, u64), EvalError> {
    if gt_idx.is_empty() || pred_idx.is_empty() {
        return Ok((0, pred_idx.len() as u64, gt_idx.len() as u64));
    }
    let pred_positions: Vec<[f32; 3]> = pred_idx
        .iter()
        .map(|&i| pred.positions[i as usize])
        .collect();
    let tree: ImmutableKdTree<f32, 3> =
        ImmutableKdTree::new_from_slice(&pred_positions).map_err(|e| EvalError::Invalid {
            what: "prediction cloud".into(),
            reason: format!("cannot build a k-d tree: {e:?}"),
        })?;
    let pred_matched: Vec<AtomicBool> = (0..pred_idx.len())
        .map(|_| AtomicBool::new(false))
        .collect();
    let tp = gt_idx
        .par_iter()
        .filter(|&&g| {
            let g = g as usize;
            let colour = gt.colors[g];
            let mut hit = false;
            tree.query(&gt.positions[g])
                .within::<SquaredEuclidean<f32>>(radius_sq)
                .unsorted()
                .visit(|r| {
                    let k = r.item as usize;
                    if cosine_similarity(colour, pred.colors[pred_idx[k] as usize]) > min_cosine {
                        hit = true;
                        pred_matched[k].store(true, Ordering::Relaxed);
                    }
                });
            hit
        })
        .count() as u64;
    let matched = pred_matched
        .iter()
        .filter(|m| m.load(Ordering::Relaxed))
        .count() as u64;
    Ok((
        tp,
        pred_idx.len() as u64 - matched,
        gt_idx.len() as u64 - tp,
    ))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn identical_clouds_score_one() {
        let t = LabelTable::builtin();
        let cloud = PaperCloud {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 0.0],
            ],
            colors: vec![t.color(1), t.color(2), t.color(0), t.color(1), t.color(1)],
            labels: vec![1, 2, 0, 1, 1],
        };
        let s = paper_iou(&cloud, &cloud, &PaperConfig::default(), &t).unwrap();
        assert_eq!(s.class(1).unwrap().iou, Some(1.0));
        assert_eq!(s.class(2).unwrap().iou, Some(1.0));
        assert_eq!(s.class(3).unwrap().iou, None);
        assert_eq!(s.miou, Some(1.0));
        assert_eq!(s.accuracy, Some(1.0));
    }
}
