//! `tourlabel eval PRED GT` (score any two labelled clouds) and `tourlabel eval TOUR` (the paper's
//! Table 1 for the four methods of a tour): reads the files, calls `eval::score_clouds`, writes
//! the report (Markdown, CSV or JSON) and optional PNG charts.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

use crate::eval::plot::{report_chart, save_png};
use crate::eval::report::Table1Row;
use crate::eval::{
    align_reconstructions, score_clouds, EvalMode, EvalReport, LabelSource, Matching, PaperConfig,
    Proximity, RansacConfig, ScoreOptions, Table1, TABLE1_METHODS,
};
use crate::io::atomic::write_bytes_atomic;
use crate::io::label_files::{read_label_file, read_sidecar, sidecar_path, LabelFileKind};
use crate::labels::LabelTable;
use crate::scene::{PointCloud, Reconstruction};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// Same points matched by index (or by transfer); ScanNet / SemanticKITTI rules.
    Standard,
    /// The paper's section 4.1: proximity + colour cosine intersections.
    Paper,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    Md,
    Csv,
    Json,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MappingArg {
    /// Ground-truth labels are already final label ids.
    Final,
    /// Ground-truth labels are NYU40 ids (ScanNet); map them with the label table.
    Nyu40,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LabelSourceArg {
    /// The `label` property of the PLY (or the label file).
    Property,
    /// The label whose colour equals the point's RGB (back-projection results).
    ExactColor,
    /// Highest cosine similarity to the label colours (COLMAP-on-overlay results).
    CosineColor,
}

/// Score a labelled cloud against ground truth, or a whole tour (Table 1).
#[derive(Debug, Clone, clap::Args)]
pub struct EvalArgs {
    /// The prediction: a PLY with a `label` property (or a painting sidecar `<ply>.labels` beside
    /// it), a KITTI .label file, a text label file (.txt, one id per line) or a sidecar. Or a
    /// tour folder, when GT is left out.
    pub pred: PathBuf,
    /// The ground truth, in the same forms.
    pub gt: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = ModeArg::Standard)]
    pub mode: ModeArg,
    /// Output format (written to stdout, or to --out).
    #[arg(long, value_enum, default_value_t = FormatArg::Md)]
    pub format: FormatArg,
    /// What the ground truth's label ids mean.
    #[arg(long, value_enum, default_value_t = MappingArg::Final)]
    pub gt_mapping: MappingArg,
    /// What the prediction's label ids mean (same choices).
    #[arg(long, value_enum, default_value_t = MappingArg::Final)]
    pub pred_mapping: MappingArg,
    /// Write the confusion-matrix heatmap and per-class bar chart to this PNG (a tour always
    /// writes results/<method>/eval.png and eval.json).
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Write the report here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Label table (default: the tour's labels.toml, else the built-in table).
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// Standard mode on two different point sets in one frame: give each ground-truth point the
    /// label of the nearest predicted point within this fraction of the ground truth's
    /// bounding-box diagonal (unmatched -> false negative; coverage is reported).
    #[arg(long)]
    pub transfer: Option<f64>,
    /// Paper mode: proximity threshold in scene units.
    #[arg(long, default_value_t = crate::eval::paper::PAPER_PROXIMITY)]
    pub proximity: f64,
    /// Paper mode: proximity threshold as a fraction of the ground truth's bounding-box
    /// diagonal (overrides --proximity).
    #[arg(long)]
    pub proximity_relative: Option<f64>,
    /// Paper mode: colours must have a cosine similarity above this.
    #[arg(long, default_value_t = crate::eval::paper::PAPER_MIN_COSINE)]
    pub min_cosine: f32,
    /// Paper mode: where the prediction's labels come from (default: its label property when it
    /// has one, else cosine colour; for a tour: exact colour for *-bp, cosine colour for *-colmap).
    #[arg(long, value_enum)]
    pub pred_labels: Option<LabelSourceArg>,
    /// Tour mode: transfer threshold (fraction of the ground-truth diagonal) for the methods
    /// that made their own reconstruction.
    #[arg(long, default_value_t = crate::eval::transfer::DEFAULT_TRANSFER_FRACTION)]
    pub tour_transfer: f64,
}

pub fn run(args: &EvalArgs) -> Result<()> {
    match &args.gt {
        Some(gt) => run_pair(args, gt),
        None if args.pred.is_dir() => run_tour(args, &args.pred),
        None => bail!(
            "{}: give a ground truth as well (tourlabel eval PRED GT), or a tour folder",
            args.pred.display()
        ),
    }
}

