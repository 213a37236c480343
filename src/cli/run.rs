//! `tourlabel run TOUR --method csail-colmap|csail-bp|ovseg-colmap|ovseg-bp|all`: the paper's
//! method combinations on a tour, each into TOUR/results/<method>/ (PLY, label list, summary).
//! It first runs what is missing and reuses what is cached: frames, subtitles + keywords (when
//! a subtitle filter needs them), each role's segmentation (masks/, overlays/), reconstructions.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

use tourlabel::backproject::BackprojectSettings;
use tourlabel::classify::ColorClassifier;
use tourlabel::methods::steps::{
    method_reconstruction, run_method_in_tour, tour_backproject_settings, tour_colmap_settings,
    FilterMode, RunOptions,
};
use tourlabel::methods::{Method, SegmenterRole};
use tourlabel::progress::Progress;
use tourlabel::segment::choice::SegmenterChoice;
use tourlabel::segment::{list_frames, mask_path, segment_folder_only, FolderInputs};
use tourlabel::tour::Tour;

#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// The tour folder.
    pub tour: PathBuf,
    /// One method, a comma-separated list, or `all`.
    #[arg(long, default_value = "all")]
    pub method: String,
    /// Subtitle filter for back-projection: `frame` (labels said in the frame's cue window),
    /// `video` (said anywhere), or `none`.
    #[arg(long, default_value = "frame", value_parser = parse_filter)]
    pub filter: FilterMode,
    /// Back-projection vote: `probability` (each observation adds the label probabilities at
    /// its keypoint) or `argmax` (one vote for the label map's pixel, the paper's). Default:
    /// `[backproject] vote` in tour.toml, else the built-in default.
    #[arg(long, value_parser = tourlabel::backproject::VoteMode::parse)]
    pub vote: Option<tourlabel::backproject::VoteMode>,
    /// Probability votes: weight of the unlabeled (background) mass against the labels' 1.
    #[arg(long)]
    pub unlabeled_weight: Option<f32>,
    /// Probability votes: the winner's mean score per observation a point needs.
    #[arg(long)]
    pub min_score: Option<f32>,
    /// 3D smoothing: blend each point's votes with its N nearest neighbours' (0 = off).
    #[arg(long)]
    pub smooth: Option<usize>,
    /// 3D smoothing: the neighbours' weight (0..1).
    #[arg(long)]
    pub smooth_weight: Option<f32>,
    /// Segment-level votes: pool the votes over the model points' superpoints at this level
    /// (0 = finest) where one label holds --segment-share of a segment's votes (default: off;
    /// they help on dense clouds and mesh vertices, not on sparse SfM points).
    #[arg(long)]
    pub segment_pool: Option<usize>,
    /// No segment-level votes.
    #[arg(long, conflicts_with = "segment_pool")]
    pub no_segment_pool: bool,
    /// Segment-level votes: the share one label needs for a segment to pool (0..1).
    #[arg(long)]
    pub segment_share: Option<f32>,
    /// Votes (argmax) or observations (probability) a point's label needs.
    #[arg(long)]
    pub min_votes: Option<u32>,
    /// Treat unlabeled pixels as no information instead of a vote for unlabeled.
    #[arg(long)]
    pub ignore_unlabeled: bool,
    /// The paper's rules: argmax votes, no smoothing (tour.toml's [backproject] is ignored;
    /// other vote flags still apply on top).
    #[arg(long)]
    pub paper_rules: bool,
    /// Closed-set segmentation run by this command (frames without masks): flip test-time
    /// augmentation. Default: `[settings.segment] flip` in tour.toml.
    #[arg(long)]
    pub flip: bool,
    /// Colour classifier of the "-colmap" methods: `cosine` (the paper) or `lab` (CIELAB nearest
    /// expected overlay colour with a chroma threshold).
    #[arg(long, default_value = "cosine", value_parser = parse_classifier)]
    pub classifier: ColorClassifier,
    /// Folder name under masks/ and overlays/ of the closed-set (CSAIL role) segmenter.
    #[arg(long, default_value = "csail")]
    pub csail_segmenter: String,
    /// Folder name under masks/ and overlays/ of the open-vocabulary (OVSeg role) segmenter.
    #[arg(long, default_value = "ovseg")]
    pub ovseg_segmenter: String,
    /// Closed-set model (description .toml or .onnx) for the CSAIL role, used when its masks are
    /// missing; default: `[settings.segment] model` in tour.toml.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Open-vocabulary CLIP model folder for the OVSeg role, used when its masks are missing;
    /// default: `[settings.segment] clip_model` in tour.toml.
    #[arg(long)]
    pub clip_model: Option<PathBuf>,
    /// The back-projection methods vote on the tour's dense points (the dense step runs first,
    /// cached; posed RGB-D tours). Default: `[settings.dense] use_for_methods` in tour.toml.
    #[arg(long, conflicts_with = "no_dense")]
    pub dense: bool,
    /// The back-projection methods vote on the sparse model's points.
    #[arg(long)]
    pub no_dense: bool,
    #[command(flatten)]
    pub colmap: super::reconstruct::ColmapArgs,
}

