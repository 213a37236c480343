//! Region grow from a clicked point: breadth-first through neighbours within a radius whose
//! colour is close to the seed's, up to a maximum count. Neighbours come from a uniform cell grid
//! (cell = radius, built once per radius and cached); returns the region as a preview, which
//! `History::paint` applies (fill selection).

use std::sync::{Arc, Mutex};

use super::AnnotateError;

/// Region-grow limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrowParams {
    /// Neighbour search radius (world units): points at most this far apart are neighbours.
    pub radius: f32,
    /// Largest RGB Euclidean distance (0..=441) from the seed colour to accept a point.
    pub max_color_distance: f32,
    /// Stop after this many points.
    pub max_count: usize,
}

impl Default for GrowParams {
    fn default() -> Self {
        GrowParams {
            radius: 0.05,
            max_color_distance: 40.0,
            max_count: 1_000_000,
        }
    }
}

/// Region grow over one cloud. Keeps the neighbour grid of the last radius used, so growing
/// again (another seed, another colour threshold) costs only the search.
pub struct RegionGrower {
    len: usize,
    grid: Mutex<Option<Arc<CellGrid>>>,
}

impl std::fmt::Debug for RegionGrower {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RegionGrower")
            .field("len", &self.len)
            .finish()
    }
}

fn color_distance2(a: [u8; 3], b: [u8; 3]) -> f32 {
    (0..3).map(|k| (a[k] as f32 - b[k] as f32).powi(2)).sum()
}

/// Whether two points are neighbours: squared f32 distance at most `r2`.
#[inline]
fn within(a: &[f32; 3], b: &[f32; 3], r2: f32) -> bool {
    let (dx, dy, dz) = (a[0] - b[0], a[1] - b[1], a[2] - b[2]);
    dx * dx + dy * dy + dz * dz <= r2
}

/// Largest number of dense grid cells per point before the grid hashes its cells instead.
const DENSE_CELLS_PER_POINT: f64 = 4.0;

/// Points bucketed by grid cell (cell edge slightly above the radius, so every neighbour lies
/// in the 3 x 3 x 3 cells around a point). Cells are indexed densely over the bounding box when
/// that is small enough, else hashed into a power-of-two table (colliding cells share a bucket;
/// the distance test sorts them out). Within a bucket points keep ascending index order.
struct CellGrid {
    radius_bits: u32,
    len: usize,
    origin: [f64; 3],
    inv_cell: f64,
    /// Dense: cells per axis. Hashed: `None`.
    dims: Option<[i64; 3]>,
    /// Hashed: table size - 1.
    mask: u64,
    /// Bucket b holds `order[start[b]..start[b + 1]]`.
    start: Vec<u32>,
    /// Point indices grouped by bucket (non-finite points are left out: they have no neighbours).
    order: Vec<u32>,
    /// `positions[order[k]]`, so a bucket's points are read contiguously.
    sorted: Vec<[f32; 3]>,
}