fn label_table(args: &EvalArgs, tour: Option<&Path>) -> Result<LabelTable> {
    if let Some(p) = &args.labels {
        return Ok(LabelTable::load(p)?);
    }
    if let Some(t) = tour {
        let p = t.join("labels.toml");
        if p.is_file() {
            return Ok(LabelTable::load(&p)?);
        }
    }
    Ok(LabelTable::builtin())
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
fn load_cloud(path: &Path) -> Result<PointCloud> {
    if is_sidecar(path) {
        let sidecar = read_sidecar(path)?;
        return Ok(PointCloud {
            labels: Some(sidecar.labels),
            ..PointCloud::default()
        });
    }
    if LabelFileKind::of(path).is_some() {
        let labels = read_label_file(path)?;
        return Ok(PointCloud {
            labels: Some(labels),
            ..PointCloud::default()
        });
    }
    let mut cloud = crate::io::ply::read_ply_path(path)?;
    let sidecar = sidecar_path(path);
    if sidecar.is_file() {
        let saved = read_sidecar(&sidecar)?;
        if saved.labels.len() != cloud.len() {
            bail!(
                "{} has {} labels but {} has {} points",
                sidecar.display(),
                saved.labels.len(),
                path.display(),
                cloud.len()
            );
        }
        cloud.labels = Some(saved.labels);
    }
    Ok(cloud)
}

fn map_labels(cloud: &mut PointCloud, mapping: MappingArg, table: &LabelTable) {
    if mapping == MappingArg::Nyu40 {
        if let Some(labels) = &mut cloud.labels {
            for l in labels.iter_mut() {
                *l = table.nyu40_to_final(*l);
            }
        }
    }
}

fn paper_config(args: &EvalArgs) -> PaperConfig {
    let proximity = match args.proximity_relative {
        Some(f) => Proximity::RelativeToDiagonal(f),
        None => Proximity::Absolute(args.proximity),
    };
    PaperConfig {
        proximity,
        min_cosine: args.min_cosine,
    }
}

fn source(arg: LabelSourceArg) -> LabelSource {
    match arg {
        LabelSourceArg::Property => LabelSource::Property,
        LabelSourceArg::ExactColor => LabelSource::ExactColor,
        LabelSourceArg::CosineColor => LabelSource::CosineColor,
    }
}

fn mode(arg: ModeArg) -> EvalMode {
    match arg {
        ModeArg::Standard => EvalMode::Standard,
        ModeArg::Paper => EvalMode::Paper,
    }
}

fn emit(args: &EvalArgs, text: &str) -> Result<()> {
    match &args.out {
        Some(p) => write_bytes_atomic(p, text.as_bytes())?,
        None => print!("{text}"),
    }
    Ok(())
}

fn run_pair(args: &EvalArgs, gt_path: &Path) -> Result<()> {
    let table = label_table(args, None)?;
    let mut gt = load_cloud(gt_path)?;
    map_labels(&mut gt, args.gt_mapping, &table);
    let mut pred = load_cloud(&args.pred)?;
    map_labels(&mut pred, args.pred_mapping, &table);
    if gt.labels.is_none() {
        bail!(
            "{}: the ground truth has no label property",
            gt_path.display()
        );
    }
    let mode = mode(args.mode);
    let pred_source = match args.pred_labels {
        Some(s) => source(s),
        None if pred.labels.is_some() => LabelSource::Property,
        None => LabelSource::CosineColor,
    };
    if mode == EvalMode::Standard && pred.labels.is_none() {
        bail!(
            "{}: the prediction has no label property",
            args.pred.display()
        );
    }
    if mode == EvalMode::Paper && (gt.is_empty() || pred.is_empty()) {
        bail!("paper mode needs point positions: give PLY files, not label files");
    }
    let gt_len = gt.labels.as_ref().map_or(0, Vec::len);
    let pred_len = pred.labels.as_ref().map_or(pred.len(), Vec::len);
    let matching = match args.transfer {
        Some(f) => {
            if gt.is_empty() || pred.is_empty() {
                bail!("--transfer needs point positions: give PLY files, not label files");
            }
            Matching::Transfer {
                alignment: None,
                threshold: Proximity::RelativeToDiagonal(f),
            }
        }
        None => {
            if mode == EvalMode::Standard && gt_len != pred_len {
                bail!(
                    "{} has {pred_len} points but {} has {gt_len}: standard IoU matches points by index; \
                     for two different point sets in one frame use --transfer FRACTION or --mode paper",
                    args.pred.display(),
                    gt_path.display()
                );
            }
            Matching::ByIndex
        }
    };
    let options = ScoreOptions {
        mode,
        matching,
        paper: paper_config(args),
        pred_source,
    };
    let scored = score_clouds(&gt, &pred, &options, &table)?;
    let report = EvalReport::new(
        mode,
        args.pred.display().to_string(),
        gt_path.display().to_string(),
        scored.scores,
        scored.coverage,
    );
    if let Some(png) = &args.png {
        save_png(
            png,
            &report_chart(scored.matrix.as_ref(), &report.classes, report.miou, &table),
        )?;
    }
    let text = match args.format {
        FormatArg::Md => report.to_markdown(),
        FormatArg::Csv => report.to_csv(),
        FormatArg::Json => report.to_json() + "\n",
    };
    emit(args, &text)
}

/// The tour's painted ground truth: labels/ground_truth.ply, or a label file there whose points
/// are those of colmap/original.
fn tour_ground_truth(tour: &Path) -> Result<(PointCloud, PathBuf)> {
    let dir = tour.join("labels");
    let ply = dir.join("ground_truth.ply");
    if ply.is_file() {
        return Ok((load_cloud(&ply)?, ply));
    }
    for ext in ["label", "txt", "labels"] {
        let p = dir.join(format!("ground_truth.{ext}"));
        if p.is_file() {
            let labels = load_cloud(&p)?.labels.unwrap_or_default();
            let model = find_model(&tour.join("colmap").join("original"))?.with_context(|| {
                format!(
                    "{}: a label file needs the points of colmap/original, which has no model",
                    p.display()
                )
            })?;
            let mut cloud = model.to_point_cloud();
            if cloud.len() != labels.len() {
                bail!(
                    "{} has {} labels but colmap/original has {} points",
                    p.display(),
                    labels.len(),
                    cloud.len()
                );
            }
            cloud.labels = Some(labels);
            return Ok((cloud, p));
        }
    }
    bail!(
        "{}: no ground truth (labels/ground_truth.ply, .label or .txt); paint one first",
        tour.display()
    )
}

/// The COLMAP model under a reconstruction folder: `sparse/` itself or the `sparse/N` with the
/// most registered images. `None` when there is none.
fn find_model(dir: &Path) -> Result<Option<Reconstruction>> {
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
        let model = crate::io::colmap::read_model(&c)?;
        if best
            .as_ref()
            .is_none_or(|b| model.images.len() > b.images.len())
        {
            best = Some(model);
        }
    }
    Ok(best)
}

