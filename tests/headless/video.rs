//! End to end with the real ffmpeg: videos built in the test from ../shared/data/kitchen photos
//! (MP4 + mov_text, MKV + subrip with a 10 s start offset) and a frames folder, through the
//! frames, subtitles and keywords steps of a tour; the step cache; cancelling; missing ffmpeg.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::Path;

use common::tour::video_fixture;
use tourlabel::progress::Progress;
use tourlabel::tour::{StepOutcome, SubtitleSource, Tour, TourError, TourSettings};
use tourlabel::video::{self, Ffmpeg, FramesSource, VideoError};

fn names(v: &[tourlabel::keywords::LabelRef]) -> Vec<&str> {
    v.iter().map(|l| l.name.as_str()).collect()
}

#[test]
fn mp4_with_mov_text_end_to_end() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let tour = Tour::create(&fx.mp4, &dir.path().join("t")).unwrap();
    let p = Progress::new();
    assert_eq!(tour.run_frames(&p).unwrap(), StepOutcome::Ran);
    let frames = tour.load_frames().unwrap();
    // 8 frames at 2 fps = 4 s; at 1 fps: the first frame of every second.
    let t: Vec<f64> = frames.frames.iter().map(|f| f.timestamp).collect();
    assert_eq!(t, [0.0, 1.0, 2.0, 3.0]);
    for (k, f) in frames.frames.iter().enumerate() {
        assert_eq!(f.file, format!("{:06}.jpg", k + 1));
        let (w, h) = image::image_dimensions(tour.frames_dir().join(&f.file)).unwrap();
        // 320 px input, max side 1000: never upscaled.
        assert_eq!((w, h, f.width, f.height), (320, 214, 320, 214));
    }
    assert_eq!(std::fs::read_dir(tour.frames_dir()).unwrap().count(), 4);
    // Frame 3 (t = 2 s) is the 5th photo: compare mean colours with the source photo.
    let got = image::open(tour.frames_dir().join("000003.jpg"))
        .unwrap()
        .to_rgb8();
    let want = image::open(fx.images.join("04.jpg")).unwrap().to_rgb8();
    let other = image::open(fx.images.join("05.jpg")).unwrap().to_rgb8();
    let diff = |a: &image::RgbImage, b: &image::RgbImage| -> f64 {
        a.pixels()
            .zip(b.pixels())
            .map(|(x, y)| (x[0] as f64 - y[0] as f64).abs())
            .sum::<f64>()
            / a.len() as f64
    };
    assert!(
        diff(&got, &want) < diff(&got, &other),
        "frame 3 is not photo 04"
    );

    // Embedded mov_text is found (no sidecar beside the video), tags stripped.
    let source = tour.find_subtitle_source(None).unwrap();
    assert!(
        matches!(source, SubtitleSource::Embedded { stream: 1, .. }),
        "{source:?}"
    );
    assert_eq!(tour.run_subtitles(None, &p).unwrap(), StepOutcome::Ran);
    let cues = tour.load_cues().unwrap();
    assert_eq!(cues.len(), 2);
    assert_eq!(cues[0].text, "Here is the kitchen table with two chairs");
    assert_eq!((cues[0].start, cues[0].end), (0.5, 1.5));
    assert_eq!((cues[1].start, cues[1].end), (2.6, 3.4));

    let (outcome, kw) = tour.run_keywords(&p).unwrap();
    assert_eq!(outcome, StepOutcome::Ran);
    let cue_words: Vec<&str> = kw.cues[0]
        .keywords
        .iter()
        .map(|k| k.text.as_str())
        .collect();
    assert_eq!(cue_words, ["kitchen table", "chair"]);
    // Window 2 s: frame 1 (t = 0) sees only cue 1 (2.6 - 2 > 0); frame 2 (t = 1) sees both.
    assert_eq!(kw.frames[0].cues, [0]);
    assert_eq!(names(&kw.frames[0].labels), ["table", "chair"]);
    assert_eq!(kw.frames[1].cues, [0, 1]);
    assert_eq!(names(&kw.frames[1].labels), ["table", "chair", "rug"]);
    assert_eq!(kw.frames[1].unmapped, ["plant"]);
    assert_eq!(names(&kw.vocabulary.labels), ["table", "chair", "rug"]);
    // keywords.json holds the same.
    assert_eq!(tour.load_keywords().unwrap(), kw);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tour.keywords_json()).unwrap()).unwrap();
    let k0 = &json["cues"][0]["keywords"][0];
    assert_eq!(k0["text"], "kitchen table");
    assert_eq!(k0["ade20k"][0]["index"], 16);
    assert_eq!(k0["label"]["id"], 3);
    assert_eq!(
        json["frames"][1]["keywords"][3]["label"],
        serde_json::Value::Null
    );
}

