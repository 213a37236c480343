//! Large planes (floor, walls, ceiling, table tops) found by RANSAC, largest first, so a person
//! can label a whole wall as background in one click. Hypotheses are scored on a random sample of
//! the cloud, then refined by least squares on all points within the distance threshold.

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use crate::progress::{Cancelled, Progress};

/// Errors of plane detection.
#[derive(Debug, thiserror::Error)]
pub enum PlaneError {
    #[error("cannot look for planes in a cloud of {0} points (need at least 3)")]
    TooFewPoints(usize),
    #[error("plane settings: {0}")]
    Settings(String),
    #[error("plane detection {0}")]
    Cancelled(#[from] Cancelled),
}

/// How planes are looked for.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct PlaneSettings {
    /// Largest distance of an inlier from the plane (world units); `None`: 2.5 x the cloud's
    /// estimated point spacing.
    pub distance: Option<f32>,
    /// Smallest plane, as a fraction of the cloud's points.
    pub min_fraction: f32,
    /// Most planes to report.
    pub max_planes: usize,
    /// RANSAC hypotheses per plane.
    pub iterations: usize,
    /// Tolerance (degrees) for calling a plane horizontal or vertical.
    pub orientation_tolerance_deg: f32,
    pub seed: u64,
}

impl Default for PlaneSettings {
    fn default() -> Self {
        PlaneSettings {
            distance: None,
            min_fraction: 0.02,
            max_planes: 8,
            iterations: 400,
            orientation_tolerance_deg: 10.0,
            seed: 7,
        }
    }
}

/// How a plane lies relative to the scene's up direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Orientation {
    Horizontal,
    Vertical,
    Slanted,
}

impl Orientation {
    pub fn name(self) -> &'static str {
        match self {
            Orientation::Horizontal => "horizontal",
            Orientation::Vertical => "vertical",
            Orientation::Slanted => "slanted",
        }
    }
}

/// A detected plane `normal . x = offset` and the points on it (ascending indices).
#[derive(Debug, Clone, PartialEq)]
pub struct Plane {
    pub normal: [f32; 3],
    pub offset: f32,
    pub orientation: Orientation,
    pub points: Vec<u32>,
}

impl Plane {
    /// Angle in degrees between this plane's normal and `direction` (0..=90, sign ignored).
    pub fn angle_to_deg(&self, direction: [f32; 3]) -> f32 {
        let d = glam::Vec3::from(direction).normalize_or_zero();
        let n = glam::Vec3::from(self.normal);
        n.dot(d).abs().min(1.0).acos().to_degrees()
    }
}

