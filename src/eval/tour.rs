//! Table 1 of a tour: score the four methods' results against the tour's painted ground truth
//! (aligning the methods that made their own reconstruction), write per-method reports and
//! charts and the table in Markdown, CSV and JSON. Used by `tourlabel eval TOUR` and the GUI.

use std::path::{Path, PathBuf};

use super::plot::{report_chart, save_png};
use super::report::Table1Row;
use super::{
    align_reconstructions, refine_icp, score_clouds, EvalError, EvalMode, EvalReport, IcpConfig,
    IouRules, LabelSource, Matching, PaperConfig, Proximity, RansacConfig, ScoreOptions, Table1,
    TABLE1_METHODS,
};
use crate::io::atomic::write_bytes_atomic;
use crate::io::label_files::{read_label_file, read_sidecar, sidecar_path, LabelFileKind};
use crate::labels::LabelTable;
use crate::scene::{PointCloud, Reconstruction};

/// Errors of scoring a tour or reading a labelled cloud.
#[derive(Debug, thiserror::Error)]
pub enum TourEvalError {
    #[error("{}: {reason}", path.display())]
    Input { path: PathBuf, reason: String },
    #[error("{}: no ground truth (labels/ground_truth.ply, .label, .txt or .labels); paint one first", tour.display())]
    NoGroundTruth { tour: PathBuf },
    #[error("{method}: {source}")]
    Scoring {
        method: String,
        #[source]
        source: EvalError,
    },
    #[error("{}: no method could be scored\n{why}", tour.display())]
    NothingScored { tour: PathBuf, why: String },
}

fn input(path: &Path, reason: impl std::fmt::Display) -> TourEvalError {
    TourEvalError::Input {
        path: path.to_path_buf(),
        reason: reason.to_string(),
    }
}

/// How a tour is scored.
#[derive(Debug, Clone, PartialEq)]
pub struct TourEvalOptions {
    pub mode: EvalMode,
    pub paper: PaperConfig,
    /// Where the predictions' labels come from (default: exact colour for `*-bp`, cosine colour
    /// for `*-colmap`).
    pub pred_labels: Option<LabelSource>,
    /// Transfer threshold (fraction of the ground-truth diagonal) for methods with their own
    /// reconstruction.
    pub transfer_fraction: f64,
    /// The ground truth's label ids are NYU40 ids (ScanNet) to map with the table.
    pub gt_is_nyu40: bool,
    /// Standard mode: how unannotated and background ground truth count (the ScanNet-rule mIoU
    /// is reported beside it in every case).
    pub rules: IouRules,
}

impl Default for TourEvalOptions {
    fn default() -> Self {
        TourEvalOptions {
            mode: EvalMode::Standard,
            paper: PaperConfig::default(),
            pred_labels: None,
            transfer_fraction: super::transfer::DEFAULT_TRANSFER_FRACTION,
            gt_is_nyu40: false,
            rules: IouRules::default(),
        }
    }
}

/// Whether a path is a painting sidecar (`<cloud>.labels`, `labels.tourlabel`).
fn is_sidecar(path: &Path) -> bool {
    matches!(
        path.extension().and_then(|e| e.to_str()),
        Some("labels" | "tourlabel")
    )
}

/// A PLY, or a label file (KITTI, text, sidecar) as a cloud with labels and no positions. A PLY
/// with a painting sidecar beside it takes its labels from the sidecar (where painting saves).
pub fn load_labelled_cloud(path: &Path) -> Result<PointCloud, TourEvalError> {
    Ok(load_labelled_cloud_with_origin(path)?.0)
}

