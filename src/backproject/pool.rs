//! Segment-level votes: each point's vote shares pooled over its superpoint (geometric segments
//! of the model's points), guarded so a segment that spans two objects is not painted one label:
//! a segment pools only where one label holds at least `min_share` of its voted mass.

use super::smooth::centred_positions;
use crate::annotate::superpoints::{compute, SuperpointSettings};
use crate::progress::Progress;
use crate::scene::Reconstruction;

/// Segment-level votes: the vote shares pooled over the model points' superpoints (at `level`,
/// 0 = finest) where one label holds at least `min_share` of the segment's mass. In tour.toml:
/// `[backproject.segments] enabled = false` turns them off.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmentPooling {
    /// Pool at all.
    pub enabled: bool,
    /// The superpoint level pooled over (0 = finest; clamped to the levels there are).
    pub level: usize,
    /// The share of a segment's vote mass one label needs for the segment to pool (0..1).
    pub min_share: f32,
}

impl SegmentPooling {
    /// No segment-level votes (the paper's rules).
    pub const OFF: SegmentPooling = SegmentPooling {
        enabled: false,
        level: 1,
        min_share: 0.6,
    };
}

impl Default for SegmentPooling {
    /// Off (see [`super::BackprojectSettings::default`]); `--segment-pool` turns it on at level 1 and
    /// share 0.6 unless told otherwise.
    fn default() -> Self {
        SegmentPooling::OFF
    }
}

/// `shares` (`planes` values a point, points3D order) pooled over the superpoints at
/// `pooling.level`: where the segment's summed shares give one label (plane 0, unlabeled, never
/// counts as agreement) at least `pooling.min_share` of the segment's mass, every point of the
/// segment, unobserved ones included, takes the segment's mean shares. Unchanged when pooling
/// is off, the model has fewer than two points or the superpoints cannot be computed.
pub fn pool_over_segments(
    reconstruction: &Reconstruction,
    shares: &[f32],
    planes: usize,
    pooling: SegmentPooling,
) -> Vec<f32> {
    let n = reconstruction.points3d.len();
    if !pooling.enabled || n < 2 || planes == 0 || shares.len() != n * planes {
        return shares.to_vec();
    }
    let positions = centred_positions(reconstruction);
    let colors: Vec<[u8; 3]> = reconstruction.points3d.values().map(|p| p.rgb).collect();
    let Ok(sp) = compute(
        &positions,
        &colors,
        &SuperpointSettings::default(),
        &Progress::new(),
    ) else {
        return shares.to_vec();
    };
    let level = pooling.level.min(sp.levels().saturating_sub(1));
    let segments = sp.segments_at(level);
    pool_with_segments(shares, planes, &segments, pooling.min_share)
}

/// [`pool_over_segments`] with the segments given (every point's segment id).
pub fn pool_with_segments(
    shares: &[f32],
    planes: usize,
    segments: &[u32],
    min_share: f32,
) -> Vec<f32> {
    let count = segments.iter().max().map_or(0, |&m| m as usize + 1);
    let mut sums = vec![0f32; count * planes];
    let mut sizes = vec![0u32; count];
    for (s, own) in segments.iter().zip(shares.chunks_exact(planes)) {
        let row = &mut sums[*s as usize * planes..(*s as usize + 1) * planes];
        for (a, &b) in row.iter_mut().zip(own) {
            *a += b;
        }
        sizes[*s as usize] += 1;
    }
    let pooled: Vec<bool> = sums
        .chunks_exact(planes)
        .map(|row| {
            let total: f32 = row.iter().sum();
            let best = row
                .iter()
                .skip(1)
                .fold(0f32, |m, &v| if v > m { v } else { m });
            total > 0.0 && best >= min_share * total
        })
        .collect();
    let mut out = shares.to_vec();
    for (s, o) in segments.iter().zip(out.chunks_exact_mut(planes)) {
        let k = *s as usize;
        if pooled[k] {
            let size = sizes[k].max(1) as f32;
            for (o, &v) in o.iter_mut().zip(&sums[k * planes..(k + 1) * planes]) {
                *o = v / size;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_segment_that_agrees_pools_and_one_that_spans_two_objects_does_not() {
        // planes: unlabeled, chair, table. Segment 0: three chair votes, one table vote, one
        // unobserved point. Segment 1: half chair, half table (two objects).
        let shares = [
            [0.1, 0.9, 0.0],
            [0.0, 1.0, 0.0],
            [0.2, 0.8, 0.0],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ]
        .concat();
        let segments = [0, 0, 0, 0, 0, 1, 1];
        let out = pool_with_segments(&shares, 3, &segments, 0.6);
        let argmax = |p: usize| {
            let row = &out[p * 3..p * 3 + 3];
            (0..3).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap()
        };
        for p in 0..5 {
            assert_eq!(argmax(p), 1, "point {p} of the chair segment is chair");
        }
        assert_eq!(
            &out[15..21],
            &shares[15..21],
            "the split segment is untouched"
        );
        // a share the segment does not reach leaves it alone
        assert_eq!(pool_with_segments(&shares, 3, &segments, 0.9), shares);
    }
}
