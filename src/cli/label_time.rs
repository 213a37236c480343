//! `tourlabel label-time GT.ply`: the scripted annotator's time-to-label on a labelled cloud for
//! three toolsets (brush only, rectangle/polygon only, every tool from a prediction), as a table
//! (Markdown) and every step (CSV; `scripts/bench_label_time` runs it on the benchmark clouds
//! and `scripts/plot_label_time.py` draws the curve).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use super::eval::MappingArg;
use tourlabel::annotate::annotator::{
    blob_prediction, run_annotator, thinnest_axis, ActionCosts, AnnotatorInput, AnnotatorSettings,
    AnnotatorStep, Toolset, CAMERA_MOVE, ZOOM_IN,
};
use tourlabel::annotate::planes::{detect_planes, PlaneSettings};
use tourlabel::annotate::superpoints::{cache, SuperpointSettings};
use tourlabel::labels::{LabelTable, UNLABELED};
use tourlabel::progress::Progress;

#[derive(Debug, clap::Args)]
pub struct LabelTimeArgs {
    /// The ground-truth cloud (a PLY with a label property).
    pub ground_truth: PathBuf,
    /// How to read its labels: final ids, or NYU40 ids (ScanNet; unannotated points are not
    /// scored, wall / floor / ceiling ... are background).
    #[arg(long, value_enum, default_value_t = MappingArg::Auto)]
    pub gt_mapping: MappingArg,
    /// A method's prediction on the same points (a PLY with a label property, same order), for
    /// accept-prediction. Without it the "all tools" run starts with no prediction to accept.
    #[arg(long, conflicts_with = "noisy_prediction")]
    pub prediction: Option<PathBuf>,
    /// No method's prediction: a stand-in made from the ground truth by relabelling this share
    /// of the points in 0.1-0.4 m blobs (see `annotate::annotator::blob_prediction`).
    #[arg(long, value_name = "SHARE")]
    pub noisy_prediction: Option<f64>,
    /// Seed of --noisy-prediction.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Stop each run at this accuracy.
    #[arg(long, default_value_t = 0.95)]
    pub target: f64,
    /// Write label_time.md and label_time.csv here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Only these toolsets (brush, shapes, all); default all three.
    #[arg(long, value_delimiter = ',')]
    pub toolsets: Vec<String>,
}

pub fn run(args: &LabelTimeArgs) -> anyhow::Result<()> {
    let table = LabelTable::builtin();
    let mut cloud = tourlabel::io::ply::read_ply_path(&args.ground_truth)?;
    let mut gt = cloud.labels.take().with_context(|| {
        format!(
            "{} has no label property to use as ground truth",
            args.ground_truth.display()
        )
    })?;
    let mapping = args
        .gt_mapping
        .resolve(&args.ground_truth, &gt, &table, "--gt-mapping")?;
    gt = tourlabel::io::label_meaning::LabelMapper::new(mapping, table.clone(), None)?
        .for_file(&args.ground_truth)?
        .to_final(&gt, &args.ground_truth)?;
    let prediction = match &args.prediction {
        Some(p) => {
            let pred = tourlabel::io::ply::read_ply_path(p)?;
            let labels = pred
                .labels
                .with_context(|| format!("{} has no label property", p.display()))?;
            anyhow::ensure!(
                labels.len() == gt.len(),
                "{} has {} points, the ground truth {}: the prediction must be on the same points",
                p.display(),
                labels.len(),
                gt.len()
            );
            Some(labels)
        }
        None => args.noisy_prediction.map(|share| {
            let pred = blob_prediction(&cloud.positions, &gt, Some(UNLABELED), share, args.seed);
            let wrong = pred.iter().zip(&gt).filter(|(p, g)| p != g).count();
            println!(
                "stand-in prediction: the ground truth with {:.1}% of the points relabelled in blobs (seed {})",
                100.0 * wrong as f64 / gt.len().max(1) as f64,
                args.seed
            );
            pred
        }),
    };
    let progress = Progress::new();
    let t = Instant::now();
    let colors: &[[u8; 3]] = if cloud.colors.len() == cloud.len() {
        &cloud.colors
    } else {
        &[]
    };
    let (superpoints, _) = cache::load_or_compute(
        &args.ground_truth,
        &cloud.positions,
        colors,
        &SuperpointSettings::default(),
        &progress,
    )?;
    let up = thinnest_axis(&cloud.positions);
    let planes = detect_planes(&cloud.positions, up, &PlaneSettings::default(), &progress)?;
    println!(
        "{} points, {} superpoints, {} planes ({:.1} s)",
        cloud.len(),
        superpoints.segment_count(0),
        planes.len(),
        t.elapsed().as_secs_f64()
    );
    let input = AnnotatorInput {
        positions: &cloud.positions,
        ground_truth: &gt,
        ignore: Some(UNLABELED),
        prediction: prediction.as_deref(),
        superpoints: Some(&superpoints),
        planes: &planes,
    };
    let wanted = |t: &str| args.toolsets.is_empty() || args.toolsets.iter().any(|w| w == t);
    let mut runs: Vec<(Toolset, Vec<AnnotatorStep>)> = Vec::new();
    for (key, toolset) in [
        ("brush", Toolset::Brush),
        ("shapes", Toolset::Shapes),
        ("all", Toolset::All),
    ] {
        if !wanted(key) {
            continue;
        }
        let t = Instant::now();
        let settings = AnnotatorSettings {
            toolset,
            target_accuracy: args.target,
            ..AnnotatorSettings::default()
        };
        let steps = run_annotator(&input, &settings);
        println!(
            "{}: {} actions, {:.1} simulated minutes, accuracy {:.1}% ({:.1} s to simulate)",
            toolset.name(),
            steps.iter().filter(|s| s.paints()).count(),
            steps.last().map_or(0.0, |s| s.seconds / 60.0),
            100.0 * steps.last().map_or(0.0, |s| s.accuracy),
            t.elapsed().as_secs_f64()
        );
        runs.push((toolset, steps));
    }
    let md = markdown(&args.ground_truth.display().to_string(), args.target, &runs);
    print!("{md}");
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        std::fs::write(out.join("label_time.md"), &md)?;
        let mut csv = String::from(CSV_HEADER);
        csv.push('\n');
        for (toolset, steps) in &runs {
            for s in steps {
                // Toolset names hold commas: quoted fields.
                let _ = writeln!(
                    csv,
                    "\"{}\",\"{}\",{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.5}",
                    toolset.name(),
                    s.action,
                    s.view,
                    s.label,
                    s.seen_gain,
                    s.gain,
                    s.cost.action,
                    s.cost.label_pick,
                    s.cost.brush_resize,
                    s.cost.camera,
                    s.cost.hide,
                    s.seconds,
                    s.accuracy
                );
            }
        }
        std::fs::write(out.join("label_time.csv"), csv)?;
        let summary = serde_json::json!({
            "cloud": args.ground_truth.display().to_string(),
            "points": cloud.len(),
            "scored_points": gt.iter().filter(|&&g| g != UNLABELED).count(),
            "prediction": match (&args.prediction, args.noisy_prediction) {
                (Some(p), _) => format!("file {}", p.display()),
                (None, Some(share)) => format!("stand-in: ground truth with {share} of the points relabelled in blobs (seed {})", args.seed),
                (None, None) => "none".to_string(),
            },
            "target": args.target,
            "costs": ActionCosts::default().describe(),
            "runs": runs.iter().map(|(toolset, steps)| summary_of(*toolset, steps)).collect::<Vec<_>>(),
        });
        std::fs::write(
            out.join("label_time.json"),
            serde_json::to_string_pretty(&summary)?,
        )?;
        println!(
            "wrote {}/label_time.md, label_time.csv and label_time.json",
            out.display()
        );
    }
    Ok(())
}

