//! Real-world video input, each case built here with the real ffmpeg (tiny, fast videos):
//! portrait phone videos (rotation metadata), variable frame rates, several subtitle tracks in
//! different languages, no audio, and paths with spaces, colons, `%` and accents.

#![allow(clippy::unwrap_used)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::Command;

use tourlabel::progress::Progress;
use tourlabel::tour::{SubtitleSource, Tour, TourError, TourSettings};
use tourlabel::video::{self, Ffmpeg, FramesSource};

fn ffmpeg<S: AsRef<OsStr>>(args: &[S]) {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y"])
        .args(args)
        .output()
        .expect("ffmpeg must be installed (apt-get install ffmpeg)");
    assert!(
        out.status.success(),
        "ffmpeg failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Run the tourlabel binary: (success, stdout + stderr).
fn tourlabel<S: AsRef<OsStr>>(args: &[S]) -> (bool, String) {
    tourlabel_in(Path::new("."), args)
}

/// Run the tourlabel binary in folder `cwd`.
fn tourlabel_in<S: AsRef<OsStr>>(cwd: &Path, args: &[S]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    (o.status.success(), text)
}

fn srt(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, format!("1\n00:00:00,500 --> 00:00:01,500\n{text}\n")).unwrap();
    p
}

fn rgb_at(img: &image::RgbImage, x: u32, y: u32) -> [u8; 3] {
    img.get_pixel(x, y).0
}

fn is_red(p: [u8; 3]) -> bool {
    p[0] > 180 && p[1] < 80 && p[2] < 80
}

fn is_blue(p: [u8; 3]) -> bool {
    p[0] < 80 && p[1] < 80 && p[2] > 180
}

/// A landscape 160x90 blue video with a red 40x30 block in its top-left corner, stored with
/// the rotation tag `rotate` (ffmpeg 5.1 writes it as the display matrix).
fn rotated_video(dir: &Path, rotate: i32) -> PathBuf {
    let plain = dir.join("landscape.mp4");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "color=c=blue:s=160x90:r=5:d=1,drawbox=x=0:y=0:w=40:h=30:color=red:t=fill",
        "-c:v",
        "libx264",
        "-preset",
        "ultrafast",
        "-pix_fmt",
        "yuv420p",
        plain.to_str().unwrap(),
    ]);
    let out = dir.join(format!("phone-{rotate}.mp4"));
    ffmpeg(&[
        "-i",
        plain.to_str().unwrap(),
        "-c",
        "copy",
        "-metadata:s:v:0",
        &format!("rotate={rotate}"),
        out.to_str().unwrap(),
    ]);
    out
}

/// ffprobe's own `rotation` of the display matrix (counter-clockwise degrees).
fn ffprobe_rotation(video: &Path) -> f64 {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-of", "json"])
        .args(["-show_entries", "stream_side_data=rotation"])
        .arg(video)
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    json["streams"][0]["side_data_list"][0]["rotation"]
        .as_f64()
        .unwrap_or(0.0)
}

