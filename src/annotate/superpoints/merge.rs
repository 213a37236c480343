//! The merging half of the superpoints: Felzenszwalb-Huttenlocher on the sorted point graph for
//! the finest level, then region merging of whole segments by their mean colour and normal for
//! each coarser level (a doubled threshold per level, so the levels nest).

use rayon::prelude::*;

use super::{Edge, SuperpointSettings, Superpoints};
use crate::progress::{Cancelled, Progress};

/// Disjoint sets with Felzenszwalb-Huttenlocher's per-set internal difference.
struct Forest {
    parent: Vec<u32>,
    size: Vec<u32>,
    internal: Vec<f32>,
}

impl Forest {
    fn new(n: usize) -> Self {
        Forest {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
            internal: vec![0.0; n],
        }
    }

    /// The root of `x` without compressing the path (for parallel readers).
    fn find_const(&self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            x = self.parent[x as usize];
        }
        x
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    /// Join the sets of roots `a` and `b` joined by an edge of `weight`; `None` for a forced
    /// merge (a segment below the minimum size), which must not raise the internal difference,
    /// or the next level would merge across the boundary it crossed.
    fn union(&mut self, a: u32, b: u32, weight: Option<f32>) {
        let (big, small) = if self.size[a as usize] >= self.size[b as usize] {
            (a, b)
        } else {
            (b, a)
        };
        self.parent[small as usize] = big;
        self.size[big as usize] += self.size[small as usize];
        let internal = self.internal[a as usize]
            .max(self.internal[b as usize])
            .max(weight.unwrap_or(0.0));
        self.internal[big as usize] = internal;
    }
}

pub(super) fn merge_levels(
    positions_len: usize,
    colors: &[[u8; 3]],
    normals: &[[f32; 3]],
    edges: &[Edge],
    settings: &SuperpointSettings,
    progress: &Progress,
) -> Result<Superpoints, Cancelled> {
    let n = positions_len;
    // Finest level: Felzenszwalb-Huttenlocher on the point graph, small segments joined after.
    let mut forest = Forest::new(n);
    for e in edges {
        let (a, b) = (forest.find(e.a), forest.find(e.b));
        if a == b {
            continue;
        }
        let w = f32::from_bits(e.weight_bits);
        let ta = forest.internal[a as usize] + settings.threshold / forest.size[a as usize] as f32;
        let tb = forest.internal[b as usize] + settings.threshold / forest.size[b as usize] as f32;
        if w <= ta.min(tb) {
            forest.union(a, b, Some(w));
        }
    }
    progress.check()?;
    let min = settings.min_size as u32;
    for e in edges {
        let (a, b) = (forest.find(e.a), forest.find(e.b));
        if a != b && (forest.size[a as usize] < min || forest.size[b as usize] < min) {
            forest.union(a, b, None);
        }
    }
    let mut id_of_root = vec![u32::MAX; n];
    let mut count = 0u32;
    let finest: Vec<u32> = (0..n as u32)
        .map(|p| {
            let r = forest.find(p) as usize;
            if id_of_root[r] == u32::MAX {
                id_of_root[r] = count;
                count += 1;
            }
            id_of_root[r]
        })
        .collect();
    drop(forest);
    drop(id_of_root);
    let finest_count = count as usize;
    let mut maps: Vec<Vec<u32>> = vec![(0..count).collect()];
    progress.set_done(1, settings.levels);
    if settings.levels == 1 {
        return Ok(Superpoints { finest, maps });
    }
    // Coarser levels merge whole segments by their mean colour and mean normal, so noise in
    // single points no longer decides.
    let mut features = vec![SegmentFeature::default(); finest_count];
    for (p, &s) in finest.iter().enumerate() {
        let c = colors.get(p).copied().unwrap_or([0; 3]);
        features[s as usize].add(c, normals[p]);
    }
    let mut pairs: Vec<(u32, u32)> = edges
        .par_iter()
        .filter_map(|e| {
            let (a, b) = (finest[e.a as usize], finest[e.b as usize]);
            (a != b).then(|| (a.min(b), a.max(b)))
        })
        .collect();
    pairs.par_sort_unstable();
    pairs.dedup();
    let use_color = !colors.is_empty();
    let mut threshold = settings.merge_threshold;
    let mut merged = Forest::new(finest_count);
    let mut sums = features;
    for level in 1..settings.levels {
        progress.check()?;
        // Candidate merges between the current segments, cheapest first; the dissimilarity is
        // re-read from the running means when a pair comes up, so merged segments are compared
        // as wholes (no chaining along a slow colour gradient).
        let mut candidates: Vec<(u32, u32, u32)> = pairs
            .iter()
            .filter_map(|&(a, b)| {
                let (ra, rb) = (merged.find_const(a), merged.find_const(b));
                (ra != rb).then(|| {
                    let d =
                        dissimilarity(&sums[ra as usize], &sums[rb as usize], use_color, settings);
                    (d.to_bits(), ra.min(rb), ra.max(rb))
                })
            })
            .collect();
        candidates.par_sort_unstable();
        candidates.dedup();
        for &(_, a, b) in &candidates {
            let (ra, rb) = (merged.find(a), merged.find(b));
            if ra == rb {
                continue;
            }
            let d = dissimilarity(&sums[ra as usize], &sums[rb as usize], use_color, settings);
            if d <= threshold {
                merged.union(ra, rb, None);
                let root = merged.find(ra);
                let other = if root == ra { rb } else { ra };
                let o = sums[other as usize];
                sums[root as usize].merge(&o);
            }
        }
        let mut id_of_root = vec![u32::MAX; finest_count];
        let mut count = 0u32;
        let map = (0..finest_count as u32)
            .map(|f| {
                let r = merged.find(f) as usize;
                if id_of_root[r] == u32::MAX {
                    id_of_root[r] = count;
                    count += 1;
                }
                id_of_root[r]
            })
            .collect();
        maps.push(map);
        progress.set_done(level + 1, settings.levels);
        threshold *= settings.level_factor;
    }
    Ok(Superpoints { finest, maps })
}