#[test]
fn mkv_with_subrip_and_start_offset_stays_aligned() {
    let fx = video_fixture();
    let tools = Ffmpeg::locate().unwrap();
    let info = video::probe(&tools, &fx.mkv_offset).unwrap();
    assert!(
        (info.start_time - 10.0).abs() < 1e-3,
        "fixture start_time {}",
        info.start_time
    );
    assert_eq!(info.subtitle_streams[0].codec, "subrip");

    let dir = tempfile::tempdir().unwrap();
    let tour = Tour::create(&fx.mkv_offset, &dir.path().join("t")).unwrap();
    let p = Progress::new();
    tour.run_frames(&p).unwrap();
    let frames = tour.load_frames().unwrap();
    let t: Vec<f64> = frames.frames.iter().map(|f| f.timestamp).collect();
    assert_eq!(t, [0.0, 1.0, 2.0, 3.0]);
    let pts: Vec<f64> = frames.frames.iter().map(|f| f.pts_time.unwrap()).collect();
    assert_eq!(pts, [10.0, 11.0, 12.0, 13.0]);
    assert!(
        matches!(frames.source, FramesSource::Video { start_time, .. } if (start_time - 10.0).abs() < 1e-3)
    );

    tour.run_subtitles(None, &p).unwrap();
    let cues = tour.load_cues().unwrap();
    assert_eq!((cues[0].start, cues[1].start), (0.5, 2.6));
    assert_eq!(cues[1].text, "and a rug under the plant");
    let (_, kw) = tour.run_keywords(&p).unwrap();
    assert_eq!(kw.frames[0].cues, [0]);
    assert_eq!(names(&kw.frames[3].labels), ["table", "chair", "rug"]);
}

#[test]
fn every_kth_frame_and_max_side() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let mut settings = TourSettings::default();
    settings.frames.every = Some(3);
    settings.frames.max_side = 200;
    let tour = Tour::create_with(&fx.mp4, &dir.path().join("t"), settings).unwrap();
    tour.run_frames(&Progress::new()).unwrap();
    let frames = tour.load_frames().unwrap();
    let t: Vec<f64> = frames.frames.iter().map(|f| f.timestamp).collect();
    assert_eq!(t, [0.0, 1.5, 3.0]);
    assert!(
        frames
            .frames
            .iter()
            .all(|f| (f.width, f.height) == (200, 134)),
        "{:?}",
        frames.frames[0]
    );
}