#[test]
fn portrait_phone_video_gives_upright_frames() {
    let dir = tempfile::tempdir().unwrap();
    let tools = Ffmpeg::locate().unwrap();
    // (rotate tag, clockwise turn for display, displayed size, where the red block must be:
    // the corner the stored top-left corner lands in after the turn)
    type Corner = fn(u32, u32) -> (u32, u32);
    let cases: [(i32, u32, (u32, u32), Corner); 3] = [
        // The usual portrait phone video: ffprobe "rotation -90", turned 90° clockwise:
        // top-left goes to top-right.
        (270, 90, (90, 160), |w, _| (w - 5, 5)),
        (90, 270, (90, 160), |_, h| (5, h - 5)),
        (180, 180, (160, 90), |w, h| (w - 5, h - 5)),
    ];
    for (rotate, cw, (w, h), corner) in cases {
        let sub = dir.path().join(format!("r{rotate}"));
        std::fs::create_dir(&sub).unwrap();
        let video = rotated_video(&sub, rotate);
        // The fixture is what it claims: ffprobe's counter-clockwise rotation.
        assert_eq!(
            ffprobe_rotation(&video),
            -(cw as f64) + if cw > 180 { 360.0 } else { 0.0 }
        );
        let info = video::probe(&tools, &video).unwrap();
        assert_eq!(info.rotation_cw, cw, "rotate={rotate}");
        assert_eq!((info.width, info.height), (w, h), "rotate={rotate}");
        assert_eq!((info.coded_width, info.coded_height), (160, 90));

        let tour = Tour::create(&video, &sub.join("tour")).unwrap();
        tour.run_frames(&Progress::new()).unwrap();
        let frames = tour.load_frames().unwrap();
        assert!(
            matches!(frames.source, FramesSource::Video { rotation_cw, .. } if rotation_cw == cw)
        );
        assert_eq!(frames.frames.len(), 1);
        let f = &frames.frames[0];
        assert_eq!((f.width, f.height), (w, h), "frames.json, rotate={rotate}");
        let img = image::open(tour.frames_dir().join(&f.file))
            .unwrap()
            .to_rgb8();
        assert_eq!(img.dimensions(), (w, h), "image, rotate={rotate}");
        let (rx, ry) = corner(w, h);
        let corners = [(5, 5), (w - 5, 5), (5, h - 5), (w - 5, h - 5)];
        for (x, y) in corners {
            let p = rgb_at(&img, x, y);
            if (x, y) == (rx, ry) {
                assert!(is_red(p), "rotate={rotate}: ({x},{y}) is {p:?}, not red");
            } else {
                assert!(is_blue(p), "rotate={rotate}: ({x},{y}) is {p:?}, not blue");
            }
        }
    }
    // max_side applies to the upright picture: a portrait frame 45 x 80.
    let video = dir.path().join("r270/phone-270.mp4");
    let mut settings = TourSettings::default();
    settings.frames.max_side = 80;
    let tour = Tour::create_with(&video, &dir.path().join("small"), settings).unwrap();
    tour.run_frames(&Progress::new()).unwrap();
    let f = &tour.load_frames().unwrap().frames[0];
    assert_eq!((f.width, f.height), (45, 80));
    // `info` says how it is stored and shown.
    let (ok, text) = tourlabel(&[OsStr::new("info"), video.as_os_str()]);
    assert!(ok, "{text}");
    assert!(
        text.contains("size:         90x160 (stored 160x90, turned 90° clockwise"),
        "{text}"
    );
}

/// Frame k of the VFR fixture has luma 20 + 5k: the frame number read back from a JPEG.
fn frame_number(img: &image::RgbImage) -> i64 {
    let mean = img.pixels().map(|p| p[1] as f64).sum::<f64>() / (img.len() / 3) as f64;
    // JPEG frames are full range: y = 16 + rgb * 219 / 255.
    let y = 16.0 + mean * 219.0 / 255.0;
    ((y - 20.0) / 5.0).round() as i64
}

/// A variable-frame-rate video like a screen recording: 1 s at 10 fps, 2 s at 2 fps, 1 s at
/// 25 fps, with jittered timestamps; frame k is a flat gray of luma 20 + 5k (lossless H.264).
fn vfr_video(path: &Path) {
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "color=c=black:s=160x90:r=10:d=1",
        "-f",
        "lavfi",
        "-i",
        "color=c=black:s=160x90:r=2:d=2",
        "-f",
        "lavfi",
        "-i",
        "color=c=black:s=160x90:r=25:d=1",
        "-filter_complex",
        "[0][1][2]concat=n=3:v=1,setpts='PTS+0.013*sin(N)/TB',\
         geq=lum='20+5*N':cb=128:cr=128,format=yuv420p",
        "-fps_mode",
        "vfr",
        "-c:v",
        "libx264",
        "-preset",
        "ultrafast",
        "-qp",
        "0",
        path.to_str().unwrap(),
    ]);
}

