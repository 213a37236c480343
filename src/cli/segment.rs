//! `tourlabel segment TOUR --segmenter closed-set|open-vocab|import:DIR`: segments the tour's
//! frames (TOUR/frames/*) with their keywords (TOUR/keywords.json) into TOUR/masks/<segmenter>/,
//! showing a progress bar with ETA. A thin layer over `crate::segment`.

use std::path::PathBuf;

use anyhow::{bail, Context};

use crate::labels::LabelTable;
use crate::progress::Progress;
use crate::segment::import::MaskImporter;
use crate::segment::runner::segment_folder;
use crate::segment::Segmenter;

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

/// A segmenter under another name (the cache folder), delegating everything else.
struct Renamed {
    inner: Box<dyn Segmenter>,
    name: String,
}

impl Segmenter for Renamed {
    fn name(&self) -> &str {
        &self.name
    }

    fn settings_hash(&self) -> String {
        self.inner.settings_hash()
    }

    fn segment(
        &mut self,
        frame: &crate::segment::Frame,
        vocabulary: &crate::segment::Vocabulary,
    ) -> Result<crate::segment::Segmentation, crate::segment::SegmentError> {
        self.inner.segment(frame, vocabulary)
    }
}

/// The masks folder name for these arguments (see [`SegmentArgs::name`]).
fn folder_name(args: &SegmentArgs) -> Option<String> {
    args.name.clone().or_else(|| match args.segmenter.as_str() {
        "closed-set" => Some("csail".to_string()),
        "open-vocab" => Some("ovseg".to_string()),
        _ => None,
    })
}

/// Build the segmenter the arguments name.
pub fn make_segmenter(
    args: &SegmentArgs,
    table: &LabelTable,
) -> anyhow::Result<Box<dyn Segmenter>> {
    if let Some(dir) = args.segmenter.strip_prefix("import:") {
        let dir = PathBuf::from(dir);
        return Ok(Box::new(MaskImporter::open(&dir, table).with_context(
            || format!("importing masks from {}", dir.display()),
        )?));
    }
    match args.segmenter.as_str() {
        #[cfg(feature = "onnx")]
        "closed-set" => {
            let Some(model) = &args.model else {
                bail!("--segmenter closed-set needs --model PATH (a description .toml or an .onnx file)")
            };
            let mut s =
                crate::segment::closed_set::ClosedSetSegmenter::load(model, table, args.threads)?;
            if args.keep_only_keyword_labels {
                s.set_keep_only_keyword_labels(true);
            }
            Ok(Box::new(s))
        }
        #[cfg(feature = "onnx")]
        "open-vocab" => {
            let Some(dir) = &args.clip_model else {
                bail!(
                    "--segmenter open-vocab needs --clip-model DIR; {}",
                    crate::segment::open_vocab::HOW_TO_GET_CLIP
                )
            };
            Ok(Box::new(
                crate::segment::open_vocab::OpenVocabSegmenter::load(dir, table, args.threads)?,
            ))
        }
        #[cfg(not(feature = "onnx"))]
        "closed-set" | "open-vocab" => {
            bail!("this tourlabel was built without feature `onnx`; rebuild with --features onnx")
        }
        other => bail!("unknown segmenter {other:?}: use closed-set, open-vocab or import:DIR"),
    }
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
    let mut segmenter = make_segmenter(args, &table)?;
    if let Some(name) = folder_name(args) {
        segmenter = Box::new(Renamed {
            inner: segmenter,
            name,
        });
    }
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
        crate::segment::runner::masks_dir(&args.tour, segmenter.name()).display()
    );
    Ok(())
}
