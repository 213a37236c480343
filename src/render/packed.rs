//! CPU-side packing of a cloud for the GPU (`PackedCloud`): packed colours, packed
//! prediction/ground-truth labels and the LOD order (a random sample in random order, so its first k entries are a
//! uniform subsample). No wgpu here, so it can be benchmarked and tested without a device.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::gpu::{pack_color, pack_labels};
use crate::scene::PointCloud;

/// At most this many points are in the LOD order: motion frames never draw more.
pub const DEFAULT_LOD_POINTS: usize = 1 << 20;

/// Everything per point that the GPU needs besides the positions (which are uploaded straight
/// from the cloud).
#[derive(Debug, Clone, PartialEq)]
pub struct PackedCloud {
    /// rgba8 per point (see `pack_color`).
    pub colors: Vec<u32>,
    /// prediction | ground truth << 16 per point (see `pack_labels`).
    pub labels: Vec<u32>,
    /// Point indices; the first k are a uniform random subsample of the cloud.
    pub lod_order: Vec<u32>,
}

impl PackedCloud {
    /// Pack `cloud`'s colours, its labels (as the prediction) and `ground_truth` (one per point,
    /// or none), and draw a LOD order of up to `lod_points` points with `seed`.
    pub fn build(
        cloud: &PointCloud,
        ground_truth: Option<&[u32]>,
        lod_points: usize,
        seed: u64,
    ) -> PackedCloud {
        let n = cloud.len();
        let prediction = cloud.labels.as_deref().filter(|l| l.len() == n);
        let ground_truth = ground_truth.filter(|l| l.len() == n);
        // The LOD draw is sequential (one random stream): run it beside the parallel packing.
        let ((colors, labels), lod_order) = rayon::join(
            || {
                let colors: Vec<u32> = cloud.colors.par_iter().map(|c| pack_color(*c)).collect();
                (colors, pack_label_layers(n, prediction, ground_truth))
            },
            || lod_order(n, lod_points, seed),
        );
        PackedCloud {
            colors,
            labels,
            lod_order,
        }
    }
}

/// Packed labels for `n` points from optional prediction and ground-truth layers.
pub fn pack_label_layers(
    n: usize,
    prediction: Option<&[u32]>,
    ground_truth: Option<&[u32]>,
) -> Vec<u32> {
    if prediction.is_none() && ground_truth.is_none() {
        // pack_labels(0, 0) == 0: a zeroed allocation, no pass over the points.
        return vec![0; n];
    }
    (0..n)
        .into_par_iter()
        .map(|i| {
            let p = prediction.map_or(0, |l| l[i]);
            let g = ground_truth.map_or(0, |l| l[i]);
            pack_labels(p, g)
        })
        .collect()
}

/// SplitMix64 (Steele, Lea and Flood 2014): a fast generator for the one draw per point of the
/// selection pass (ChaCha8 there cost most of the draw-data build), seeded from the ChaCha stream.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// `min(k, n)` distinct point indices in random order such that any prefix is a uniform random
/// subsample without replacement: a uniform k-subset chosen in one sequential pass (Knuth's
/// selection sampling, Algorithm S: index i is taken with probability (still needed) / (still
/// left)), then shuffled (Fisher-Yates). Sequential memory access only, no n-sized table.
pub fn lod_order(n: usize, k: usize, seed: u64) -> Vec<u32> {
    let k = k.min(n);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out: Vec<u32> = if k == n {
        (0..n as u32).collect()
    } else {
        let mut draws = SplitMix64(rng.random());
        let mut chosen = Vec::with_capacity(k);
        for i in 0..n {
            let needed = (k - chosen.len()) as u128;
            if needed == 0 {
                break;
            }
            // A uniform draw in [0, n - i) by 64-bit multiply-shift (bias below 2^-40).
            let draw = (u128::from(draws.next_u64()) * (n - i) as u128) >> 64;
            if draw < needed {
                chosen.push(i as u32);
            }
        }
        chosen
    };
    for i in (1..out.len()).rev() {
        let j = rng.random_range(0..=i);
        out.swap(i, j);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lod_order_is_a_sample_without_repeats() {
        for (n, k) in [(1000, 1000), (1000, 100), (100_000, 1000), (10, 50), (0, 5)] {
            let o = lod_order(n, k, 3);
            assert_eq!(o.len(), k.min(n));
            let mut seen = vec![false; n];
            for &i in &o {
                assert!(!seen[i as usize], "repeat {i}");
                seen[i as usize] = true;
            }
        }
    }

    #[test]
    fn lod_order_picks_every_point_and_position_equally_often() {
        // 4000 draws of 5 of 20 points: each point is in the sample 1000 times and first 200
        // times in expectation; a biased sampler or shuffle lands far outside these bounds.
        let (n, k, runs) = (20usize, 5usize, 4000u64);
        let mut picked = vec![0u32; n];
        let mut first = vec![0u32; n];
        for seed in 0..runs {
            let o = lod_order(n, k, seed);
            assert_eq!(o.len(), k);
            for &i in &o {
                picked[i as usize] += 1;
            }
            first[o[0] as usize] += 1;
        }
        assert!(
            picked.iter().all(|&c| (880..1120).contains(&c)),
            "{picked:?}"
        );
        assert!(first.iter().all(|&c| (140..260).contains(&c)), "{first:?}");
        // k = n is a full shuffle: a permutation, not the identity.
        let all = lod_order(1000, 5000, 1);
        let mut sorted = all.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..1000).collect::<Vec<u32>>());
        assert_ne!(all, sorted);
    }

    #[test]
    fn lod_prefix_is_spread_over_the_cloud() {
        // the first 10% of the order covers every tenth of the index range about equally
        let o = lod_order(100_000, 100_000, 9);
        let mut bins = [0usize; 10];
        for &i in &o[..10_000] {
            bins[i as usize / 10_000] += 1;
        }
        for b in bins {
            assert!((800..1200).contains(&b), "{bins:?}");
        }
    }

    #[test]
    fn build_packs_every_point() {
        let mut cloud = PointCloud::with_capacity(3);
        for i in 0..3u8 {
            cloud.positions.push([i as f32, 0.0, 0.0]);
            cloud.colors.push([i, 10 + i, 20 + i]);
        }
        cloud.labels = Some(vec![1, 2, 3]);
        let d = PackedCloud::build(&cloud, Some(&[4, 5, 6]), 10, 1);
        assert_eq!(d.colors[2], pack_color([2, 12, 22]));
        assert_eq!(
            d.labels,
            vec![pack_labels(1, 4), pack_labels(2, 5), pack_labels(3, 6)]
        );
        assert_eq!(d.lod_order.len(), 3);
        // a wrong-length ground truth is ignored rather than read out of bounds
        let d = PackedCloud::build(&cloud, Some(&[4]), 10, 1);
        assert_eq!(d.labels[0], pack_labels(1, 0));
    }
}