/// [`load_labelled_cloud`] for any cloud format (PLY, LAS/LAZ, PCD), with the f64 origin its
/// positions are relative to (zero but for survey coordinates; see `io::cloud`).
pub fn load_labelled_cloud_with_origin(
    path: &Path,
) -> Result<(PointCloud, [f64; 3]), TourEvalError> {
    if is_sidecar(path) {
        let sidecar = read_sidecar(path).map_err(|e| input(path, e))?;
        let cloud = PointCloud {
            labels: Some(sidecar.labels),
            ..PointCloud::default()
        };
        return Ok((cloud, [0.0; 3]));
    }
    if LabelFileKind::of(path).is_some() {
        let labels = read_label_file(path).map_err(|e| input(path, e))?;
        let cloud = PointCloud {
            labels: Some(labels),
            ..PointCloud::default()
        };
        return Ok((cloud, [0.0; 3]));
    }
    let opened = crate::io::cloud::read_cloud_path(path, &crate::progress::Progress::new())
        .map_err(|e| input(path, e))?;
    let (mut cloud, origin) = (opened.cloud, opened.origin);
    let sidecar = sidecar_path(path);
    if sidecar.is_file() {
        let saved = read_sidecar(&sidecar).map_err(|e| input(&sidecar, e))?;
        if saved.labels.len() != cloud.len() {
            return Err(input(
                &sidecar,
                format!(
                    "has {} labels but {} has {} points",
                    saved.labels.len(),
                    path.display(),
                    cloud.len()
                ),
            ));
        }
        cloud.labels = Some(saved.labels);
    }
    Ok((cloud, origin))
}

/// The tour's painted ground truth: labels/ground_truth.ply, or a label file there whose points
/// are those of colmap/original.
pub fn tour_ground_truth(tour: &Path) -> Result<(PointCloud, PathBuf), TourEvalError> {
    let dir = tour.join("labels");
    let ply = dir.join("ground_truth.ply");
    if ply.is_file() {
        return Ok((load_labelled_cloud(&ply)?, ply));
    }
    for ext in ["label", "txt", "labels"] {
        let p = dir.join(format!("ground_truth.{ext}"));
        if p.is_file() {
            let labels = load_labelled_cloud(&p)?.labels.unwrap_or_default();
            let model = find_model(&tour.join("colmap").join("original"))?.ok_or_else(|| {
                input(
                    &p,
                    "a label file needs the points of colmap/original, which has no model",
                )
            })?;
            let mut cloud = model.to_point_cloud();
            if cloud.len() != labels.len() {
                return Err(input(
                    &p,
                    format!(
                        "has {} labels but colmap/original has {} points",
                        labels.len(),
                        cloud.len()
                    ),
                ));
            }
            cloud.labels = Some(labels);
            return Ok((cloud, p));
        }
    }
    Err(TourEvalError::NoGroundTruth {
        tour: tour.to_path_buf(),
    })
}

/// The COLMAP model under a reconstruction folder: `sparse/` itself or the `sparse/N` with the
/// most registered images. `None` when there is none.
pub fn find_model(dir: &Path) -> Result<Option<Reconstruction>, TourEvalError> {
    let sparse = dir.join("sparse");
    let mut candidates = vec![sparse.clone(), dir.to_path_buf()];
    if let Ok(entries) = std::fs::read_dir(&sparse) {
        let mut subs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        subs.sort();
        candidates.extend(subs);
    }
    let mut best: Option<Reconstruction> = None;
    for c in candidates {
        if !(c.join("images.bin").is_file() || c.join("images.txt").is_file()) {
            continue;
        }
        let model = crate::io::colmap::read_model(&c).map_err(|e| input(&c, e))?;
        if best
            .as_ref()
            .is_none_or(|b| model.images.len() > b.images.len())
        {
            best = Some(model);
        }
    }
    Ok(best)
}

