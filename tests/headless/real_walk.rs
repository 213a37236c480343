//! Issue 23's short real clip in CI: 40 posed frames of ScanNet scene0113_00 (../shared) made
//! into a 2 fps tour video, as a phone tour would be, then `new` (1 fps: 20 frames), `frames` and
//! `reconstruct` with the colmap binary at the defaults. The kept model must pass its checks,
//! hold at least 90% of the frames in one model, and its cameras must lie within a few
//! centimetres of the true ones after a least-squares Sim(3). The full table over both walks is
//! scripts/bench_real_walks.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use glam::DVec3;

use crate::common;

/// The camera centre of a ScanNet pose file (camera-to-world 4x4); `None` for the invalid
/// (`-inf`) poses ScanNet writes where tracking was lost.
fn true_centre(pose: &Path) -> Option<DVec3> {
    let values: Vec<f64> = std::fs::read_to_string(pose)
        .unwrap()
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    assert_eq!(values.len(), 16, "{}", pose.display());
    let c = DVec3::new(values[3], values[7], values[11]);
    c.is_finite().then_some(c)
}

#[test]
fn a_short_real_walk_registers_at_the_defaults_with_centimetre_cameras() {
    let posed = common::shared("data/scannet-scene0113_00/posed");
    let tmp = tempfile::tempdir().unwrap();
    let video = tmp.path().join("walk.mp4");
    let status = std::process::Command::new("ffmpeg")
        .args([
            "-loglevel",
            "error",
            "-y",
            "-framerate",
            "2",
            "-start_number",
            "0",
            "-i",
        ])
        .arg(posed.join("%05d.jpg"))
        .args(["-frames:v", "40", "-c:v", "libx264", "-pix_fmt", "yuv420p"])
        .arg(&video)
        .status()
        .expect("ffmpeg runs (scripts/setup-test-env installs it)");
    assert!(status.success());
    let tour = tmp.path().join("tour");
    let run = |args: &[&dyn AsRef<std::ffi::OsStr>]| {
        let (ok, text) = common::run_tourlabel(args);
        assert!(ok, "{text}");
        text
    };
    run(&[&"new", &video, &"--out", &tour]);
    run(&[&"frames", &tour]);
    let text = run(&[&"reconstruct", &tour, &"--backend", &"binary"]);
    println!("{text}");
    assert!(text.contains("all checks passed"), "{text}");

    let output = tourlabel::reconstruct::read_output(&tour.join("colmap/original")).unwrap();
    let frames = output.input_images;
    assert_eq!(frames, 20);
    assert!(
        output.registered_images * 10 >= frames as u64 * 9,
        "{} of {frames} frames registered",
        output.registered_images
    );
    assert_eq!(output.models, 1, "{output:?}");

    // Tour frame k (1 fps from a 2 fps clip of posed frames 0, 1, ...) is posed frame 2(k-1).
    let model = tourlabel::io::colmap::read_model(&output.model_dir).unwrap();
    let (mut src, mut dst) = (Vec::new(), Vec::new());
    for image in model.images.values() {
        let k: usize = image.name.split('.').next().unwrap().parse().unwrap();
        if let Some(truth) = true_centre(&posed.join(format!("{:05}.txt", 2 * (k - 1)))) {
            src.push(image.centre());
            dst.push(truth);
        }
    }
    let fit = tourlabel::eval::umeyama(&src, &dst).unwrap();
    let mut errors: Vec<f64> = src
        .iter()
        .zip(&dst)
        .map(|(s, d)| (fit.apply(*s) - *d).length())
        .collect();
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let worst = errors[errors.len() - 1];
    println!(
        "{} cameras: median error {:.1} cm, worst {:.1} cm after Sim(3) (scale {:.3})",
        errors.len(),
        median * 100.0,
        worst * 100.0,
        fit.scale
    );
    assert!(median <= 0.05, "median camera error {median} m");
    assert!(worst <= 0.15, "worst camera error {worst} m");
}
