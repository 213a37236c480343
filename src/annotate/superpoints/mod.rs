//! Superpoints: a coarse-to-fine over-segmentation of a cloud into small coherent segments that a
//! person paints with one click. The finest level is Felzenszwalb-Huttenlocher merging on a
//! k-nearest-neighbour graph (edge weight = normal angle + colour distance + distance, normals from
//! local PCA); each coarser level merges neighbouring segments of the one below by their mean
//! colour and normal with a doubled threshold, so the levels nest.

pub mod cache;
mod merge;

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rayon::prelude::*;

use crate::progress::{Cancelled, Progress};

/// Errors of the superpoint computation.
#[derive(Debug, thiserror::Error)]
pub enum SuperpointError {
    #[error("cannot compute superpoints of an empty cloud")]
    Empty,
    #[error("the cloud has {positions} positions but {colors} colours")]
    ColourCount { positions: usize, colors: usize },
    #[error(
        "point {index} has a non-finite position {position:?}: superpoints need finite coordinates"
    )]
    NonFinite { index: usize, position: [f32; 3] },
    #[error("superpoint settings: {0}")]
    Settings(String),
    #[error("the cloud has {0} points; superpoints index points with u32 (at most 4,294,967,295)")]
    TooManyPoints(usize),
    #[error("superpoint computation {0}")]
    Cancelled(#[from] Cancelled),
    #[error(transparent)]
    ScanNet(#[from] crate::io::scannet::ScanNetError),
}

/// How the graph is built and merged. Weights are dimensionless: the normal term is
/// `1 - |n_i . n_j|`, the colour term the RGB distance over 441 (black to white), the distance
/// term the edge length over the cloud's median neighbour spacing.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct SuperpointSettings {
    /// Neighbours per point for the local PCA normal (the graph uses the nearest `graph_neighbours`).
    pub normal_neighbours: usize,
    /// Graph edges per point.
    pub graph_neighbours: usize,
    pub normal_weight: f32,
    pub color_weight: f32,
    pub distance_weight: f32,
    /// Felzenszwalb-Huttenlocher `k` of the finest level (larger: bigger segments).
    pub threshold: f32,
    /// Number of levels, finest first.
    pub levels: usize,
    /// Level 1 merges neighbouring segments whose mean colour and normal differ by at most this
    /// (the same weights as the edges); each further level multiplies it by `level_factor`.
    pub merge_threshold: f32,
    pub level_factor: f32,
    /// Segments smaller than this (points) are merged into a neighbour at the finest level.
    pub min_size: usize,
}

impl Default for SuperpointSettings {
    fn default() -> Self {
        SuperpointSettings {
            normal_neighbours: 10,
            graph_neighbours: 6,
            normal_weight: 1.0,
            color_weight: 4.0,
            distance_weight: 0.1,
            threshold: 0.25,
            levels: 5,
            merge_threshold: 0.1,
            level_factor: 2.0,
            min_size: 6,
        }
    }
}

impl SuperpointSettings {
    fn validate(&self) -> Result<(), SuperpointError> {
        let bad = |what: &str| Err(SuperpointError::Settings(what.to_string()));
        if self.graph_neighbours == 0 || self.normal_neighbours < 3 {
            return bad("need at least 1 graph neighbour and 3 normal neighbours");
        }
        if self.graph_neighbours > 64 || self.normal_neighbours > 64 {
            return bad("at most 64 neighbours");
        }
        if self.levels == 0 || self.levels > 16 {
            return bad("levels must be 1 to 16");
        }
        let weights = [
            self.normal_weight,
            self.color_weight,
            self.distance_weight,
            self.threshold,
            self.merge_threshold,
        ];
        if weights.iter().any(|w| !w.is_finite() || *w < 0.0) {
            return bad("weights and threshold must be finite and >= 0");
        }
        if !(self.level_factor.is_finite() && self.level_factor >= 1.0) {
            return bad("level_factor must be >= 1");
        }
        Ok(())
    }

    /// The settings as bytes, for the cache key.
    pub(crate) fn key_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        for v in [
            self.normal_neighbours,
            self.graph_neighbours,
            self.levels,
            self.min_size,
        ] {
            out.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for v in [
            self.normal_weight,
            self.color_weight,
            self.distance_weight,
            self.threshold,
            self.merge_threshold,
            self.level_factor,
        ] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }
}

