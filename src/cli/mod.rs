//! The command line: a clap tree whose subcommands are thin layers over the core, one file
//! per subcommand. Every GUI action that computes something has a twin here.

pub mod convert;
pub mod dense;
pub mod eval;
pub mod export_labels;
pub mod frames;
pub mod ground_truth;
pub mod info;
pub mod keywords;
pub mod label_time;
pub mod new;
pub mod posed;
pub mod reconstruct;
#[cfg(feature = "render")]
pub mod render;
pub mod run;
pub mod segment;
pub mod setup;
pub mod subtitles;
pub mod superpoints;
pub mod synth;
#[cfg(feature = "speech")]
pub mod transcribe;
#[cfg(feature = "gui")]
pub mod view;

use clap::{Parser, Subcommand};

/// House-tour videos to semantically labelled 3D point clouds.
#[derive(Debug, Parser)]
#[command(name = "tourlabel", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Counts, bounding box and label histogram of a COLMAP model folder or a cloud file.
    Info(info::InfoArgs),
    /// Convert COLMAP bin <-> txt, and any cloud (COLMAP, PLY, LAS/LAZ, PCD) to a cloud file.
    Convert(convert::ConvertArgs),
    /// Write labels (a painting sidecar, label file or labelled cloud) into a cloud file's own
    /// points: LAS/LAZ classification or PCD label, every other field kept.
    ExportLabels(export_labels::ExportLabelsArgs),
    /// Write a synthetic furnished room: COLMAP model, ground-truth PLY and label maps.
    Synth(synth::SynthArgs),
    /// Score a labelled cloud against ground truth (standard or paper IoU), or a tour's Table 1.
    Eval(eval::EvalArgs),
    /// Time-to-label with a scripted annotator: brush only, shapes only, all tools from a prediction.
    LabelTime(label_time::LabelTimeArgs),
    /// Superpoints (and planes) of a cloud for the segment tool, cached beside it.
    Superpoints(superpoints::SuperpointsArgs),
    /// Make a tour folder from a video or a folder of frames.
    New(new::NewArgs),
    /// A COLMAP model (and an oracle narration) from posed RGB-D frames: the points of a given
    /// cloud, or without one the frames' depth fused into a dense cloud.
    Posed(posed::PosedArgs),
    /// Ground truth on the tour's own points: align its COLMAP cameras to true poses (Sim(3)),
    /// then each point takes its nearest ground-truth point's label (labels/ground_truth.ply).
    GroundTruth(ground_truth::GroundTruthArgs),
    /// Extract the tour's frames (ffmpeg) with their timestamps.
    Frames(frames::FramesArgs),
    /// Read the tour's subtitles: a sidecar .srt/.vtt, an embedded stream, or a transcript.
    Subtitles(subtitles::SubtitlesArgs),
    /// Speech to subtitles with Whisper: writes TOUR/transcript.srt from the tour's audio.
    #[cfg(feature = "speech")]
    Transcribe(transcribe::TranscribeArgs),
    /// Nouns of every cue mapped to ADE20K classes and final labels, per cue and per frame.
    Keywords(keywords::KeywordsArgs),
    /// 2D segmentation of every frame: closed-set ADE20K, open-vocabulary CLIP, or imported masks.
    Segment(segment::SegmentArgs),
    /// Run COLMAP on the tour's original or overlay frames.
    Reconstruct(reconstruct::ReconstructArgs),
    /// A dense cloud for the tour in TOUR/dense/<source>/: depth fusion of posed RGB-D frames, or
    /// multi-view stereo on the tour's COLMAP model.
    Dense(dense::DenseArgs),
    /// Run the paper's methods end to end, reusing what is cached.
    Run(run::RunArgs),
    /// Render a cloud or COLMAP model offscreen to a PNG (no window or display needed).
    #[cfg(feature = "render")]
    Render(render::RenderArgs),
    /// Open PLY, LAS/LAZ and PCD files and COLMAP model folders in the viewer.
    #[cfg(feature = "gui")]
    View(view::ViewArgs),
    /// Fetch run-time pieces into the per-user cache (ONNX Runtime, Whisper models).
    Setup(setup::SetupArgs),
}

/// Run one subcommand.
pub fn run(command: &Command) -> anyhow::Result<()> {
    match command {
        Command::Info(a) => info::run(a),
        Command::Convert(a) => convert::run(a),
        Command::ExportLabels(a) => export_labels::run(a),
        Command::Synth(a) => synth::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Superpoints(a) => superpoints::run(a),
        Command::LabelTime(a) => label_time::run(a),
        Command::New(a) => new::run(a),
        Command::Posed(a) => posed::run(a),
        Command::GroundTruth(a) => ground_truth::run(a),
        Command::Frames(a) => frames::run(a),
        Command::Subtitles(a) => subtitles::run(a),
        #[cfg(feature = "speech")]
        Command::Transcribe(a) => transcribe::run(a),
        Command::Keywords(a) => keywords::run(a),
        Command::Segment(a) => segment::run(a),
        Command::Reconstruct(a) => reconstruct::run(a),
        Command::Dense(a) => dense::run(a),
        Command::Run(a) => run::run(a),
        #[cfg(feature = "render")]
        Command::Render(a) => render::run(a),
        #[cfg(feature = "gui")]
        Command::View(a) => view::run(a),
        Command::Setup(a) => setup::run(a),
    }
}

/// One line for an error and its causes, skipping causes the message already quotes.
pub fn error_chain(error: &anyhow::Error) -> String {
    let mut text = error.to_string();
    for cause in error.chain().skip(1) {
        let c = cause.to_string();
        if !text.contains(&c) {
            text.push_str(": ");
            text.push_str(&c);
        }
    }
    text
}

/// Run `work` with a fresh [`Progress`] shown as a bar (see [`watch_progress`]).
pub(crate) fn with_progress_bar<T: Send>(
    work: impl FnOnce(&tourlabel::progress::Progress) -> T + Send,
) -> T {
    let progress = tourlabel::progress::Progress::new();
    watch_progress(&progress, || work(&progress))
}

/// A bar for long CLI work, driven by a core `Progress` from another thread.
pub(crate) fn watch_progress<T: Send>(
    progress: &tourlabel::progress::Progress,
    work: impl FnOnce() -> T + Send,
) -> T {
    use indicatif::{ProgressBar, ProgressStyle};
    let bar = ProgressBar::new(1000);
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} {msg:32} [{bar:30}] {percent:>3}% eta {eta}")
    {
        bar.set_style(style);
    }
    std::thread::scope(|s| {
        let handle = s.spawn(work);
        while !handle.is_finished() {
            bar.set_message(progress.stage_text());
            bar.set_position((progress.fraction() * 1000.0) as u64);
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        bar.finish_and_clear();
        match handle.join() {
            Ok(v) => v,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}
