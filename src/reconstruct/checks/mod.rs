//! Checks a COLMAP model before anything uses it: the share of frames it registered, whether its
//! camera path follows the frames' time order at a sane scale, its reprojection error and tracks,
//! and whether sub-models sharing frames agree. Figures and verdicts only; which model is kept
//! and what is retried is `run`'s.

use std::collections::HashMap;

use glam::DVec3;

use crate::scene::Reconstruction;

/// A model holding fewer than half of the frames is not a model of the walk: on the real
/// 75-frame walk the rejected runs kept 14-17 frames, the usable ones 51-75.
pub const MIN_REGISTERED_SHARE: f64 = 0.5;
/// Below this share the summary warns (the same 90% at which a split walk is retried).
pub const WARN_REGISTERED_SHARE: f64 = 0.9;
/// A step between neighbouring frames is a jump when it is longer than this many median steps
/// (per frame of the gap) ... A real walk's pace is uneven: the true camera path of the ScanNet
/// dev walk (150 frames) has steps up to 11.3x its median (1.38 m against 0.12 m), and COLMAP's
/// model of its frames 0-19 a step of 8.7x its median, so 20x.
pub const JUMP_STEP_FACTOR: f64 = 20.0;
/// ... and longer than this share of the scene extent: half the scene between two frames of a
/// walk that advances ~0.1 m a frame. That real 8.7x step was 46% of its model's extent, so
/// this bound alone would be close; the two together are not. (At 5x and 25% that right
/// 20-frame model was rejected.)
pub const JUMP_EXTENT_SHARE: f64 = 0.5;
/// Jumps allowed: none. Both conditions together mean the time-ordered path teleports across
/// half the scene between two frames; a right model of a walk does not (a run of
/// unregistered frames widens the allowance by its length), a torn one does (a misplaced
/// stretch of the walk gives one jump, a misplaced frame two).
pub const MAX_JUMPS: usize = 0;
/// COLMAP's mapper drops observations beyond 4 px (`filter_max_reproj_error`) and sound
/// models average 0.5-1.2 px (the fox model's points 0.45 px, ScanNet frames 0-19 1.03 px); a
/// mean over 2 px means most
/// observations sit near that cut-off.
pub const MAX_MEAN_REPROJECTION_ERROR: f64 = 2.0;
/// COLMAP keeps points seen at least twice; a mean near 2 means almost every point is seen
/// only by the pair that made it, with nothing tying frames further apart (fox 4.4, ScanNet's
/// depth-tested model 4.8).
pub const MIN_MEAN_TRACK_LENGTH: f64 = 2.5;
/// The median step between neighbouring frames must be at least this share of the scene
/// extent: 30 fps video in a 5 m room moves about 1 cm a frame (2e-3); 1e-3 is a camera path
/// collapsed to a point.
pub const MIN_STEP_TO_EXTENT: f64 = 1e-3;
/// ... and at most this share: neighbouring frames that are half the scene apart share too
/// little to have been matched, so the scale between path and points is broken.
pub const MAX_STEP_TO_EXTENT: f64 = 0.5;
/// The camera path (bounding box of all centres) may be at most this many times the points'
/// extent: cameras film the points, from among them or from a viewing distance around them.
pub const MAX_PATH_TO_EXTENT: f64 = 3.0;
/// Sub-models sharing at least 3 frames must agree, after the best similarity, to within this
/// share of the shared centres' own spread (rms residual / rms distance from their centroid).
/// Relative to the spread, not the scene: a short shared stretch is small against the scene
/// even when the two models disagree completely (a fit that shrinks one onto the other's
/// centroid scores 1.0); models that agree score about 0 (camera noise is millimetres).
pub const MAX_SUBMODEL_RESIDUAL: f64 = 0.2;
/// The scene extent is the diagonal of the box between these percentiles of the points on each
/// axis, so a few far-off points (through a window, mismatches) do not set it.
pub const EXTENT_PERCENTILES: (f64, f64) = (0.05, 0.95);
/// A probe mapping (started at another frame) is compared with the model only when it holds at
/// least this share of the model's frames: a short probe says little about the whole.
pub const MIN_PROBE_OVERLAP: f64 = 0.5;

