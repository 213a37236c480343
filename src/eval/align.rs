//! Similarity transforms (scale, rotation, translation) between two reconstructions of one scene:
//! the closed-form least-squares fit of Umeyama (1991) and RANSAC over the camera centres of
//! images registered in both. Geometry only; moving labels across is `transfer`.

use std::collections::HashMap;
use std::path::Path;

use glam::{DQuat, DVec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::EvalError;
use crate::scene::{PointCloud, Reconstruction};

/// `x -> scale * rotation * x + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sim3 {
    pub scale: f64,
    pub rotation: DQuat,
    pub translation: DVec3,
}

impl Default for Sim3 {
    fn default() -> Self {
        Self {
            scale: 1.0,
            rotation: DQuat::IDENTITY,
            translation: DVec3::ZERO,
        }
    }
}

impl Sim3 {
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.scale * (self.rotation * p) + self.translation
    }

    /// The transform that undoes this one.
    pub fn inverse(&self) -> Self {
        let rotation = self.rotation.inverse();
        let scale = 1.0 / self.scale;
        Self {
            scale,
            rotation,
            translation: -(scale * (rotation * self.translation)),
        }
    }

    /// A copy of a cloud with every position transformed (colours, labels, ids kept).
    pub fn transform_cloud(&self, cloud: &PointCloud) -> PointCloud {
        let mut out = cloud.clone();
        for p in &mut out.positions {
            *p = self
                .apply(DVec3::from_array(p.map(f64::from)))
                .as_vec3()
                .to_array();
        }
        out
    }
}

/// Least-squares similarity with `dst[i] ~ scale * R * src[i] + t` (Umeyama's closed form; the
/// rotation is found as the dominant eigenvector of Horn's 4x4 quaternion matrix, which gives the
/// same optimum as Umeyama's SVD and is always a proper rotation). Needs >= 3 pairs whose source
/// points are not collinear.
pub fn umeyama(src: &[DVec3], dst: &[DVec3]) -> Result<Sim3, EvalError> {
    let what = || "similarity fit".to_string();
    if src.len() != dst.len() {
        return Err(EvalError::Invalid {
            what: what(),
            reason: format!("{} source but {} target points", src.len(), dst.len()),
        });
    }
    if src.len() < 3 {
        return Err(EvalError::TooFewCorrespondences {
            what: what(),
            found: src.len(),
            needed: 3,
        });
    }
    let n = src.len() as f64;
    let mean_src = src.iter().copied().sum::<DVec3>() / n;
    let mean_dst = dst.iter().copied().sum::<DVec3>() / n;
    let mut s = [[0.0f64; 3]; 3];
    let mut cov = [[0.0f64; 3]; 3];
    let mut var_src = 0.0;
    for (a, b) in src.iter().zip(dst) {
        let a = (*a - mean_src).to_array();
        let b = (*b - mean_dst).to_array();
        for i in 0..3 {
            for j in 0..3 {
                s[i][j] += a[i] * b[j];
                cov[i][j] += a[i] * a[j];
            }
            var_src += a[i] * a[i];
        }
    }
    // Collinear or coincident sources leave the rotation about their line undetermined.
    let cov_eig = jacobi_eigen(cov).0;
    let mut ev = cov_eig;
    ev.sort_by(|a, b| b.total_cmp(a));
    if ev[0].partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || ev[1] <= 1e-12 * ev[0] {
        return Err(EvalError::Degenerate { what: what() });
    }
    let [[sxx, sxy, sxz], [syx, syy, syz], [szx, szy, szz]] = s;
    let horn = [
        [sxx + syy + szz, syz - szy, szx - sxz, sxy - syx],
        [syz - szy, sxx - syy - szz, sxy + syx, szx + sxz],
        [szx - sxz, sxy + syx, -sxx + syy - szz, syz + szy],
        [sxy - syx, szx + sxz, syz + szy, -sxx - syy + szz],
    ];
    let (values, vectors) = jacobi_eigen(horn);
    let mut best = 0;
    for k in 1..4 {
        if values[k] > values[best] {
            best = k;
        }
    }
    let q = [
        vectors[0][best],
        vectors[1][best],
        vectors[2][best],
        vectors[3][best],
    ];
    let rotation = DQuat::from_xyzw(q[1], q[2], q[3], q[0]).normalize();
    let mut dot = 0.0;
    for (a, b) in src.iter().zip(dst) {
        dot += (*b - mean_dst).dot(rotation * (*a - mean_src));
    }
    let scale = dot / var_src;
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(EvalError::Degenerate { what: what() });
    }
    let translation = mean_dst - scale * (rotation * mean_src);
    Ok(Sim3 {
        scale,
        rotation,
        translation,
    })
}

