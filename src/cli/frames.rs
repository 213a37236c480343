//! `tourlabel frames TOUR`: extract (video) or import (images folder) the tour's frames, with a
//! progress bar.

use std::path::PathBuf;

use anyhow::Result;

use tourlabel::progress::Progress;
use tourlabel::tour::{StepOutcome, Tour};

#[derive(Debug, Clone, clap::Args)]
pub struct FramesArgs {
    /// The tour folder (made by `tourlabel new`).
    pub tour: PathBuf,
}

pub fn run(args: &FramesArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let progress = Progress::new();
    let outcome = super::watch_progress(&progress, || tour.run_frames(&progress))?;
    let frames = tour.load_frames()?;
    let first = frames.frames.first().map(|f| f.timestamp).unwrap_or(0.0);
    let last = frames.frames.last().map(|f| f.timestamp).unwrap_or(0.0);
    let verb = match outcome {
        StepOutcome::Ran => "wrote",
        StepOutcome::Skipped => "up to date (inputs unchanged):",
    };
    println!(
        "{verb} {} frames in {} ({first:.3} s .. {last:.3} s), index {}",
        frames.frames.len(),
        tour.frames_dir().display(),
        tour.frames_json().display()
    );
    Ok(())
}
