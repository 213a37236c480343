//! How close a reconstructed cloud is to a reference: precision (share of its points within a
//! tolerance of the reference), recall (share of reference points within the tolerance of it)
//! and their F-score, as in the Tanks and Temples and ScanNet dense-reconstruction benchmarks.

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

/// Precision, recall and F-score at one tolerance.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GeometryScore {
    pub tolerance_m: f64,
    pub precision: f64,
    pub recall: f64,
    pub fscore: f64,
    /// Median distance of the reconstructed points to the reference.
    pub median_distance_m: f64,
}

/// Share of `points` with a `to` point within `tolerance`, and the median distance (NaN for
/// empty input).
fn within(points: &[[f32; 3]], to: &[[f32; 3]], tolerance: f64) -> (f64, f64) {
    if points.is_empty() || to.is_empty() {
        return (0.0, f64::NAN);
    }
    let Ok(tree) = ImmutableKdTree::<f32, 3>::new_from_slice(to) else {
        return (0.0, f64::NAN);
    };
    let mut d: Vec<f32> = points
        .par_iter()
        .map(|p| {
            tree.query(p)
                .nearest_one::<SquaredEuclidean<f32>>()
                .execute()
                .distance
                .sqrt()
        })
        .collect();
    let close = d.iter().filter(|&&x| (x as f64) <= tolerance).count();
    let mid = d.len() / 2;
    let (_, m, _) = d.select_nth_unstable_by(mid, f32::total_cmp);
    (close as f64 / points.len() as f64, *m as f64)
}

/// Scores `reconstructed` against `reference` (both in one frame, metres).
pub fn geometry_score(
    reconstructed: &[[f32; 3]],
    reference: &[[f32; 3]],
    tolerance_m: f64,
) -> GeometryScore {
    let (precision, median) = within(reconstructed, reference, tolerance_m);
    let (recall, _) = within(reference, reconstructed, tolerance_m);
    let fscore = if precision + recall > 0.0 {
        2.0 * precision * recall / (precision + recall)
    } else {
        0.0
    };
    GeometryScore {
        tolerance_m,
        precision,
        recall,
        fscore,
        median_distance_m: median,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precision_and_recall_count_each_side() {
        let reference: Vec<[f32; 3]> = (0..100).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
        // The first half of the line, and 50 points 1 m off it.
        let mut rec: Vec<[f32; 3]> = reference[..50].to_vec();
        rec.extend((0..50).map(|i| [i as f32 * 0.01, 1.0, 0.0]));
        let s = geometry_score(&rec, &reference, 0.05);
        assert!((s.precision - 0.5).abs() < 1e-9, "{s:?}");
        // Reference points up to 0.49 + 0.05 are covered: 55 of 100.
        assert!((s.recall - 0.55).abs() < 1e-9, "{s:?}");
        let f = 2.0 * 0.5 * 0.55 / 1.05;
        assert!((s.fscore - f).abs() < 1e-9);
        let empty = geometry_score(&[], &reference, 0.05);
        assert_eq!(
            (empty.precision, empty.recall, empty.fscore),
            (0.0, 0.0, 0.0)
        );
    }
}
