//! `tourlabel frames TOUR`: extract (video) or import (images folder) the tour's frames, with a
//! progress bar. Also holds the progress-bar helper the other tour subcommands share.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;

use crate::progress::Progress;
use crate::tour::{StepOutcome, Tour};

#[derive(Debug, Clone, clap::Args)]
pub struct FramesArgs {
    /// The tour folder (made by `tourlabel new`).
    pub tour: PathBuf,
}

pub fn run(args: &FramesArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let outcome = with_progress_bar(|p| tour.run_frames(p))?;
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

/// Run `work` on this thread while another draws its [`Progress`] as an indicatif bar (on
/// stderr; hidden when stderr is not a terminal).
pub fn with_progress_bar<T: Send>(work: impl FnOnce(&Progress) -> T + Send) -> T {
    let progress = Progress::new();
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:24} [{bar:40}] {percent:>3}% {elapsed_precise}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let done = std::sync::atomic::AtomicBool::new(false);
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                bar.set_message(progress.stage_text());
                bar.set_position((progress.fraction() * 1000.0) as u64);
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        let r = work(&progress);
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        r
    });
    bar.finish_and_clear();
    result
}