impl RunArgs {
    /// `--dense` / `--no-dense`, or `None` for the tour's setting.
    pub fn dense_choice(&self) -> Option<bool> {
        match (self.dense, self.no_dense) {
            (true, _) => Some(true),
            (_, true) => Some(false),
            _ => None,
        }
    }
}

/// Models named in tour.toml's `[settings.segment]` table (relative paths are relative to the tour).
#[derive(Debug, Default, serde::Deserialize)]
struct SegmentDefaults {
    model: Option<PathBuf>,
    clip_model: Option<PathBuf>,
    #[serde(default)]
    flip: bool,
}

fn segment_defaults(tour: &Tour) -> Result<SegmentDefaults> {
    let Some(value) = tour.config.settings.other.get("segment") else {
        return Ok(SegmentDefaults::default());
    };
    let d: SegmentDefaults = value.clone().try_into().with_context(|| {
        format!(
            "{}: the [settings.segment] table",
            tour.toml_path().display()
        )
    })?;
    let abs = |p: Option<PathBuf>| {
        p.map(|p| {
            if p.is_relative() {
                tour.dir().join(p)
            } else {
                p
            }
        })
    };
    Ok(SegmentDefaults {
        model: abs(d.model),
        clip_model: abs(d.clip_model),
        flip: d.flip,
    })
}

/// Frames, then keywords (only when the filter needs them), then every needed role's masks and
/// overlays: each step reuses its cached output; segmentation runs only for frames without a
/// mask, with the model from the flags or tour.toml.
fn prepare_inputs(
    tour: &Tour,
    methods: &[Method],
    args: &RunArgs,
    options: &RunOptions,
) -> Result<()> {
    super::with_progress_bar(|p| tour.run_frames(p))
        .with_context(|| format!("{}: extracting frames", tour.dir().display()))?;
    if args.filter != FilterMode::None && !tour.keywords_json().is_file() {
        super::with_progress_bar(|p| {
            tour.run_subtitles(None, p)?;
            tour.run_keywords(p).map(|_| ())
        })
        .with_context(|| {
            format!(
                "{}: the subtitle filter needs keywords (or run with --filter none)",
                tour.dir().display()
            )
        })?;
    }
    // With an existing COLMAP model, back-projection looks masks up by the model's image names,
    // which are the files of the images folder given to `tourlabel new --colmap`: segment those.
    // Only the images the model has (it may use a subset of the folder).
    let (frames_dir, only) = match (
        &tour.config.inputs.colmap_model,
        &tour.config.inputs.frames_dir,
    ) {
        (Some(model), Some(images)) => {
            let rec = tourlabel::io::colmap::read_model(model)
                .with_context(|| format!("reading the tour's COLMAP model {}", model.display()))?;
            let names: std::collections::BTreeSet<String> =
                rec.images.values().map(|im| im.name.clone()).collect();
            (images.clone(), Some(names))
        }
        _ => (tour.frames_dir(), None),
    };
    let frames: Vec<PathBuf> = list_frames(&frames_dir)?
        .into_iter()
        .filter(|f| {
            only.as_ref().is_none_or(|names| {
                f.file_name()
                    .is_some_and(|n| names.contains(n.to_string_lossy().as_ref()))
            })
        })
        .collect();
    let defaults = segment_defaults(tour)?;
    let mut roles: Vec<SegmenterRole> = methods.iter().map(|m| m.segmenter).collect();
    roles.dedup();
    for role in roles {
        let folder = options
            .segmenters
            .get(&role)
            .cloned()
            .unwrap_or_else(|| role.dir_name().to_string());
        let missing = frames
            .iter()
            .filter(|f| !mask_path(tour.dir(), &folder, f).is_file())
            .count();
        if missing == 0 {
            continue;
        }
        let (word, model, clip, flag) = match role {
            SegmenterRole::Csail => (
                "closed-set",
                args.model.clone().or(defaults.model.clone()),
                None,
                "--model PATH",
            ),
            SegmenterRole::Ovseg => (
                "open-vocab",
                None,
                args.clip_model.clone().or(defaults.clip_model.clone()),
                "--clip-model DIR",
            ),
        };
        if model.is_none() && clip.is_none() {
            bail!(
                "{missing} of {} frames have no masks/{folder} label map: give {flag}, set it in \
                 tour.toml's [settings.segment] table, or run `tourlabel segment {}` first",
                frames.len(),
                tour.dir().display()
            );
        }
        let (table, _) = tour.label_table()?;
        let mut choice = SegmenterChoice::parse(word, model, clip)?;
        choice.name = Some(folder.clone());
        if let tourlabel::segment::choice::SegmenterKind::ClosedSet { flip, .. } = &mut choice.kind
        {
            *flip = args.flip || defaults.flip;
        }
        let mut segmenter = choice
            .build(&table)
            .with_context(|| format!("building the {word} segmenter for masks/{folder}"))?;
        let keywords = Some(tour.keywords_json()).filter(|p| p.is_file());
        let progress = Progress::new();
        let seg = segmenter.as_mut();
        let summary = super::watch_progress(&progress, || {
            let inputs = FolderInputs {
                frames_dir: &frames_dir,
                only: only.as_ref(),
                keywords: keywords.as_deref(),
            };
            segment_folder_only(seg, &inputs, tour.dir(), &table, &progress, true)
        })?;
        println!(
            "masks/{folder}: {} frames segmented, {} cached",
            summary.segmented, summary.skipped
        );
    }
    Ok(())
}

