//! The paper's four method combinations as core functions over explicit inputs:
//! {csail, ovseg} x {colour classification of a model built from overlay frames ("-colmap"),
//! back-projection of label maps onto the model of the original frames ("-bp")}, and the result
//! folder each writes (`<method>.ply`, `<method>.labels.txt`, `summary.json`); and the same as
//! tour steps (which model, which masks, cached reconstructions). Not segmentation: the tour's
//! masks/ and overlays/ must exist.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::backproject::{
    backproject_with, labelled_cloud, BackprojectSettings, Backprojection, ProbabilityMaps,
    SubtitleFilter, VoteMode,
};
use crate::classify::{ColorClassifier, PreparedClassifier};
use crate::labels::{LabelId, LabelTable};
use crate::progress::Progress;
use crate::reconstruct::StageTiming;
use crate::scene::{ImageId, LabelImage, Reconstruction};

/// Errors of running a method.
#[derive(Debug, thiserror::Error)]
pub enum MethodError {
    #[error(
        "unknown method {0:?}: expected csail-colmap, csail-bp, ovseg-colmap, ovseg-bp or all"
    )]
    UnknownMethod(String),
    #[error(transparent)]
    Dense(#[from] crate::dense::DenseError),
    #[error(transparent)]
    Backproject(#[from] crate::backproject::BackprojectError),
    #[error("cannot write {path}: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error("cancelled")]
    Cancelled,
    #[error(transparent)]
    Tour(#[from] crate::tour::TourError),
    #[error(transparent)]
    Reconstruct(#[from] crate::reconstruct::ReconstructError),
    #[error(transparent)]
    Model(#[from] crate::io::colmap::ColmapError),
    #[error("unknown reconstruction input {0:?}: expected original or overlay:SEGMENTER")]
    UnknownInput(String),
    #[error("tour {tour}: no label maps in {dir} for {method}: run `tourlabel segment {tour} --segmenter {segmenter}` first")]
    NoMasks {
        tour: PathBuf,
        dir: PathBuf,
        method: String,
        segmenter: String,
    },
    #[error("tour {tour}: no overlay frames in {dir} for {method}: run `tourlabel segment {tour} --segmenter {segmenter}` (it writes overlays) first")]
    NoOverlays {
        tour: PathBuf,
        dir: PathBuf,
        method: String,
        segmenter: String,
    },
    #[error("tour {tour}: the subtitle filter needs keywords.json: run `tourlabel keywords {tour}` first, or use --filter none")]
    NoKeywords { tour: PathBuf },
    #[error("tour {tour}: [settings.colmap] settings in tour.toml: {reason}")]
    ColmapSettings { tour: PathBuf, reason: String },
    #[error("tour {tour}: [settings.backproject] settings in tour.toml: {reason}")]
    BackprojectSettings { tour: PathBuf, reason: String },
    #[error("{method}: the per-frame subtitle filter matches none of the model's {images} images (keywords.json names frames like {keyword_example:?}, the model's images are named like {image_example:?}{hint}); run `tourlabel keywords TOUR` again after `tourlabel frames`, or use --filter video")]
    FilterMatchesNoImage {
        method: String,
        images: usize,
        keyword_example: String,
        image_example: String,
        hint: String,
    },
    #[error("{method}: no point got a label. {reason}")]
    NothingLabelled { method: String, reason: String },
}

/// Which 2D segmenter made the labels: the paper's closed-set (CSAIL's ADE20K models) or
/// open-vocabulary (OVSeg) role.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum SegmenterRole {
    Csail,
    Ovseg,
}

/// How 2D labels reach the 3D points.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Approach {
    /// COLMAP on the overlay frames, then colour classification of the points.
    ColmapOnOverlays,
    /// Back-projection onto the model of the original frames.
    Backprojection,
}

/// One of the four methods.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct Method {
    pub segmenter: SegmenterRole,
    pub approach: Approach,
}

impl SegmenterRole {
    /// The segmenter's folder name under masks/ and overlays/.
    pub fn dir_name(self) -> &'static str {
        match self {
            SegmenterRole::Csail => "csail",
            SegmenterRole::Ovseg => "ovseg",
        }
    }
}