/// What a check measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CheckKind {
    /// Registered frames / input frames.
    RegisteredShare,
    /// Jumps between neighbouring registered frames (in frame order).
    Continuity,
    /// Mean of the points' reprojection errors, pixels.
    ReprojectionError,
    /// Mean track length (observations per point).
    TrackLength,
    /// Median step between neighbouring frames / scene extent.
    Baseline,
    /// Camera path extent / scene extent.
    PathExtent,
    /// Worst rms disagreement with a sub-model sharing frames / the shared centres' spread.
    SubModels,
    /// Worst disagreement (as `SubModels`) with a mapping of the same matches started at
    /// another frame: a weakly linked walk can be folded in one start and right in another.
    Stability,
}

impl CheckKind {
    /// How the check is named in messages.
    pub fn describe(self) -> &'static str {
        match self {
            CheckKind::RegisteredShare => "registered share",
            CheckKind::Continuity => "camera path continuity",
            CheckKind::ReprojectionError => "reprojection error",
            CheckKind::TrackLength => "track length",
            CheckKind::Baseline => "baseline vs scene",
            CheckKind::PathExtent => "camera path vs scene",
            CheckKind::SubModels => "sub-model agreement",
            CheckKind::Stability => "mapping stability",
        }
    }
}

/// One check: its figure, the range it must lie in, and the verdict.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CheckResult {
    pub check: CheckKind,
    /// `None` where the model gives nothing to measure (e.g. no second model sharing frames).
    pub figure: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    pub passed: bool,
    /// The figure in words ("14 of 75 frames (19%)").
    pub detail: String,
}

/// Every check of one model, with the counts they were made from.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelChecks {
    pub frames: usize,
    pub registered: usize,
    /// Models of the mapping this one came from.
    pub models: usize,
    pub points: usize,
    /// Median step between neighbouring registered frames, model units.
    pub median_step: Option<f64>,
    /// Diagonal of the points' 5-95 percentile box, model units.
    pub scene_extent: Option<f64>,
    pub checks: Vec<CheckResult>,
}

impl ModelChecks {
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| c.passed)
    }

    /// The checks that failed, in check order.
    pub fn failures(&self) -> impl Iterator<Item = &CheckResult> {
        self.checks.iter().filter(|c| !c.passed)
    }

    /// "51 of 75 frames registered in 2 models".
    pub fn sentence(&self) -> String {
        registered_sentence(self.registered as u64, self.frames, self.models)
    }

    /// "failed: camera path continuity (4 jumps in 20 steps ...); ..." or "all checks passed".
    pub fn verdict(&self) -> String {
        let failed: Vec<String> = self
            .failures()
            .map(|c| format!("{} ({})", c.check.describe(), c.detail))
            .collect();
        if failed.is_empty() {
            "all checks passed".into()
        } else {
            format!("failed: {}", failed.join("; "))
        }
    }
}

/// "N of M frames registered in K model(s)".
pub fn registered_sentence(registered: u64, frames: usize, models: usize) -> String {
    let s = if models == 1 { "" } else { "s" };
    format!("{registered} of {frames} frames registered in {models} model{s}")
}

/// The warning for a model holding less than [`WARN_REGISTERED_SHARE`] of the frames.
pub fn registered_warning(registered: u64, frames: usize) -> Option<String> {
    if frames == 0 || registered as f64 >= WARN_REGISTERED_SHARE * frames as f64 {
        return None;
    }
    Some(format!(
        "warning: only {:.0}% of the frames are in the model; the rest get no labels. Try a \
         higher frame rate (`tourlabel new --fps 2`, tour.toml [settings.frames] fps), \
         `tourlabel setup pycolmap` (its global mapper is the last retry), more features \
         (`--max-image-size 1600`, `--max-features 8192`) or `--matcher exhaustive`",
        100.0 * registered as f64 / frames as f64
    ))
}