fn parse_filter(text: &str) -> Result<FilterMode, String> {
    match text {
        "frame" => Ok(FilterMode::Frame),
        "video" => Ok(FilterMode::Video),
        "none" => Ok(FilterMode::None),
        other => Err(format!("{other:?}: expected frame, video or none")),
    }
}

fn parse_classifier(text: &str) -> Result<ColorClassifier, String> {
    match text {
        "cosine" => Ok(ColorClassifier::Cosine),
        "lab" => Ok(ColorClassifier::lab()),
        other => Err(format!("{other:?}: expected cosine or lab")),
    }
}

/// The vote settings: the paper's rules or tour.toml's `[backproject]` over the defaults, then
/// the flags.
pub fn backproject_settings(tour: &Tour, args: &RunArgs) -> Result<BackprojectSettings> {
    let mut s = if args.paper_rules {
        BackprojectSettings::paper()
    } else {
        tour_backproject_settings(tour)?
    };
    if let Some(v) = args.vote {
        s.vote = v;
    }
    if let Some(w) = args.unlabeled_weight {
        s.unlabeled_weight = w;
    }
    if let Some(m) = args.min_score {
        s.min_score = m;
    }
    if let Some(k) = args.smooth {
        s.smoothing.neighbours = k;
    }
    if let Some(w) = args.smooth_weight {
        s.smoothing.weight = w;
    }
    if let Some(level) = args.segment_pool {
        s.segments.enabled = true;
        s.segments.level = level;
    }
    if args.no_segment_pool {
        s.segments.enabled = false;
    }
    if let Some(share) = args.segment_share {
        s.segments.min_share = share;
    }
    if let Some(n) = args.min_votes {
        s.min_votes = n;
    }
    if args.ignore_unlabeled {
        s.count_unlabeled = false;
    }
    Ok(s)
}

pub fn run(args: &RunArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let methods = Method::parse_list(&args.method)?;
    let options = RunOptions {
        segmenters: [
            (SegmenterRole::Csail, args.csail_segmenter.clone()),
            (SegmenterRole::Ovseg, args.ovseg_segmenter.clone()),
        ]
        .into_iter()
        .collect(),
        filter: args.filter,
        backproject: backproject_settings(&tour, args)?,
        classifier: args.classifier,
        colmap: args.colmap.apply(tour_colmap_settings(&tour)?),
        dense: args.dense_choice(),
    };
    prepare_inputs(&tour, &methods, args, &options)?;
    let mut failed = Vec::new();
    for method in methods {
        match super::with_progress_bar(|p| run_method_in_tour(&tour, method, &options, p)) {
            Ok(summary) => {
                let labelled: usize = summary
                    .label_counts
                    .iter()
                    .filter(|(name, _)| name.as_str() != "unlabeled")
                    .map(|(_, n)| n)
                    .sum();
                let total: f64 = summary.timings.iter().map(|t| t.seconds).sum();
                println!(
                    "{:<13} {} points, {} labelled, {:.1} s -> {}",
                    method.name(),
                    summary.points,
                    labelled,
                    total,
                    tour.results_dir().join(method.name()).display()
                );
                if let Some(done) = method_reconstruction(&tour, method, &options) {
                    println!("    reconstruction: {}", done.sentence());
                    if let Some(w) = done.warning() {
                        println!("    {w}");
                    }
                }
                for (name, n) in summary.label_counts.iter().filter(|(_, n)| **n > 0) {
                    println!("    {name:<10} {n}");
                }
            }
            Err(e) => {
                eprintln!("{:<13} failed: {e}", method.name());
                failed.push(method.name());
            }
        }
    }
    if !failed.is_empty() {
        anyhow::bail!(
            "{} of the methods failed: {}",
            failed.len(),
            failed.join(", ")
        );
    }
    Ok(())
}