impl CellGrid {
    fn build(positions: &[[f32; 3]], radius: f32) -> CellGrid {
        let finite = |p: &[f32; 3]| p.iter().all(|v| v.is_finite());
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in positions.iter().filter(|p| finite(p)) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k] as f64);
                hi[k] = hi[k].max(p[k] as f64);
            }
        }
        if lo[0] > hi[0] {
            lo = [0.0; 3];
            hi = [0.0; 3];
        }
        // A margin over the radius keeps f32 rounding of the distance test inside the 27 cells.
        let cell = radius as f64 * (1.0 + 1e-5);
        let inv_cell = 1.0 / cell;
        let n = positions.len();
        let extent: Vec<f64> = (0..3)
            .map(|k| ((hi[k] - lo[k]) * inv_cell).floor() + 1.0)
            .collect();
        let dense_cells = extent[0] * extent[1] * extent[2];
        let (dims, buckets, mask) = if dense_cells <= (n as f64 * DENSE_CELLS_PER_POINT).max(4096.0)
        {
            let d = [extent[0] as i64, extent[1] as i64, extent[2] as i64];
            (Some(d), (d[0] * d[1] * d[2]) as usize, 0)
        } else {
            let size = (2 * n).next_power_of_two().max(1024);
            (None, size, size as u64 - 1)
        };
        let mut grid = CellGrid {
            radius_bits: radius.to_bits(),
            len: n,
            origin: lo,
            inv_cell,
            dims,
            mask,
            start: vec![0u32; buckets + 1],
            order: Vec::new(),
            sorted: Vec::new(),
        };
        let bucket_of: Vec<u32> = positions
            .iter()
            .map(|p| {
                if finite(p) {
                    grid.bucket(grid.cell_of(p)).unwrap_or(u32::MAX)
                } else {
                    u32::MAX
                }
            })
            .collect();
        for &b in &bucket_of {
            if b != u32::MAX {
                grid.start[b as usize + 1] += 1;
            }
        }
        for b in 1..grid.start.len() {
            grid.start[b] += grid.start[b - 1];
        }
        let placed = grid.start[buckets] as usize;
        let mut cursor = grid.start.clone();
        let mut order = vec![0u32; placed];
        let mut sorted = vec![[0f32; 3]; placed];
        for (i, &b) in bucket_of.iter().enumerate() {
            if b != u32::MAX {
                let slot = &mut cursor[b as usize];
                order[*slot as usize] = i as u32;
                sorted[*slot as usize] = positions[i];
                *slot += 1;
            }
        }
        grid.order = order;
        grid.sorted = sorted;
        grid
    }

    #[inline]
    fn cell_of(&self, p: &[f32; 3]) -> [i64; 3] {
        [0, 1, 2].map(|k| ((p[k] as f64 - self.origin[k]) * self.inv_cell).floor() as i64)
    }

    /// The bucket of a cell; `None` outside a dense grid.
    #[inline]
    fn bucket(&self, c: [i64; 3]) -> Option<u32> {
        match self.dims {
            Some(d) => {
                if (0..3).any(|k| c[k] < 0 || c[k] >= d[k]) {
                    return None;
                }
                Some(((c[2] * d[1] + c[1]) * d[0] + c[0]) as u32)
            }
            None => {
                let h = (c[0] as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    ^ (c[1] as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
                    ^ (c[2] as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
                Some(((h ^ (h >> 29)) & self.mask) as u32)
            }
        }
    }

    /// Indices of all points within `r2` of `q`, ascending, into `out` (cleared first).
    fn neighbours(&self, q: &[f32; 3], r2: f32, out: &mut Vec<u32>) {
        out.clear();
        if !q.iter().all(|v| v.is_finite()) {
            return;
        }
        let c = self.cell_of(q);
        let mut scan = |from: usize, to: usize| {
            for k in from..to {
                if within(&self.sorted[k], q, r2) {
                    out.push(self.order[k]);
                }
            }
        };
        match self.dims {
            Some(d) => {
                // Per (z, y) row the three x cells are consecutive buckets: one slice.
                let lo = |k: usize| c[k].saturating_sub(1).max(0);
                let hi = |k: usize| c[k].saturating_add(1).min(d[k] - 1);
                let (x0, x1) = (lo(0), hi(0));
                if x0 > x1 {
                    return;
                }
                for z in lo(2)..=hi(2) {
                    for y in lo(1)..=hi(1) {
                        let row = (z * d[1] + y) * d[0];
                        let from = self.start[(row + x0) as usize] as usize;
                        let to = self.start[(row + x1) as usize + 1] as usize;
                        scan(from, to);
                    }
                }
                out.sort_unstable();
            }
            None => {
                let mut seen = [u32::MAX; 27];
                let mut n_seen = 0;
                for dz in -1..=1 {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            let cell = [0, 1, 2].map(|k| c[k].wrapping_add([dx, dy, dz][k]));
                            let Some(b) = self.bucket(cell) else {
                                continue;
                            };
                            // Two neighbour cells may hash to one bucket: scan it once.
                            if seen[..n_seen].contains(&b) {
                                continue;
                            }
                            seen[n_seen] = b;
                            n_seen += 1;
                            scan(
                                self.start[b as usize] as usize,
                                self.start[b as usize + 1] as usize,
                            );
                        }
                    }
                }
                out.sort_unstable();
            }
        }
    }
}

impl RegionGrower {
    /// A grower for a cloud of these positions (the same positions must be passed to
    /// [`RegionGrower::grow`]). The neighbour grid is built on the first grow with a radius.
    pub fn new(positions: &[[f32; 3]]) -> Result<Self, AnnotateError> {
        Ok(RegionGrower {
            len: positions.len(),
            grid: Mutex::new(None),
        })
    }

    /// The grid for `radius`, built now unless the last one was for the same radius.
    fn grid(&self, positions: &[[f32; 3]], radius: f32) -> Arc<CellGrid> {
        let mut slot = self.grid.lock().unwrap_or_else(|e| e.into_inner());
        match slot.as_ref() {
            Some(g) if g.radius_bits == radius.to_bits() && g.len == positions.len() => {
                Arc::clone(g)
            }
            _ => {
                let g = Arc::new(CellGrid::build(positions, radius));
                *slot = Some(Arc::clone(&g));
                g
            }
        }
    }