/// Check `model` (one of the `models` a mapping wrote, which it may be part of) against the
/// input `frames` (file names; their natural order is the walk's time order).
pub fn check_model(
    model: &Reconstruction,
    models: &[&Reconstruction],
    frames: &[String],
) -> ModelChecks {
    let mut order: Vec<&str> = frames.iter().map(String::as_str).collect();
    order.sort_by(|a, b| crate::video::natural_cmp(a, b));
    let index: HashMap<&str, usize> = order.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let registered = model.images.len();
    let n = frames.len();
    let extent = scene_extent(model);
    let path = camera_path(model, &index);
    let steps: Vec<(f64, f64)> = path
        .windows(2)
        .map(|w| (w[0].1.distance(w[1].1), (w[1].0 - w[0].0) as f64))
        .collect();
    let median_step = median(steps.iter().map(|(d, gap)| d / gap).collect());
    let mut checks = vec![registered_check(registered, n)];
    checks.push(continuity_check(&steps, median_step, extent));
    checks.push(reprojection_check(model));
    checks.push(track_check(model));
    checks.push(baseline_check(median_step, extent, steps.len()));
    checks.push(path_check(&path, extent));
    checks.push(submodel_check(model, models));
    ModelChecks {
        frames: n,
        registered,
        models: models.len().max(1),
        points: model.points3d.len(),
        median_step,
        scene_extent: extent,
        checks,
    }
}

/// Registered camera centres in frame order: (frame index, centre); images whose name is not a
/// frame are left out.
fn camera_path(model: &Reconstruction, index: &HashMap<&str, usize>) -> Vec<(usize, DVec3)> {
    let mut path: Vec<(usize, DVec3)> = model
        .images
        .values()
        .filter_map(|im| Some((*index.get(im.name.as_str())?, im.centre())))
        .filter(|(_, c)| c.is_finite())
        .collect();
    path.sort_by_key(|(i, _)| *i);
    path.dedup_by_key(|(i, _)| *i);
    path
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let mid = v.len() / 2;
    Some(if v.len() % 2 == 0 {
        0.5 * (v[mid - 1] + v[mid])
    } else {
        v[mid]
    })
}

/// The value at share `q` (0..=1) of the sorted `v` (nearest rank).
fn percentile(sorted: &[f64], q: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let i = ((q * last as f64).round() as usize).min(last);
    sorted.get(i).copied()
}

/// Diagonal of the box between the [`EXTENT_PERCENTILES`] of the points on each axis.
pub fn scene_extent(model: &Reconstruction) -> Option<f64> {
    let mut axes: [Vec<f64>; 3] = Default::default();
    for p in model.points3d.values().filter(|p| p.xyz.is_finite()) {
        for (axis, v) in axes.iter_mut().zip(p.xyz.to_array()) {
            axis.push(v);
        }
    }
    let mut sq = 0.0;
    for axis in &mut axes {
        axis.sort_by(f64::total_cmp);
        let lo = percentile(axis, EXTENT_PERCENTILES.0)?;
        let hi = percentile(axis, EXTENT_PERCENTILES.1)?;
        sq += (hi - lo) * (hi - lo);
    }
    Some(sq.sqrt())
}

fn result(
    check: CheckKind,
    figure: Option<f64>,
    (min, max): (Option<f64>, Option<f64>),
    detail: String,
) -> CheckResult {
    let passed = figure
        .is_some_and(|f| f.is_finite() && min.is_none_or(|m| f >= m) && max.is_none_or(|m| f <= m));
    CheckResult {
        check,
        figure,
        min,
        max,
        passed,
        detail,
    }
}

/// A check with nothing to measure passes (it cannot tell a good model from a bad one).
fn not_applicable(check: CheckKind, detail: &str) -> CheckResult {
    CheckResult {
        check,
        figure: None,
        min: None,
        max: None,
        passed: true,
        detail: detail.into(),
    }
}

fn registered_check(registered: usize, n: usize) -> CheckResult {
    let share = (n > 0).then(|| registered as f64 / n as f64);
    result(
        CheckKind::RegisteredShare,
        share,
        (Some(MIN_REGISTERED_SHARE), None),
        format!(
            "{registered} of {n} frames ({:.0}%), at least {:.0}% needed",
            100.0 * share.unwrap_or(0.0),
            100.0 * MIN_REGISTERED_SHARE
        ),
    )
}

