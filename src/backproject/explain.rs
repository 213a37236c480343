//! Explaining one point's back-projected label: every observation of its track with the pixel
//! it looked up, what it saw there (label, or sampled probabilities) and whether it voted.

use indexmap::IndexMap;

use super::{
    probability, BackprojectSettings, DropReason, ObservationRecord, Outcome, Prepared,
    ProbabilityMaps, SubtitleFilter, VoteMode,
};
use crate::labels::LabelId;
use crate::scene::{ImageId, LabelImage, Reconstruction};

/// Every observation of one point with what it saw and whether it voted (for the UI); `None`
/// when the point is not in the model. Same rules as [`backproject_with`] (probability votes
/// list the sampled probabilities).
pub fn explain_point(
    reconstruction: &Reconstruction,
    maps: &IndexMap<ImageId, LabelImage>,
    probs: Option<&ProbabilityMaps>,
    filter: &SubtitleFilter,
    settings: &BackprojectSettings,
    point_id: crate::scene::Point3DId,
) -> Option<Vec<ObservationRecord>> {
    let point = reconstruction.points3d.get(&point_id)?;
    let probability = settings.vote == VoteMode::Probability;
    let prepared = Prepared::new(
        reconstruction,
        maps,
        probs.filter(|_| probability),
        filter,
        settings.count_unlabeled,
    );
    let planes = probability::planes_of(maps, probs);
    let mut sampled = vec![0f32; planes];
    let records = point
        .track
        .iter()
        .map(|el| {
            let image = reconstruction.images.get(&el.image_id);
            let xy = image
                .and_then(|im| im.keypoints.get(el.point2d_idx as usize))
                .map(|k| [k.xy.x, k.xy.y]);
            let mut record = ObservationRecord {
                image_id: el.image_id,
                image_name: image.map(|im| im.name.clone()).unwrap_or_default(),
                point2d_idx: el.point2d_idx,
                xy,
                map_pixel: None,
                label: None,
                probabilities: Vec::new(),
                filtered: Vec::new(),
                dropped: None,
            };
            if probability {
                let slot = prepared.slot(el.image_id) as usize;
                match prepared
                    .images
                    .get(slot)
                    .map(|im| probability::sample_observation(im, el.point2d_idx, &mut sampled))
                {
                    None => record.dropped = Some(DropReason::BadTrack),
                    Some(Err((reason, px))) => {
                        record.dropped = Some(reason);
                        record.map_pixel = px;
                    }
                    Some(Ok(px)) => {
                        record.map_pixel = Some(px);
                        let im = &prepared.images[slot];
                        let contribution = probability::contribution(
                            &sampled,
                            &im.allowed,
                            settings.unlabeled_weight_or_zero(),
                        );
                        record.label = Some(contribution.top);
                        record.dropped = contribution.dropped;
                        for (l, &p) in sampled.iter().enumerate() {
                            if p > 0.005 {
                                record.probabilities.push((l as LabelId, p));
                                if l > 0 && !im.allowed.get(l).copied().unwrap_or(false) {
                                    record.filtered.push(l as LabelId);
                                }
                            }
                        }
                    }
                }
            } else {
                let (map_pixel, label, dropped) = match prepared.observe(el) {
                    Outcome::Vote(l, px) => (Some(px), Some(l), None),
                    Outcome::Drop(r, px, l) => (px, l, Some(r)),
                };
                record.map_pixel = map_pixel;
                record.label = label;
                record.dropped = dropped;
            }
            record
        })
        .collect();
    Some(records)
}