/// Eigenvalues and eigenvectors (columns) of a symmetric matrix by cyclic Jacobi rotations.
fn jacobi_eigen<const N: usize>(mut a: [[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    let mut v = [[0.0; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..N)
            .flat_map(|i| (0..N).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i][j] * a[i][j])
            .sum();
        let scale: f64 = (0..N).map(|i| a[i][i] * a[i][i]).sum::<f64>() + off;
        if off <= 1e-30 * scale || off == 0.0 {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for row in a.iter_mut() {
                    let akp = row[p];
                    let akq = row[q];
                    row[p] = c * akp - s * akq;
                    row[q] = s * akp + c * akq;
                }
                let (rp, rq) = (a[p], a[q]);
                a[p] = std::array::from_fn(|k| c * rp[k] - s * rq[k]);
                a[q] = std::array::from_fn(|k| s * rp[k] + c * rq[k]);
                for row in v.iter_mut() {
                    let vkp = row[p];
                    let vkq = row[q];
                    row[p] = c * vkp - s * vkq;
                    row[q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut values = [0.0; N];
    for (i, value) in values.iter_mut().enumerate() {
        *value = a[i][i];
    }
    (values, v)
}

/// Settings of the RANSAC fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacConfig {
    /// Random 3-point samples to try (all triples are tried instead when there are fewer).
    pub iterations: usize,
    /// A pair is an inlier when |T(src) - dst| <= this fraction of the bounding-box diagonal of
    /// the target points.
    pub inlier_fraction: f64,
    pub seed: u64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        Self {
            iterations: 2000,
            inlier_fraction: 0.02,
            seed: 7,
        }
    }
}

/// A fitted alignment and how well it is supported.
#[derive(Debug, Clone, PartialEq)]
pub struct Alignment {
    pub sim3: Sim3,
    /// Number of correspondences the fit used.
    pub correspondences: usize,
    /// Correspondences within the inlier threshold of the final fit.
    pub inliers: usize,
    pub inlier_mask: Vec<bool>,
    /// RMS distance |T(src) - dst| over the inliers, in target units.
    pub rms: f64,
}

/// Robust similarity `dst ~ T(src)`: RANSAC over 3-point Umeyama fits, then Umeyama refits on the
/// inliers until the inlier set stops changing.
pub fn ransac_sim3(
    src: &[DVec3],
    dst: &[DVec3],
    config: &RansacConfig,
) -> Result<Alignment, EvalError> {
    let what = || "RANSAC similarity fit".to_string();
    if src.len() != dst.len() {
        return Err(EvalError::Invalid {
            what: what(),
            reason: format!("{} source but {} target points", src.len(), dst.len()),
        });
    }
    let n = src.len();
    if n < 3 {
        return Err(EvalError::TooFewCorrespondences {
            what: what(),
            found: n,
            needed: 3,
        });
    }
    let threshold = config.inlier_fraction * diagonal(dst);
    let inliers_of = |t: &Sim3| -> (Vec<bool>, usize, f64) {
        let mut mask = vec![false; n];
        let mut count = 0;
        let mut sq = 0.0;
        for i in 0..n {
            let d = (t.apply(src[i]) - dst[i]).length();
            if d <= threshold {
                mask[i] = true;
                count += 1;
                sq += d * d;
            }
        }
        (mask, count, sq)
    };
    let mut best: Option<(Sim3, usize, f64)> = None;
    let mut consider = |sample: [usize; 3]| {
        let s = sample.map(|i| src[i]);
        let d = sample.map(|i| dst[i]);
        if let Ok(t) = umeyama(&s, &d) {
            let (_, count, sq) = inliers_of(&t);
            let better = match &best {
                None => true,
                Some((_, c, e)) => count > *c || (count == *c && sq < *e),
            };
            if better {
                best = Some((t, count, sq));
            }
        }
    };
    let triples = n * (n - 1) * (n - 2) / 6;
    if triples <= config.iterations {
        for a in 0..n {
            for b in a + 1..n {
                for c in b + 1..n {
                    consider([a, b, c]);
                }
            }
        }
    } else {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        for _ in 0..config.iterations {
            let a = rng.random_range(0..n);
            let mut b = rng.random_range(0..n - 1);
            if b >= a {
                b += 1;
            }
            let mut c = rng.random_range(0..n);
            while c == a || c == b {
                c = rng.random_range(0..n);
            }
            consider([a, b, c]);
        }
    }
    let (mut sim3, _, _) = best.ok_or_else(|| EvalError::Degenerate { what: what() })?;
    let (mut mask, mut count, mut sq) = inliers_of(&sim3);
    for _ in 0..10 {
        let s: Vec<DVec3> = (0..n).filter(|&i| mask[i]).map(|i| src[i]).collect();
        let d: Vec<DVec3> = (0..n).filter(|&i| mask[i]).map(|i| dst[i]).collect();
        let Ok(refit) = umeyama(&s, &d) else { break };
        let (m2, c2, sq2) = inliers_of(&refit);
        if c2 < count {
            break;
        }
        let stable = m2 == mask;
        sim3 = refit;
        (mask, count, sq) = (m2, c2, sq2);
        if stable {
            break;
        }
    }
    if count < 3 {
        return Err(EvalError::TooFewCorrespondences {
            what: "RANSAC inliers".into(),
            found: count,
            needed: 3,
        });
    }
    Ok(Alignment {
        sim3,
        correspondences: n,
        inliers: count,
        inlier_mask: mask,
        rms: (sq / count as f64).sqrt(),
    })
}

fn diagonal(points: &[DVec3]) -> f64 {
    let Some(&first) = points.first() else {
        return 0.0;
    };
    let (lo, hi) = points
        .iter()
        .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    (hi - lo).length()
}

/// The frame name images are matched by: the file name without folder and extension, so
/// `frames/0001.jpg` in one model matches `overlays/csail/0001.png` in another.
pub fn frame_key(image_name: &str) -> String {
    Path::new(image_name)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| image_name.to_string())
}

/// Camera-centre pairs (pred, gt) of the images registered in both models, matched by
/// [`frame_key`]; names that occur twice in one model are skipped as ambiguous.
pub fn matched_camera_centres(
    gt: &Reconstruction,
    pred: &Reconstruction,
) -> (Vec<DVec3>, Vec<DVec3>) {
    fn by_key(rec: &Reconstruction) -> HashMap<String, Option<DVec3>> {
        let mut m: HashMap<String, Option<DVec3>> = HashMap::new();
        for im in rec.images.values() {
            m.entry(frame_key(&im.name))
                .and_modify(|v| *v = None)
                .or_insert(Some(im.centre()));
        }
        m
    }
    let gt_keys = by_key(gt);
    let mut pairs: Vec<(String, DVec3, DVec3)> = by_key(pred)
        .into_iter()
        .filter_map(|(k, p)| {
            let g = (*gt_keys.get(&k)?)?;
            Some((k, p?, g))
        })
        .collect();
    pairs.sort_by(|a, b| a.0.cmp(&b.0));
    pairs.into_iter().map(|(_, p, g)| (p, g)).unzip()
}

/// The similarity taking the prediction's model into the ground truth's frame, fitted with
/// RANSAC on the camera centres of images registered in both (at least 3).
pub fn align_reconstructions(
    gt: &Reconstruction,
    pred: &Reconstruction,
    config: &RansacConfig,
) -> Result<Alignment, EvalError> {
    let (src, dst) = matched_camera_centres(gt, pred);
    if src.len() < 3 {
        return Err(EvalError::TooFewCorrespondences {
            what: "images registered in both reconstructions (matched by frame name)".into(),
            found: src.len(),
            needed: 3,
        });
    }
    ransac_sim3(&src, &dst, config)
}

/// Settings of [`refine_icp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpConfig {
    /// At most this many rounds (0: the initial similarity is kept).
    pub rounds: usize,
    /// Pairs nearer than this always take part, however tight the 80% quantile gets.
    pub min_radius: f64,
    /// Stop when no point moved more than this in a round (target units).
    pub tolerance: f64,
}

/// What [`refine_icp`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct IcpFit {
    pub sim3: Sim3,
    pub rounds: usize,
    /// Median distance of the transformed points to their nearest target point, before and after.
    pub median_before: f64,
    pub median_after: f64,
    /// Per point (input order): index of the nearest target point and the distance to it.
    pub nearest: Vec<(usize, f64)>,
}