/// Every video frame's presentation time, as ffprobe decodes them.
fn ffprobe_frame_times(video: &Path) -> Vec<f64> {
    let o = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-of", "json"])
        .args(["-show_entries", "frame=pts_time"])
        .arg(video)
        .output()
        .unwrap();
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    json["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["pts_time"].as_str().unwrap().parse().unwrap())
        .collect()
}

#[test]
fn variable_frame_rate_timestamps_are_the_frames_own() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("screen.mp4");
    vfr_video(&video);
    let truth = ffprobe_frame_times(&video);
    assert_eq!(truth.len(), 39);
    let info = video::probe(&Ffmpeg::locate().unwrap(), &video).unwrap();
    assert!(info.variable_frame_rate, "{info:?}");
    assert_eq!(info.video_start_time, 0.0);

    let fps = 4.0;
    // The rule: the first frame in every 1/fps-long interval from the stream's start; an
    // interval without a frame gives none (no duplicates, no retimed frames).
    let mut expected: Vec<(usize, f64)> = Vec::new();
    let mut last_bin = -1i64;
    for (k, &t) in truth.iter().enumerate() {
        let bin = (t * fps + 1e-6).floor() as i64;
        if bin > last_bin {
            expected.push((k, t));
            last_bin = bin;
        }
    }
    // The 2 fps stretch leaves intervals empty: fewer frames than 4 s * 4 fps.
    assert!(expected.len() < 16 && expected.len() > 8, "{expected:?}");

    let mut settings = TourSettings::default();
    settings.frames.fps = fps;
    settings.subtitles.cue_window_s = 0.0;
    let tour = Tour::create_with(&video, &dir.path().join("t"), settings).unwrap();
    tour.run_frames(&Progress::new()).unwrap();
    let frames = tour.load_frames().unwrap();
    let got: Vec<f64> = frames.frames.iter().map(|f| f.timestamp).collect();
    let want: Vec<f64> = expected
        .iter()
        .map(|(_, t)| (t * 1e6).round() / 1e6)
        .collect();
    assert_eq!(got, want);
    for (f, (k, t)) in frames.frames.iter().zip(&expected) {
        assert_eq!(f.pts_time, Some(*t));
        // The picture is that very frame, not a neighbour.
        let img = image::open(tour.frames_dir().join(&f.file))
            .unwrap()
            .to_rgb8();
        assert_eq!(frame_number(&img), *k as i64, "{} at {t}", f.file);
    }

    // Cues map to the frames shown during them: 1.40-1.60 holds only the frame at ~1.487;
    // 2.10-2.40 falls between the 2 fps frames (1.99 and 2.51), so no frame gets it.
    std::fs::write(
        video.with_extension("srt"),
        "1\n00:00:01,400 --> 00:00:01,600\nthe kitchen table\n\n\
         2\n00:00:02,100 --> 00:00:02,400\na chair\n",
    )
    .unwrap();
    tour.run_subtitles(None, &Progress::new()).unwrap();
    let (_, kw) = tour.run_keywords(&Progress::new()).unwrap();
    let with_cue = |c: usize| -> Vec<f64> {
        kw.frames
            .iter()
            .zip(&frames.frames)
            .filter(|(k, _)| k.cues.contains(&c))
            .map(|(_, f)| f.timestamp)
            .collect()
    };
    let at_1_5 = truth
        .iter()
        .copied()
        .find(|t| (1.4..=1.6).contains(t))
        .unwrap();
    assert_eq!(with_cue(0), [(at_1_5 * 1e6).round() / 1e6]);
    assert!(with_cue(1).is_empty(), "{:?}", with_cue(1));
}

/// A video with three subtitle tracks: French (marked default), English, German.
fn multi_track_video(dir: &Path, ext: &str) -> PathBuf {
    let fr = srt(dir, "fr.srt", "la table de cuisine");
    let en = srt(dir, "en.srt", "the kitchen table");
    let de = srt(dir, "de.srt", "der Küchentisch");
    let out = dir.join(format!("house.{ext}"));
    let codec = if ext == "mp4" { "mov_text" } else { "srt" };
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=size=160x90:rate=5:duration=2",
        "-i",
        fr.to_str().unwrap(),
        "-i",
        en.to_str().unwrap(),
        "-i",
        de.to_str().unwrap(),
        "-map",
        "0:v",
        "-map",
        "1",
        "-map",
        "2",
        "-map",
        "3",
        "-c:v",
        "libx264",
        "-preset",
        "ultrafast",
        "-c:s",
        codec,
        "-metadata:s:s:0",
        "language=fra",
        "-metadata:s:s:1",
        "language=eng",
        "-metadata:s:s:2",
        "language=ger",
        "-disposition:s:0",
        "default",
        "-disposition:s:1",
        "0",
        "-disposition:s:2",
        "0",
        out.to_str().unwrap(),
    ]);
    out
}

fn cue_text(tour: &Tour) -> String {
    tour.load_cues().unwrap()[0].text.clone()
}