fn run_tour(args: &EvalArgs, tour: &Path) -> Result<()> {
    let table = label_table(args, Some(tour))?;
    let (mut gt, gt_path) = tour_ground_truth(tour)?;
    map_labels(&mut gt, args.gt_mapping, &table);
    let mode = mode(args.mode);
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
        let pred = crate::io::ply::read_ply_path(&pred_path)?;
        let own_model = method.strip_suffix("-colmap");
        let mut note = None;
        let matching = match own_model {
            Some(seg) => {
                let pred_model = find_model(&tour.join("colmap").join(format!("overlay-{seg}")))?;
                match (&gt_model, pred_model) {
                    (Some(g), Some(p)) => {
                        let fit = align_reconstructions(g, &p, &RansacConfig::default())
                            .with_context(|| {
                                format!(
                                    "{method}: aligning colmap/overlay-{seg} to colmap/original"
                                )
                            })?;
                        note = Some(format!(
                            "aligned by Sim(3) on {}/{} camera inliers (rms {:.4}, scale {:.4})",
                            fit.inliers, fit.correspondences, fit.rms, fit.sim3.scale
                        ));
                        Matching::Transfer {
                            alignment: Some(fit.sim3),
                            threshold: Proximity::RelativeToDiagonal(args.tour_transfer),
                        }
                    }
                    _ if pred.len() == gt.len() => Matching::ByIndex,
                    _ => {
                        rows.push(row(
                            None,
                            Some(format!(
                                "its own reconstruction cannot be aligned: colmap/original or colmap/overlay-{seg} has no model"
                            )),
                            None,
                        ));
                        continue;
                    }
                }
            }
            None if pred.len() == gt.len() => Matching::ByIndex,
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
        let pred_source = match args.pred_labels {
            Some(s) => source(s),
            None if own_model.is_some() => LabelSource::CosineColor,
            None => LabelSource::ExactColor,
        };
        let options = ScoreOptions {
            mode,
            matching,
            paper: paper_config(args),
            pred_source,
        };
        let scored = score_clouds(&gt, &pred, &options, &table)
            .with_context(|| format!("scoring {method}"))?;
        let report = EvalReport::new(
            mode,
            pred_path.display().to_string(),
            gt_path.display().to_string(),
            scored.scores,
            scored.coverage,
        );
        let dir = results.join(method);
        write_bytes_atomic(&dir.join("eval.json"), (report.to_json() + "\n").as_bytes())?;
        save_png(
            &dir.join("eval.png"),
            &report_chart(scored.matrix.as_ref(), &report.classes, report.miou, &table),
        )?;
        rows.push(row(Some(report), None, note));
    }
    if rows.iter().all(|r| r.report.is_none()) {
        let why: Vec<String> = rows
            .iter()
            .filter_map(|r| r.missing.clone().map(|m| format!("{}: {m}", r.method)))
            .collect();
        bail!(
            "{}: no method could be scored\n{}",
            tour.display(),
            why.join("\n")
        );
    }
    let table1 = Table1::new(rows);
    std::fs::create_dir_all(&results).with_context(|| format!("creating {}", results.display()))?;
    write_bytes_atomic(&results.join("table1.md"), table1.to_markdown().as_bytes())?;
    write_bytes_atomic(&results.join("table1.csv"), table1.to_csv().as_bytes())?;
    write_bytes_atomic(
        &results.join("table1.json"),
        (table1.to_json() + "\n").as_bytes(),
    )?;
    let text = match args.format {
        FormatArg::Md => table1.to_markdown(),
        FormatArg::Csv => table1.to_csv(),
        FormatArg::Json => table1.to_json() + "\n",
    };
    emit(args, &text)?;
    eprintln!("wrote {}/table1.{{md,csv,json}}", results.display());
    Ok(())
}