impl Method {
    pub const ALL: [Method; 4] = [
        Method {
            segmenter: SegmenterRole::Csail,
            approach: Approach::ColmapOnOverlays,
        },
        Method {
            segmenter: SegmenterRole::Csail,
            approach: Approach::Backprojection,
        },
        Method {
            segmenter: SegmenterRole::Ovseg,
            approach: Approach::ColmapOnOverlays,
        },
        Method {
            segmenter: SegmenterRole::Ovseg,
            approach: Approach::Backprojection,
        },
    ];

    /// "csail-colmap", "csail-bp", "ovseg-colmap", "ovseg-bp" (also the results folder name).
    pub fn name(self) -> &'static str {
        match (self.segmenter, self.approach) {
            (SegmenterRole::Csail, Approach::ColmapOnOverlays) => "csail-colmap",
            (SegmenterRole::Csail, Approach::Backprojection) => "csail-bp",
            (SegmenterRole::Ovseg, Approach::ColmapOnOverlays) => "ovseg-colmap",
            (SegmenterRole::Ovseg, Approach::Backprojection) => "ovseg-bp",
        }
    }

    /// Parse a `--method` value; "all" gives the four.
    pub fn parse_list(text: &str) -> Result<Vec<Method>, MethodError> {
        let mut out = Vec::new();
        for part in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            if part == "all" {
                out.extend(Method::ALL);
            } else {
                let m = Method::ALL
                    .into_iter()
                    .find(|m| m.name() == part)
                    .ok_or_else(|| MethodError::UnknownMethod(part.to_string()))?;
                out.push(m);
            }
        }
        out.sort();
        out.dedup();
        if out.is_empty() {
            return Err(MethodError::UnknownMethod(text.to_string()));
        }
        Ok(out)
    }
}

/// What `summary.json` of a result folder holds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MethodSummary {
    pub method: String,
    /// The COLMAP model the points come from.
    pub model_dir: PathBuf,
    pub points: usize,
    pub images: usize,
    /// Points per label name (every label of the table, zeros included).
    pub label_counts: BTreeMap<String, usize>,
    /// Method settings (classifier, or filter kind and vote settings, masks folder).
    pub settings: serde_json::Value,
    /// Wall time per stage, in order.
    pub timings: Vec<StageTiming>,
    /// Back-projection only: observations used, and dropped per reason, over all points.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observations: Option<BTreeMap<String, u64>>,
}

/// Paths of a method's result folder.
pub fn result_paths(out_dir: &Path, method: &str) -> (PathBuf, PathBuf, PathBuf) {
    (
        out_dir.join(format!("{method}.ply")),
        out_dir.join(format!("{method}.labels.txt")),
        out_dir.join("summary.json"),
    )
}

fn label_counts(labels: &[LabelId], table: &LabelTable) -> BTreeMap<String, usize> {
    let mut counts: BTreeMap<String, usize> =
        table.labels().iter().map(|l| (l.name.clone(), 0)).collect();
    for &l in labels {
        *counts.entry(table.name(l)).or_insert(0) += 1;
    }
    counts
}