#[test]
fn subtitle_tracks_by_number_and_language() {
    for ext in ["mp4", "mkv"] {
        let dir = tempfile::tempdir().unwrap();
        let video = multi_track_video(dir.path(), ext);
        let info = video::probe(&Ffmpeg::locate().unwrap(), &video).unwrap();
        let langs: Vec<(u32, Option<&str>, bool)> = info
            .subtitle_streams
            .iter()
            .map(|s| (s.track, s.language.as_deref(), s.default))
            .collect();
        assert_eq!(
            langs,
            [
                (1, Some("fra"), true),
                (2, Some("eng"), false),
                (3, Some("ger"), false)
            ],
            "{ext}"
        );
        let p = Progress::new();
        let mut tour = Tour::create(&video, &dir.path().join("t")).unwrap();
        // Default: English (the keyword step reads English), although French is the default.
        let source = tour.find_subtitle_source(None).unwrap();
        assert!(
            matches!(
                &source,
                SubtitleSource::Embedded {
                    track: 2,
                    stream: 2,
                    ..
                }
            ),
            "{source:?}"
        );
        assert!(
            source
                .describe()
                .starts_with("subtitle track 2 (eng, stream #2)"),
            "{}",
            source.describe()
        );
        tour.run_subtitles(None, &p).unwrap();
        assert_eq!(cue_text(&tour), "the kitchen table", "{ext}");
        // By number, and by language in any code form.
        let choices: [(Option<u32>, Option<&str>, &str); 5] = [
            (Some(1), None, "la table de cuisine"),
            (Some(3), None, "der Küchentisch"),
            (None, Some("fr"), "la table de cuisine"),
            (None, Some("German"), "der Küchentisch"),
            (None, Some("deu"), "der Küchentisch"),
        ];
        for (track, language, text) in choices {
            tour.config.settings.subtitles.track = track;
            tour.config.settings.subtitles.language = language.map(String::from);
            tour.save().unwrap();
            tour.run_subtitles(None, &p).unwrap();
            assert_eq!(cue_text(&tour), text, "{ext} {track:?} {language:?}");
        }
        // What does not exist: an error that lists what does.
        for (track, language, asked) in [
            (Some(4), None, "there is no subtitle track 4"),
            (
                None,
                Some("spa"),
                "there is no text subtitle track in language \"spa\"",
            ),
        ] {
            tour.config.settings.subtitles.track = track;
            tour.config.settings.subtitles.language = language.map(String::from);
            let e = tour.run_subtitles(None, &p).unwrap_err();
            assert!(matches!(e, TourError::NoSuchSubtitles { .. }), "{e:?}");
            let e = e.to_string();
            assert!(e.contains(asked), "{e}");
            for listed in [
                "track 1 (fra",
                "track 2 (eng",
                "track 3 (ger",
                "--subtitle-track N",
            ] {
                assert!(e.contains(listed), "{listed} missing in: {e}");
            }
        }
        // Both at once is a settings error.
        tour.config.settings.subtitles.track = Some(1);
        tour.config.settings.subtitles.language = Some("fr".into());
        assert!(tour.save().unwrap_err().to_string().contains("not both"));
    }
}

#[test]
fn subtitle_choice_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let video = multi_track_video(dir.path(), "mkv");
    let out = dir.path().join("t");
    let os = |s: &str| std::ffi::OsString::from(s);
    // `info` lists the tracks.
    let (ok, text) = tourlabel(&[os("info"), video.clone().into()]);
    assert!(ok, "{text}");
    assert!(
        text.contains("track 1 (fra, subrip, default, stream #1)"),
        "{text}"
    );
    assert!(text.contains("track 3 (ger, subrip, stream #3)"), "{text}");
    assert!(text.contains("audio:        none"), "{text}");
    // `new` with a language that does not exist: fails, listing the tracks.
    let (ok, text) = tourlabel(&[
        os("new"),
        video.clone().into(),
        os("--out"),
        out.clone().into(),
        os("--subtitle-language"),
        os("it"),
    ]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("no text subtitle track in language \"it\"") && text.contains("track 2 (eng"),
        "{text}"
    );
    let (ok, text) = tourlabel(&[
        os("new"),
        video.clone().into(),
        os("--out"),
        out.clone().into(),
        os("--subtitle-language"),
        os("fr"),
    ]);
    assert!(ok, "{text}");
    assert!(
        text.contains("subtitles: subtitle track 1 (fra, stream #1)"),
        "{text}"
    );
    assert_eq!(
        Tour::open(&out)
            .unwrap()
            .config
            .settings
            .subtitles
            .language
            .as_deref(),
        Some("fr")
    );
    let (ok, text) = tourlabel(&[os("subtitles"), out.clone().into()]);
    assert!(ok && text.contains("subtitle track 1 (fra"), "{text}");
    assert_eq!(cue_text(&Tour::open(&out).unwrap()), "la table de cuisine");
    // `subtitles --subtitle-track 3`: remembered, replacing the language.
    let (ok, text) = tourlabel(&[
        os("subtitles"),
        out.clone().into(),
        os("--subtitle-track"),
        os("3"),
    ]);
    assert!(ok, "{text}");
    let tour = Tour::open(&out).unwrap();
    assert_eq!(tour.config.settings.subtitles.track, Some(3));
    assert_eq!(tour.config.settings.subtitles.language, None);
    assert_eq!(cue_text(&tour), "der Küchentisch");
    // A track that does not exist: an error, and tour.toml keeps track 3.
    let (ok, text) = tourlabel(&[
        os("subtitles"),
        out.clone().into(),
        os("--subtitle-track"),
        os("7"),
    ]);
    assert!(
        !ok && text.contains("there is no subtitle track 7"),
        "{text}"
    );
    assert_eq!(
        Tour::open(&out).unwrap().config.settings.subtitles.track,
        Some(3)
    );
    // A language-tagged sidecar counts for its language; other languages still come from
    // the embedded tracks.
    srt(dir.path(), "house.fr.srt", "a French sidecar lamp");
    let (ok, text) = tourlabel(&[
        os("subtitles"),
        out.clone().into(),
        os("--subtitle-language"),
        os("fra"),
    ]);
    assert!(ok && text.contains("sidecar file"), "{text}");
    assert_eq!(
        cue_text(&Tour::open(&out).unwrap()),
        "a French sidecar lamp"
    );
    let (ok, text) = tourlabel(&[
        os("subtitles"),
        out.clone().into(),
        os("--subtitle-language"),
        os("en"),
    ]);
    assert!(ok && text.contains("subtitle track 2 (eng"), "{text}");
    assert_eq!(cue_text(&Tour::open(&out).unwrap()), "the kitchen table");
}

