//! `tourlabel synth --video` end to end with the real ffmpeg: every file of a 20-frame walk
//! (frames, label maps, narration, true model, ground-truth cloud, synth.json, tour.mp4 with a
//! subtitle track), clear errors for bad settings and for a missing ffmpeg.

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::Command;

use crate::common;

fn names(dir: &Path, ext: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(ext))
        .collect();
    v.sort();
    v
}

/// ffprobe's count of decoded frames of the first video stream, and the codecs of the
/// subtitle streams.
fn probe_mp4(mp4: &Path) -> (u64, Vec<String>) {
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-show_streams",
            "-of",
            "json",
        ])
        .arg(mp4)
        .output()
        .expect("ffprobe runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let streams = json["streams"].as_array().unwrap();
    let video = streams
        .iter()
        .find(|s| s["codec_type"] == "video")
        .expect("a video stream");
    assert_eq!(video["codec_name"], "h264");
    assert_eq!(video["pix_fmt"], "yuv420p");
    let frames = video["nb_read_frames"].as_str().unwrap().parse().unwrap();
    let subtitles = streams
        .iter()
        .filter(|s| s["codec_type"] == "subtitle")
        .map(|s| s["codec_name"].as_str().unwrap_or("").to_string())
        .collect();
    (frames, subtitles)
}

#[test]
fn synth_video_writes_frames_truth_narration_and_an_mp4_with_subtitles() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("walk");
    let (ok, text) = common::run_tourlabel(&[
        &"synth",
        &"--video",
        &"--frames",
        &"20",
        &"--width",
        &"320",
        &"--out",
        &out,
    ]);
    assert!(ok, "{text}");
    assert!(
        text.contains("20 frames 320x240") && text.contains("tour.mp4 written"),
        "{text}"
    );

    // Frames and label maps: the same 20 names, the same size.
    let frames = names(&out.join("frames"), ".jpg");
    let maps = names(&out.join("label_maps"), ".png");
    assert_eq!(frames.len(), 20);
    assert_eq!(frames[0], "frame_00001.jpg");
    assert_eq!(
        frames
            .iter()
            .map(|f| f.replace(".jpg", ".png"))
            .collect::<Vec<_>>(),
        maps
    );
    for (f, m) in frames.iter().zip(&maps) {
        assert_eq!(
            image::image_dimensions(out.join("frames").join(f)).unwrap(),
            (320, 240)
        );
        let map = image::open(out.join("label_maps").join(m)).unwrap();
        assert!(matches!(map, image::DynamicImage::ImageLuma8(_)), "{m}");
        assert_eq!((map.width(), map.height()), (320, 240));
        // Final label ids only: 1..=11 objects, 12 background; every pixel hits something.
        assert!(
            map.to_luma8().pixels().all(|p| (1..=12).contains(&p[0])),
            "{m}"
        );
    }

    // The true cameras: one PINHOLE camera, every frame, named as the frames.
    let model = tourlabel::io::colmap::read_model(&out.join("true_model")).unwrap();
    assert_eq!(model.cameras.len(), 1);
    let camera = model.cameras.values().next().unwrap();
    assert_eq!((camera.width, camera.height), (320, 240));
    let mut image_names: Vec<String> = model.images.values().map(|i| i.name.clone()).collect();
    image_names.sort();
    assert_eq!(image_names, frames);
    assert!(model.points3d.len() > 1000, "{}", model.points3d.len());
    assert!(tourlabel::io::colmap::consistency_issues(&model).is_empty());

    // The ground-truth cloud: about 200k labelled points, every object and the background.
    let cloud = tourlabel::io::ply::read_ply_path(&out.join("ground_truth.ply")).unwrap();
    assert!(
        (190_000..=200_000).contains(&cloud.len()),
        "{}",
        cloud.len()
    );
    let histogram = cloud.label_histogram();
    assert_eq!(
        histogram.keys().copied().collect::<Vec<_>>(),
        (1..=12).collect::<Vec<u32>>()
    );

    // The narration names objects, in order, within the video's 20 s.
    let cues = tourlabel::subtitles::read_subtitles(&out.join("narration.srt")).unwrap();
    assert!(cues.len() >= 5, "{cues:?}");
    assert!(cues.windows(2).all(|w| w[0].end <= w[1].start + 1e-9));
    assert!(cues.last().unwrap().end <= 20.0);
    assert!(cues.iter().any(|c| c.text.contains("bed")), "{cues:?}");

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("synth.json")).unwrap()).unwrap();
    assert_eq!(json["frames"], 20);
    assert_eq!(
        (json["width"].as_u64(), json["height"].as_u64()),
        (Some(320), Some(240))
    );
    assert_eq!(json["seed"], 7);
    assert!(json["render_seconds"].as_f64().unwrap() > 0.0);

    // tour.mp4: 20 H.264 frames and the narration as a mov_text track.
    let (count, subtitles) = probe_mp4(&out.join("tour.mp4"));
    assert_eq!(count, 20);
    assert_eq!(subtitles, ["mov_text"]);
    assert!(!out.join("tour.partial.mp4").exists());
}

