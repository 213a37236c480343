//! Real end to end on the fox COLMAP fixture (12 real frames at 800 px, real COLMAP 3.8): the
//! model read back, back-projection of label maps (derived deterministically from the frames by
//! colour quantisation, at a quarter of the frame size: the segment step's ADE20K maps were not
//! on this branch), every point has a vote record, and every label equals an independent
//! Python/NumPy implementation over COLMAP's text export of the same model and the same PNGs.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::Path;

use tourlabel::backproject::{backproject, load_label_maps, BackprojectSettings, SubtitleFilter};

/// Label 0 for low-saturation pixels, else 1 + hue sector (11 sectors), on a quarter-size map.
fn quantised_label_map(frame: &Path) -> image::GrayImage {
    let img = image::open(frame).unwrap().to_rgb8();
    let (w, h) = (img.width() / 4, img.height() / 4);
    image::GrayImage::from_fn(w, h, |x, y| {
        let p = img.get_pixel(x * 4 + 2, y * 4 + 2).0.map(f64::from);
        let max = p[0].max(p[1]).max(p[2]);
        let min = p[0].min(p[1]).min(p[2]);
        if max - min < 24.0 {
            return image::Luma([0]);
        }
        let d = max - min;
        let hue = if max == p[0] {
            ((p[1] - p[2]) / d).rem_euclid(6.0)
        } else if max == p[1] {
            (p[2] - p[0]) / d + 2.0
        } else {
            (p[0] - p[1]) / d + 4.0
        } * 60.0;
        image::Luma([1 + ((hue / 360.0 * 11.0) as u8).min(10)])
    })
}

#[test]
fn fox_backprojection_matches_numpy_over_colmaps_text_export() {
    let fox = common::fox::fox_model();
    let tmp = tempfile::tempdir().unwrap();
    let masks = tmp.path().join("masks");
    std::fs::create_dir_all(&masks).unwrap();
    let mut frames = 0;
    for entry in std::fs::read_dir(&fox.images_dir).unwrap() {
        let f = entry.unwrap().path();
        let stem = f.file_stem().unwrap().to_string_lossy().into_owned();
        quantised_label_map(&f)
            .save(masks.join(format!("{stem}.png")))
            .unwrap();
        frames += 1;
    }
    assert_eq!(frames, 12);
    check_against_numpy(&fox, tmp.path(), &masks, 100);
}

/// The paper's CSAIL role for real: the ADE20K model in ../shared segments the 12 fox frames,
/// and back-projection of those label maps onto COLMAP's model equals numpy's, ties aside.
#[cfg(feature = "onnx")]
#[test]
fn fox_backprojection_of_real_ade20k_masks_matches_numpy() {
    use tourlabel::segment::closed_set::ClosedSetSegmenter;
    common::segment::use_test_onnxruntime();
    let fox = common::fox::fox_model();
    let tmp = tempfile::tempdir().unwrap();
    let table = tourlabel::labels::LabelTable::builtin();
    let model = common::shared("models/ade20k-deeplabv3-mnv2/model.onnx");
    let mut seg = ClosedSetSegmenter::load(&model, &table, 0).expect("load ADE20K model");
    let progress = tourlabel::progress::Progress::new();
    let summary = tourlabel::segment::segment_folder(
        &mut seg,
        &fox.images_dir,
        None,
        tmp.path(),
        &table,
        &progress,
        false,
    )
    .unwrap();
    assert_eq!(summary.segmented, 12);
    let masks =
        tourlabel::segment::masks_dir(tmp.path(), tourlabel::segment::Segmenter::name(&seg));
    check_against_numpy(&fox, tmp.path(), &masks, 1);
}