#[test]
fn no_audio_is_a_clear_error_before_any_model() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("silent walk.mp4");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=size=160x90:rate=5:duration=1",
        "-c:v",
        "libx264",
        "-preset",
        "ultrafast",
        video.to_str().unwrap(),
    ]);
    let out = dir.path().join("t");
    let (ok, text) = tourlabel(&[
        OsStr::new("new"),
        video.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    assert!(ok, "{text}");
    assert!(text.contains("audio:        none"), "{text}");
    // A model path that does not exist: were it loaded first, that would be the error.
    let (ok, text) = tourlabel(&[
        OsStr::new("transcribe"),
        out.as_os_str(),
        OsStr::new("--model"),
        dir.path().join("no-such-model").as_os_str(),
    ]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("silent walk.mp4 has no audio stream to transcribe; add subtitles instead")
            && text.contains("--srt FILE"),
        "{text}"
    );
    assert!(!text.contains("no-such-model"), "{text}");
    assert!(!Tour::open(&out).unwrap().transcript_srt().exists());
}

#[test]
fn paths_with_spaces_colons_percent_and_accents() {
    let dir = tempfile::tempdir().unwrap();
    let home = dir.path().join("my tour");
    std::fs::create_dir(&home).unwrap();
    let subs = srt(&home, "subs in.srt", "the kitchen table");
    let video = home.join("Maison été: salon.mp4");
    ffmpeg(&[
        "-f",
        "lavfi",
        "-i",
        "testsrc=size=160x90:rate=5:duration=3",
        "-i",
        subs.to_str().unwrap(),
        "-map",
        "0:v",
        "-map",
        "1",
        "-c:v",
        "libx264",
        "-preset",
        "ultrafast",
        "-c:s",
        "mov_text",
        "-metadata:s:s:0",
        "language=eng",
        video.to_str().unwrap(),
    ]);
    // Relative paths from inside "my tour": "visite: ..." would be taken by ffmpeg for a
    // protocol, and the '%' in the tour folder for a number in the image2 pattern.
    let rel_video = "Maison été: salon.mp4";
    let rel_out = "visite: 100% été";
    for args in [
        vec!["new", rel_video, "--out", rel_out],
        vec!["frames", rel_out],
        vec!["subtitles", rel_out],
        vec!["keywords", rel_out],
    ] {
        let (ok, text) = tourlabel_in(&home, &args);
        assert!(ok, "{args:?}: {text}");
    }
    let out = home.join(rel_out);
    let tour = Tour::open(&out).unwrap();
    let frames = tour.load_frames().unwrap();
    let t: Vec<f64> = frames.frames.iter().map(|f| f.timestamp).collect();
    assert_eq!(t, [0.0, 1.0, 2.0]);
    for f in &frames.frames {
        assert!(tour.frames_dir().join(&f.file).is_file());
    }
    assert!(
        matches!(&frames.source, FramesSource::Video { path, .. } if path.ends_with("Maison été: salon.mp4"))
    );
    assert_eq!(cue_text(&tour), "the kitchen table");
    let kw = tour.load_keywords().unwrap();
    assert_eq!(kw.frames[1].labels[0].name, "table");
    // A sidecar beside the odd name is found as well.
    srt(&home, "Maison été: salon.srt", "a sidecar chair");
    tour.run_subtitles(None, &Progress::new()).unwrap();
    assert_eq!(cue_text(&tour), "a sidecar chair");
}
