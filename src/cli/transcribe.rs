//! `tourlabel transcribe TOUR [--model base|tiny.en|PATH] [--language xx]`: Whisper speech to
//! text on the tour's video, written as TOUR/transcript.srt for the subtitles step.

use std::path::PathBuf;

use anyhow::Result;

use tourlabel::speech::{self, TranscribeOptions};
use tourlabel::tour::Tour;

#[derive(Debug, Clone, clap::Args)]
pub struct TranscribeArgs {
    /// The tour folder.
    pub tour: PathBuf,
    /// Model: `base` (multilingual), `tiny.en` (installed with `tourlabel setup whisper`) or
    /// the path of a CTranslate2 Whisper model folder.
    #[arg(long, default_value = "base")]
    pub model: String,
    /// Spoken language code (en, de, fr, ...); detected from the first 30 s when not given.
    #[arg(long)]
    pub language: Option<String>,
}

pub fn run(args: &TranscribeArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let options = TranscribeOptions {
        model: args.model.clone(),
        language: args.language.clone(),
    };
    let started = std::time::Instant::now();
    let transcript = super::with_progress_bar(|p| speech::transcribe_tour(&tour, &options, p))?;
    let seconds = started.elapsed().as_secs_f64();
    for s in &transcript.segments {
        println!("[{:8.2} -> {:8.2}] {}", s.start, s.end, s.text);
    }
    if transcript.segments.is_empty() {
        println!(
            "no speech found in {:.1} s of audio",
            transcript.audio_seconds
        );
    } else {
        println!(
            "wrote {} segments ({}) to {}",
            transcript.segments.len(),
            transcript.language.as_deref().unwrap_or("en"),
            tour.transcript_srt().display()
        );
    }
    println!(
        "{:.1} s of audio in {seconds:.1} s (real-time factor {:.2})",
        transcript.audio_seconds,
        seconds / transcript.audio_seconds.max(1e-9)
    );
    Ok(())
}
