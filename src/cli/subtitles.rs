//! `tourlabel subtitles TOUR [--srt FILE]`: pick the tour's subtitle source (explicit file,
//! sidecar beside the video, embedded stream, transcript) and write TOUR/subtitles.srt.

use std::path::PathBuf;

use anyhow::Result;

use crate::tour::{StepOutcome, Tour};

#[derive(Debug, Clone, clap::Args)]
pub struct SubtitlesArgs {
    /// The tour folder.
    pub tour: PathBuf,
    /// Use this .srt or .vtt file (remembered in tour.toml).
    #[arg(long)]
    pub srt: Option<PathBuf>,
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
    let source = tour.find_subtitle_source(None)?;
    let progress = crate::progress::Progress::new();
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