/// Score every method of the tour; writes results/<method>/eval.{json,png} and
/// results/table1.{md,csv,json}. Methods without results are rows with the reason.
pub fn evaluate_tour(
    tour: &Path,
    options: &TourEvalOptions,
    table: &LabelTable,
) -> Result<Table1, TourEvalError> {
    let (mut gt, gt_path) = tour_ground_truth(tour)?;
    if options.gt_is_nyu40 {
        if let Some(labels) = &mut gt.labels {
            for l in labels.iter_mut() {
                *l = table.nyu40_to_final(*l);
            }
        }
    }
    let results = tour.join("results");
    let gt_model = find_model(&tour.join("colmap").join("original"))?;
    let mut rows = Vec::new();
    for method in TABLE1_METHODS {
        let pred_path = results.join(method).join(format!("{method}.ply"));
        let row =
            |report: Option<EvalReport>, missing: Option<String>, note: Option<String>| Table1Row {
                method: method.to_string(),
                report,
                missing,
                note,
            };
        if !pred_path.is_file() {
            rows.push(row(None, Some(format!("no {}", pred_path.display())), None));
            continue;
        }
        let pred = crate::io::ply::read_ply_path(&pred_path).map_err(|e| input(&pred_path, e))?;
        let own_model = method.strip_suffix("-colmap");
        let mut note = None;
        let matching = match own_model {
            Some(seg) => {
                let overlay = own_overlay_folder(&results.join(method), seg);
                let pred_model = find_model(&tour.join("colmap").join(&overlay))?;
                match (&gt_model, pred_model) {
                    (Some(g), Some(p)) => {
                        let fit = align_reconstructions(g, &p, &RansacConfig::default()).map_err(
                            |source| TourEvalError::Scoring {
                                method: format!(
                                    "{method}: aligning colmap/{overlay} to colmap/original"
                                ),
                                source,
                            },
                        )?;
                        // The cameras' fit, refined by ICP of the method's points on the
                        // ground truth's (two SfM models agree only to a few centimetres).
                        let diagonal = super::paper::bbox_diagonal(&gt.positions);
                        let pred_points: Vec<glam::DVec3> = pred
                            .positions
                            .iter()
                            .map(|p| glam::DVec3::from_array(p.map(f64::from)))
                            .collect();
                        let icp = refine_icp(
                            &pred_points,
                            &gt.positions,
                            fit.sim3,
                            &IcpConfig {
                                rounds: 50,
                                min_radius: 2.0 * options.transfer_fraction * diagonal,
                                tolerance: 1e-5 * diagonal,
                            },
                        )
                        .map_err(|source| TourEvalError::Scoring {
                            method: format!("{method}: ICP of its points on the ground truth"),
                            source,
                        })?;
                        note = Some(format!(
                            "aligned by Sim(3) on {}/{} camera inliers (rms {:.4}, scale {:.4}), then ICP on the points ({} rounds, median distance {:.4} -> {:.4})",
                            fit.inliers,
                            fit.correspondences,
                            fit.rms,
                            fit.sim3.scale,
                            icp.rounds,
                            icp.median_before,
                            icp.median_after
                        ));
                        Matching::Transfer {
                            alignment: Some(icp.sim3),
                            threshold: Proximity::RelativeToDiagonal(options.transfer_fraction),
                        }
                    }
                    _ if pred.len() == gt.len() => Matching::ByIndex,
                    _ => {
                        rows.push(row(
                            None,
                            Some(format!(
                                "its own reconstruction cannot be aligned: colmap/original or colmap/{overlay} has no model"
                            )),
                            None,
                        ));
                        continue;
                    }
                }
            }
            None if pred.len() == gt.len() => Matching::ByIndex,
            // Voted on the tour's dense points (TOUR/dense/<source>/model, in colmap/original's
            // frame): each ground-truth point takes the label of the nearest dense point.
            None if voted_on_dense(&results.join(method)) => {
                note = Some(format!(
                    "voted on {} dense points: each of the {} ground-truth points takes its \
                     nearest dense point's label (within {} of the diagonal)",
                    pred.len(),
                    gt.len(),
                    options.transfer_fraction
                ));
                Matching::Transfer {
                    alignment: None,
                    threshold: Proximity::RelativeToDiagonal(options.transfer_fraction),
                }
            }
            None => {
                rows.push(row(
                    None,
                    Some(format!(
                        "{} points but the ground truth has {}: not painted on the same reconstruction",
                        pred.len(),
                        gt.len()
                    )),
                    None,
                ));
                continue;
            }
        };
        let pred_source = match options.pred_labels {
            Some(s) => s,
            None if own_model.is_some() => LabelSource::CosineColor,
            None => LabelSource::ExactColor,
        };
        let score_options = ScoreOptions {
            mode: options.mode,
            matching,
            paper: options.paper,
            pred_source,
            rules: options.rules,
        };
        let scored = score_clouds(&gt, &pred, &score_options, table).map_err(|source| {
            TourEvalError::Scoring {
                method: format!("scoring {method}"),
                source,
            }
        })?;
        let report = EvalReport::new(
            options.mode,
            pred_path.display().to_string(),
            gt_path.display().to_string(),
            scored.scores,
            scored.coverage,
        );
        let dir = results.join(method);
        let json = dir.join("eval.json");
        write_bytes_atomic(&json, (report.to_json() + "\n").as_bytes())
            .map_err(|e| input(&json, e))?;
        let png = dir.join("eval.png");
        save_png(
            &png,
            &report_chart(scored.matrix.as_ref(), &report.classes, report.miou, table),
        )
        .map_err(|e| input(&png, e))?;
        rows.push(row(Some(report), None, note));
    }
    if rows.iter().all(|r| r.report.is_none()) {
        let why: Vec<String> = rows
            .iter()
            .filter_map(|r| r.missing.clone().map(|m| format!("{}: {m}", r.method)))
            .collect();
        return Err(TourEvalError::NothingScored {
            tour: tour.to_path_buf(),
            why: why.join("\n"),
        });
    }
    let table1 = Table1::new(rows);
    std::fs::create_dir_all(&results).map_err(|e| input(&results, e))?;
    for (name, text) in [
        ("table1.md", table1.to_markdown()),
        ("table1.csv", table1.to_csv()),
        ("table1.json", table1.to_json() + "\n"),
    ] {
        let p = results.join(name);
        write_bytes_atomic(&p, text.as_bytes()).map_err(|e| input(&p, e))?;
    }
    Ok(table1)
}