/// Write `<method>.ply` (the model's RGB, a `label` property, points3D order), `<method>.labels.txt` (one
/// label id per line, same order) and `summary.json`, each atomically; summary.json last, so its
/// presence marks a complete result.
fn write_results(
    out_dir: &Path,
    reconstruction: &Reconstruction,
    labels: &[LabelId],
    summary: &MethodSummary,
) -> Result<(), MethodError> {
    let (ply, txt, json) = result_paths(out_dir, &summary.method);
    let write_err = |path: &Path, reason: String| MethodError::Write {
        path: path.to_path_buf(),
        reason,
    };
    std::fs::create_dir_all(out_dir).map_err(|e| write_err(out_dir, e.to_string()))?;
    let _ = std::fs::remove_file(&json);
    let cloud = labelled_cloud(reconstruction, labels);
    crate::io::ply::write_ply_path(&ply, &cloud).map_err(|e| write_err(&ply, e.to_string()))?;
    let mut text = String::with_capacity(labels.len() * 3);
    for l in labels {
        text.push_str(&l.to_string());
        text.push('\n');
    }
    crate::io::atomic::write_bytes_atomic(&txt, text.as_bytes())
        .map_err(|e| write_err(&txt, e.to_string()))?;
    let body = serde_json::to_vec_pretty(summary).map_err(|e| write_err(&json, e.to_string()))?;
    crate::io::atomic::write_bytes_atomic(&json, &body)
        .map_err(|e| write_err(&json, e.to_string()))?;
    Ok(())
}

/// What a method labels and where its result folder goes: the parameters both approaches share.
#[derive(Debug, Clone, Copy)]
pub struct MethodJob<'a> {
    /// The method's name (`csail-bp`, `csail-colmap`, ...), also the result files' stem.
    pub method: &'a str,
    /// The model whose points are labelled.
    pub reconstruction: &'a Reconstruction,
    /// The folder the model was read from (recorded in the summary).
    pub model_dir: &'a Path,
    /// The label table of the names and colours written.
    pub table: &'a LabelTable,
    /// The result folder.
    pub out_dir: &'a Path,
}

/// The inputs of a back-projection besides the model: the label maps and how they vote.
#[derive(Debug, Clone, Copy)]
pub struct BackprojectionInputs<'a> {
    /// One label map per image.
    pub maps: &'a indexmap::IndexMap<ImageId, LabelImage>,
    /// Per-pixel probabilities, for the probability vote.
    pub probs: Option<&'a ProbabilityMaps>,
    /// The folder the maps were read from (recorded in the summary).
    pub masks_dir: &'a Path,
    /// Which labels the subtitles allow.
    pub filter: &'a SubtitleFilter,
    /// The vote's settings.
    pub settings: &'a BackprojectSettings,
}