/// Back-project the label maps in `masks` onto the fox model and compare every point with
/// tests/backproject_check.py over COLMAP's own text export of the same model.
fn check_against_numpy(fox: &common::fox::FoxModel, tmp: &Path, masks: &Path, min_labelled: usize) {
    let rec = tourlabel::io::colmap::read_model(&fox.sparse_dir).unwrap();
    assert!(
        rec.images.len() >= 10 && rec.points3d.len() > 1000,
        "{:?}",
        rec.stats()
    );
    let maps = load_label_maps(&rec, masks).unwrap();
    assert_eq!(maps.len(), rec.images.len());
    let bp = backproject(
        &rec,
        &maps,
        &SubtitleFilter::None,
        &BackprojectSettings::default(),
    );
    assert_eq!(bp.votes.len(), rec.points3d.len());

    // COLMAP's own text export for the independent check
    let txt = tmp.join("txt");
    std::fs::create_dir_all(&txt).unwrap();
    let status = std::process::Command::new("colmap")
        .args(["model_converter", "--input_path"])
        .arg(&fox.sparse_dir)
        .arg("--output_path")
        .arg(&txt)
        .args(["--output_type", "TXT"])
        .status()
        .unwrap();
    assert!(status.success());
    let script = common::root().join("tests/backproject_check.py");
    let py = std::process::Command::new(common::python())
        .arg(&script)
        .arg(&txt)
        .arg(masks)
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let expected: std::collections::HashMap<String, (u32, bool, u32)> =
        serde_json::from_slice(&py.stdout).unwrap();
    assert_eq!(expected.len(), rec.points3d.len());

    let (mut compared, mut ties, mut labelled) = (0, 0, 0);
    for ((id, p), (&label, votes)) in rec.points3d.iter().zip(bp.labels.iter().zip(&bp.votes)) {
        // every point has a vote record accounting for its whole track
        assert_eq!(
            (votes.used + votes.dropped()) as usize,
            p.track.len(),
            "point {}",
            id.0
        );
        let (py_label, py_tied, py_votes) = expected[&id.0.to_string()];
        assert_eq!(votes.used, py_votes, "point {}: votes used", id.0);
        if py_tied {
            ties += 1;
            continue;
        }
        assert_eq!(label, py_label, "point {}: {votes:?}", id.0);
        compared += 1;
        labelled += usize::from(label != 0);
    }
    println!("compared {compared} points ({labelled} labelled), {ties} ties aside");
    assert!(
        compared > 1000 && labelled >= min_labelled,
        "compared {compared}, labelled {labelled}"
    );
}

/// `tourlabel run` segments what has no masks yet itself: without a model it says which flag
/// to give; with `--model` it writes the CSAIL masks and the method's result, whose labels equal
/// back-projection of those very masks.
#[cfg(feature = "onnx")]
#[test]
fn run_segments_missing_masks_itself_given_a_model() {
    common::segment::use_test_onnxruntime();
    let fox = common::fox::fox_model();
    let tmp = tempfile::tempdir().unwrap();
    let tour = tmp.path().join("tour");
    let bin = env!("CARGO_BIN_EXE_tourlabel");
    let out = std::process::Command::new(bin)
        .arg("new")
        .arg(&fox.images_dir)
        .arg("--colmap")
        .arg(&fox.sparse_dir)
        .arg("--out")
        .arg(&tour)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = |extra: &[&std::ffi::OsStr]| {
        std::process::Command::new(bin)
            .arg("run")
            .arg(&tour)
            .args(["--method", "csail-bp", "--filter", "none"])
            .args(extra)
            .output()
            .unwrap()
    };
    let no_model = run(&[]);
    assert!(!no_model.status.success());
    let err = String::from_utf8_lossy(&no_model.stderr);
    assert!(
        err.contains("--model") && err.contains("masks/csail"),
        "the error says what to give: {err}"
    );
    let model = common::shared("models/ade20k-deeplabv3-mnv2/model.onnx");
    let ok = run(&[std::ffi::OsStr::new("--model"), model.as_os_str()]);
    assert!(
        ok.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&ok.stdout),
        String::from_utf8_lossy(&ok.stderr)
    );
    let masks = tour.join("masks/csail");
    let n_masks = std::fs::read_dir(&masks)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .is_ok_and(|e| e.path().extension().is_some_and(|x| x == "png"))
        })
        .count();
    assert_eq!(n_masks, 12, "run segmented every frame");
    let ply =
        tourlabel::io::ply::read_ply_path(&tour.join("results/csail-bp/csail-bp.ply")).unwrap();
    let rec = tourlabel::io::colmap::read_model(&fox.sparse_dir).unwrap();
    let maps = load_label_maps(&rec, &masks).unwrap();
    let probs = tourlabel::backproject::load_probability_maps(&rec, &masks).unwrap();
    assert_eq!(
        probs.len(),
        12,
        "the closed-set model wrote a probability map per frame"
    );
    let bp = tourlabel::backproject::backproject_with(
        &rec,
        &maps,
        Some(&probs),
        &SubtitleFilter::None,
        &BackprojectSettings::default(),
    );
    assert_eq!(
        ply.labels.as_deref(),
        Some(&bp.labels[..]),
        "labels of the masks run made, by the default vote"
    );
    // A second run reuses the masks (no model needed any more).
    let again = run(&[]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}
