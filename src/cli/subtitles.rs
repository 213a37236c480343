//! `tourlabel subtitles TOUR [--srt FILE | --subtitle-track N | --subtitle-language LANG]`: pick
//! the tour's subtitle source (explicit file, sidecar beside the video, embedded track,
//! transcript) and write TOUR/subtitles.srt.

use std::path::PathBuf;

use anyhow::Result;

use tourlabel::tour::{StepOutcome, Tour};

#[derive(Debug, Clone, clap::Args)]
pub struct SubtitlesArgs {
    /// The tour folder.
    pub tour: PathBuf,
    /// Use this .srt or .vtt file (remembered in tour.toml).
    #[arg(long)]
    pub srt: Option<PathBuf>,
    /// Read this embedded subtitle track (1-based, as `tourlabel info VIDEO` lists them;
    /// remembered in tour.toml as settings.subtitles.track).
    #[arg(long, conflicts_with_all = ["srt", "subtitle_language"])]
    pub subtitle_track: Option<u32>,
    /// Read subtitles in this language (en, fra, French, ...): a sidecar tagged with it or the
    /// embedded track in it (remembered as settings.subtitles.language).
    #[arg(long, conflicts_with = "srt")]
    pub subtitle_language: Option<String>,
}

pub fn run(args: &SubtitlesArgs) -> Result<()> {
    let mut tour = Tour::open(&args.tour)?;
    if let Some(srt) = &args.srt {
        let abs = std::fs::canonicalize(srt)
            .map_err(|e| anyhow::anyhow!("subtitles {}: {e}", srt.display()))?;
        if tour.config.inputs.subtitles.as_ref() != Some(&abs) {
            tour.config.inputs.subtitles = Some(abs);
            tour.save()?;
        }
    }
    if args.subtitle_track.is_some() || args.subtitle_language.is_some() {
        // Check the choice on a copy first, so that one that matches nothing is not saved.
        let mut chosen = tour.clone();
        chosen.config.settings.subtitles.track = args.subtitle_track;
        chosen.config.settings.subtitles.language = args.subtitle_language.clone();
        chosen.find_subtitle_source(None)?;
        if chosen.config != tour.config {
            chosen.save()?;
        }
        tour = chosen;
    }
    let source = tour.find_subtitle_source(None)?;
    let progress = tourlabel::progress::Progress::new();
    let outcome = super::watch_progress(&progress, || tour.run_subtitles(None, &progress))?;
    let cues = tour.load_cues()?;
    let verb = match outcome {
        StepOutcome::Ran => "wrote",
        StepOutcome::Skipped => "up to date (inputs unchanged):",
    };
    println!(
        "{verb} {} cues from {} to {}",
        cues.len(),
        source.describe(),
        tour.subtitles_srt().display()
    );
    Ok(())
}