fn continuity_check(
    steps: &[(f64, f64)],
    median_step: Option<f64>,
    extent: Option<f64>,
) -> CheckResult {
    let (Some(median_step), Some(extent)) = (median_step, extent) else {
        return not_applicable(CheckKind::Continuity, "fewer than 2 frames or no points");
    };
    if steps.len() < 2 {
        return not_applicable(CheckKind::Continuity, "fewer than 3 registered frames");
    }
    let jumps = steps
        .iter()
        .filter(|(d, gap)| {
            *d > JUMP_STEP_FACTOR * median_step * gap && *d > JUMP_EXTENT_SHARE * extent
        })
        .count();
    result(
        CheckKind::Continuity,
        Some(jumps as f64),
        (None, Some(MAX_JUMPS as f64)),
        format!(
            "{jumps} jumps in {} steps between neighbouring frames (a jump: over \
             {JUMP_STEP_FACTOR}x the median step and over {:.0}% of the scene), at most \
             {MAX_JUMPS} allowed",
            steps.len(),
            100.0 * JUMP_EXTENT_SHARE,
        ),
    )
}

fn reprojection_check(model: &Reconstruction) -> CheckResult {
    let errors: Vec<f64> = model.points3d.values().map(|p| p.error).collect();
    let mean = (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64);
    result(
        CheckKind::ReprojectionError,
        mean,
        (None, Some(MAX_MEAN_REPROJECTION_ERROR)),
        match mean {
            Some(m) => format!("mean {m:.2} px, at most {MAX_MEAN_REPROJECTION_ERROR} px"),
            None => "no points".into(),
        },
    )
}

fn track_check(model: &Reconstruction) -> CheckResult {
    let stats = model.stats();
    let mean = (stats.points > 0).then_some(stats.mean_track_length);
    result(
        CheckKind::TrackLength,
        mean,
        (Some(MIN_MEAN_TRACK_LENGTH), None),
        match mean {
            Some(m) => {
                format!("mean {m:.2} observations per point, at least {MIN_MEAN_TRACK_LENGTH}")
            }
            None => "no points".into(),
        },
    )
}

fn baseline_check(median_step: Option<f64>, extent: Option<f64>, steps: usize) -> CheckResult {
    let (Some(step), Some(extent)) = (median_step, extent) else {
        return not_applicable(
            CheckKind::Baseline,
            "fewer than 2 registered frames or no points",
        );
    };
    if steps == 0 {
        return not_applicable(CheckKind::Baseline, "fewer than 2 registered frames");
    }
    let ratio = if extent > 0.0 {
        step / extent
    } else {
        f64::INFINITY
    };
    result(
        CheckKind::Baseline,
        Some(ratio),
        (Some(MIN_STEP_TO_EXTENT), Some(MAX_STEP_TO_EXTENT)),
        format!(
            "median step between neighbouring frames {step:.3e} = {ratio:.2e} of the scene extent \
             {extent:.3e}, allowed {MIN_STEP_TO_EXTENT:e}..{MAX_STEP_TO_EXTENT}"
        ),
    )
}

fn path_check(path: &[(usize, DVec3)], extent: Option<f64>) -> CheckResult {
    let Some(extent) = extent else {
        return not_applicable(CheckKind::PathExtent, "no points");
    };
    let Some(&(_, first)) = path.first() else {
        return not_applicable(CheckKind::PathExtent, "no registered frames");
    };
    let (lo, hi) = path
        .iter()
        .fold((first, first), |(lo, hi), &(_, c)| (lo.min(c), hi.max(c)));
    let span = (hi - lo).length();
    let ratio = if extent > 0.0 {
        span / extent
    } else {
        f64::INFINITY
    };
    result(
        CheckKind::PathExtent,
        Some(ratio),
        (None, Some(MAX_PATH_TO_EXTENT)),
        format!(
            "camera path {span:.3e} across = {ratio:.2}x the scene extent, at most \
             {MAX_PATH_TO_EXTENT}x"
        ),
    )
}