/// A "-bp" method: back-project `inputs.maps` onto `job.reconstruction` and write the result
/// folder. `timings` are earlier stages (e.g. reading the model) to record first.
pub fn run_backprojection(
    job: &MethodJob,
    inputs: &BackprojectionInputs,
    mut timings: Vec<StageTiming>,
    progress: &Progress,
) -> Result<(Backprojection, MethodSummary), MethodError> {
    let MethodJob {
        method,
        reconstruction,
        model_dir,
        table,
        out_dir,
    } = *job;
    let BackprojectionInputs {
        maps,
        probs,
        masks_dir,
        filter,
        settings,
    } = *inputs;
    progress.stage(format!("{method}: back-projection"));
    progress.check().map_err(|_| MethodError::Cancelled)?;
    let t = Instant::now();
    let bp = backproject_with(reconstruction, maps, probs, filter, settings);
    timings.push(StageTiming {
        stage: "back-projection".into(),
        seconds: t.elapsed().as_secs_f64(),
    });
    progress.check().map_err(|_| MethodError::Cancelled)?;
    let mut observations: BTreeMap<String, u64> = BTreeMap::new();
    for v in &bp.votes {
        for (k, n) in [
            ("used", v.used),
            ("dropped-filtered", v.dropped_filtered),
            ("dropped-out-of-bounds", v.dropped_out_of_bounds),
            ("dropped-unlabeled", v.dropped_unlabeled),
            ("dropped-missing-map", v.dropped_missing_map),
            ("dropped-bad-track", v.dropped_bad_track),
        ] {
            *observations.entry(k.to_string()).or_insert(0) += u64::from(n);
        }
    }
    let tied = bp.votes.iter().filter(|v| v.tied).count();
    if !reconstruction.points3d.is_empty() && bp.labels.iter().all(|&l| l == 0) {
        return Err(MethodError::NothingLabelled {
            method: method.to_string(),
            reason: why_nothing_labelled(&observations, filter, settings),
        });
    }
    let allowed = match filter {
        SubtitleFilter::None => serde_json::Value::Null,
        SubtitleFilter::WholeVideo(set) => {
            serde_json::json!(set.iter().map(|&l| table.name(l)).collect::<Vec<_>>())
        }
        SubtitleFilter::PerImage(per) => serde_json::json!(per.len()),
    };
    let mut summary = MethodSummary {
        method: method.to_string(),
        model_dir: model_dir.to_path_buf(),
        points: reconstruction.points3d.len(),
        images: reconstruction.images.len(),
        label_counts: label_counts(&bp.labels, table),
        settings: serde_json::json!({
            "approach": "back-projection",
            "masks_dir": masks_dir,
            "label_maps": maps.len(),
            "subtitle_filter": filter.kind(),
            "allowed": allowed,
            "min_votes": settings.min_votes,
            "count_unlabeled": settings.count_unlabeled,
            "vote": settings.vote,
            "probability_maps": probs.map_or(0, |p| p.len()),
            "unlabeled_weight": settings.unlabeled_weight,
            "min_score": settings.min_score,
            "smoothing": settings.smoothing,
            "tie_rule": "smallest label id",
            "tied_points": tied,
        }),
        timings,
        observations: Some(observations),
    };
    let t = Instant::now();
    write_results(out_dir, reconstruction, &bp.labels, &summary)?;
    summary.timings.push(StageTiming {
        stage: "writing results".into(),
        seconds: t.elapsed().as_secs_f64(),
    });
    // rewrite the summary with the write time (the files above are already complete)
    let (_, _, json) = result_paths(out_dir, method);
    let body = serde_json::to_vec_pretty(&summary).map_err(|e| MethodError::Write {
        path: json.clone(),
        reason: e.to_string(),
    })?;
    crate::io::atomic::write_bytes_atomic(&json, &body).map_err(|e| MethodError::Write {
        path: json.clone(),
        reason: e.to_string(),
    })?;
    Ok((bp, summary))
}

/// Why a back-projection labelled no point, from its observation counts: what to change.
fn why_nothing_labelled(
    observations: &BTreeMap<String, u64>,
    filter: &SubtitleFilter,
    settings: &BackprojectSettings,
) -> String {
    let get = |k: &str| observations.get(k).copied().unwrap_or(0);
    let (used, filtered) = (get("used"), get("dropped-filtered"));
    let total: u64 = observations.values().sum();
    if total == 0 {
        return "The model's points have no observations (empty tracks).".into();
    }
    if used == 0 && filtered > 0 {
        return format!(
            "The {} subtitle filter dropped every labelled observation ({filtered} of {total}):              the subtitles name none of the labels the segmenter saw, or the filter's frames do              not match the model's images. Try --filter video or --filter none.",
            filter.kind()
        );
    }
    if used == 0 {
        return format!(
            "None of the {total} observations could vote ({} without a label map, {} outside              the maps, {} bad track entries, {} unlabeled pixels not counted).",
            get("dropped-missing-map"),
            get("dropped-out-of-bounds"),
            get("dropped-bad-track"),
            get("dropped-unlabeled")
        );
    }
    let mode = match settings.vote {
        VoteMode::Argmax => "every point's majority was unlabeled (the segmenter saw background                              there); try --vote probability with --unlabeled-weight below 1"
            .to_string(),
        VoteMode::Probability => format!(
            "unlabeled outweighed every label at every point (unlabeled weight {}, min score {});              lower --unlabeled-weight or --min-score",
            settings.unlabeled_weight, settings.min_score
        ),
    };
    format!("{used} observations voted ({filtered} dropped by the subtitle filter), but {mode}.")
}

