//! `tourlabel new VIDEO_OR_FRAMES_DIR --out TOUR`: make a tour folder (tour.toml with inputs and
//! settings). It runs no step; `frames`, `subtitles` and `keywords` do.

use std::path::PathBuf;

use anyhow::Result;

use tourlabel::tour::{Tour, TourSettings};

#[derive(Debug, Clone, clap::Args)]
pub struct NewArgs {
    /// A video file, or a folder of images (frames in file-name order).
    pub input: PathBuf,
    /// The tour folder to make (new or empty; an existing tour gets its inputs replaced).
    #[arg(long)]
    pub out: PathBuf,
    /// Frames per second to extract (video), or the rate the images were taken at (folder).
    #[arg(long, conflicts_with = "every")]
    pub fps: Option<f64>,
    /// Take every k-th frame instead (of the video, or of the folder's images).
    #[arg(long)]
    pub every: Option<u32>,
    /// With a frames folder and --every: the folder's frame rate for timestamps (default 1).
    #[arg(long)]
    pub input_fps: Option<f64>,
    /// Longer side of the extracted frames in pixels (never upscaled).
    #[arg(long, default_value_t = 1000)]
    pub max_side: u32,
    /// A subtitle file (.srt or .vtt) for the tour.
    #[arg(long)]
    pub srt: Option<PathBuf>,
    /// Read this embedded subtitle track (1-based among the video's subtitle tracks, as
    /// `tourlabel info VIDEO` lists them).
    #[arg(long, conflicts_with_all = ["srt", "subtitle_language"])]
    pub subtitle_track: Option<u32>,
    /// Read subtitles in this language (en, eng, fr, fra, French, ...): a sidecar tagged with it
    /// (`house.fr.srt`) or the embedded track in it. Default: an untagged sidecar, else the first
    /// English track, else the track marked default, else the first text track.
    #[arg(long, conflicts_with = "srt")]
    pub subtitle_language: Option<String>,
    /// An existing COLMAP model folder to use instead of reconstructing.
    #[arg(long)]
    pub colmap: Option<PathBuf>,
    /// Half-width in seconds of the window in which a cue counts for a frame.
    #[arg(long)]
    pub cue_window: Option<f64>,
}

pub fn run(args: &NewArgs) -> Result<()> {
    let mut settings = TourSettings::default();
    if let Some(f) = args.fps.or(args.input_fps) {
        settings.frames.fps = f;
    }
    settings.frames.every = args.every;
    settings.frames.max_side = args.max_side;
    if let Some(w) = args.cue_window {
        settings.subtitles.cue_window_s = w;
    }
    settings.subtitles.track = args.subtitle_track;
    settings.subtitles.language = args.subtitle_language.clone();
    let mut tour = Tour::create_with(&args.input, &args.out, settings)?;
    let abs =
        |p: &PathBuf| std::fs::canonicalize(p).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()));
    if let Some(srt) = &args.srt {
        tour.config.inputs.subtitles = Some(abs(srt)?);
    }
    if let Some(model) = &args.colmap {
        tour.config.inputs.colmap_model = Some(abs(model)?);
    }
    tour.save()?;
    println!(
        "made tour {} (settings in {})",
        tour.dir().display(),
        tour.toml_path().display()
    );
    if let Some(video) = &tour.config.inputs.video {
        match tourlabel::video::Ffmpeg::locate().and_then(|t| tourlabel::video::probe(&t, video)) {
            Ok(info) => super::info::print_video(&info),
            Err(e) => println!("  (cannot probe the video yet: {e})"),
        }
    }
    // Say which subtitles the subtitles step will read; a track or language asked for that
    // does not exist is an error now rather than at that step.
    match tour.find_subtitle_source(None) {
        Ok(source) => println!("subtitles: {}", source.describe()),
        Err(e @ tourlabel::tour::TourError::NoSuchSubtitles { .. }) => return Err(e.into()),
        Err(e) => println!("subtitles: none yet ({e})"),
    }
    println!(
        "next: tourlabel frames {0} && tourlabel subtitles {0} && tourlabel keywords {0}",
        tour.dir().display()
    );
    Ok(())
}
