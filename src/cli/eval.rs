//! `tourlabel eval PRED GT` (score any two labelled clouds) and `tourlabel eval TOUR` (the paper's
//! Table 1 for the four methods of a tour): reads the files, calls `eval::score_clouds`, writes
//! the report (Markdown, CSV or JSON) and optional PNG charts.

use std::path::{Path, PathBuf};

use anyhow::{bail, Result};

use tourlabel::eval::plot::{report_chart, save_png};
use tourlabel::eval::tour::{evaluate_tour, load_labelled_cloud_with_origin, TourEvalOptions};
use tourlabel::eval::{
    score_clouds, EvalMode, EvalReport, IouRules, LabelSource, Matching, PaperConfig, Proximity,
    ScoreOptions, Unpainted,
};
use tourlabel::io::atomic::write_bytes_atomic;
use tourlabel::io::cloud::shift_origin;
use tourlabel::io::label_meaning::{guess_meaning, MeaningGuess};
use tourlabel::io::label_meaning::{LabelMapper, LabelMapping};
use tourlabel::labels::LabelTable;
use tourlabel::scene::PointCloud;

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
    /// Tell from the ids and the file: final ids when every id is one and nothing says
    /// otherwise, the names of a classes.txt beside the file; else an error asking to choose.
    Auto,
    /// Label ids are already final label ids.
    Final,
    /// Label ids are NYU40 ids (ScanNet); map them with the label table.
    Nyu40,
    /// The ScanNet benchmark's 20 classes numbered 0-19 (20, 255 and -1: not annotated).
    #[value(name = "scannet20")]
    ScanNet20,
    /// Labels are ASPRS classes (a LAS/LAZ classification); map them with the ASPRS table.
    Asprs,
    /// The file's own class names: a classes.txt (or FILE_STEM.classes.txt) beside it, or a
    /// LAS Classification Lookup VLR.
    Names,
}

