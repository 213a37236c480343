//! Evaluation benchmarks: paper-mode IoU on 1M vs 1M points (the data is also written to
//! target/bench-eval/ for scripts/bench_eval.py, the scipy cKDTree version of the same procedure),
//! the incremental confusion update for 100k changed points, and a full standard IoU for scale.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tourlabel::eval::{
    paper_iou, standard_iou, IncrementalConfusion, LabelChange, PaperCloud, PaperConfig,
};
use tourlabel::labels::LabelTable;

const N: usize = 1_000_000;

/// Ground truth: 1M points in a 10 x 8 x 3 m room, labelled by 1 m floor cell; prediction: each
/// point jittered by up to 8e-5 per axis (so some pairs fall outside r = 1e-4), 20% of labels
/// changed, 5% of colours washed out toward white (failing the cosine test).
fn clouds(table: &LabelTable) -> (PaperCloud, PaperCloud) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let max = table.max_id();
    let mut gt = PaperCloud::default();
    let mut pred = PaperCloud::default();
    for _ in 0..N {
        let p = [
            rng.random_range(0.0..10.0f32),
            rng.random_range(0.0..8.0f32),
            rng.random_range(0.0..3.0f32),
        ];
        let cell = (p[0] as u32) * 7 + (p[1] as u32) * 3;
        let label = cell % (max + 1);
        gt.positions.push(p);
        gt.labels.push(label);
        gt.colors.push(table.color(label));
        let j = 8e-5f32;
        let q = p.map(|x| x + rng.random_range(-j..j));
        let pl = if rng.random_bool(0.2) {
            rng.random_range(0..=max)
        } else {
            label
        };
        let mut colour = table.color(pl);
        if rng.random_bool(0.05) {
            colour = colour.map(|c| ((u16::from(c) + 255) / 2) as u8);
        }
        pred.positions.push(q);
        pred.labels.push(pl);
        pred.colors.push(colour);
    }
    (gt, pred)
}

fn bytes_of_f32(v: &[[f32; 3]]) -> Vec<u8> {
    v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect()
}

/// Write both clouds and our counts for scripts/bench_eval.py.
fn write_for_python(
    gt: &PaperCloud,
    pred: &PaperCloud,
    table: &LabelTable,
) -> std::io::Result<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-eval");
    std::fs::create_dir_all(&dir)?;
    for (name, c) in [("gt", gt), ("pred", pred)] {
        std::fs::write(
            dir.join(format!("{name}_positions.f32")),
            bytes_of_f32(&c.positions),
        )?;
        std::fs::write(
            dir.join(format!("{name}_colors.u8")),
            c.colors.iter().flatten().copied().collect::<Vec<u8>>(),
        )?;
        std::fs::write(
            dir.join(format!("{name}_labels.u32")),
            c.labels
                .iter()
                .flat_map(|l| l.to_le_bytes())
                .collect::<Vec<u8>>(),
        )?;
    }
    let scores =
        paper_iou(gt, pred, &PaperConfig::default(), table).map_err(std::io::Error::other)?;
    let json = serde_json::json!({
        "radius": tourlabel::eval::PAPER_PROXIMITY,
        "min_cosine": tourlabel::eval::PAPER_MIN_COSINE,
        "num_labels": table.max_id() + 1,
        "classes": scores.classes,
        "miou": scores.miou,
    });
    std::fs::write(
        dir.join("rust_scores.json"),
        serde_json::to_string_pretty(&json).map_err(std::io::Error::other)?,
    )?;
    Ok(dir)
}

fn bench_paper(c: &mut Criterion) {
    let table = LabelTable::builtin();
    let (gt, pred) = clouds(&table);
    match write_for_python(&gt, &pred, &table) {
        Ok(dir) => eprintln!(
            "paper-mode data for scripts/bench_eval.py written to {}",
            dir.display()
        ),
        Err(e) => eprintln!("could not write the data for scripts/bench_eval.py: {e}"),
    }
    let mut g = c.benchmark_group("eval");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_secs(2));
    g.bench_function("paper_iou_1M_vs_1M", |b| {
        b.iter(|| black_box(paper_iou(&gt, &pred, &PaperConfig::default(), &table).map(|s| s.miou)))
    });
    g.bench_function("standard_iou_1M", |b| {
        b.iter(|| black_box(standard_iou(&gt.labels, &pred.labels, &table).map(|s| s.miou)))
    });

    // 100k changed ground-truth points of a 1M-point labelling (a big paint stroke).
    let n = table.max_id() as usize + 1;
    let inc = IncrementalConfusion::new(gt.labels.clone(), pred.labels.clone(), n).ok();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut seen = vec![false; N];
    let mut changes = Vec::with_capacity(100_000);
    while changes.len() < 100_000 {
        let point = rng.random_range(0..N);
        if !std::mem::replace(&mut seen[point], true) {
            changes.push(LabelChange {
                point,
                old: gt.labels[point],
                new: rng.random_range(0..n as u32),
            });
        }
    }
    if let Some(inc) = inc {
        g.bench_function("incremental_100k_changes", |b| {
            b.iter_batched_ref(
                || inc.clone(),
                |inc| black_box(inc.apply_gt_changes(&changes).is_ok()),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench_paper);
criterion_main!(benches);