#[test]
fn synth_video_is_deterministic_and_odd_widths_become_even() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let out = dir.path().join(name);
        let (ok, text) = common::run_tourlabel(&[
            &"synth",
            &"--video",
            &"--frames",
            &"3",
            &"--width",
            &"101",
            &"--out",
            &out,
        ]);
        assert!(ok, "{text}");
        out
    };
    let (a, b) = (run("a"), run("b"));
    for f in [
        "frames/frame_00002.jpg",
        "label_maps/frame_00003.png",
        "narration.srt",
        "ground_truth.ply",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f} differs between two runs"
        );
    }
    // 101 px -> 100 x 74 (even, for H.264).
    assert_eq!(
        image::image_dimensions(a.join("frames/frame_00001.jpg")).unwrap(),
        (100, 74)
    );
}

#[test]
fn synth_video_rejects_bad_settings() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    for (args, says) in [
        (vec!["--frames", "1"], "1 frames"),
        (vec!["--fps", "0"], "0 fps"),
        (vec!["--width", "8"], "pixels"),
    ] {
        let mut all: Vec<&dyn AsRef<std::ffi::OsStr>> = vec![&"synth", &"--video", &"--out", &out];
        for a in &args {
            all.push(a);
        }
        let (ok, text) = common::run_tourlabel(&all);
        assert!(!ok && text.contains(says), "{args:?}: {text}");
    }
    // --frames and --fps belong to --video; --images and --surface-points to the room.
    let (ok, text) = common::run_tourlabel(&[&"synth", &"--frames", &"5", &"--out", &out]);
    assert!(!ok && text.contains("--video"), "{text}");
    let (ok, text) =
        common::run_tourlabel(&[&"synth", &"--video", &"--images", &"5", &"--out", &out]);
    assert!(!ok && text.contains("--images"), "{text}");
}

#[test]
fn synth_video_without_ffmpeg_writes_the_frames_and_says_how_to_install_it() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty-path");
    std::fs::create_dir_all(&empty).unwrap();
    let out = dir.path().join("walk");
    let run = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args([
            "synth", "--video", "--frames", "2", "--width", "64", "--out",
        ])
        .arg(&out)
        .env("PATH", &empty)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(!run.status.success(), "{text}");
    assert!(text.contains("ffmpeg not found"), "{text}");
    assert!(text.contains("apt-get install ffmpeg"), "{text}");
    assert!(text.contains("tour.mp4 NOT written"), "{text}");
    assert_eq!(names(&out.join("frames"), ".jpg").len(), 2);
    assert!(out.join("ground_truth.ply").exists() && out.join("narration.srt").exists());
    assert!(!out.join("tour.mp4").exists());
}
