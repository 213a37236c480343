//! Real data end to end: the first 20 posed frames of ScanNet scene0000_00 (../shared) made into
//! a tour the way a user with known poses would (`tourlabel posed` + `new --colmap`), segmented by
//! the real ADE20K model, back-projected with the **default** settings (per-frame subtitle filter
//! included) and scored against ScanNet's ground truth. The CI subset of
//! scripts/bench_scannet.py, with floors on what it must reach.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use tourlabel::eval::{standard_iou_rules, IouRules};
use tourlabel::labels::LabelTable;

const FRAMES: &str = "20";

fn tourlabel(args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args(args)
        .output()
        .expect("run tourlabel");
    assert!(
        out.status.success(),
        "tourlabel {:?} failed:\n{}\n{}",
        args,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn os<P: AsRef<std::ffi::OsStr> + ?Sized>(p: &P) -> &std::ffi::OsStr {
    p.as_ref()
}

/// The tour of the first 20 frames, segmented once (shared by the tests of this file).
fn tour() -> PathBuf {
    static TOUR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    TOUR.get_or_init(|| {
        common::segment::use_test_onnxruntime();
        let posed = common::shared("data/scannet-scene0000_00/posed");
        let gt = common::shared("data/scannet-scene0000_00/scene0000_00_nyu40.ply");
        let model = common::shared("models/ade20k-deeplabv3-mnv2/model.onnx");
        let dir = common::fixture_dir("scannet-real");
        let (sparse, srt, tour) = (
            dir.join("model"),
            dir.join("narration.srt"),
            dir.join("tour"),
        );
        let _ = std::fs::remove_dir_all(&tour);
        tourlabel(&[
            os("posed"),
            os(&posed),
            os("--cloud"),
            os(&gt),
            os("--out"),
            os(&sparse),
            os("--srt"),
            os(&srt),
            os("--first"),
            os(FRAMES),
        ]);
        tourlabel(&[
            os("new"),
            os(&posed),
            os("--colmap"),
            os(&sparse),
            os("--srt"),
            os(&srt),
            os("--out"),
            os(&tour),
        ]);
        // Segments the 20 frames (the model's own images) with the real ADE20K model, then runs
        // the default back-projection.
        tourlabel(&[
            os("run"),
            os(&tour),
            os("--method"),
            os("csail-bp"),
            os("--model"),
            os(&model),
        ]);
        tour
    })
    .clone()
}

fn ground_truth(table: &LabelTable) -> Vec<u32> {
    let gt = common::shared("data/scannet-scene0000_00/scene0000_00_nyu40.ply");
    let cloud = tourlabel::io::ply::read_ply_path(&gt).unwrap();
    cloud
        .labels
        .unwrap()
        .into_iter()
        .map(|c| table.nyu40_to_final(c))
        .collect()
}

fn result_labels(tour: &Path) -> Vec<u32> {
    let txt = std::fs::read_to_string(tour.join("results/csail-bp/csail-bp.labels.txt")).unwrap();
    txt.lines().map(|l| l.parse().unwrap()).collect()
}

/// The regression of the `--colmap` per-frame filter (keywords.json names frames/000001.jpg,
/// the model's images are 00000.jpg): with the default filter it used to label 0 points
/// silently. Both the paper's rules and the defaults must label a real share now, the defaults
/// score clearly above the paper's rules with background counted, and above the floors.
#[cfg(feature = "onnx")]
#[test]
fn default_settings_label_a_colmap_tour_of_real_frames() {
    let tour = tour();
    let table = LabelTable::builtin();
    let gt = ground_truth(&table);
    let defaults = result_labels(&tour);
    assert_eq!(
        defaults.len(),
        gt.len(),
        "the model keeps the cloud's points"
    );
    let default_scores = standard_iou_rules(&gt, &defaults, &table, IouRules::default()).unwrap();
    let default_scannet = standard_iou_rules(&gt, &defaults, &table, IouRules::scannet()).unwrap();
    // The paper's rules on the same masks: argmax votes, per-frame filter.
    tourlabel(&[
        os("run"),
        os(&tour),
        os("--method"),
        os("csail-bp"),
        os("--paper-rules"),
    ]);
    let paper = result_labels(&tour);
    let paper_scores = standard_iou_rules(&gt, &paper, &table, IouRules::default()).unwrap();
    let labelled = |l: &[u32]| l.iter().filter(|&&x| x != 0).count();
    let (d, p) = (
        default_scores.miou.unwrap_or(0.0),
        paper_scores.miou.unwrap_or(0.0),
    );
    println!(
        "20 frames: defaults mIoU {:.1}% (ScanNet rule {:.1}%), {} labelled; paper rules {:.1}%, {} labelled",
        100.0 * d,
        100.0 * default_scannet.miou.unwrap_or(0.0),
        labelled(&defaults),
        100.0 * p,
        labelled(&paper)
    );
    // Measured here: paper rules 691 points labelled, 1.3% mIoU; defaults 3,718 points, 11.7%
    // (12.0% by the ScanNet rule). mIoU is over the whole scene's ground truth, most of which
    // these 20 frames never see. Floors leave room for onnxruntime / rounding differences.
    assert!(labelled(&paper) > 400, "the per-frame filter labels points");
    assert!(labelled(&defaults) > 2500);
    assert!(d >= MIN_DEFAULT_MIOU, "defaults: mIoU {d}");
    assert!(d >= 3.0 * p, "defaults {d} vs paper rules {p}");
}

/// Floor of the default setting's mIoU (background counted) on the 20-frame subset.
const MIN_DEFAULT_MIOU: f64 = 0.09;
