//! 3D smoothing of back-projected votes: each point's score vector blended with the mean of its
//! nearest neighbours' (k-d tree over the model's points), so an isolated wrong vote on a wall
//! gives way to its surroundings and a point no frame labelled can take its neighbours' label.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use super::Smoothing;
use crate::scene::Reconstruction;

/// The model's point positions (points3D order) relative to their centroid, in f32: survey-scale
/// coordinates keep their precision. Shared by the smoothing and the segment pooling.
pub(super) fn centred_positions(reconstruction: &Reconstruction) -> Vec<[f32; 3]> {
    let n = reconstruction.points3d.len().max(1);
    let centre = reconstruction
        .points3d
        .values()
        .fold(glam::DVec3::ZERO, |a, p| a + p.xyz)
        / n as f64;
    reconstruction
        .points3d
        .values()
        .map(|p| (p.xyz - centre).as_vec3().to_array())
        .collect()
}

/// `shares` (`planes` values a point, points3D order) smoothed: `(1 - w) * own + w * mean of
/// the k nearest other points`. Returns `shares` unchanged when smoothing is off, the model has
/// fewer than two points, or the positions cannot be indexed.
pub fn smooth_scores(
    reconstruction: &Reconstruction,
    shares: &[f32],
    planes: usize,
    smoothing: Smoothing,
) -> Vec<f32> {
    let n = reconstruction.points3d.len();
    if !smoothing.is_on() || n < 2 || planes == 0 || shares.len() != n * planes {
        return shares.to_vec();
    }
    let positions = centred_positions(reconstruction);
    let Ok(tree) = ImmutableKdTree::<f32, 3>::new_from_slice(&positions) else {
        return shares.to_vec();
    };
    let k = smoothing.neighbours.min(n - 1);
    let Some(query_n) = NonZeroUsize::new(k + 1) else {
        return shares.to_vec();
    };
    let w = smoothing.weight.clamp(0.0, 1.0);
    let mut out = vec![0f32; shares.len()];
    out.par_chunks_mut(planes)
        .enumerate()
        .with_min_len(1024)
        .for_each(|(i, o)| {
            let found = tree
                .query(&positions[i])
                .nearest_n::<SquaredEuclidean<f32>>(query_n)
                .execute();
            let mut mean = vec![0f32; planes];
            let mut count = 0usize;
            for nb in found.iter().filter(|nb| nb.item as usize != i).take(k) {
                let j = nb.item as usize;
                for (m, &s) in mean.iter_mut().zip(&shares[j * planes..(j + 1) * planes]) {
                    *m += s;
                }
                count += 1;
            }
            let own = &shares[i * planes..(i + 1) * planes];
            for ((o, &s), m) in o.iter_mut().zip(own).zip(&mean) {
                let neighbour_mean = if count > 0 { m / count as f32 } else { s };
                *o = (1.0 - w) * s + w * neighbour_mean;
            }
        });
    out
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::super::{backproject_with, BackprojectSettings, SubtitleFilter};
    use super::*;
    use crate::synthetic::{generate, SyntheticConfig};

    #[test]
    fn smoothing_repairs_isolated_wrong_votes() {
        let s = generate(&SyntheticConfig {
            num_images: 8,
            ..SyntheticConfig::default()
        });
        // Corrupt every label map: 1 pixel in 40 gets the label 10 (clock) no object has there.
        let mut maps = s.label_images.clone();
        for m in maps.values_mut() {
            for (i, l) in m.labels.iter_mut().enumerate() {
                if i % 40 == 7 {
                    *l = 10;
                }
            }
        }
        let plain = backproject_with(
            &s.reconstruction,
            &maps,
            None,
            &SubtitleFilter::None,
            &BackprojectSettings::paper(),
        );
        let mut settings = BackprojectSettings::paper();
        settings.smoothing = Smoothing {
            neighbours: 8,
            weight: 0.5,
        };
        let smoothed = backproject_with(
            &s.reconstruction,
            &maps,
            None,
            &SubtitleFilter::None,
            &settings,
        );
        let wrong = |labels: &[u32]| {
            labels
                .iter()
                .zip(&s.point_labels)
                .filter(|(a, b)| a != b)
                .count()
        };
        assert!(
            wrong(&smoothed.labels) < wrong(&plain.labels),
            "smoothed {} wrong, plain {}",
            wrong(&smoothed.labels),
            wrong(&plain.labels)
        );
        // Off means off: the plain argmax result exactly.
        settings.smoothing = Smoothing::OFF;
        let off = backproject_with(
            &s.reconstruction,
            &maps,
            None,
            &SubtitleFilter::None,
            &settings,
        );
        assert_eq!(off.labels, plain.labels);
    }
}
