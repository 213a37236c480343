//! Probability votes: every observation adds the label probabilities the segmenter gave at its
//! keypoint (bilinear in the `.prob` map; a one-hot of the label map where there is none), the
//! subtitle filter removes the mass of labels it does not allow (never handing it to
//! unlabeled), unlabeled mass is weighted, and the point takes the best mean score.

use indexmap::IndexMap;
use rayon::prelude::*;

use super::{
    BackprojectSettings, Backprojection, DropReason, ImageLookup, PointVotes, Prepared,
    ProbabilityMaps, SubtitleFilter,
};
use crate::labels::{LabelId, UNLABELED};
use crate::scene::{ImageId, LabelImage, Reconstruction};
#[cfg(test)]
use crate::segment::probmap::ProbabilityMap;

/// Planes of the score vectors: the most planes of any probability map, and at least one past
/// the largest label of any label map.
pub(super) fn planes_of(
    maps: &IndexMap<ImageId, LabelImage>,
    probs: Option<&ProbabilityMaps>,
) -> usize {
    let from_probs = probs
        .into_iter()
        .flat_map(|p| p.values())
        .map(|p| p.planes as usize)
        .max()
        .unwrap_or(0);
    let from_maps = maps
        .iter()
        .filter(|(id, _)| probs.is_none_or(|p| !p.contains_key(*id)))
        .map(|(_, m)| m.labels.iter().copied().max().unwrap_or(0) as usize + 1)
        .max()
        .unwrap_or(1);
    from_probs.max(from_maps).max(1)
}

/// What one observation samples: the label probabilities at its keypoint into `out` (zeros
/// past the map's planes), and the map pixel it read; or why it did not vote.
pub(super) fn sample_observation(
    im: &ImageLookup<'_>,
    point2d_idx: u32,
    out: &mut [f32],
) -> Result<[u32; 2], (DropReason, Option<[u32; 2]>)> {
    if im.map.is_none() && im.probs.is_none() {
        return Err((DropReason::MissingMap, None));
    }
    let Some(kp) = im.keypoints.get(point2d_idx as usize) else {
        return Err((DropReason::BadTrack, None));
    };
    out.iter_mut().for_each(|v| *v = 0.0);
    if let Some(p) = im.probs {
        if !(im.cam_w > 0.0 && im.cam_h > 0.0) {
            return Err((DropReason::OutOfBounds, None));
        }
        let (u, v) = (kp.xy.x / im.cam_w, kp.xy.y / im.cam_h);
        let n = out.len().min(p.planes as usize);
        if !p.sample(u, v, &mut out[..n]) {
            return Err((DropReason::OutOfBounds, None));
        }
        let px = [
            (u * p.width as f64).floor() as u32,
            (v * p.height as f64).floor() as u32,
        ];
        return Ok(px);
    }
    let Some(map) = im.map else {
        return Err((DropReason::MissingMap, None));
    };
    let fx = (kp.xy.x * im.scale_x).floor();
    let fy = (kp.xy.y * im.scale_y).floor();
    if !(fx >= 0.0 && fy >= 0.0 && fx < map.width as f64 && fy < map.height as f64) {
        return Err((DropReason::OutOfBounds, None));
    }
    let (col, row) = (fx as u32, fy as u32);
    let Some(&label) = map
        .labels
        .get(row as usize * map.width as usize + col as usize)
    else {
        return Err((DropReason::OutOfBounds, None));
    };
    match out.get_mut(label as usize) {
        Some(o) => *o = 1.0,
        None => return Err((DropReason::OutOfBounds, Some([col, row]))),
    }
    Ok([col, row])
}

/// What a sampled observation adds once the filter and the unlabeled weight are applied.
pub(super) struct Contribution {
    /// The allowed label (or unlabeled) with the largest weighted score, for the vote overview.
    pub top: LabelId,
    /// Why it added nothing, if it did not.
    pub dropped: Option<DropReason>,
}

/// Apply the filter and the unlabeled weight to `sampled` in place (dropped mass set to 0).
pub(super) fn weigh(sampled: &mut [f32], allowed: &[bool; 256], unlabeled_weight: f32) {
    for (l, p) in sampled.iter_mut().enumerate() {
        if l == UNLABELED as usize {
            *p *= unlabeled_weight;
        } else if !allowed.get(l).copied().unwrap_or(false) {
            *p = 0.0;
        }
    }
}

/// The contribution of `sampled` (unweighted probabilities) without changing it.
pub(super) fn contribution(
    sampled: &[f32],
    allowed: &[bool; 256],
    unlabeled_weight: f32,
) -> Contribution {
    let mut weighted = sampled.to_vec();
    weigh(&mut weighted, allowed, unlabeled_weight);
    summarise(sampled, &weighted)
}