/// Running sums of a segment's colours and normals.
#[derive(Debug, Clone, Copy, Default)]
struct SegmentFeature {
    count: f64,
    color: [f64; 3],
    /// Sum of normals flipped to agree with the first one added.
    normal: [f64; 3],
    normals: f64,
}

impl SegmentFeature {
    fn add(&mut self, c: [u8; 3], n: [f32; 3]) {
        self.count += 1.0;
        for (sum, v) in self.color.iter_mut().zip(c) {
            *sum += v as f64;
        }
        if n != [0.0; 3] {
            let dot: f64 = (0..3).map(|k| self.normal[k] * n[k] as f64).sum();
            let sign = if dot < 0.0 { -1.0 } else { 1.0 };
            for (sum, v) in self.normal.iter_mut().zip(n) {
                *sum += sign * v as f64;
            }
            self.normals += 1.0;
        }
    }

    fn merge(&mut self, o: &SegmentFeature) {
        self.count += o.count;
        let dot: f64 = (0..3).map(|k| self.normal[k] * o.normal[k]).sum();
        let sign = if dot < 0.0 { -1.0 } else { 1.0 };
        for k in 0..3 {
            self.color[k] += o.color[k];
            self.normal[k] += sign * o.normal[k];
        }
        self.normals += o.normals;
    }

    fn mean_color(&self) -> [f64; 3] {
        let c = self.count.max(1.0);
        [self.color[0] / c, self.color[1] / c, self.color[2] / c]
    }

    /// The mean normal, and how consistent the normals are (|sum| / count: 1 for a flat patch,
    /// near 0 for a curved or noisy one).
    fn mean_normal(&self) -> Option<([f64; 3], f64)> {
        let len = (0..3).map(|k| self.normal[k].powi(2)).sum::<f64>().sqrt();
        if self.normals < 1.0 || len <= 0.0 {
            return None;
        }
        let n = [
            self.normal[0] / len,
            self.normal[1] / len,
            self.normal[2] / len,
        ];
        Some((n, len / self.normals))
    }
}

/// How different two segments look: colour distance of their means (over 441) and the angle
/// between their mean normals, weighted by how flat both are.
fn dissimilarity(
    a: &SegmentFeature,
    b: &SegmentFeature,
    use_color: bool,
    settings: &SuperpointSettings,
) -> f32 {
    let color = if use_color {
        let (ca, cb) = (a.mean_color(), b.mean_color());
        (0..3).map(|k| (ca[k] - cb[k]).powi(2)).sum::<f64>().sqrt() / 441.7
    } else {
        0.0
    };
    let normal = match (a.mean_normal(), b.mean_normal()) {
        (Some((na, fa)), Some((nb, fb))) => {
            let dot = (0..3).map(|k| na[k] * nb[k]).sum::<f64>().abs().min(1.0);
            (1.0 - dot) * fa.min(fb)
        }
        _ => 0.0,
    };
    let d = settings.color_weight as f64 * color + settings.normal_weight as f64 * normal;
    if d.is_finite() {
        d.max(0.0) as f32
    } else {
        f32::MAX
    }
}