/// Refine `init` (points -> target frame) by trimmed point-to-point ICP: each round pairs every
/// point with its nearest target point, refits the similarity (Umeyama) on the 80% nearest pairs
/// (at least those within `min_radius`; the rest may be surfaces the target lacks, or outliers),
/// and stops when the points stop moving. Corrects the few-centimetre misfits of a similarity
/// fitted on SfM camera centres.
pub fn refine_icp(
    points: &[DVec3],
    target: &[[f32; 3]],
    init: Sim3,
    config: &IcpConfig,
) -> Result<IcpFit, EvalError> {
    use kiddo::{ImmutableKdTree, SquaredEuclidean};
    use rayon::prelude::*;
    if target.is_empty() {
        return Err(EvalError::Empty {
            what: "ICP target cloud".into(),
        });
    }
    let tree: ImmutableKdTree<f32, 3> =
        ImmutableKdTree::new_from_slice(target).map_err(|e| EvalError::Invalid {
            what: "ICP target cloud".into(),
            reason: format!("cannot build a k-d tree: {e:?}"),
        })?;
    let nearest = |t: &Sim3| -> Vec<(usize, f64)> {
        points
            .par_iter()
            .map(|p| {
                let q = t.apply(*p).as_vec3().to_array();
                let nn = tree
                    .query(&q)
                    .nearest_one::<SquaredEuclidean<f32>>()
                    .execute();
                (nn.item as usize, f64::from(nn.distance).sqrt())
            })
            .collect()
    };
    let quantile = |nn: &[(usize, f64)], q: f64| {
        let mut d: Vec<f64> = nn.iter().map(|n| n.1).collect();
        d.sort_by(f64::total_cmp);
        d.get(((d.len() as f64 * q) as usize).min(d.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
    };
    let mut sim3 = init;
    let mut nn = nearest(&sim3);
    let median_before = quantile(&nn, 0.5);
    let mut rounds = 0;
    while rounds < config.rounds {
        let radius = quantile(&nn, 0.8).max(config.min_radius);
        let (src, dst): (Vec<DVec3>, Vec<DVec3>) = nn
            .iter()
            .zip(points)
            .filter(|((_, d), _)| *d <= radius)
            .map(|((i, _), p)| (*p, DVec3::from_array(target[*i].map(f64::from))))
            .unzip();
        if src.len() < 30 {
            break;
        }
        let Ok(next) = umeyama(&src, &dst) else {
            break;
        };
        let moved = points
            .iter()
            .step_by((points.len() / 1000).max(1))
            .map(|p| (next.apply(*p) - sim3.apply(*p)).length())
            .fold(0.0, f64::max);
        sim3 = next;
        nn = nearest(&sim3);
        rounds += 1;
        if moved < config.tolerance {
            break;
        }
    }
    Ok(IcpFit {
        sim3,
        rounds,
        median_before,
        median_after: quantile(&nn, 0.5),
        nearest: nn,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn umeyama_recovers_a_known_transform() {
        let t = Sim3 {
            scale: 2.5,
            rotation: DQuat::from_axis_angle(DVec3::new(1.0, 2.0, -0.5).normalize(), 2.0),
            translation: DVec3::new(3.0, -1.0, 0.25),
        };
        let src = [DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(0.3, 0.2, 1.0)];
        let dst: Vec<DVec3> = src.iter().map(|&p| t.apply(p)).collect();
        let fit = umeyama(&src, &dst).unwrap();
        assert!((fit.scale - 2.5).abs() < 1e-12);
        assert!(fit.rotation.angle_between(t.rotation) < 1e-10);
        assert!((fit.translation - t.translation).length() < 1e-10);
        let back = fit.inverse();
        assert!((back.apply(fit.apply(src[3])) - src[3]).length() < 1e-12);
    }

    #[test]
    fn degenerate_and_short_inputs_are_errors() {
        let line = [DVec3::ZERO, DVec3::X, 2.0 * DVec3::X];
        assert!(matches!(
            umeyama(&line, &line),
            Err(EvalError::Degenerate { .. })
        ));
        assert!(matches!(
            umeyama(&line[..2], &line[..2]),
            Err(EvalError::TooFewCorrespondences { .. })
        ));
    }

    #[test]
    fn frame_keys_ignore_folder_and_extension() {
        assert_eq!(frame_key("frames/0001.jpg"), "0001");
        assert_eq!(frame_key("0001.png"), "0001");
    }
}