/// A nested over-segmentation: every point's segment at the finest level, and for each level a
/// map from finest segment to that level's segment. Segment ids of a level are `0..count`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Superpoints {
    finest: Vec<u32>,
    /// `maps[l][finest segment]` = segment at level `l` (`maps[0]` is the identity).
    maps: Vec<Vec<u32>>,
}

impl Superpoints {
    /// Build from parts (the cache reader); checks that every id is in range.
    pub(crate) fn from_parts(finest: Vec<u32>, maps: Vec<Vec<u32>>) -> Option<Self> {
        let finest_count = maps.first()?.len();
        if finest.iter().any(|&s| s as usize >= finest_count) {
            return None;
        }
        for map in &maps {
            if map.len() != finest_count {
                return None;
            }
            let count = map.iter().max().map_or(0, |&m| m as usize + 1);
            if count > finest_count {
                return None;
            }
        }
        Some(Superpoints { finest, maps })
    }

    /// ScanNet's own over-segmentation: level 0 its segments, level 1 (with an aggregation) its
    /// annotated instances, each segment in no instance one of its own.
    pub fn from_scannet(s: &crate::io::scannet::ScanNetSegments) -> Option<Self> {
        let count = s.segments();
        let mut maps = vec![(0..u32::try_from(count).ok()?).collect::<Vec<u32>>()];
        if let Some(instances) = &s.instance_of_segment {
            // ids in order of first appearance, so a level's ids are 0..count
            let mut compact = std::collections::HashMap::new();
            let map = instances
                .iter()
                .map(|&i| {
                    let next = compact.len() as u32;
                    *compact.entry(i).or_insert(next)
                })
                .collect();
            maps.push(map);
        }
        Self::from_parts(s.segment_of_vertex.clone(), maps)
    }

    pub(crate) fn parts(&self) -> (&[u32], &[Vec<u32>]) {
        (&self.finest, &self.maps)
    }

    /// Number of points segmented.
    pub fn len(&self) -> usize {
        self.finest.len()
    }

    pub fn is_empty(&self) -> bool {
        self.finest.is_empty()
    }

    /// Number of levels, finest (0) to coarsest.
    pub fn levels(&self) -> usize {
        self.maps.len()
    }

    /// Number of segments at `level` (clamped to the coarsest).
    pub fn segment_count(&self, level: usize) -> usize {
        let map = &self.maps[level.min(self.maps.len() - 1)];
        map.iter().max().map_or(0, |&m| m as usize + 1)
    }

    /// The segment of `point` at `level` (clamped to the coarsest); `None` past the cloud.
    pub fn segment_of(&self, level: usize, point: usize) -> Option<u32> {
        let map = &self.maps[level.min(self.maps.len() - 1)];
        self.finest.get(point).map(|&f| map[f as usize])
    }

    /// Every point's segment at `level`.
    pub fn segments_at(&self, level: usize) -> Vec<u32> {
        let map = &self.maps[level.min(self.maps.len() - 1)];
        self.finest.iter().map(|&f| map[f as usize]).collect()
    }

    /// The points of every segment at `level`, for painting a segment whole.
    pub fn members(&self, level: usize) -> SegmentMembers {
        SegmentMembers::new(&self.segments_at(level))
    }
}

/// The segments of which at least `share` (0..=1) of the points lie in `region` (the segments a
/// colour region grow reaches, for "grow to similar neighbours").
pub fn segments_covered(
    superpoints: &Superpoints,
    level: usize,
    members: &SegmentMembers,
    region: &[u32],
    share: f32,
) -> Vec<u32> {
    let mut inside = std::collections::HashMap::<u32, usize>::new();
    for &p in region {
        if let Some(s) = superpoints.segment_of(level, p as usize) {
            *inside.entry(s).or_default() += 1;
        }
    }
    let mut out: Vec<u32> = inside
        .into_iter()
        .filter(|&(s, n)| n as f32 >= share * members.points(s).len() as f32)
        .map(|(s, _)| s)
        .collect();
    out.sort_unstable();
    out
}

