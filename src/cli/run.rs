//! `tourlabel run TOUR --method csail-colmap|csail-bp|ovseg-colmap|ovseg-bp|all`: the paper's
//! method combinations on a tour, each into TOUR/results/<method>/ (PLY, label list, summary).
//! Reconstructions are cached; segmentation (masks/, overlays/) must have been run.

use std::path::PathBuf;

use anyhow::Result;

use crate::backproject::BackprojectSettings;
use crate::classify::ColorClassifier;
use crate::methods::steps::{run_method_in_tour, tour_colmap_settings, FilterMode, RunOptions};
use crate::methods::Method;
use crate::tour::Tour;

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
    /// Votes a point's winning label needs (else the point stays unlabeled).
    #[arg(long, default_value_t = 1)]
    pub min_votes: u32,
    /// Treat unlabeled pixels as no information instead of a vote for unlabeled.
    #[arg(long)]
    pub ignore_unlabeled: bool,
    /// Colour classifier of the "-colmap" methods: `cosine` (the paper) or `lab` (CIELAB nearest
    /// expected overlay colour with a chroma threshold).
    #[arg(long, default_value = "cosine", value_parser = parse_classifier)]
    pub classifier: ColorClassifier,
    #[command(flatten)]
    pub colmap: super::reconstruct::ColmapArgs,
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
        "lab" => Ok(ColorClassifier::default()),
        other => Err(format!("{other:?}: expected cosine or lab")),
    }
}

pub fn run(args: &RunArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let methods = Method::parse_list(&args.method)?;
    let options = RunOptions {
        filter: args.filter,
        backproject: BackprojectSettings {
            min_votes: args.min_votes,
            count_unlabeled: !args.ignore_unlabeled,
        },
        classifier: args.classifier,
        colmap: args.colmap.apply(tour_colmap_settings(&tour)?),
    };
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
