//! Moving a prediction's labels onto the ground truth's points when the two come from different
//! reconstructions (already aligned, see `align`): nearest neighbour within a threshold.
//! Ground-truth points with no neighbour get "unlabeled", so they count as false negatives.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::paper::{bbox_diagonal, Proximity};
use super::{EvalError, Layer};
use crate::labels::{LabelId, UNLABELED};
use crate::scene::PointCloud;

/// The default transfer threshold: 1% of the ground truth's bounding-box diagonal.
pub const DEFAULT_TRANSFER_FRACTION: f64 = 0.01;

/// Predicted labels per ground-truth point.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfer {
    /// One label per ground-truth point: the label of its nearest predicted point within the
    /// threshold, or unlabeled when there is none (scored as a false negative on labelled ground
    /// truth, since predicted unlabeled on a labelled point is an FN).
    pub labels: Vec<LabelId>,
    /// Ground-truth points that found a partner.
    pub matched: usize,
    /// matched / ground-truth points (0 for an empty ground truth).
    pub coverage: f64,
    /// The threshold used, in ground-truth scene units.
    pub radius: f64,
}

/// Transfer the labels of `pred_aligned` (in the ground truth's frame) onto the points of `gt`.
/// `threshold` is usually `Proximity::RelativeToDiagonal(f)`: f times the ground truth's
/// bounding-box diagonal.
pub fn transfer_labels(
    gt: &PointCloud,
    pred_aligned: &PointCloud,
    threshold: Proximity,
) -> Result<Transfer, EvalError> {
    let pred_labels = pred_aligned
        .labels
        .as_ref()
        .ok_or_else(|| EvalError::Invalid {
            what: "prediction cloud".into(),
            reason: "has no labels to transfer".into(),
        })?;
    if pred_labels.len() != pred_aligned.positions.len() {
        return Err(EvalError::Invalid {
            what: "prediction cloud".into(),
            reason: format!(
                "{} positions but {} labels",
                pred_aligned.positions.len(),
                pred_labels.len()
            ),
        });
    }
    let radius = threshold.radius(bbox_diagonal(&gt.positions));
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(EvalError::Invalid {
            what: "transfer threshold".into(),
            reason: format!("{radius} is not >= 0"),
        });
    }
    if pred_aligned.is_empty() || gt.is_empty() {
        return Ok(Transfer {
            labels: vec![UNLABELED; gt.len()],
            matched: 0,
            coverage: 0.0,
            radius,
        });
    }
    let tree: ImmutableKdTree<f32, 3> = ImmutableKdTree::new_from_slice(&pred_aligned.positions)
        .map_err(|e| EvalError::Invalid {
            what: format!("{} cloud", Layer::Prediction),
            reason: format!("cannot build a k-d tree: {e:?}"),
        })?;
    let radius_sq = (radius * radius) as f32;
    let found: Vec<Option<LabelId>> = gt
        .positions
        .par_iter()
        .map(|p| {
            let nn = tree
                .query(p)
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute();
            (nn.distance <= radius_sq).then(|| pred_labels[nn.item as usize])
        })
        .collect();
    let matched = found.iter().filter(|f| f.is_some()).count();
    let labels = found.into_iter().map(|f| f.unwrap_or(UNLABELED)).collect();
    Ok(Transfer {
        labels,
        matched,
        coverage: matched as f64 / gt.len() as f64,
        radius,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_within_threshold_or_unlabeled() {
        let gt = PointCloud {
            positions: vec![[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [5.0, 0.0, 0.0]],
            colors: vec![[0; 3]; 3],
            ..Default::default()
        };
        let pred = PointCloud {
            positions: vec![[0.05, 0.0, 0.0], [9.0, 0.0, 0.0], [0.5, 0.0, 0.0]],
            colors: vec![[0; 3]; 3],
            labels: Some(vec![3, 4, 5]),
            point_ids: None,
        };
        // diagonal 10, radius 0.2
        let t = transfer_labels(&gt, &pred, Proximity::RelativeToDiagonal(0.02)).unwrap();
        assert_eq!(t.labels, vec![3, 0, 0]);
        assert_eq!(t.matched, 1);
        assert!((t.coverage - 1.0 / 3.0).abs() < 1e-12);
        let t = transfer_labels(&gt, &pred, Proximity::Absolute(1.0)).unwrap();
        assert_eq!(t.labels, vec![3, 4, 0]);
    }
}
