//! Real end to end: 12 fox frames at 800 px -> real COLMAP 3.8 through `reconstruct` -> the
//! model read back -> back-projection of label maps (derived deterministically from the frames
//! by colour quantisation, at a quarter of the frame size) -> every point has a vote record and
//! its label equals an independent Python/NumPy implementation over COLMAP's text export.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};
use std::time::Instant;

use tourlabel::backproject::{backproject, load_label_maps, BackprojectSettings, SubtitleFilter};
use tourlabel::progress::Progress;
use tourlabel::reconstruct::{reconstruct, ColmapSettings, MatcherChoice};

fn shared(rel: &str) -> PathBuf {
    match std::env::var_os("TOURLABEL_SHARED") {
        Some(dir) => {
            let p = PathBuf::from(dir).join(rel);
            assert!(p.exists(), "test data {} is missing", p.display());
            p
        }
        None => common::shared(rel),
    }
}

/// Every second fox frame (12), longer side 800 px, as JPEG.
fn fox_frames(dir: &Path) -> Vec<PathBuf> {
    std::fs::create_dir_all(dir).unwrap();
    let src = shared("data/fox");
    let mut names: Vec<_> = std::fs::read_dir(&src)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".jpg"))
        .collect();
    names.sort();
    let mut out = Vec::new();
    for name in names.iter().step_by(2) {
        let img = image::ImageReader::open(src.join(name))
            .unwrap()
            .with_guessed_format()
            .unwrap()
            .decode()
            .unwrap();
        let path = dir.join(name);
        img.resize(800, 800, image::imageops::FilterType::Triangle)
            .to_rgb8()
            .save(&path)
            .unwrap();
        out.push(path);
    }
    assert_eq!(out.len(), 12);
    out
}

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
    let tmp = tempfile::tempdir().unwrap();
    let frames_dir = tmp.path().join("frames");
    let frames = fox_frames(&frames_dir);
    let masks = tmp.path().join("masks");
    std::fs::create_dir_all(&masks).unwrap();
    for f in &frames {
        let stem = f.file_stem().unwrap().to_string_lossy().into_owned();
        quantised_label_map(f)
            .save(masks.join(format!("{stem}.png")))
            .unwrap();
    }

    let settings = ColmapSettings {
        max_image_size: 800,
        matcher: MatcherChoice::Exhaustive,
        ..ColmapSettings::default()
    };
    let progress = Progress::new();
    let start = Instant::now();
    let out = reconstruct(
        &frames_dir,
        &tmp.path().join("colmap"),
        &settings,
        &progress,
    )
    .unwrap();
    println!(
        "real COLMAP on 12 fox frames: {:.1} s, {}/12 images, {} points, stages {:?}",
        start.elapsed().as_secs_f64(),
        out.registered_images,
        out.points,
        out.timings
    );
    assert!(out.registered_images >= 10, "{out:?}");
    assert!(out.points > 1000, "{out:?}");

    let rec = tourlabel::io::colmap::read_model(&out.model_dir).unwrap();
    assert_eq!(rec.points3d.len() as u64, out.points);
    assert_eq!(rec.images.len() as u64, out.registered_images);
    let maps = load_label_maps(&rec, &masks).unwrap();
    assert_eq!(maps.len(), rec.images.len());
    let bp = backproject(
        &rec,
        &maps,
        &SubtitleFilter::None,
        &BackprojectSettings::default(),
    );
    assert_eq!(bp.votes.len(), rec.points3d.len());

    // COLMAP's own text export for the independent check
    let txt = tmp.path().join("txt");
    std::fs::create_dir_all(&txt).unwrap();
    let status = std::process::Command::new("colmap")
        .args(["model_converter", "--input_path"])
        .arg(&out.model_dir)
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
        .arg(&masks)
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
        compared > 1000 && labelled > 100,
        "compared {compared}, labelled {labelled}"
    );
}