#[test]
fn frames_folder_opened_by_content() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let images = dir.path().join("images");
    std::fs::create_dir(&images).unwrap();
    // Two real full-size kitchen photos (1558 x 1039), one with a wrong extension, plus noise.
    std::fs::copy(common::shared("data/kitchen/00.jpg"), images.join("1.png")).unwrap();
    std::fs::copy(fx.images.join("01.jpg"), images.join("2.jpg")).unwrap();
    std::fs::copy(
        common::shared("data/kitchen/02.jpg"),
        images.join("10.jpeg"),
    )
    .unwrap();
    std::fs::write(images.join("notes.txt"), "not an image").unwrap();
    let mut settings = TourSettings::default();
    settings.frames.fps = 2.0;
    let tour = Tour::create_with(&images, &dir.path().join("t"), settings).unwrap();
    assert!(tour.config.inputs.frames_dir.is_some());
    assert_eq!(tour.run_frames(&Progress::new()).unwrap(), StepOutcome::Ran);
    let frames = tour.load_frames().unwrap();
    let got: Vec<(f64, &str, u32, u32)> = frames
        .frames
        .iter()
        .map(|f| (f.timestamp, f.source.as_deref().unwrap(), f.width, f.height))
        .collect();
    assert_eq!(
        got,
        [
            (0.0, "1.png", 1000, 667),
            (0.5, "2.jpg", 320, 214),
            (1.0, "10.jpeg", 1000, 667)
        ]
    );
    let (w, h) = image::image_dimensions(tour.frames_dir().join("000001.jpg")).unwrap();
    assert_eq!((w, h), (1000, 667));

    // No subtitles anywhere: a clear error naming what was tried.
    let e = tour
        .run_subtitles(None, &Progress::new())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no subtitles found") && e.contains("--srt"),
        "{e}"
    );
    // A transcript (speech step) is used when nothing else exists.
    std::fs::write(
        tour.transcript_srt(),
        "1\n00:00:00,000 --> 00:00:01,000\nthe lamp\n",
    )
    .unwrap();
    assert!(matches!(
        tour.find_subtitle_source(None).unwrap(),
        SubtitleSource::File {
            kind: "transcribed",
            ..
        }
    ));
    tour.run_subtitles(None, &Progress::new()).unwrap();
    let (_, kw) = tour.run_keywords(&Progress::new()).unwrap();
    assert_eq!(names(&kw.frames[2].labels), ["lamp"]);
}

#[test]
fn sidecar_and_explicit_subtitles_win() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("house.mp4");
    std::fs::copy(&fx.mp4, &video).unwrap();
    std::fs::write(
        dir.path().join("house.srt"),
        "1\n00:00:01,000 --> 00:00:02,000\na sidecar bed\n",
    )
    .unwrap();
    let tour = Tour::create(&video, &dir.path().join("t")).unwrap();
    let p = Progress::new();
    assert!(matches!(
        tour.find_subtitle_source(None).unwrap(),
        SubtitleSource::File {
            kind: "sidecar",
            ..
        }
    ));
    tour.run_subtitles(None, &p).unwrap();
    assert_eq!(tour.load_cues().unwrap()[0].text, "a sidecar bed");
    // A language-tagged sidecar is found too.
    std::fs::rename(
        dir.path().join("house.srt"),
        dir.path().join("house.en.srt"),
    )
    .unwrap();
    assert_eq!(
        tourlabel::tour::find_sidecar(&video).as_deref(),
        Some(dir.path().join("house.en.srt").as_path())
    );
    let vtt = dir.path().join("other.vtt");
    std::fs::write(
        &vtt,
        "WEBVTT\n\n00:00.000 --> 00:01.000\nan explicit clock\n",
    )
    .unwrap();
    assert_eq!(
        tour.run_subtitles(Some(&vtt), &p).unwrap(),
        StepOutcome::Ran
    );
    assert_eq!(tour.load_cues().unwrap()[0].text, "an explicit clock");
    assert_eq!(
        tour.run_subtitles(Some(&vtt), &p).unwrap(),
        StepOutcome::Skipped
    );
}