fn summarise(sampled: &[f32], weighted: &[f32]) -> Contribution {
    let mut top = 0usize;
    for (l, &w) in weighted.iter().enumerate() {
        if w > weighted[top] {
            top = l;
        }
    }
    let total: f32 = weighted.iter().sum();
    let dropped = if total > 0.0 {
        None
    } else if sampled.iter().skip(1).any(|&p| p > 0.0) {
        Some(DropReason::Filtered)
    } else {
        Some(DropReason::Unlabeled)
    };
    Contribution {
        top: top as LabelId,
        dropped,
    }
}

/// Probability votes over every point (points3D order): the provenance (with undecided labels)
/// and each point's mean weighted score per observation (`planes` values a point, zeros for a
/// point with fewer than `min_votes` observations). [`decide_all`] turns the scores into labels.
pub fn backproject_probability(
    reconstruction: &Reconstruction,
    maps: &IndexMap<ImageId, LabelImage>,
    probs: Option<&ProbabilityMaps>,
    filter: &SubtitleFilter,
    settings: &BackprojectSettings,
) -> (Backprojection, Vec<f32>, usize) {
    let prepared = Prepared::new(
        reconstruction,
        maps,
        probs,
        filter,
        settings.count_unlabeled,
    );
    let planes = planes_of(maps, probs);
    let unlabeled_weight = settings.unlabeled_weight_or_zero();
    let points: Vec<_> = reconstruction.points3d.values().collect();
    let mut shares = vec![0f32; points.len() * planes];
    let votes: Vec<PointVotes> = points
        .par_iter()
        .zip(shares.par_chunks_mut(planes))
        .with_min_len(1024)
        .map(|(p, share)| {
            let mut v = PointVotes::default();
            let mut sampled = vec![0f32; planes];
            let mut overview = [0u32; 256];
            for el in &p.track {
                let slot = prepared.slot(el.image_id) as usize;
                let Some(im) = prepared.images.get(slot) else {
                    v.drop(DropReason::BadTrack);
                    continue;
                };
                match sample_observation(im, el.point2d_idx, &mut sampled) {
                    Err((reason, _)) => v.drop(reason),
                    Ok(_) => {
                        let raw = sampled.clone();
                        weigh(&mut sampled, &im.allowed, unlabeled_weight);
                        let c = summarise(&raw, &sampled);
                        match c.dropped {
                            Some(reason) => v.drop(reason),
                            None => {
                                v.used += 1;
                                overview[c.top as usize & 0xFF] += 1;
                                for (s, &w) in share.iter_mut().zip(&sampled) {
                                    *s += w;
                                }
                            }
                        }
                    }
                }
            }
            v.votes = overview
                .iter()
                .enumerate()
                .filter(|(_, &n)| n > 0)
                .map(|(l, &n)| (l as LabelId, n))
                .collect();
            if v.used >= settings.min_votes.max(1) {
                let n = v.used as f32;
                share.iter_mut().for_each(|s| *s /= n);
            } else {
                share.iter_mut().for_each(|s| *s = 0.0);
            }
            v
        })
        .collect();
    let labels = vec![UNLABELED; votes.len()];
    (Backprojection { labels, votes }, shares, planes)
}