impl MappingArg {
    /// The command-line name of a mapping.
    pub fn name_of(m: LabelMapping) -> &'static str {
        match m {
            LabelMapping::Final => "final",
            LabelMapping::Nyu40 => "nyu40",
            LabelMapping::ScanNet20 => "scannet20",
            LabelMapping::Asprs => "asprs",
            LabelMapping::Names => "names",
        }
    }

    /// What `path`'s label ids mean: the mapping given, or for `auto` the one the ids and the
    /// file leave no doubt about; otherwise an error saying why and naming `flag`.
    pub fn resolve(
        self,
        path: &Path,
        ids: &[u32],
        table: &LabelTable,
        flag: &str,
    ) -> Result<LabelMapping> {
        Ok(match self {
            MappingArg::Auto => match guess_meaning(path, ids, table) {
                MeaningGuess::Sure(m) => m,
                MeaningGuess::Ask { suggested, reason } => bail!(
                    "{}: cannot tell what its label ids mean ({reason}); pass {flag} {} \
                     (likeliest) or another of final, nyu40, scannet20, asprs, names",
                    path.display(),
                    Self::name_of(suggested)
                ),
            },
            other => other.named_or_final(),
        })
    }

    /// The mapping named (`auto`: final ids), for ids to write or a mapping given outright.
    pub fn named_or_final(self) -> LabelMapping {
        match self {
            MappingArg::Auto | MappingArg::Final => LabelMapping::Final,
            MappingArg::Nyu40 => LabelMapping::Nyu40,
            MappingArg::ScanNet20 => LabelMapping::ScanNet20,
            MappingArg::Asprs => LabelMapping::Asprs,
            MappingArg::Names => LabelMapping::Names,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnpaintedArg {
    /// Ground-truth 0 is "not annotated": ignored. Background must be painted (or mapped, e.g.
    /// NYU40 wall / floor) to count.
    Ignore,
    /// Ground-truth 0 is background: a predicted label on an unpainted point is a false
    /// positive (for painted clouds with no background label at all).
    Background,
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
    /// Standard mode: how unpainted (label 0) ground truth counts. Background-labelled ground
    /// truth always counts; the ScanNet-rule mIoU (background ignored) is reported beside it.
    #[arg(long, value_enum, default_value_t = UnpaintedArg::Ignore)]
    pub unpainted: UnpaintedArg,
    /// Output format (written to stdout, or to --out).
    #[arg(long, value_enum, default_value_t = FormatArg::Md)]
    pub format: FormatArg,
    /// What the ground truth's label ids mean (auto: final ids when nothing leaves doubt, else
    /// an error asking to choose).
    #[arg(long, value_enum, default_value_t = MappingArg::Auto)]
    pub gt_mapping: MappingArg,
    /// What the prediction's label ids mean (same choices).
    #[arg(long, value_enum, default_value_t = MappingArg::Auto)]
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
    /// ASPRS table for `--gt-mapping asprs` / `--pred-mapping asprs` (default: the built-in
    /// assets/asprs.toml).
    #[arg(long)]
    pub asprs_table: Option<PathBuf>,
    /// Standard mode on two different point sets in one frame: give each ground-truth point the
    /// label of the nearest predicted point within this fraction of the ground truth's
    /// bounding-box diagonal (unmatched -> false negative; coverage is reported).
    #[arg(long)]
    pub transfer: Option<f64>,
    /// Paper mode: proximity threshold in scene units.
    #[arg(long, default_value_t = tourlabel::eval::PAPER_PROXIMITY)]
    pub proximity: f64,
    /// Paper mode: proximity threshold as a fraction of the ground truth's bounding-box
    /// diagonal (overrides --proximity).
    #[arg(long)]
    pub proximity_relative: Option<f64>,
    /// Paper mode: colours must have a cosine similarity above this.
    #[arg(long, default_value_t = tourlabel::eval::PAPER_MIN_COSINE)]
    pub min_cosine: f32,
    /// Paper mode: where the prediction's labels come from (default: its label property when it
    /// has one, else cosine colour; for a tour: exact colour for *-bp, cosine colour for *-colmap).
    #[arg(long, value_enum)]
    pub pred_labels: Option<LabelSourceArg>,
    /// Tour mode: transfer threshold (fraction of the ground-truth diagonal) for the methods
    /// that made their own reconstruction.
    #[arg(long, default_value_t = tourlabel::eval::DEFAULT_TRANSFER_FRACTION)]
    pub tour_transfer: f64,
}

pub fn run(args: &EvalArgs) -> Result<()> {
    if args.mode == ModeArg::Paper && args.unpainted != UnpaintedArg::Ignore {
        bail!("--unpainted applies to --mode standard; paper mode keeps the paper's rules");
    }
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

pub(super) fn map_labels(
    cloud: &mut PointCloud,
    mapping: MappingArg,
    table: &LabelTable,
    asprs_table: Option<&Path>,
    path: &Path,
    flag: &str,
) -> Result<()> {
    if let Some(labels) = &mut cloud.labels {
        let mapping = mapping.resolve(path, labels, table, flag)?;
        let mapper = LabelMapper::new(mapping, table.clone(), asprs_table)?.for_file(path)?;
        *labels = mapper.to_final(labels, path)?;
    }
    Ok(())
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

fn rules(args: &EvalArgs) -> IouRules {
    IouRules::default().with_unpainted(match args.unpainted {
        UnpaintedArg::Ignore => Unpainted::Ignore,
        UnpaintedArg::Background => Unpainted::Background,
    })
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
    let (mut gt, gt_origin) = load_labelled_cloud_with_origin(gt_path)?;
    let asprs = args.asprs_table.as_deref();
    map_labels(
        &mut gt,
        args.gt_mapping,
        &table,
        asprs,
        gt_path,
        "--gt-mapping",
    )?;
    let (mut pred, pred_origin) = load_labelled_cloud_with_origin(&args.pred)?;
    map_labels(
        &mut pred,
        args.pred_mapping,
        &table,
        asprs,
        &args.pred,
        "--pred-mapping",
    )?;
    // survey clouds are re-centred on their own origins: put the prediction in the GT's frame
    shift_origin(&mut pred, pred_origin, gt_origin);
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
        rules: rules(args),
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

fn run_tour(args: &EvalArgs, tour: &Path) -> Result<()> {
    let table = label_table(args, Some(tour))?;
    let options = TourEvalOptions {
        mode: mode(args.mode),
        paper: paper_config(args),
        pred_labels: args.pred_labels.map(source),
        transfer_fraction: args.tour_transfer,
        gt_is_nyu40: args.gt_mapping == MappingArg::Nyu40,
        rules: rules(args),
    };
    let table1 = evaluate_tour(tour, &options, &table)?;
    let text = match args.format {
        FormatArg::Md => table1.to_markdown(),
        FormatArg::Csv => table1.to_csv(),
        FormatArg::Json => table1.to_json() + "\n",
    };
    emit(args, &text)?;
    eprintln!(
        "wrote {}/table1.{{md,csv,json}}",
        tour.join("results").display()
    );
    Ok(())
}