#[test]
fn steps_are_cached_until_inputs_or_settings_change() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t");
    let tour = Tour::create(&fx.mp4, &out).unwrap();
    let p = Progress::new();
    assert_eq!(tour.run_frames(&p).unwrap(), StepOutcome::Ran);
    let mtime = std::fs::metadata(tour.frames_dir().join("000001.jpg"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(tour.run_frames(&p).unwrap(), StepOutcome::Skipped);
    assert_eq!(tour.run_subtitles(None, &p).unwrap(), StepOutcome::Ran);
    assert_eq!(tour.run_subtitles(None, &p).unwrap(), StepOutcome::Skipped);
    assert_eq!(tour.run_keywords(&p).unwrap().0, StepOutcome::Ran);
    assert_eq!(tour.run_keywords(&p).unwrap().0, StepOutcome::Skipped);
    // Reopened from disk: still cached.
    let reopened = Tour::open(&out).unwrap();
    assert_eq!(reopened.run_frames(&p).unwrap(), StepOutcome::Skipped);
    assert_eq!(
        std::fs::metadata(tour.frames_dir().join("000001.jpg"))
            .unwrap()
            .modified()
            .unwrap(),
        mtime
    );
    // A changed setting re-runs the step, and the keywords step after it.
    let mut changed = Tour::open(&out).unwrap();
    changed.config.settings.frames.fps = 2.0;
    changed.save().unwrap();
    let changed = Tour::open(&out).unwrap();
    assert_eq!(changed.run_frames(&p).unwrap(), StepOutcome::Ran);
    assert_eq!(changed.load_frames().unwrap().frames.len(), 8);
    assert_eq!(
        changed.run_subtitles(None, &p).unwrap(),
        StepOutcome::Skipped
    );
    assert_eq!(changed.run_keywords(&p).unwrap().0, StepOutcome::Ran);
    assert_eq!(changed.load_keywords().unwrap().frames.len(), 8);
    // The cue window is a keywords setting only.
    let mut w = Tour::open(&out).unwrap();
    w.config.settings.subtitles.cue_window_s = 0.0;
    w.save().unwrap();
    assert_eq!(w.run_frames(&p).unwrap(), StepOutcome::Skipped);
    let (o, kw) = w.run_keywords(&p).unwrap();
    assert_eq!(o, StepOutcome::Ran);
    assert!(kw.frames[0].cues.is_empty()); // t = 0, cue 1 starts at 0.5
}

#[test]
fn cancelled_extraction_leaves_nothing_that_looks_finished() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let tour = Tour::create(&fx.mp4, &dir.path().join("t")).unwrap();
    let p = Progress::new();
    p.cancel();
    let e = tour.run_frames(&p).unwrap_err();
    assert!(
        matches!(e, TourError::Video(VideoError::Cancelled(_))),
        "{e:?}"
    );
    let left: Vec<String> = std::fs::read_dir(tour.dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["tour.toml"], "left behind: {left:?}");
    assert!(matches!(
        tour.load_frames(),
        Err(TourError::NoFrames { .. })
    ));
}

#[test]
fn broken_video_reports_the_tool_output() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.mp4");
    std::fs::write(&bad, b"this is not a video at all").unwrap();
    let tour = Tour::create(&bad, &dir.path().join("t")).unwrap();
    let e = tour.run_frames(&Progress::new()).unwrap_err().to_string();
    assert!(
        e.contains("ffprobe failed") && e.contains("broken.mp4") && e.contains("Invalid data"),
        "{e}"
    );
}

#[test]
fn missing_ffmpeg_gives_the_install_hint() {
    let empty = tempfile::tempdir().unwrap();
    let e = Ffmpeg::locate_in(empty.path().as_os_str())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "ffmpeg not found: install it with `apt-get install ffmpeg`"
    );
    // And through a whole step, in a child process whose PATH is an empty folder.
    let fx = video_fixture();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "video::frames_step_without_ffmpeg_child",
            "--include-ignored",
            "--nocapture",
        ])
        .env("PATH", empty.path())
        .env("TOURLABEL_TEST_VIDEO", &fx.mp4)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && text.contains("1 passed"), "{text}");
}

/// Run by `missing_ffmpeg_gives_the_install_hint` with PATH set to an empty folder.
#[test]
#[ignore = "run as a child of missing_ffmpeg_gives_the_install_hint"]
fn frames_step_without_ffmpeg_child() {
    let video = std::env::var_os("TOURLABEL_TEST_VIDEO").expect("run by the parent test");
    let dir = tempfile::tempdir().unwrap();
    let tour = Tour::create(Path::new(&video), &dir.path().join("t")).unwrap();
    let e = tour.run_frames(&Progress::new()).unwrap_err().to_string();
    assert_eq!(
        e,
        "ffmpeg not found: install it with `apt-get install ffmpeg`"
    );
}