/// The `model_dir` a result's summary.json names (`None` without a readable one).
fn summary_model_dir(result_dir: &Path) -> Option<PathBuf> {
    let text = std::fs::read_to_string(result_dir.join("summary.json")).ok()?;
    let summary = serde_json::from_str::<serde_json::Value>(&text).ok()?;
    Some(PathBuf::from(summary.get("model_dir")?.as_str()?))
}

/// Whether a back-projection result voted on the tour's dense points: its summary.json's
/// `model_dir` is `<...>/dense/<source>/model`.
fn voted_on_dense(result_dir: &Path) -> bool {
    summary_model_dir(result_dir).is_some_and(|dir| {
        let names: Vec<&std::ffi::OsStr> = dir.components().map(|c| c.as_os_str()).collect();
        names.len() >= 3 && names[names.len() - 3] == "dense"
    })
}

/// The folder (under TOUR/colmap) of a -colmap result's own reconstruction: the `overlay-*`
/// folder its summary.json's `model_dir` names (a run with `--csail-segmenter NAME`
/// reconstructs overlay-NAME), else `overlay-{seg}` (the method's own segmenter).
fn own_overlay_folder(result_dir: &Path, seg: &str) -> String {
    summary_model_dir(result_dir)
        .and_then(|dir| {
            dir.components().rev().find_map(|c| {
                let name = c.as_os_str().to_str()?;
                name.starts_with("overlay-").then(|| name.to_string())
            })
        })
        .unwrap_or_else(|| format!("overlay-{seg}"))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_colmap_result_is_aligned_by_the_overlay_folder_its_summary_names() {
        let tmp = tempfile::tempdir().unwrap();
        let result = tmp.path().join("csail-colmap");
        std::fs::create_dir_all(&result).unwrap();
        // No summary: the method's own segmenter.
        assert_eq!(own_overlay_folder(&result, "csail"), "overlay-csail");
        // `run --csail-segmenter oracle` reconstructed overlay-oracle.
        std::fs::write(
            result.join("summary.json"),
            r#"{"method": "csail-colmap", "model_dir": "T/colmap/overlay-oracle/sparse/1"}"#,
        )
        .unwrap();
        assert_eq!(own_overlay_folder(&result, "csail"), "overlay-oracle");
        assert!(!voted_on_dense(&result));
        // A summary that names no overlay folder (or is broken): the default again.
        std::fs::write(result.join("summary.json"), "{not json").unwrap();
        assert_eq!(own_overlay_folder(&result, "csail"), "overlay-csail");
        assert!(!voted_on_dense(&result));
    }

    #[test]
    fn a_result_on_the_dense_model_is_known_by_its_summary() {
        let tmp = tempfile::tempdir().unwrap();
        let result = tmp.path().join("csail-bp");
        std::fs::create_dir_all(&result).unwrap();
        assert!(!voted_on_dense(&result));
        for (dir, dense) in [
            ("/t/T/dense/original/model", true),
            ("T/dense/rgbd/model", true),
            ("T/colmap/original/sparse/0", false),
            ("T/dense", false),
        ] {
            std::fs::write(
                result.join("summary.json"),
                format!(r#"{{"method": "csail-bp", "model_dir": "{dir}"}}"#),
            )
            .unwrap();
            assert_eq!(voted_on_dense(&result), dense, "{dir}");
        }
    }
}