    /// Grow from `seed`; `allowed` (e.g. visible, unhidden points) limits the region.
    /// The seed comes first; the order is breadth-first, each point's neighbours taken in
    /// ascending index order. A radius that is not a positive finite number grows nothing past
    /// the seed.
    pub fn grow(
        &self,
        positions: &[[f32; 3]],
        colors: &[[u8; 3]],
        seed: u32,
        params: &GrowParams,
        allowed: Option<&[bool]>,
    ) -> Result<Vec<u32>, AnnotateError> {
        let n = positions.len();
        if n != self.len || colors.len() != n {
            return Err(AnnotateError::WrongLength {
                expected: self.len,
                actual: n.min(colors.len()),
            });
        }
        if seed as usize >= n {
            return Err(AnnotateError::IndexOutOfRange {
                index: seed,
                len: n,
            });
        }
        let ok = |i: usize| allowed.is_none_or(|m| m.get(i).copied().unwrap_or(false));
        if !ok(seed as usize) || params.max_count == 0 {
            return Ok(Vec::new());
        }
        if !(params.radius > 0.0 && params.radius.is_finite()) {
            return Ok(vec![seed]);
        }
        let grid = self.grid(positions, params.radius);
        let seed_color = colors[seed as usize];
        let max_c2 = params.max_color_distance * params.max_color_distance;
        let r2 = params.radius * params.radius;
        let mut visited = vec![0u64; n.div_ceil(64)];
        let mut mark = |j: usize| -> bool {
            let (w, bit) = (j / 64, 1u64 << (j % 64));
            let was = visited[w] & bit != 0;
            visited[w] |= bit;
            was
        };
        mark(seed as usize);
        // The region is its own breadth-first queue: points are expanded in the order added.
        let mut region = vec![seed];
        let mut head = 0;
        let mut neighbours: Vec<u32> = Vec::new();
        while let Some(&i) = region.get(head) {
            head += 1;
            grid.neighbours(&positions[i as usize], r2, &mut neighbours);
            for &j in &neighbours {
                let j = j as usize;
                if mark(j) {
                    continue;
                }
                if !ok(j) || color_distance2(colors[j], seed_color) > max_c2 {
                    continue;
                }
                region.push(j as u32);
                if region.len() >= params.max_count {
                    return Ok(region);
                }
            }
        }
        Ok(region)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn grows_through_similar_colour_and_stops_at_gaps() {
        // Two rows of points 0.1 apart; a gap of 1.0 separates the second group; one red point.
        let mut pos = Vec::new();
        let mut col = Vec::new();
        for i in 0..10 {
            pos.push([i as f32 * 0.1, 0.0, 0.0]);
            col.push(if i == 5 { [255, 0, 0] } else { [100, 100, 100] });
        }
        for i in 0..5 {
            pos.push([2.0 + i as f32 * 0.1, 0.0, 0.0]);
            col.push([100, 100, 100]);
        }
        let g = RegionGrower::new(&pos).unwrap();
        let p = GrowParams {
            radius: 0.15,
            max_color_distance: 10.0,
            max_count: 100,
        };
        let mut r = g.grow(&pos, &col, 0, &p, None).unwrap();
        r.sort();
        assert_eq!(r, vec![0, 1, 2, 3, 4]);
        let p2 = GrowParams { radius: 0.25, ..p };
        let mut r = g.grow(&pos, &col, 0, &p2, None).unwrap();
        r.sort();
        assert_eq!(r, vec![0, 1, 2, 3, 4, 6, 7, 8, 9]);
        let p3 = GrowParams { max_count: 3, ..p2 };
        assert_eq!(g.grow(&pos, &col, 0, &p3, None).unwrap().len(), 3);
        let mask: Vec<bool> = (0..15).map(|i| i != 2).collect();
        assert_eq!(g.grow(&pos, &col, 0, &p, Some(&mask)).unwrap(), vec![0, 1]);
        assert!(g.grow(&pos, &col, 99, &p, None).is_err());
    }

    /// Breadth-first search with brute-force neighbours (every point, ascending index).
    fn reference_grow(
        pos: &[[f32; 3]],
        col: &[[u8; 3]],
        seed: usize,
        p: &GrowParams,
        allowed: Option<&[bool]>,
    ) -> Vec<u32> {
        let ok = |i: usize| allowed.is_none_or(|m| m[i]);
        if !ok(seed) || p.max_count == 0 {
            return Vec::new();
        }
        let r2 = p.radius * p.radius;
        let c2 = p.max_color_distance * p.max_color_distance;
        let dist_c = |a: [u8; 3], b: [u8; 3]| -> f32 {
            (0..3).map(|k| (a[k] as f32 - b[k] as f32).powi(2)).sum()
        };
        let mut seen = vec![false; pos.len()];
        seen[seed] = true;
        let mut out = vec![seed as u32];
        let mut queue = std::collections::VecDeque::from([seed]);
        while let Some(i) = queue.pop_front() {
            for j in 0..pos.len() {
                let (dx, dy, dz) = (
                    pos[j][0] - pos[i][0],
                    pos[j][1] - pos[i][1],
                    pos[j][2] - pos[i][2],
                );
                if dx * dx + dy * dy + dz * dz > r2 || seen[j] {
                    continue;
                }
                seen[j] = true;
                if !ok(j) || dist_c(col[j], col[seed]) > c2 {
                    continue;
                }
                out.push(j as u32);
                if out.len() >= p.max_count {
                    return out;
                }
                queue.push_back(j);
            }
        }
        out
    }

    #[test]
    fn grid_grow_equals_reference_bfs_on_random_clouds() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut biggest, mut truncated) = (0, 0);
        for case in 0..40 {
            let n = rng.random_range(1..1500);
            // Cases 0..30: a unit box (dense grid); 30..: clusters 1e5 apart (hashed cells).
            let spread = if case < 30 { 1.0f32 } else { 1e5 };
            let centres: Vec<[f32; 3]> = (0..4)
                .map(|_| [0, 1, 2].map(|_| rng.random_range(0.0..spread)))
                .collect();
            let mut pos: Vec<[f32; 3]> = (0..n)
                .map(|_| {
                    let c = centres[rng.random_range(0..4)];
                    c.map(|v| v + rng.random_range(0.0..0.6f32))
                })
                .collect();
            // Exact duplicates and a flat patch (many points on one plane).
            for k in 0..n / 10 {
                pos[k] = pos[n - 1 - k];
                pos[(k * 7) % n][2] = centres[0][2];
            }
            let col: Vec<[u8; 3]> = (0..n)
                .map(|_| [0, 1, 2].map(|_| rng.random_range(0..4u8) * 20))
                .collect();
            let allowed: Vec<bool> = (0..n).map(|_| rng.random_bool(0.9)).collect();
            let params = GrowParams {
                radius: rng.random_range(0.02..0.15),
                max_color_distance: rng.random_range(0.0..60.0),
                max_count: if rng.random_bool(0.5) {
                    rng.random_range(1..200)
                } else {
                    usize::MAX
                },
            };
            let g = RegionGrower::new(&pos).unwrap();
            for _ in 0..5 {
                let seed = rng.random_range(0..n);
                let mask = rng.random_bool(0.5).then_some(allowed.as_slice());
                let fast = g.grow(&pos, &col, seed as u32, &params, mask).unwrap();
                let slow = reference_grow(&pos, &col, seed, &params, mask);
                assert_eq!(fast, slow, "case {case}, seed {seed}, {params:?}");
                biggest = biggest.max(fast.len());
                truncated += usize::from(fast.len() == params.max_count);
            }
        }
        // The cases reach big regions and the max-count cut, not only lone seeds.
        assert!(biggest > 300 && truncated > 5, "{biggest} {truncated}");
    }

    #[test]
    fn a_new_radius_rebuilds_the_grid_and_bad_radii_keep_the_seed() {
        let pos: Vec<[f32; 3]> = (0..20).map(|i| [i as f32 * 0.1, 0.0, 0.0]).collect();
        let col = vec![[9u8, 9, 9]; 20];
        let g = RegionGrower::new(&pos).unwrap();
        let p = |radius| GrowParams {
            radius,
            max_color_distance: 1.0,
            max_count: 100,
        };
        assert_eq!(g.grow(&pos, &col, 0, &p(0.15), None).unwrap().len(), 20);
        assert_eq!(g.grow(&pos, &col, 0, &p(0.05), None).unwrap(), vec![0]);
        assert_eq!(g.grow(&pos, &col, 3, &p(0.15), None).unwrap().len(), 20);
        for bad in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert_eq!(g.grow(&pos, &col, 4, &p(bad), None).unwrap(), vec![4]);
        }
        // A non-finite point is nobody's neighbour.
        let mut pos2 = pos.clone();
        pos2[10] = [f32::NAN, 0.0, 0.0];
        let g2 = RegionGrower::new(&pos2).unwrap();
        let r = g2.grow(&pos2, &col, 0, &p(0.15), None).unwrap();
        assert_eq!(r, (0..10).collect::<Vec<u32>>());
    }
}
