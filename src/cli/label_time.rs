//! `tourlabel label-time GT.ply`: the scripted annotator's time-to-label on a labelled cloud for
//! three toolsets (brush only, rectangle/polygon only, every tool from a prediction), as a table
//! (Markdown) and a curve (CSV; `scripts/plot_label_time.py` draws the PNG).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use super::eval::MappingArg;
use crate::annotate::annotator::{
    run_annotator, ActionCosts, AnnotatorInput, AnnotatorSettings, AnnotatorStep, Toolset,
};
use crate::annotate::planes::{detect_planes, PlaneSettings};
use crate::annotate::superpoints::{cache, SuperpointSettings};
use crate::labels::{LabelTable, UNLABELED};
use crate::progress::Progress;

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
    #[arg(long)]
    pub prediction: Option<PathBuf>,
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
    let mut cloud = crate::io::ply::read_ply_path(&args.ground_truth)?;
    let mut gt = cloud.labels.take().with_context(|| {
        format!(
            "{} has no label property to use as ground truth",
            args.ground_truth.display()
        )
    })?;
    let mapping = args
        .gt_mapping
        .resolve(&args.ground_truth, &gt, &table, "--gt-mapping")?;
    gt = crate::io::cloud::LabelMapper::new(mapping, table.clone(), None)?
        .for_file(&args.ground_truth)?
        .to_final(&gt, &args.ground_truth)?;
    let prediction = match &args.prediction {
        Some(p) => {
            let pred = crate::io::ply::read_ply_path(p)?;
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
        None => None,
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
            steps.len(),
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
        let mut csv = String::from("toolset,action,seconds,accuracy\n");
        for (toolset, steps) in &runs {
            for s in steps {
                // Toolset names hold commas: quoted fields.
                let _ = writeln!(
                    csv,
                    "\"{}\",\"{}\",{:.2},{:.5}",
                    toolset.name(),
                    s.action,
                    s.seconds,
                    s.accuracy
                );
            }
        }
        std::fs::write(out.join("label_time.csv"), csv)?;
        println!("wrote {}/label_time.md and label_time.csv", out.display());
    }
    Ok(())
}

/// The table: actions, simulated minutes, accuracy reached, and the mix of actions.
fn markdown(name: &str, target: f64, runs: &[(Toolset, Vec<AnnotatorStep>)]) -> String {
    let c = ActionCosts::default();
    let mut md = format!(
        "time to label {name} to {:.0}% (costs: click {} s, brush stroke {} s, rectangle {} s, polygon {} s, plane {} s, accept {} s, label change {} s, camera move {} s)\n\n",
        100.0 * target,
        c.click, c.brush, c.rect, c.polygon, c.plane, c.accept, c.label_change, c.camera
    );
    md += "| toolset | actions | simulated minutes | accuracy reached | actions used |\n|---|---|---|---|---|\n";
    for (toolset, steps) in runs {
        let mut mix = std::collections::BTreeMap::<&str, usize>::new();
        for s in steps {
            *mix.entry(s.action).or_default() += 1;
        }
        let mix: Vec<String> = mix.iter().map(|(a, n)| format!("{n} {a}")).collect();
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {:.1}% | {} |",
            toolset.name(),
            steps.len(),
            steps.last().map_or(0.0, |s| s.seconds / 60.0),
            100.0 * steps.last().map_or(0.0, |s| s.accuracy),
            mix.join(", ")
        );
    }
    md
}

/// The axis along which the cloud is thinnest (a room's up), as a unit vector.
fn thinnest_axis(positions: &[[f32; 3]]) -> [f32; 3] {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let extent = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    let k = (0..3)
        .min_by(|&a, &b| extent[a].total_cmp(&extent[b]))
        .unwrap_or(2);
    let mut up = [0.0; 3];
    up[k] = 1.0;
    up
}