/// A "-colmap" method: classify the colours of the points of a model built from overlay frames.
pub fn run_overlay_classification(
    job: &MethodJob,
    classifier: ColorClassifier,
    mut timings: Vec<StageTiming>,
    progress: &Progress,
) -> Result<(Vec<LabelId>, MethodSummary), MethodError> {
    let MethodJob {
        method,
        reconstruction,
        model_dir,
        table,
        out_dir,
    } = *job;
    progress.stage(format!("{method}: colour classification"));
    progress.check().map_err(|_| MethodError::Cancelled)?;
    let t = Instant::now();
    let colors: Vec<[u8; 3]> = reconstruction.points3d.values().map(|p| p.rgb).collect();
    let labels = PreparedClassifier::new(classifier, table).classify_all(&colors);
    timings.push(StageTiming {
        stage: "colour classification".into(),
        seconds: t.elapsed().as_secs_f64(),
    });
    let summary = MethodSummary {
        method: method.to_string(),
        model_dir: model_dir.to_path_buf(),
        points: reconstruction.points3d.len(),
        images: reconstruction.images.len(),
        label_counts: label_counts(&labels, table),
        settings: serde_json::json!({ "approach": "colmap-on-overlays", "classifier": classifier }),
        timings,
        observations: None,
    };
    write_results(out_dir, reconstruction, &labels, &summary)?;
    Ok((labels, summary))
}

pub mod steps;

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::synthetic::{generate, SyntheticConfig};

    #[test]
    fn method_names_parse() {
        assert_eq!(Method::parse_list("all").unwrap().len(), 4);
        let two = Method::parse_list("ovseg-bp,csail-colmap").unwrap();
        assert_eq!(
            two.iter().map(|m| m.name()).collect::<Vec<_>>(),
            ["csail-colmap", "ovseg-bp"]
        );
        assert!(Method::parse_list("csail")
            .unwrap_err()
            .to_string()
            .contains("csail-bp"));
    }

    #[test]
    fn result_folders_line_up_with_the_model() {
        let s = generate(&SyntheticConfig {
            num_images: 8,
            ..SyntheticConfig::default()
        });
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("csail-bp");
        let job = MethodJob {
            method: "csail-bp",
            reconstruction: &s.reconstruction,
            model_dir: Path::new("model"),
            table: &s.table,
            out_dir: &out,
        };
        let inputs = BackprojectionInputs {
            maps: &s.label_images,
            probs: None,
            masks_dir: Path::new("masks"),
            filter: &SubtitleFilter::None,
            settings: &BackprojectSettings::paper(),
        };
        let (bp, summary) =
            run_backprojection(&job, &inputs, Vec::new(), &Progress::new()).unwrap();
        assert_eq!(bp.labels, s.point_labels);
        let cloud = crate::io::ply::read_ply_path(&out.join("csail-bp.ply")).unwrap();
        assert_eq!(cloud.labels.as_deref(), Some(&s.point_labels[..]));
        assert_eq!(cloud.len(), s.reconstruction.points3d.len());
        let txt = std::fs::read_to_string(out.join("csail-bp.labels.txt")).unwrap();
        let ids: Vec<LabelId> = txt.lines().map(|l| l.parse().unwrap()).collect();
        assert_eq!(ids, s.point_labels);
        let back: MethodSummary =
            serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(back, summary);
        assert_eq!(
            summary.label_counts.values().sum::<usize>(),
            s.point_labels.len()
        );
        assert_eq!(
            summary
                .timings
                .iter()
                .map(|t| t.stage.as_str())
                .collect::<Vec<_>>(),
            ["back-projection", "writing results"]
        );

        let out2 = dir.path().join("csail-colmap");
        let job = MethodJob {
            method: "csail-colmap",
            out_dir: &out2,
            ..job
        };
        let (labels, summary2) =
            run_overlay_classification(&job, ColorClassifier::Cosine, Vec::new(), &Progress::new())
                .unwrap();
        assert_eq!(labels.len(), s.point_labels.len());
        assert_eq!(summary2.settings["classifier"]["kind"], "cosine");
        assert!(out2.join("csail-colmap.ply").is_file());
    }
}