/// How far `other`'s camera centres are from `model`'s on the frames both hold (by name), after
/// the best similarity: (rms residual / rms spread of the shared centres, shared frames).
/// `None` under 3 shared frames, for collinear or coincident shared centres.
pub fn disagreement(model: &Reconstruction, other: &Reconstruction) -> Option<(f64, usize)> {
    let centres: HashMap<&str, DVec3> = model
        .images
        .values()
        .map(|im| (im.name.as_str(), im.centre()))
        .collect();
    let (src, dst): (Vec<DVec3>, Vec<DVec3>) = other
        .images
        .values()
        .filter_map(|im| Some((im.centre(), *centres.get(im.name.as_str())?)))
        .unzip();
    if src.len() < 3 {
        return None;
    }
    let sim = crate::eval::umeyama(&src, &dst).ok()?;
    let k = src.len() as f64;
    let mean = dst.iter().copied().sum::<DVec3>() / k;
    let spread = (dst.iter().map(|d| d.distance_squared(mean)).sum::<f64>() / k).sqrt();
    let residual = (src
        .iter()
        .zip(&dst)
        .map(|(s, d)| sim.apply(*s).distance_squared(*d))
        .sum::<f64>()
        / k)
        .sqrt();
    (spread > 0.0).then(|| (residual / spread, src.len()))
}

/// The worst disagreement of `model` with any other model sharing at least 3 frames.
fn submodel_check(model: &Reconstruction, models: &[&Reconstruction]) -> CheckResult {
    let worst = models
        .iter()
        .filter(|m| !std::ptr::eq(**m, model))
        .filter_map(|other| disagreement(model, other))
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match worst {
        None => not_applicable(CheckKind::SubModels, "no other model shares 3 frames"),
        Some((ratio, shared)) => result(
            CheckKind::SubModels,
            Some(ratio),
            (None, Some(MAX_SUBMODEL_RESIDUAL)),
            format!(
                "{shared} shared frames disagree by {:.0}% of their spread after the best \
                 similarity, at most {:.0}%",
                100.0 * ratio,
                100.0 * MAX_SUBMODEL_RESIDUAL
            ),
        ),
    }
}

/// Mapping stability: `model` against the largest model of each probe mapping (the same
/// matches mapped again from another start, named by `start`). Probes holding under
/// [`MIN_PROBE_OVERLAP`] of the model's frames are not compared. The figure is the upper median
/// of the compared probes' disagreements (as sub-models'), so the model fails when at least half
/// of them place its frames elsewhere, and one odd probe does not sink it (the fox frames: 11 of
/// 12 starts give the same model, one start a different one).
pub fn stability_check(model: &Reconstruction, probes: &[(String, Reconstruction)]) -> CheckResult {
    let need = ((model.images.len() as f64 * MIN_PROBE_OVERLAP).ceil() as usize).max(3);
    let mut compared: Vec<(f64, usize, &str)> = probes
        .iter()
        .filter_map(|(start, probe)| {
            let (ratio, shared) = disagreement(model, probe)?;
            (shared >= need).then_some((ratio, shared, start.as_str()))
        })
        .collect();
    if compared.is_empty() {
        return not_applicable(
            CheckKind::Stability,
            &format!(
                "no probe mapping from another start frame ({} tried) held {need} of the \
                 model's frames",
                probes.len()
            ),
        );
    }
    compared.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (median, _, _) = compared[compared.len() / 2];
    let disagreeing: Vec<&str> = compared
        .iter()
        .filter(|c| c.0 > MAX_SUBMODEL_RESIDUAL)
        .map(|c| c.2)
        .collect();
    let worst = compared[compared.len() - 1];
    result(
        CheckKind::Stability,
        Some(median),
        (None, Some(MAX_SUBMODEL_RESIDUAL)),
        format!(
            "{} mapping(s) from other start frames compared, {} disagree{}; median disagreement \
             {:.0}% of the shared frames' spread (worst {:.0}%, from {}), at most {:.0}%",
            compared.len(),
            disagreeing.len(),
            if disagreeing.is_empty() {
                String::new()
            } else {
                format!(" (from {})", disagreeing.join(", "))
            },
            100.0 * median,
            100.0 * worst.0,
            worst.2,
            100.0 * MAX_SUBMODEL_RESIDUAL
        ),
    )
}

/// Add (or replace) one check's result.
impl ModelChecks {
    pub fn set(&mut self, result: CheckResult) {
        self.checks.retain(|c| c.check != result.check);
        self.checks.push(result);
    }
}

#[cfg(test)]
pub(crate) mod tests;