/// Simulated minutes until the accuracy first reaches `accuracy` (None if it never does).
pub fn minutes_to(steps: &[AnnotatorStep], accuracy: f64) -> Option<f64> {
    steps
        .iter()
        .find(|s| s.accuracy >= accuracy)
        .map(|s| s.seconds / 60.0)
}

/// One run's figures for label_time.json.
fn summary_of(toolset: Toolset, steps: &[AnnotatorStep]) -> serde_json::Value {
    let count = |a: &str| steps.iter().filter(|s| s.action == a).count();
    let mut mix = std::collections::BTreeMap::<&str, usize>::new();
    for s in steps {
        *mix.entry(s.action).or_default() += 1;
    }
    serde_json::json!({
        "toolset": toolset.name(),
        "actions": steps.iter().filter(|s| s.paints()).count(),
        "camera_moves": count(CAMERA_MOVE),
        "zooms": count(ZOOM_IN),
        "minutes": steps.last().map_or(0.0, |s| s.seconds / 60.0),
        "accuracy": steps.last().map_or(0.0, |s| s.accuracy),
        "minutes_to_80": minutes_to(steps, 0.80),
        "minutes_to_90": minutes_to(steps, 0.90),
        "minutes_to_95": minutes_to(steps, 0.95),
        "steps": mix,
    })
}

/// The columns of label_time.csv, one row per step (costs in seconds, by part).
pub const CSV_HEADER: &str = "toolset,action,view,label,seen_gain,gain,action_s,label_pick_s,brush_resize_s,camera_s,hide_s,seconds,accuracy";

/// The table: actions, simulated minutes, accuracy reached, and the mix of steps.
fn markdown(name: &str, target: f64, runs: &[(Toolset, Vec<AnnotatorStep>)]) -> String {
    let mut md = format!(
        "time to label {name} to {:.0}% (costs: {})\n\n",
        100.0 * target,
        ActionCosts::default().describe()
    );
    md += "| toolset | actions | simulated minutes | accuracy reached | minutes to 80 / 90 / 95% | steps |\n|---|---|---|---|---|---|\n";
    for (toolset, steps) in runs {
        let mut mix = std::collections::BTreeMap::<&str, usize>::new();
        for s in steps {
            *mix.entry(s.action).or_default() += 1;
        }
        let mix: Vec<String> = mix.iter().map(|(a, n)| format!("{n} {a}")).collect();
        let to = |a: f64| minutes_to(steps, a).map_or("-".to_string(), |m| format!("{m:.1}"));
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {:.1}% | {} / {} / {} | {} |",
            toolset.name(),
            steps.iter().filter(|s| s.paints()).count(),
            steps.last().map_or(0.0, |s| s.seconds / 60.0),
            100.0 * steps.last().map_or(0.0, |s| s.accuracy),
            to(0.80),
            to(0.90),
            to(0.95),
            mix.join(", ")
        );
    }
    md
}
