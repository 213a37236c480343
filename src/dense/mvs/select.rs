//! What each reference image needs from the sparse model before stereo: its source views (the
//! images sharing most sparse points seen under a useful triangulation angle) and its depth
//! range (percentiles of its points' depths, widened by a margin).

use std::collections::HashMap;

use super::undistort::PinholeImage;
use super::MvsOptions;
use crate::scene::{Image, ImageId, Reconstruction};

/// Source views and depth range of one reference image.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plan {
    /// Best first.
    pub source_ids: Vec<ImageId>,
    /// `None` when the image sees fewer than `min_sparse_points` points.
    pub depth_range: Option<(f32, f32)>,
}

impl Plan {
    /// The loaded source images, in the plan's order.
    pub fn sources<'a>(
        &self,
        index: &HashMap<ImageId, usize>,
        loaded: &'a [PinholeImage],
    ) -> Vec<&'a PinholeImage> {
        self.source_ids
            .iter()
            .filter_map(|id| index.get(id).and_then(|&i| loaded.get(i)))
            .collect()
    }
}

/// The plan of `image`: for every sparse point it sees, every other registered image in the
/// point's track whose viewing ray makes an angle within the options' range with this image's
/// ray counts once; the `source_views` images with the highest counts are the sources.
pub(crate) fn plan(model: &Reconstruction, image: &Image, options: &MvsOptions) -> Plan {
    let centre = image.centre();
    let (lo, hi) = (
        options.min_triangulation_angle.to_radians(),
        options.max_triangulation_angle.to_radians(),
    );
    let mut scores: HashMap<ImageId, usize> = HashMap::new();
    let mut depths = Vec::new();
    for kp in &image.keypoints {
        let Some(point) = kp.point3d_id.and_then(|id| model.points3d.get(&id)) else {
            continue;
        };
        let z = image.world_to_camera(point.xyz).z;
        if z > 0.0 && z.is_finite() {
            depths.push(z);
        }
        let ray = point.xyz - centre;
        for el in &point.track {
            if el.image_id == image.id {
                continue;
            }
            let Some(other) = model.images.get(&el.image_id) else {
                continue;
            };
            let angle = ray.angle_between(point.xyz - other.centre());
            if angle >= lo && angle <= hi {
                *scores.entry(el.image_id).or_insert(0) += 1;
            }
        }
    }
    let mut ranked: Vec<(ImageId, usize)> = scores.into_iter().collect();
    ranked.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    let source_ids = ranked
        .into_iter()
        .take(options.source_views)
        .map(|(id, _)| id)
        .collect();
    let depth_range = if depths.len() < options.min_sparse_points.max(1) {
        None
    } else {
        depths.sort_by(f64::total_cmp);
        let at = |q: f64| depths[((depths.len() - 1) as f64 * q).round() as usize];
        let (p_lo, p_hi) = options.depth_percentiles;
        let near = at(p_lo) * (1.0 - options.depth_margin);
        let far = at(p_hi) * (1.0 + options.depth_margin);
        (near > 0.0 && far > near).then_some((near as f32, far as f32))
    };
    Plan {
        source_ids,
        depth_range,
    }
}
