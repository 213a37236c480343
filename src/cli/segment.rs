//! `tourlabel segment TOUR --segmenter closed-set|open-vocab|import:DIR`: segments the tour's
//! frames (TOUR/frames/*) with their keywords (TOUR/keywords.json) into TOUR/masks/<segmenter>/,
//! showing a progress bar with ETA. A thin layer over `tourlabel::segment`.

use std::path::PathBuf;

use anyhow::{bail, Context};

use tourlabel::labels::LabelTable;
use tourlabel::progress::Progress;
use tourlabel::segment::choice::{SegmenterChoice, SegmenterKind};
use tourlabel::segment::segment_folder;

/// Arguments of `tourlabel segment`.
#[derive(clap::Args, Debug, Clone)]
pub struct SegmentArgs {
    /// The tour folder: frames in TOUR/frames/, per-frame keywords in TOUR/keywords.json.
    pub tour: PathBuf,
    /// closed-set (ADE20K-style ONNX model), open-vocab (dense CLIP) or import:DIR (PNG masks).
    #[arg(long, default_value = "closed-set")]
    pub segmenter: String,
    /// closed-set: a model description .toml, or an .onnx (description = same-stem .toml beside
    /// it, or a built-in preset recognised by sha256).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// open-vocab: the CLIP folder (vision_model.onnx, text_model.onnx, vocab.json, merges.txt,
    /// visual_projection.npy, optional clip.toml), as made by scripts/export_clip.py.
    #[arg(long)]
    pub clip_model: Option<PathBuf>,
    /// Frames folder (default TOUR/frames).
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// Keywords file (default TOUR/keywords.json when it exists).
    #[arg(long)]
    pub keywords: Option<PathBuf>,
    /// closed-set: keep only the final labels the frame's keywords name.
    #[arg(long)]
    pub keep_only_keyword_labels: bool,
    /// closed-set: flip test-time augmentation (average the logits of each frame and its mirror
    /// image; twice the model time).
    #[arg(long)]
    pub flip: bool,
    /// ONNX Runtime threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Also write overlay frames (labels blended at alpha 0.5) to TOUR/overlays/<segmenter>/.
    #[arg(long)]
    pub overlays: bool,
    /// Label table (default: the built-in assets/labels.toml).
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// Folder name under masks/ and overlays/. Default: the paper's role, `csail` for closed-set
    /// and `ovseg` for open-vocab (what `tourlabel run` reads), the segmenter's own name for import.
    #[arg(long)]
    pub name: Option<String>,
}

/// The segmenter choice these arguments name.
pub fn segmenter_choice(args: &SegmentArgs) -> anyhow::Result<SegmenterChoice> {
    let mut choice =
        SegmenterChoice::parse(&args.segmenter, args.model.clone(), args.clip_model.clone())?;
    if let SegmenterKind::ClosedSet {
        keep_only_keyword_labels,
        flip,
        ..
    } = &mut choice.kind
    {
        *keep_only_keyword_labels = args.keep_only_keyword_labels;
        *flip = args.flip;
    }
    choice.threads = args.threads;
    choice.name = args.name.clone();
    Ok(choice)
}

/// Run `tourlabel segment`.
pub fn run(args: &SegmentArgs) -> anyhow::Result<()> {
    let table = match &args.labels {
        Some(p) => LabelTable::load(p)?,
        None => LabelTable::builtin(),
    };
    let frames = args
        .frames
        .clone()
        .unwrap_or_else(|| args.tour.join("frames"));
    if !frames.is_dir() {
        bail!(
            "no frames folder {} (extract frames first, or give --frames DIR)",
            frames.display()
        );
    }
    let keywords = args
        .keywords
        .clone()
        .or_else(|| Some(args.tour.join("keywords.json")).filter(|p| p.exists()));
    let choice = segmenter_choice(args)?;
    let mut segmenter = choice
        .build(&table)
        .with_context(|| format!("segmenter {}", args.segmenter))?;
    let progress = Progress::new();
    let tour = args.tour.clone();
    let overlays = args.overlays;
    let seg = segmenter.as_mut();
    let result = super::watch_progress(&progress, || {
        segment_folder(
            seg,
            &frames,
            keywords.as_deref(),
            &tour,
            &table,
            &progress,
            overlays,
        )
    });
    let summary = result?;
    println!(
        "{}: {} frames segmented, {} unchanged (cached); label maps in {}",
        segmenter.name(),
        summary.segmented,
        summary.skipped,
        tourlabel::segment::masks_dir(&args.tour, segmenter.name()).display()
    );
    Ok(())
}