/// Estimated point spacing: the median nearest-neighbour distance of a random sample, scaled from
/// the sample's density to the cloud's as for points on surfaces (spacing ~ 1 / sqrt(density)).
pub fn estimate_spacing(positions: &[[f32; 3]], seed: u64) -> f32 {
    const SAMPLE: usize = 100_000;
    let n = positions.len();
    if n < 2 {
        return 0.0;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let sample: Vec<[f32; 3]> = if n <= SAMPLE {
        positions.to_vec()
    } else {
        (0..SAMPLE)
            .map(|_| positions[rng.random_range(0..n)])
            .collect()
    };
    let Ok(tree) = ImmutableKdTree::<f32, 3>::new_from_slice(&sample) else {
        return 0.0;
    };
    let two = NonZeroUsize::new(2).unwrap_or(NonZeroUsize::MIN);
    let mut nearest: Vec<f32> = sample
        .par_iter()
        .filter_map(|p| {
            let found = tree
                .query(p)
                .nearest_n::<SquaredEuclidean<f32>>(two)
                .execute();
            found
                .iter()
                .map(|f| f.distance)
                .find(|d| *d > 0.0)
                .map(f32::sqrt)
        })
        .collect();
    if nearest.is_empty() {
        return 0.0;
    }
    let mid = nearest.len() / 2;
    let (_, m, _) = nearest.select_nth_unstable_by(mid, f32::total_cmp);
    *m * (sample.len() as f32 / n as f32).sqrt()
}

/// Find the large planes of a cloud, largest first; `up` is the scene's up direction (for the
/// orientation). Each point belongs to at most one plane (the nearest of those it lies on).
pub fn detect_planes(
    positions: &[[f32; 3]],
    up: [f32; 3],
    settings: &PlaneSettings,
    progress: &Progress,
) -> Result<Vec<Plane>, PlaneError> {
    let n = positions.len();
    if n < 3 {
        return Err(PlaneError::TooFewPoints(n));
    }
    if settings.iterations == 0 || !(0.0..=1.0).contains(&settings.min_fraction) {
        return Err(PlaneError::Settings(
            "need at least one iteration and a minimum fraction in 0..=1".into(),
        ));
    }
    let distance = match settings.distance {
        Some(d) if d.is_finite() && d > 0.0 => d,
        Some(d) => {
            return Err(PlaneError::Settings(format!(
                "distance {d} must be a positive number"
            )))
        }
        None => {
            let s = estimate_spacing(positions, settings.seed);
            if s > 0.0 {
                2.5 * s
            } else {
                return Ok(Vec::new()); // every point in one place: no plane
            }
        }
    };
    let min_points = ((settings.min_fraction * n as f32).ceil() as usize).max(3);
    let up = glam::Vec3::from(up).normalize_or(glam::Vec3::Z);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(settings.seed);
    let mut taken = vec![false; n];
    let mut planes = Vec::new();
    let mut bands = Vec::new();
    progress.stage("planes");
    while planes.len() < settings.max_planes {
        progress.check()?;
        let remaining: Vec<u32> = (0..n as u32).filter(|&i| !taken[i as usize]).collect();
        if remaining.len() < min_points {
            break;
        }
        let sample: Vec<glam::Vec3> = (0..remaining.len().min(50_000))
            .map(|_| {
                let i = remaining[rng.random_range(0..remaining.len())];
                glam::Vec3::from(positions[i as usize])
            })
            .collect();
        let Some((normal, offset)) =
            best_hypothesis(&sample, distance, settings.iterations, &mut rng)
        else {
            break;
        };
        // Refine: least squares on the points within the surface's own noise band (3 robust
        // sigmas of the residuals, from their median), so a rug on the floor or the feet of the
        // furniture neither tilt the plane nor join it.
        let (mut normal, mut offset) = (normal, offset);
        let mut band = distance;
        let mut inliers = inliers_of(positions, &remaining, normal, offset, distance);
        for _ in 0..3 {
            let mut residuals: Vec<f32> = inliers
                .iter()
                .map(|&i| (normal.dot(glam::Vec3::from(positions[i as usize])) - offset).abs())
                .collect();
            if residuals.is_empty() {
                break;
            }
            let mid = residuals.len() / 2;
            let (_, mad, _) = residuals.select_nth_unstable_by(mid, f32::total_cmp);
            band = (3.0 * 1.4826 * *mad).clamp(0.02 * distance, distance);
            let core = inliers_of(positions, &inliers, normal, offset, band);
            let pts: Vec<[f32; 3]> = core.iter().map(|&i| positions[i as usize]).collect();
            let Some((n2, d2)) = fit_plane(&pts) else {
                break;
            };
            (normal, offset) = (n2, d2);
            inliers = inliers_of(positions, &remaining, normal, offset, distance);
        }
        let inliers = inliers_of(positions, &inliers, normal, offset, band);
        if inliers.len() < min_points {
            break;
        }
        for &i in &inliers {
            taken[i as usize] = true;
        }
        bands.push(band);
        let tolerance = settings.orientation_tolerance_deg.to_radians();
        let angle_to_up = normal.dot(up).abs().min(1.0).acos();
        let orientation = if angle_to_up <= tolerance {
            Orientation::Horizontal
        } else if angle_to_up >= std::f32::consts::FRAC_PI_2 - tolerance {
            Orientation::Vertical
        } else {
            Orientation::Slanted
        };
        planes.push(Plane {
            normal: normal.to_array(),
            offset,
            orientation,
            points: inliers,
        });
        progress.set_done(planes.len(), settings.max_planes);
    }
    reassign_to_nearest(positions, &mut planes, &bands);
    planes.sort_by_key(|p| std::cmp::Reverse(p.points.len()));
    Ok(planes)
}

/// Points near where two planes meet went to the plane found first; give each to the plane it is
/// nearest (a floor point beside a wall belongs to the floor).
fn reassign_to_nearest(positions: &[[f32; 3]], planes: &mut [Plane], bands: &[f32]) {
    if planes.len() < 2 {
        return;
    }
    let geometry: Vec<(glam::Vec3, f32)> = planes
        .iter()
        .map(|p| (glam::Vec3::from(p.normal), p.offset))
        .collect();
    let mut owner: Vec<(u32, usize)> = planes
        .iter()
        .enumerate()
        .flat_map(|(k, p)| p.points.iter().map(move |&i| (i, k)))
        .collect();
    owner.par_iter_mut().for_each(|(i, k)| {
        let x = glam::Vec3::from(positions[*i as usize]);
        let mut best = (geometry[*k].0.dot(x) - geometry[*k].1).abs();
        for (j, (n, d)) in geometry.iter().enumerate() {
            let dist = (n.dot(x) - d).abs();
            if dist <= bands[j] && dist < best {
                best = dist;
                *k = j;
            }
        }
    });
    for p in planes.iter_mut() {
        p.points.clear();
    }
    owner.sort_unstable();
    for (i, k) in owner {
        planes[k].points.push(i);
    }
}

/// The hypothesis (through three sample points) with the most sample inliers.
fn best_hypothesis(
    sample: &[glam::Vec3],
    distance: f32,
    iterations: usize,
    rng: &mut impl Rng,
) -> Option<(glam::Vec3, f32)> {
    if sample.len() < 3 {
        return None;
    }
    let hypotheses: Vec<(glam::Vec3, f32)> = (0..iterations)
        .filter_map(|_| {
            let a = sample[rng.random_range(0..sample.len())];
            let b = sample[rng.random_range(0..sample.len())];
            let c = sample[rng.random_range(0..sample.len())];
            let normal = (b - a).cross(c - a).try_normalize()?;
            Some((normal, normal.dot(a)))
        })
        .collect();
    hypotheses
        .par_iter()
        .map(|&(normal, offset)| {
            let count = sample
                .iter()
                .filter(|p| (normal.dot(**p) - offset).abs() <= distance)
                .count();
            (count, normal, offset)
        })
        .max_by_key(|h| h.0)
        .filter(|h| h.0 >= 3)
        .map(|(_, normal, offset)| (normal, offset))
}

fn inliers_of(
    positions: &[[f32; 3]],
    candidates: &[u32],
    normal: glam::Vec3,
    offset: f32,
    distance: f32,
) -> Vec<u32> {
    candidates
        .par_iter()
        .copied()
        .filter(|&i| {
            (normal.dot(glam::Vec3::from(positions[i as usize])) - offset).abs() <= distance
        })
        .collect()
}

/// Least-squares plane through points (PCA); `None` when they do not span a plane.
fn fit_plane(points: &[[f32; 3]]) -> Option<(glam::Vec3, f32)> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let mut mean = glam::DVec3::ZERO;
    for p in points {
        mean += glam::Vec3::from(*p).as_dvec3() / n;
    }
    let mut cov = [[0f64; 3]; 3];
    for p in points {
        let d = glam::Vec3::from(*p).as_dvec3() - mean;
        let d = [d.x, d.y, d.z];
        for r in 0..3 {
            for c in 0..3 {
                cov[r][c] += d[r] * d[c] / n;
            }
        }
    }
    let v = super::superpoints::smallest_eigenvector(cov)?;
    let normal = glam::DVec3::from(v).as_vec3();
    Some((normal, normal.dot(mean.as_vec3())))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_floor_and_a_wall_are_found_with_their_orientation() {
        let mut p = Vec::new();
        for i in 0..60 {
            for j in 0..60 {
                p.push([i as f32 * 0.05, j as f32 * 0.05, 0.0]); // floor z = 0
                p.push([0.0, i as f32 * 0.05, 0.05 + j as f32 * 0.04]); // wall x = 0
            }
        }
        let planes = detect_planes(
            &p,
            [0.0, 0.0, 1.0],
            &PlaneSettings::default(),
            &Progress::new(),
        )
        .unwrap();
        assert!(planes.len() >= 2, "{}", planes.len());
        let floor = planes
            .iter()
            .find(|pl| pl.orientation == Orientation::Horizontal)
            .unwrap();
        assert!(floor.angle_to_deg([0.0, 0.0, 1.0]) < 0.5);
        assert!(floor.points.len() >= 3600 - 60, "{}", floor.points.len());
        let wall = planes
            .iter()
            .find(|pl| pl.orientation == Orientation::Vertical)
            .unwrap();
        assert!(wall.angle_to_deg([1.0, 0.0, 0.0]) < 0.5);
        // every point is on at most one plane
        let mut seen = vec![false; p.len()];
        for pl in &planes {
            for &i in &pl.points {
                assert!(!std::mem::replace(&mut seen[i as usize], true));
            }
        }
    }

    #[test]
    fn degenerate_clouds_give_no_planes_or_clear_errors() {
        let s = PlaneSettings::default();
        let progress = Progress::new();
        assert!(matches!(
            detect_planes(&[[0.0; 3]; 2], [0.0, 0.0, 1.0], &s, &progress),
            Err(PlaneError::TooFewPoints(2))
        ));
        // all points in one place, or on a line: nothing to report, no panic
        assert!(
            detect_planes(&[[1.0; 3]; 100], [0.0, 0.0, 1.0], &s, &progress)
                .unwrap()
                .is_empty()
        );
        let line: Vec<[f32; 3]> = (0..500).map(|i| [i as f32 * 0.01, 0.0, 0.0]).collect();
        let planes = detect_planes(&line, [0.0, 0.0, 1.0], &s, &progress).unwrap();
        assert!(planes.is_empty(), "{planes:?}");
        let bad = PlaneSettings {
            distance: Some(-1.0),
            ..s
        };
        assert!(detect_planes(&line, [0.0, 0.0, 1.0], &bad, &progress).is_err());
    }
}