/// A bright colour for segment `s` (a hash, so neighbours rarely look alike), for showing
/// segments.
pub fn segment_color(s: u32) -> [u8; 3] {
    let h = s.wrapping_mul(0x9E37_79B9).rotate_left(13) ^ 0x5bd1_e995;
    let c = |k: u32| 60 + ((h >> (8 * k)) & 0xff) as u8 % 196;
    [c(0), c(1), c(2)]
}

/// Points grouped by segment (compressed rows): `points(s)` lists segment `s`'s points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentMembers {
    offsets: Vec<u32>,
    points: Vec<u32>,
}

impl SegmentMembers {
    /// Group points by the segment ids in `segment_of_point` (ids `0..count`).
    pub fn new(segment_of_point: &[u32]) -> Self {
        let count = segment_of_point.iter().max().map_or(0, |&m| m as usize + 1);
        let mut offsets = vec![0u32; count + 1];
        for &s in segment_of_point {
            offsets[s as usize + 1] += 1;
        }
        for i in 0..count {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut points = vec![0u32; segment_of_point.len()];
        for (p, &s) in segment_of_point.iter().enumerate() {
            points[fill[s as usize] as usize] = p as u32;
            fill[s as usize] += 1;
        }
        SegmentMembers { offsets, points }
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.offsets.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The points of segment `s` (empty past the last segment).
    pub fn points(&self, s: u32) -> &[u32] {
        let s = s as usize;
        if s + 1 >= self.offsets.len() {
            return &[];
        }
        &self.points[self.offsets[s] as usize..self.offsets[s + 1] as usize]
    }
}

/// The per-point geometry the graph needs: unit normals (zero where PCA is degenerate) and the
/// cloud's median nearest-neighbour spacing.
struct Geometry {
    neighbours: Vec<u32>,
    k: usize,
    normals: Vec<[f32; 3]>,
    spacing: f32,
}

/// Compute the superpoints of a cloud. `colors` may be empty (a cloud without colours: the colour
/// term is then zero). Reports progress in stages and stops with `Cancelled` when asked.
pub fn compute(
    positions: &[[f32; 3]],
    colors: &[[u8; 3]],
    settings: &SuperpointSettings,
    progress: &Progress,
) -> Result<Superpoints, SuperpointError> {
    settings.validate()?;
    let n = positions.len();
    if n == 0 {
        return Err(SuperpointError::Empty);
    }
    if n > u32::MAX as usize {
        return Err(SuperpointError::TooManyPoints(n));
    }
    if !colors.is_empty() && colors.len() != n {
        return Err(SuperpointError::ColourCount {
            positions: n,
            colors: colors.len(),
        });
    }
    if let Some(index) = positions
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(SuperpointError::NonFinite {
            index,
            position: positions[index],
        });
    }
    if n == 1 {
        return Ok(Superpoints {
            finest: vec![0],
            maps: vec![vec![0]; settings.levels],
        });
    }
    let geometry = neighbours_and_normals(positions, settings, progress)?;
    progress.stage("superpoints: graph");
    let mut edges = graph_edges(positions, colors, &geometry, settings);
    let Geometry {
        neighbours,
        normals,
        ..
    } = geometry;
    drop(neighbours);
    progress.check()?;
    progress.stage("superpoints: sorting edges");
    edges.par_sort_unstable_by_key(|e| e.weight_bits);
    progress.check()?;
    progress.stage("superpoints: merging");
    Ok(merge::merge_levels(
        n, colors, &normals, &edges, settings, progress,
    )?)
}

/// One graph edge; `weight_bits` is the f32 weight's bits (weights are >= 0, so the bits sort
/// like the values).
#[derive(Debug, Clone, Copy)]
struct Edge {
    weight_bits: u32,
    a: u32,
    b: u32,
}

fn neighbours_and_normals(
    positions: &[[f32; 3]],
    settings: &SuperpointSettings,
    progress: &Progress,
) -> Result<Geometry, SuperpointError> {
    let n = positions.len();
    progress.stage("superpoints: neighbours");
    let tree = ImmutableKdTree::<f32, 3>::new_from_slice(positions)
        .map_err(|e| SuperpointError::Settings(format!("cannot index the cloud's points: {e}")))?;
    progress.check()?;
    let k = settings
        .normal_neighbours
        .max(settings.graph_neighbours)
        .min(n - 1);
    let query_n = NonZeroUsize::new(k + 1).unwrap_or(NonZeroUsize::MIN);
    let mut neighbours = vec![u32::MAX; n * k];
    let mut normals = vec![[0f32; 3]; n];
    let mut nearest = vec![0f32; n];
    const CHUNK: usize = 16_384;
    let chunks = n.div_ceil(CHUNK);
    let done = std::sync::atomic::AtomicUsize::new(0);
    neighbours
        .par_chunks_mut(CHUNK * k)
        .zip(normals.par_chunks_mut(CHUNK))
        .zip(nearest.par_chunks_mut(CHUNK))
        .enumerate()
        .try_for_each(|(c, ((nb_chunk, normal_chunk), nearest_chunk))| {
            progress.check()?;
            let start = c * CHUNK;
            let mut pts: Vec<[f32; 3]> = Vec::with_capacity(k + 1);
            for (i, normal) in normal_chunk.iter_mut().enumerate() {
                let p = start + i;
                let found = tree
                    .query(&positions[p])
                    .nearest_n::<SquaredEuclidean<f32>>(query_n)
                    .execute();
                pts.clear();
                pts.push(positions[p]);
                let row = &mut nb_chunk[i * k..(i + 1) * k];
                let mut filled = 0;
                for nb in found.iter().filter(|nb| nb.item as usize != p).take(k) {
                    row[filled] = nb.item;
                    if filled == 0 {
                        nearest_chunk[i] = nb.distance.sqrt();
                    }
                    filled += 1;
                    if filled <= settings.normal_neighbours {
                        pts.push(positions[nb.item as usize]);
                    }
                }
                *normal = pca_normal(&pts);
            }
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress.set_done(d, chunks);
            Ok::<(), Cancelled>(())
        })?;
    let spacing = median(&mut nearest);
    Ok(Geometry {
        neighbours,
        k,
        normals,
        spacing,
    })
}

/// The median of the positive values (0 if none), reordering `values`.
fn median(values: &mut [f32]) -> f32 {
    let mut positive: Vec<f32> = values.iter().copied().filter(|v| *v > 0.0).collect();
    if positive.is_empty() {
        return 0.0;
    }
    let mid = positive.len() / 2;
    let (_, m, _) = positive.select_nth_unstable_by(mid, f32::total_cmp);
    *m
}

fn graph_edges(
    positions: &[[f32; 3]],
    colors: &[[u8; 3]],
    geometry: &Geometry,
    settings: &SuperpointSettings,
) -> Vec<Edge> {
    let k = geometry.k;
    let g = settings.graph_neighbours.min(k);
    let spacing = if geometry.spacing > 0.0 {
        geometry.spacing
    } else {
        1.0
    };
    (0..positions.len())
        .into_par_iter()
        .with_min_len(4096)
        .flat_map_iter(|p| {
            let row = &geometry.neighbours[p * k..p * k + g];
            row.iter().filter(|&&q| q != u32::MAX).map(move |&q| {
                let q = q as usize;
                let w = edge_weight(
                    positions,
                    colors,
                    &geometry.normals,
                    spacing,
                    settings,
                    p,
                    q,
                );
                Edge {
                    weight_bits: w.to_bits(),
                    a: p as u32,
                    b: q as u32,
                }
            })
        })
        .collect()
}

fn edge_weight(
    positions: &[[f32; 3]],
    colors: &[[u8; 3]],
    normals: &[[f32; 3]],
    spacing: f32,
    settings: &SuperpointSettings,
    p: usize,
    q: usize,
) -> f32 {
    let (np, nq) = (normals[p], normals[q]);
    let normal_term = if np == [0.0; 3] || nq == [0.0; 3] {
        0.0
    } else {
        1.0 - (np[0] * nq[0] + np[1] * nq[1] + np[2] * nq[2])
            .abs()
            .min(1.0)
    };
    let color_term = if colors.is_empty() {
        0.0
    } else {
        let (a, b) = (colors[p], colors[q]);
        let d2: f32 = (0..3).map(|c| (a[c] as f32 - b[c] as f32).powi(2)).sum();
        d2.sqrt() / 441.7
    };
    let (a, b) = (positions[p], positions[q]);
    let dist = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let w = settings.normal_weight * normal_term
        + settings.color_weight * color_term
        + settings.distance_weight * (dist / spacing).min(10.0);
    if w.is_finite() {
        w.max(0.0)
    } else {
        0.0
    }
}

/// The unit normal of a local patch: the eigenvector of the smallest eigenvalue of the points'
/// covariance; zero when the patch has no plane (fewer than 3 distinct points, or collinear).
pub(crate) fn pca_normal(points: &[[f32; 3]]) -> [f32; 3] {
    if points.len() < 3 {
        return [0.0; 3];
    }
    let n = points.len() as f64;
    let mut mean = [0f64; 3];
    for p in points {
        for c in 0..3 {
            mean[c] += p[c] as f64 / n;
        }
    }
    let mut cov = [[0f64; 3]; 3];
    for p in points {
        let d = [
            p[0] as f64 - mean[0],
            p[1] as f64 - mean[1],
            p[2] as f64 - mean[2],
        ];
        for r in 0..3 {
            for c in 0..3 {
                cov[r][c] += d[r] * d[c] / n;
            }
        }
    }
    smallest_eigenvector(cov).map_or([0.0; 3], |v| [v[0] as f32, v[1] as f32, v[2] as f32])
}

/// Eigenvector of the smallest eigenvalue of a symmetric 3x3 matrix (analytic eigenvalues, vector
/// from the largest cross product of the rows of `A - lambda I`); `None` when the smallest
/// eigenvalue is not separated from the middle one (no unique plane).
pub(crate) fn smallest_eigenvector(a: [[f64; 3]; 3]) -> Option<[f64; 3]> {
    let trace = a[0][0] + a[1][1] + a[2][2];
    let scale = trace.abs();
    if scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    let q = trace / 3.0;
    let p1 = a[0][1].powi(2) + a[0][2].powi(2) + a[1][2].powi(2);
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p <= 1e-12 * scale {
        return None; // isotropic: no preferred direction
    }
    let mut b = [[0f64; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            b[r][c] = (a[r][c] - if r == c { q } else { 0.0 }) / p;
        }
    }
    let det_b = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let r = (det_b / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    let middle = 3.0 * q - largest - smallest;
    if middle - smallest <= 1e-6 * scale {
        return None; // a line or a sphere-like blob: the normal is not defined
    }
    let m = [
        [a[0][0] - smallest, a[0][1], a[0][2]],
        [a[1][0], a[1][1] - smallest, a[1][2]],
        [a[2][0], a[2][1], a[2][2] - smallest],
    ];
    let cross = |u: [f64; 3], v: [f64; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let candidates = [cross(m[0], m[1]), cross(m[0], m[2]), cross(m[1], m[2])];
    let best = candidates.iter().copied().max_by(|x, y| {
        let nx = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        let ny = y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
        nx.total_cmp(&ny)
    })?;
    let len = (best[0] * best[0] + best[1] * best[1] + best[2] * best[2]).sqrt();
    if !(len > 0.0 && len.is_finite()) {
        return None;
    }
    Some([best[0] / len, best[1] / len, best[2] / len])
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn plane_grid(n: usize, z: f32, color: [u8; 3]) -> (Vec<[f32; 3]>, Vec<[u8; 3]>) {
        let mut p = Vec::new();
        for i in 0..n {
            for j in 0..n {
                p.push([i as f32 * 0.01, j as f32 * 0.01, z]);
            }
        }
        let c = vec![color; p.len()];
        (p, c)
    }

    #[test]
    fn eigenvector_of_a_flat_patch_is_its_normal() {
        let pts = [
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [0.0, 1.0, 1.0],
            [1.0, 1.0, 1.0],
            [0.5, 0.3, 1.0],
        ];
        let n = pca_normal(&pts);
        assert!((n[2].abs() - 1.0).abs() < 1e-5, "{n:?}");
        // collinear and coincident points have no normal
        assert_eq!(
            pca_normal(&[[0.0; 3], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]),
            [0.0; 3]
        );
        assert_eq!(pca_normal(&[[1.0; 3]; 5]), [0.0; 3]);
    }

    #[test]
    fn two_differently_coloured_planes_never_share_a_segment() {
        let (mut p, mut c) = plane_grid(30, 0.0, [200, 30, 30]);
        let (p2, c2) = plane_grid(30, 0.005, [30, 30, 200]);
        // the second plane sits beside the first, touching it
        p.extend(p2.iter().map(|q| [q[0] + 0.3, q[1], q[2]]));
        c.extend(c2);
        let sp = compute(&p, &c, &SuperpointSettings::default(), &Progress::new()).unwrap();
        for level in 0..sp.levels() {
            let seg = sp.segments_at(level);
            let (left, right) = seg.split_at(900);
            assert!(left.iter().all(|s| !right.contains(s)), "level {level}");
        }
        // coarser levels have no more segments than finer ones
        for level in 1..sp.levels() {
            assert!(sp.segment_count(level) <= sp.segment_count(level - 1));
        }
        assert!(sp.segment_count(sp.levels() - 1) <= 2 + 1);
    }

    #[test]
    fn levels_nest() {
        let (p, c) = plane_grid(40, 0.0, [100, 100, 100]);
        let c: Vec<[u8; 3]> = c
            .iter()
            .enumerate()
            .map(|(i, _)| [(i * 37 % 256) as u8, (i * 11 % 256) as u8, 90])
            .collect();
        let sp = compute(&p, &c, &SuperpointSettings::default(), &Progress::new()).unwrap();
        for level in 1..sp.levels() {
            let fine = sp.segments_at(level - 1);
            let coarse = sp.segments_at(level);
            let mut parent = std::collections::HashMap::new();
            for (f, c) in fine.iter().zip(&coarse) {
                assert_eq!(
                    *parent.entry(*f).or_insert(*c),
                    *c,
                    "level {level} splits a finer segment"
                );
            }
        }
    }

    #[test]
    fn segment_colours_differ_and_stay_bright() {
        let colours: std::collections::HashSet<[u8; 3]> = (0..1000).map(segment_color).collect();
        assert!(colours.len() > 990);
        assert!(colours.iter().all(|c| c.iter().all(|&v| v >= 60)));
    }

    #[test]
    fn members_list_every_point_once() {
        let seg = [2u32, 0, 2, 1, 0];
        let m = SegmentMembers::new(&seg);
        assert_eq!(m.len(), 3);
        assert_eq!(m.points(0), &[1, 4]);
        assert_eq!(m.points(1), &[3]);
        assert_eq!(m.points(2), &[0, 2]);
        assert!(m.points(7).is_empty());
    }

    #[test]
    fn degenerate_clouds_give_results_or_clear_errors() {
        let progress = Progress::new();
        let s = SuperpointSettings::default();
        assert!(matches!(
            compute(&[], &[], &s, &progress),
            Err(SuperpointError::Empty)
        ));
        // duplicates only, no colours
        let sp = compute(&[[1.0, 2.0, 3.0]; 50], &[], &s, &progress).unwrap();
        assert_eq!(sp.len(), 50);
        // collinear
        let line: Vec<[f32; 3]> = (0..200).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
        let sp = compute(&line, &[], &s, &progress).unwrap();
        assert!(sp.segment_count(0) >= 1);
        let one = compute(&[[0.0; 3]], &[[1, 2, 3]], &s, &progress).unwrap();
        assert_eq!(one.segment_count(0), 1);
        let err = compute(&[[0.0, f32::NAN, 0.0]; 3], &[], &s, &progress).unwrap_err();
        assert!(err.to_string().contains("point 0"), "{err}");
        let err = compute(&[[0.0; 3]; 3], &[[0; 3]; 2], &s, &progress).unwrap_err();
        assert!(matches!(err, SuperpointError::ColourCount { .. }));
        let cancelled = Progress::new();
        cancelled.cancel();
        let (p, c) = plane_grid(20, 0.0, [1, 2, 3]);
        assert!(matches!(
            compute(&p, &c, &s, &cancelled),
            Err(SuperpointError::Cancelled(_))
        ));
    }
}