/// Label every point from its scores (`planes` a point): the best label, ties to the smaller
/// id; unlabeled when all scores are 0 or the winner (not unlabeled) scores below `min_score`.
/// Also records the scores in the provenance.
pub(super) fn decide_all(bp: &mut Backprojection, shares: &[f32], planes: usize, min_score: f32) {
    bp.labels
        .par_iter_mut()
        .zip(bp.votes.par_iter_mut())
        .zip(shares.par_chunks(planes.max(1)))
        .for_each(|((label, votes), s)| {
            let mut best = 0usize;
            for (l, &v) in s.iter().enumerate() {
                if v > s[best] {
                    best = l;
                }
            }
            votes.tied = s
                .iter()
                .enumerate()
                .any(|(l, &v)| l != best && v == s[best] && v > 0.0);
            votes.scores = s
                .iter()
                .enumerate()
                .filter(|(_, &v)| v > 0.0)
                .map(|(l, &v)| (l as LabelId, v))
                .collect();
            *label = if s[best] <= 0.0 || (best != 0 && s[best] < min_score) {
                UNLABELED
            } else {
                best as LabelId
            };
        });
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::super::{backproject, backproject_with, VoteMode};
    use super::*;
    use crate::synthetic::{generate, SyntheticConfig};

    fn probability() -> BackprojectSettings {
        BackprojectSettings {
            vote: VoteMode::Probability,
            ..BackprojectSettings::paper()
        }
    }

    #[test]
    fn one_hot_probabilities_give_the_argmax_result_on_the_synthetic_room() {
        let s = generate(&SyntheticConfig {
            num_images: 8,
            ..SyntheticConfig::default()
        });
        let argmax = backproject(
            &s.reconstruction,
            &s.label_images,
            &SubtitleFilter::None,
            &BackprojectSettings::paper(),
        );
        // No .prob maps: each label map votes one-hot.
        let bp = backproject_with(
            &s.reconstruction,
            &s.label_images,
            None,
            &SubtitleFilter::None,
            &probability(),
        );
        assert_eq!(bp.labels, argmax.labels);
        assert_eq!(bp.labels, s.point_labels);
        // The same maps as explicit probability maps.
        let probs: ProbabilityMaps = s
            .label_images
            .iter()
            .map(|(id, m)| (*id, ProbabilityMap::one_hot(m, 12)))
            .collect();
        let bp = backproject_with(
            &s.reconstruction,
            &s.label_images,
            Some(&probs),
            &SubtitleFilter::None,
            &probability(),
        );
        // Bilinear sampling blends the pixels around a keypoint, so a point on an object's edge
        // may take a neighbour's label: a handful of points, never more than 0.05%.
        let wrong = count_wrong(&bp.labels, &s.point_labels);
        assert!(wrong * 2000 <= s.point_labels.len(), "{wrong} wrong");
    }

    fn count_wrong(got: &[LabelId], truth: &[LabelId]) -> usize {
        got.iter().zip(truth).filter(|(a, b)| a != b).count()
    }

    #[test]
    fn oracle_probabilities_with_noise_recover_the_ground_truth() {
        // Oracle probabilities: 0.55 on the true label, 0.45 spread over two wrong ones: the
        // true label must win everywhere but on a few edge points (see above).
        let s = generate(&SyntheticConfig {
            num_images: 8,
            ..SyntheticConfig::default()
        });
        let probs: ProbabilityMaps = s
            .label_images
            .iter()
            .map(|(id, m)| {
                let mut p = ProbabilityMap::one_hot(m, 12);
                for (px, &l) in m.labels.iter().enumerate() {
                    let cell = &mut p.data[px * 12..(px + 1) * 12];
                    cell.iter_mut().for_each(|v| *v = 0);
                    cell[l as usize] = 140;
                    cell[(l as usize + 3) % 12] = 70;
                    cell[(l as usize + 7) % 12] = 45;
                }
                (*id, p)
            })
            .collect();
        let bp = backproject_with(
            &s.reconstruction,
            &s.label_images,
            Some(&probs),
            &SubtitleFilter::None,
            &probability(),
        );
        let wrong = count_wrong(&bp.labels, &s.point_labels);
        assert!(wrong * 2000 <= s.point_labels.len(), "{wrong} wrong");
    }

    #[test]
    fn a_filtered_label_gives_way_to_the_next_allowed_one() {
        // One point seen once: 50% wall (unlabeled), 45% cabinet (5), 5% bed (1).
        let s = generate(&SyntheticConfig {
            num_images: 2,
            ..SyntheticConfig::default()
        });
        let (&id, map) = s.label_images.first().unwrap();
        let mut p = ProbabilityMap::one_hot(map, 12);
        for cell in p.data.chunks_exact_mut(12) {
            cell.iter_mut().for_each(|v| *v = 0);
            cell[0] = 128;
            cell[5] = 115;
            cell[1] = 12;
        }
        let probs: ProbabilityMaps = [(id, p)].into_iter().collect();
        let mut maps = IndexMap::new();
        maps.insert(id, map.clone());
        let seen = |bp: &Backprojection| {
            bp.labels
                .iter()
                .zip(&bp.votes)
                .filter(|(_, v)| v.used > 0)
                .map(|(&l, _)| l)
                .collect::<Vec<_>>()
        };
        // Unlabeled weight 1: wall wins. Weight 0.8: cabinet (0.45 > 0.8 * 0.5).
        let bp = backproject_with(
            &s.reconstruction,
            &maps,
            Some(&probs),
            &SubtitleFilter::None,
            &probability(),
        );
        assert!(seen(&bp).iter().all(|&l| l == 0));
        let mut settings = probability();
        settings.unlabeled_weight = 0.8;
        let bp = backproject_with(
            &s.reconstruction,
            &maps,
            Some(&probs),
            &SubtitleFilter::None,
            &settings,
        );
        assert!(!seen(&bp).is_empty() && seen(&bp).iter().all(|&l| l == 5));
        // Cabinet filtered out: its mass is dropped, not given to unlabeled, so bed (allowed)
        // wins only when unlabeled weighs less than bed's share; with weight 0.8 wall wins.
        let filter = SubtitleFilter::WholeVideo([1].into_iter().collect());
        let bp = backproject_with(&s.reconstruction, &maps, Some(&probs), &filter, &settings);
        assert!(seen(&bp).iter().all(|&l| l == 0));
        settings.unlabeled_weight = 0.05;
        let bp = backproject_with(&s.reconstruction, &maps, Some(&probs), &filter, &settings);
        assert!(!seen(&bp).is_empty() && seen(&bp).iter().all(|&l| l == 1));
        // The winner's score is bed's 12/255: a min_score above it leaves the points unlabeled.
        settings.min_score = 0.1;
        let bp = backproject_with(&s.reconstruction, &maps, Some(&probs), &filter, &settings);
        assert!(seen(&bp).iter().all(|&l| l == 0));
    }
}