#[test]
fn cli_subcommands_run_the_whole_chain() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t");
    let run = |args: &[&std::ffi::OsStr]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_tourlabel"))
            .args(args)
            .output()
            .unwrap();
        let text =
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
        (o.status.success(), text)
    };
    let os = |s: &str| std::ffi::OsString::from(s);
    let (ok, text) = run(&[
        &os("new"),
        fx.mp4.as_os_str(),
        &os("--out"),
        out.as_os_str(),
        &os("--fps"),
        &os("2"),
        &os("--max-side"),
        &os("160"),
        &os("--srt"),
        fx.srt.as_os_str(),
        &os("--cue-window"),
        &os("0.5"),
    ]);
    assert!(ok, "{text}");
    let tour = Tour::open(&out).unwrap();
    assert_eq!(tour.config.settings.frames.fps, 2.0);
    assert_eq!(tour.config.settings.frames.max_side, 160);
    for step in ["frames", "subtitles", "keywords"] {
        let (ok, text) = run(&[&os(step), out.as_os_str()]);
        assert!(ok, "{step}: {text}");
        if step == "keywords" {
            assert!(text.contains("kitchen table -> table"), "{text}");
            assert!(text.contains("plant (unmapped)"), "{text}");
        }
    }
    let kw = tour.load_keywords().unwrap();
    assert_eq!(kw.frames.len(), 8);
    assert_eq!(kw.cue_window_s, 0.5);
    // t = 3.5 s: only cue 2 (2.6 .. 3.4) is within 0.5 s.
    assert_eq!(kw.frames[7].cues, [1]);
    // A tour that does not exist: a clear error.
    let (ok, text) = run(&[&os("frames"), dir.path().join("nope").as_os_str()]);
    assert!(
        !ok && text.contains("not a tour folder") && text.contains("tourlabel new"),
        "{text}"
    );
}

#[test]
fn cancel_during_extraction_kills_ffmpeg_and_cleans_up() {
    let dir = tempfile::tempdir().unwrap();
    let long = dir.path().join("long.mp4");
    let made = std::process::Command::new("ffmpeg")
        .args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-nostdin",
            "-y",
            "-f",
            "lavfi",
            "-i",
        ])
        .args([
            "testsrc=size=640x480:rate=25",
            "-t",
            "40",
            "-c:v",
            "libx264",
            "-preset",
            "ultrafast",
        ])
        .arg(&long)
        .status()
        .unwrap();
    assert!(made.success());
    let mut settings = TourSettings::default();
    settings.frames.fps = 25.0;
    let tour = Tour::create_with(&long, &dir.path().join("t"), settings).unwrap();
    let p = Progress::new();
    let watcher = {
        let p = p.clone();
        std::thread::spawn(move || {
            let t0 = std::time::Instant::now();
            while p.fraction() < 0.05 && t0.elapsed().as_secs() < 60 {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            let seen = p.fraction();
            p.cancel();
            seen
        })
    };
    let t0 = std::time::Instant::now();
    let e = tour.run_frames(&p).unwrap_err();
    let seen = watcher.join().unwrap();
    assert!(
        matches!(e, TourError::Video(VideoError::Cancelled(_))),
        "{e:?}"
    );
    assert!(seen > 0.0 && seen < 1.0, "cancelled at fraction {seen}");
    assert!(t0.elapsed().as_secs() < 30);
    let left: Vec<String> = std::fs::read_dir(tour.dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["tour.toml"], "left behind: {left:?}");
}

#[test]
fn cancelled_import_leaves_nothing() {
    let fx = video_fixture();
    let dir = tempfile::tempdir().unwrap();
    let tour = Tour::create(&fx.images, &dir.path().join("t")).unwrap();
    let p = Progress::new();
    p.cancel();
    assert!(matches!(
        tour.run_frames(&p),
        Err(TourError::Video(VideoError::Cancelled(_)))
    ));
    let left: Vec<String> = std::fs::read_dir(tour.dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, ["tour.toml"]);
}
