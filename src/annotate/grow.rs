//! Region grow from a clicked point over a KD-tree of the cloud (kiddo): breadth-first through
//! neighbours within a radius whose colour is close to the seed's, up to a maximum count.
//! Returns the region as a preview; applying it is a `History::paint` (fill selection).

use std::collections::VecDeque;

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use super::AnnotateError;

/// Region-grow limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrowParams {
    /// Neighbour search radius (world units).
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

/// A KD-tree over a cloud's positions, built once per cloud.
pub struct RegionGrower {
    tree: ImmutableKdTree<f32, 3>,
    len: usize,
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

impl RegionGrower {
    pub fn new(positions: &[[f32; 3]]) -> Result<Self, AnnotateError> {
        let tree = ImmutableKdTree::new_from_slice(positions)
            .map_err(|e| AnnotateError::Tree(format!("{e:?}")))?;
        Ok(RegionGrower {
            tree,
            len: positions.len(),
        })
    }

    /// Grow from `seed`; `allowed` (e.g. visible, unhidden points) limits the region.
    /// The seed comes first; the order is breadth-first.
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
        let seed_color = colors[seed as usize];
        let max_c2 = params.max_color_distance * params.max_color_distance;
        let r2 = params.radius * params.radius;
        let mut visited = vec![false; n];
        visited[seed as usize] = true;
        let mut region = vec![seed];
        let mut queue = VecDeque::from([seed]);
        let mut neighbours: Vec<u32> = Vec::new();
        while let Some(i) = queue.pop_front() {
            neighbours.clear();
            self.tree
                .query(&positions[i as usize])
                .within::<SquaredEuclidean<f32>>(r2)
                .unsorted()
                .without_distances()
                .visit(|r| neighbours.push(r.item));
            for &j in &neighbours {
                let j = j as usize;
                if visited[j] {
                    continue;
                }
                visited[j] = true;
                if !ok(j) || color_distance2(colors[j], seed_color) > max_c2 {
                    continue;
                }
                region.push(j as u32);
                if region.len() >= params.max_count {
                    return Ok(region);
                }
                queue.push_back(j as u32);
            }
        }
        Ok(region)
    }
}

#[cfg(test)]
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
}
