//! Running COLMAP: fake `colmap` scripts that fail, hang, write garbage or a tiny model (errors,
//! cancel of the process group, model choice, no half-written output), and one real COLMAP
//! failure on 8 kitchen frames that must say what to do.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::{Path, PathBuf};

use std::time::{Duration, Instant};

use tourlabel::progress::Progress;
use tourlabel::reconstruct::{
    reconstruct, BackendChoice, CheckKind, ColmapSettings, MapperChoice, MatcherChoice,
    ReconstructError,
};

fn three_images(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    for i in 0..3 {
        let img = image::RgbImage::from_fn(16, 12, |x, y| {
            image::Rgb([(x * 10) as u8, (y * 20) as u8, i * 50])
        });
        img.save(dir.join(format!("{i:04}.png"))).unwrap();
    }
}

/// A bash script standing in for colmap.
fn fake_colmap(dir: &Path, body: &str) -> PathBuf {
    fake_colmap_with_help(dir, "COLMAP 3.8 -- fake", body)
}

/// A fake colmap whose `colmap help` prints `help` (the commands it lists, one per line).
fn fake_colmap_with_help(dir: &Path, help: &str, body: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = dir.join("colmap");
    let script = format!(
        "#!/bin/bash\nsub=$1; shift\nif [ \"$sub\" = help ] || [ \"$1\" = -h ]; then printf '{help}\\n'; exit 0; fi\nout=\"\"\nwhile [ $# -gt 0 ]; do if [ \"$1\" = --output_path ]; then out=$2; fi; shift; done\n{body}\n"
    );
    std::fs::write(&path, script).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

fn settings_for(colmap: PathBuf) -> ColmapSettings {
    ColmapSettings {
        colmap,
        // not Auto: a pycolmap venv on this machine must not replace the fake
        backend: BackendChoice::Binary,
        ..ColmapSettings::default()
    }
}

/// Nothing but the images and the tool are left in `parent` besides `keep`.
fn leftovers(parent: &Path) -> Vec<String> {
    std::fs::read_dir(parent)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.') || n == "out")
        .collect()
}

#[test]
fn missing_colmap_says_how_to_install_it() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let settings = settings_for(tmp.path().join("no-such-colmap"));
    let err = reconstruct(
        &tmp.path().join("images"),
        &tmp.path().join("out"),
        &settings,
        &Progress::new(),
    )
    .unwrap_err();
    assert!(
        matches!(err, ReconstructError::ColmapMissing { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("apt-get install colmap"), "{err}");
    assert!(
        leftovers(tmp.path()).is_empty(),
        "{:?}",
        leftovers(tmp.path())
    );
}

#[test]
fn failing_colmap_quotes_the_end_of_its_log() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let colmap = fake_colmap(
        tmp.path(),
        "for i in $(seq 1 40); do echo \"log line $i\"; done\nsleep 0.3\necho 'F1214 sift.cc:42] Check failed: boom' >&2\nexit 3",
    );
    let err = reconstruct(
        &tmp.path().join("images"),
        &tmp.path().join("out"),
        &settings_for(colmap),
        &Progress::new(),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(
            err,
            ReconstructError::Failed {
                stage: "feature extraction",
                ..
            }
        ),
        "{text}"
    );
    assert!(
        text.contains("exit code 3")
            && text.contains("Check failed: boom")
            && text.contains("log line 40"),
        "{text}"
    );
    assert!(
        !text.contains("log line 5\n"),
        "only the last lines are quoted: {text}"
    );
    assert!(tmp.path().join("out.failed.log").is_file());
    assert!(
        leftovers(tmp.path()).is_empty(),
        "{:?}",
        leftovers(tmp.path())
    );
}

#[test]
fn garbage_model_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let colmap = fake_colmap(
        tmp.path(),
        "head -c 300 /dev/urandom\nif [ \"$sub\" = mapper ]; then mkdir -p \"$out/0\"; for f in cameras images points3D; do printf 'garbage!!!' > \"$out/0/$f.bin\"; done; fi\nexit 0",
    );
    let err = reconstruct(
        &tmp.path().join("images"),
        &tmp.path().join("out"),
        &settings_for(colmap),
        &Progress::new(),
    )
    .unwrap_err();
    assert!(matches!(err, ReconstructError::BadModel { .. }), "{err}");
    assert!(err.to_string().contains("images.bin"), "{err}");
    assert!(
        leftovers(tmp.path()).is_empty(),
        "{:?}",
        leftovers(tmp.path())
    );
}

#[test]
fn mapper_without_a_model_says_what_to_try() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let colmap = fake_colmap(
        tmp.path(),
        "if [ \"$sub\" = mapper ]; then echo 'Finding good initial image pair'; echo '  => No good initial image pair found.'; echo 'ERROR: failed to create sparse model'; exit 1; fi\nexit 0",
    );
    let err = reconstruct(
        &tmp.path().join("images"),
        &tmp.path().join("out"),
        &settings_for(colmap),
        &Progress::new(),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, ReconstructError::MapperGaveUp { images: 3, .. }),
        "{text}"
    );
    for words in [
        "No good initial image pair found",
        "more frames",
        "exhaustive",
        "max image size",
    ] {
        assert!(text.contains(words), "{words:?} missing in: {text}");
    }
}

fn alive(pid: u32) -> bool {
    // A zombie (state Z) counts as dead.
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => {
            stat.rsplit(')')
                .next()
                .and_then(|s| s.split_whitespace().next())
                != Some("Z")
        }
        Err(_) => false,
    }
}

#[test]
fn cancel_kills_the_hanging_process_group_promptly() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let pids = tmp.path().join("pids");
    let colmap = fake_colmap(
        tmp.path(),
        &format!(
            "echo 'Processed file [1/3]'\nsleep 1000 &\necho \"$$ $!\" > {}\nwait",
            pids.display()
        ),
    );
    let progress = Progress::new();
    let watcher = progress.clone();
    let images = tmp.path().join("images");
    let out = tmp.path().join("out");
    let handle =
        std::thread::spawn(move || reconstruct(&images, &out, &settings_for(colmap), &progress));
    let start = Instant::now();
    while !pids.exists() && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let text = std::fs::read_to_string(&pids).unwrap();
    let ids: Vec<u32> = text
        .split_whitespace()
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(ids.len(), 2);
    // the log was streamed into the progress before cancelling
    let t = Instant::now();
    while watcher.stage_text() != "feature extraction 1/3" && t.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(watcher.stage_text(), "feature extraction 1/3");
    let cancelled_at = Instant::now();
    watcher.cancel();
    let result = handle.join().unwrap();
    let took = cancelled_at.elapsed();
    assert!(
        matches!(result, Err(ReconstructError::Cancelled)),
        "{result:?}"
    );
    assert!(took < Duration::from_secs(3), "cancel took {took:?}");
    let t = Instant::now();
    while ids.iter().any(|&p| alive(p)) && t.elapsed() < Duration::from_secs(2) {
        std::thread::sleep(Duration::from_millis(20));
    }
    for pid in ids {
        assert!(
            !alive(pid),
            "process {pid} of the group survived the cancel"
        );
    }
    assert!(
        leftovers(tmp.path()).is_empty(),
        "{:?}",
        leftovers(tmp.path())
    );
}

/// A valid tiny model that passes the model checks: `images` images named like
/// [`three_images`]' frames (`0000.png`, ...), 20 cm apart on a line, and `points` points on a
/// grid in front of them, each seen 3 times (error 0.5 px).
fn tiny_model(dir: &Path, images: u32, points: u64) {
    tiny_model_with_step(dir, images, points, 0.2);
}

/// [`tiny_model`] with the cameras `step` apart (0: all at one spot, which the checks reject).
fn tiny_model_with_step(dir: &Path, images: u32, points: u64, step: f64) {
    use tourlabel::scene::{
        Camera, CameraId, Image, ImageId, Keypoint, Point3D, Point3DId, Reconstruction,
        TrackElement,
    };
    let mut rec = Reconstruction::default();
    rec.cameras.insert(
        CameraId(1),
        Camera::pinhole(CameraId(1), 16, 12, 10.0, 10.0, 8.0, 6.0),
    );
    for i in 1..=images {
        rec.images.insert(
            ImageId(i),
            Image {
                id: ImageId(i),
                rotation: glam::DQuat::IDENTITY,
                translation: glam::DVec3::new(-step * f64::from(i), 0.0, 0.0),
                camera_id: CameraId(1),
                name: format!("{:04}.png", i - 1),
                keypoints: Vec::new(),
            },
        );
    }
    for p in 1..=points {
        let id = Point3DId(p);
        let mut track = Vec::new();
        for j in 0..3 {
            let image_id = ImageId(((p + j) % u64::from(images)) as u32 + 1);
            let Some(image) = rec.images.get_mut(&image_id) else {
                continue;
            };
            track.push(TrackElement {
                image_id,
                point2d_idx: image.keypoints.len() as u32,
            });
            image.keypoints.push(Keypoint {
                xy: glam::DVec2::new(8.0, 6.0),
                point3d_id: Some(id),
            });
        }
        let g = |k: u64| (p / k % 5) as f64 * 0.5;
        rec.points3d.insert(
            id,
            Point3D {
                id,
                xyz: glam::DVec3::new(g(1) - 1.0, g(5), 2.0 + g(25)),
                rgb: [0; 3],
                error: 0.5,
                track,
            },
        );
    }
    tourlabel::io::colmap::write_model_bin(dir, &rec).unwrap();
}

#[test]
fn largest_model_is_chosen_and_the_output_appears_whole() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    // model 0: 2 images 90 points; model 1: 3 images 10 points; model 2: 3 images 20 points
    let templates = tmp.path().join("templates");
    for (m, imgs, pts) in [(0, 2, 90), (1, 3, 10), (2, 3, 20)] {
        tiny_model(&templates.join(m.to_string()), imgs, pts);
    }
    let mapper = format!(
        "if [ \"$sub\" = mapper ]; then cp -r {}/* \"$out/\"; echo 'Registering image #3 (2)'; fi\n",
        templates.display()
    );
    let colmap = fake_colmap(
        tmp.path(),
        &format!(
            "echo \"$sub\" >> {}/calls\n{mapper}exit 0",
            tmp.path().display()
        ),
    );
    let out = tmp.path().join("out");
    // an older complete result is replaced
    std::fs::create_dir_all(out.join("old")).unwrap();
    let progress = Progress::new();
    let settings = ColmapSettings {
        matcher: MatcherChoice::Sequential,
        ..settings_for(colmap)
    };
    let result = reconstruct(&tmp.path().join("images"), &out, &settings, &progress).unwrap();
    assert_eq!(result.model_dir, out.join("sparse/2"));
    assert_eq!(
        (result.registered_images, result.points, result.models),
        (3, 20, 3)
    );
    assert!(out.join("reconstruct.json").is_file() && out.join("colmap.log").is_file());
    assert!(!out.join("old").exists());
    assert_eq!(tourlabel::reconstruct::read_output(&out).unwrap(), result);
    let calls = std::fs::read_to_string(tmp.path().join("calls")).unwrap();
    assert_eq!(calls, "feature_extractor\nsequential_matcher\nmapper\n");
    let log = std::fs::read_to_string(out.join("colmap.log")).unwrap();
    assert!(
        log.contains("--SiftExtraction.use_gpu 0") && log.contains("--ImageReader.single_camera 1"),
        "{log}"
    );
    assert!(
        log.contains("--SequentialMatching.overlap 10") && log.contains("SIMPLE_RADIAL"),
        "{log}"
    );
    assert!(
        progress
            .stage_text()
            .starts_with("done: 3/3 images, 20 points"),
        "{}",
        progress.stage_text()
    );
    let hidden: Vec<_> = leftovers(tmp.path())
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
}

/// A sequential run whose largest model holds too few images (a walk split in two) is matched
/// exhaustively and mapped again; the better result is kept and both attempts are reported.
#[test]
fn a_walk_still_split_after_exhaustive_matching_is_mapped_globally_where_colmap_can() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let templates = tmp.path().join("templates");
    tiny_model(&templates.join("split/0"), 2, 50);
    tiny_model(&templates.join("split/1"), 1, 40);
    tiny_model(&templates.join("whole/0"), 3, 30);
    let body = format!(
        "echo \"$sub\" >> {calls}\n\
         if [ \"$sub\" = mapper ]; then cp -r {t}/split/* \"$out/\"; fi\n\
         if [ \"$sub\" = global_mapper ]; then cp -r {t}/whole/* \"$out/\"; fi\n\
         exit 0",
        calls = tmp.path().join("calls").display(),
        t = templates.display()
    );
    let help = "COLMAP 3.14 -- fake\\n  feature_extractor\\n  global_mapper\\n  mapper";
    let colmap = fake_colmap_with_help(tmp.path(), help, &body);
    let out = tmp.path().join("out");
    let settings = ColmapSettings {
        matcher: MatcherChoice::Sequential,
        mapper: MapperChoice::Incremental,
        ..settings_for(colmap)
    };
    let result = reconstruct(
        &tmp.path().join("images"),
        &out,
        &settings,
        &Progress::new(),
    )
    .unwrap();
    let calls = std::fs::read_to_string(tmp.path().join("calls")).unwrap();
    assert_eq!(
        calls,
        "feature_extractor\nsequential_matcher\nmapper\nexhaustive_matcher\nmapper\nglobal_mapper\n"
    );
    // More images wins over more points.
    assert_eq!(
        (result.registered_images, result.points, result.models),
        (3, 30, 1)
    );
    assert_eq!(result.mapper, MapperChoice::Global);
    let attempts: Vec<_> = result
        .attempts
        .iter()
        .map(|a| (a.matcher, a.mapper, a.registered_images))
        .collect();
    assert_eq!(
        attempts,
        [
            (MatcherChoice::Sequential, MapperChoice::Incremental, 2),
            (MatcherChoice::Exhaustive, MapperChoice::Incremental, 2),
            (MatcherChoice::Exhaustive, MapperChoice::Global, 3),
        ]
    );
    assert_eq!(
        result.timings.last().map(|t| t.stage.as_str()),
        Some("global mapping (retry)")
    );
    assert!(!out.join("sparse/1").exists() && !out.join("sparse-retry").exists());
}

#[test]
fn a_split_walk_is_matched_exhaustively_and_mapped_again() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let templates = tmp.path().join("templates");
    tiny_model(&templates.join("split/0"), 2, 50);
    tiny_model(&templates.join("split/1"), 1, 40);
    tiny_model(&templates.join("whole/0"), 3, 70);
    let marker = tmp.path().join("exhaustive-ran");
    let body = format!(
        "echo \"$sub\" >> {calls}\n\
         if [ \"$sub\" = exhaustive_matcher ]; then touch {marker}; fi\n\
         if [ \"$sub\" = mapper ]; then if [ -e {marker} ]; then cp -r {t}/whole/* \"$out/\"; else cp -r {t}/split/* \"$out/\"; fi; fi\n\
         exit 0",
        calls = tmp.path().join("calls").display(),
        marker = marker.display(),
        t = templates.display()
    );
    let colmap = fake_colmap(tmp.path(), &body);
    let out = tmp.path().join("out");
    let settings = ColmapSettings {
        matcher: MatcherChoice::Sequential,
        ..settings_for(colmap.clone())
    };
    let result = reconstruct(
        &tmp.path().join("images"),
        &out,
        &settings,
        &Progress::new(),
    )
    .unwrap();
    let calls = std::fs::read_to_string(tmp.path().join("calls")).unwrap();
    assert_eq!(
        calls,
        "feature_extractor\nsequential_matcher\nmapper\nexhaustive_matcher\nmapper\n"
    );
    assert_eq!(
        (result.registered_images, result.points, result.models),
        (3, 70, 1)
    );
    let attempts: Vec<_> = result
        .attempts
        .iter()
        .map(|a| (a.matcher, a.registered_images, a.models))
        .collect();
    assert_eq!(
        attempts,
        [
            (MatcherChoice::Sequential, 2, 2),
            (MatcherChoice::Exhaustive, 3, 1)
        ]
    );
    let stages: Vec<&str> = result.timings.iter().map(|t| t.stage.as_str()).collect();
    assert_eq!(
        stages,
        [
            "feature extraction",
            "matching",
            "mapping",
            "matching (exhaustive retry)",
            "mapping (retry)"
        ]
    );
    assert!(!out.join("sparse-retry").exists() && out.join("sparse/0").is_dir());
    assert!(
        !out.join("sparse/1").exists(),
        "the split models were replaced"
    );

    // Retries off: the split result stands.
    let tmp2 = tempfile::tempdir().unwrap();
    three_images(&tmp2.path().join("images"));
    std::fs::remove_file(tmp.path().join("calls")).unwrap();
    std::fs::remove_file(&marker).unwrap();
    let settings = ColmapSettings {
        retry_below_share: 0.0,
        ..settings
    };
    let result = reconstruct(
        &tmp2.path().join("images"),
        &tmp2.path().join("out"),
        &settings,
        &Progress::new(),
    )
    .unwrap();
    assert_eq!((result.registered_images, result.models), (2, 2));
    assert_eq!(result.attempts.len(), 1);
}

/// A model that fails its checks (cameras collapsed to one spot) is not kept even when it holds
/// more frames: the global mapper's smaller model that passes wins, and reconstruct.json says
/// which strategy won and records every check's figure.
#[test]
fn a_model_failing_its_checks_gives_way_to_one_that_passes() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let templates = tmp.path().join("templates");
    tiny_model_with_step(&templates.join("collapsed/0"), 3, 60, 0.0);
    tiny_model(&templates.join("good/0"), 2, 40);
    let body = format!(
        "if [ \"$sub\" = mapper ]; then cp -r {t}/collapsed/* \"$out/\"; fi\n\
         if [ \"$sub\" = global_mapper ]; then cp -r {t}/good/* \"$out/\"; fi\n\
         exit 0",
        t = templates.display()
    );
    let help = "COLMAP 3.14 -- fake\\n  feature_extractor\\n  global_mapper\\n  mapper";
    let colmap = fake_colmap_with_help(tmp.path(), help, &body);
    let out = tmp.path().join("out");
    // 3 images: auto matching is exhaustive, so the global mapper is the only retry.
    let result = reconstruct(
        &tmp.path().join("images"),
        &out,
        &settings_for(colmap),
        &Progress::new(),
    )
    .unwrap();
    assert_eq!((result.registered_images, result.points), (2, 40));
    assert_eq!(result.mapper, MapperChoice::Global);
    assert_eq!(result.kept_attempt, Some(1));
    assert_eq!(result.strategy, "exhaustive matching + global mapper");
    let first = result.attempts[0].checks.as_ref().unwrap();
    let failed: Vec<CheckKind> = first.failures().map(|c| c.check).collect();
    assert_eq!(failed, [CheckKind::Baseline], "{}", first.verdict());
    assert_eq!(result.attempts[0].registered_images, 3);
    let kept = result.checks.as_ref().unwrap();
    assert!(kept.passed(), "{}", kept.verdict());
    assert_eq!(result.sentence(), "2 of 3 frames registered in 1 model");
    assert!(result.warning().unwrap().contains("67%"));
    let json = std::fs::read_to_string(out.join("reconstruct.json")).unwrap();
    for key in [
        "\"strategy\"",
        "\"kept_attempt\"",
        "\"registered-share\"",
        "\"baseline\"",
        "\"figure\"",
    ] {
        assert!(json.contains(key), "{key} missing in reconstruct.json");
    }
    assert_eq!(tourlabel::reconstruct::read_output(&out).unwrap(), result);
}

/// When every strategy's model fails its checks, the run fails, naming each strategy, what it
/// registered, the check that failed with its figure, and what to try; no output appears.
#[test]
fn every_strategy_failing_its_checks_fails_the_step_with_what_was_tried() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    let templates = tmp.path().join("templates");
    tiny_model(&templates.join("one/0"), 1, 30);
    tiny_model_with_step(&templates.join("collapsed/0"), 3, 30, 0.0);
    let body = format!(
        "echo \"$sub\" >> {calls}\n\
         if [ \"$sub\" = mapper ]; then cp -r {t}/one/* \"$out/\"; fi\n\
         if [ \"$sub\" = global_mapper ]; then cp -r {t}/collapsed/* \"$out/\"; fi\n\
         exit 0",
        calls = tmp.path().join("calls").display(),
        t = templates.display()
    );
    let help = "COLMAP 3.14 -- fake\\n  feature_extractor\\n  global_mapper\\n  mapper";
    let colmap = fake_colmap_with_help(tmp.path(), help, &body);
    let out = tmp.path().join("out");
    let settings = ColmapSettings {
        matcher: MatcherChoice::Sequential,
        ..settings_for(colmap)
    };
    let err = reconstruct(
        &tmp.path().join("images"),
        &out,
        &settings,
        &Progress::new(),
    )
    .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, ReconstructError::NoModelPassed { images: 3, .. }),
        "{text}"
    );
    let calls = std::fs::read_to_string(tmp.path().join("calls")).unwrap();
    assert_eq!(
        calls,
        "feature_extractor\nsequential_matcher\nmapper\nexhaustive_matcher\nmapper\nglobal_mapper\n"
    );
    for words in [
        "sequential matching + incremental mapper: 1 of 3 frames registered in 1 model",
        "exhaustive matching + incremental mapper: 1 of 3 frames",
        "exhaustive matching + global mapper: 3 of 3 frames",
        "registered share (1 of 3 frames (33%), at least 50% needed)",
        "baseline vs scene (median step between neighbouring frames 0.000e0",
        "higher frame rate",
        "more features",
    ] {
        assert!(text.contains(words), "{words:?} missing in: {text}");
    }
    // This colmap has a global mapper, so pycolmap is not the advice.
    assert!(!text.contains("setup pycolmap"), "{text}");
    assert!(!out.exists());
    assert!(tmp.path().join("out.failed.log").is_file());
}

/// Real COLMAP 3.8: 8 of the kitchen photos (every third) at 800 px do not give the mapper an
/// initial pair. The error must say so and what to try.
#[test]
fn real_colmap_gives_up_on_eight_kitchen_frames_with_advice() {
    let tmp = tempfile::tempdir().unwrap();
    let images = tmp.path().join("images");
    std::fs::create_dir_all(&images).unwrap();
    for i in (0..24).step_by(3) {
        let src = common::shared(&format!("data/kitchen/{i:02}.jpg"));
        let img = image::ImageReader::open(&src)
            .unwrap()
            .with_guessed_format()
            .unwrap()
            .decode()
            .unwrap();
        img.resize(800, 800, image::imageops::FilterType::Triangle)
            .to_rgb8()
            .save(images.join(format!("{i:02}.jpg")))
            .unwrap();
    }
    let settings = ColmapSettings {
        max_image_size: 800,
        matcher: MatcherChoice::Exhaustive,
        backend: BackendChoice::Binary,
        ..ColmapSettings::default()
    };
    let start = Instant::now();
    let err = reconstruct(
        &images,
        &tmp.path().join("out"),
        &settings,
        &Progress::new(),
    )
    .unwrap_err();
    println!(
        "real COLMAP on 8 kitchen frames gave up after {:.1} s",
        start.elapsed().as_secs_f64()
    );
    let text = err.to_string();
    assert!(
        matches!(err, ReconstructError::MapperGaveUp { images: 8, .. }),
        "{text}"
    );
    for words in [
        "No good initial image pair found",
        "more frames",
        "higher resolution",
        "exhaustive matching",
    ] {
        assert!(text.contains(words), "{words:?} missing in: {text}");
    }
    assert!(!tmp.path().join("out").exists());
}

/// Real COLMAP 3.8 through `reconstruct` on the fox fixture's 12 frames (800 px): every stage
/// streams into the progress, the model registers the frames and reads back with the counts
/// the runner reported.
#[test]
fn real_colmap_reconstructs_the_fox_frames() {
    let fox = common::fox::fox_model();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("original");
    let settings = ColmapSettings {
        max_image_size: 800,
        backend: BackendChoice::Binary,
        ..ColmapSettings::default()
    };
    let progress = Progress::new();
    let seen = std::sync::Mutex::new(std::collections::BTreeSet::new());
    let done = std::sync::atomic::AtomicBool::new(false);
    let start = Instant::now();
    let result = std::thread::scope(|s| {
        s.spawn(|| {
            while !done.load(std::sync::atomic::Ordering::Relaxed) {
                let stage = progress.stage_text();
                let kind = stage.split([' ', ':']).next().unwrap_or("").to_string();
                seen.lock().unwrap().insert(kind);
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        let r = reconstruct(&fox.images_dir, &out, &settings, &progress);
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        r
    })
    .unwrap();
    println!(
        "real COLMAP on the 12 fox frames: {:.1} s, {}/{} images, {} points, {:?}",
        start.elapsed().as_secs_f64(),
        result.registered_images,
        result.input_images,
        result.points,
        result.timings
    );
    assert_eq!(
        result.matcher,
        MatcherChoice::Exhaustive,
        "auto picks exhaustive below 30 images"
    );
    // The good real fixture passes every model check; its figures show the margins.
    let checks = result.checks.as_ref().unwrap();
    for c in &checks.checks {
        println!("  fox check {:?}: {:?} ({})", c.check, c.figure, c.detail);
    }
    assert!(checks.passed(), "{}", checks.verdict());
    assert!(
        result.registered_images >= 10 && result.points > 1000,
        "{result:?}"
    );
    let rec = tourlabel::io::colmap::read_model(&result.model_dir).unwrap();
    assert_eq!(
        (rec.images.len() as u64, rec.points3d.len() as u64),
        (result.registered_images, result.points)
    );
    let mut seen = seen.into_inner().unwrap();
    seen.insert(
        progress
            .stage_text()
            .split([' ', ':'])
            .next()
            .unwrap_or("")
            .to_string(),
    );
    for stage in ["feature", "matching", "mapping", "done"] {
        assert!(seen.contains(stage), "stage {stage} never shown: {seen:?}");
    }
    // extraction, matching, mapping, and the stability probes of the kept model
    assert_eq!(result.timings.len(), 4, "{:?}", result.timings);
    assert_eq!(result.timings[3].stage, "mapping stability probes");
    let stability = checks
        .checks
        .iter()
        .find(|c| c.check == tourlabel::reconstruct::CheckKind::Stability)
        .unwrap();
    assert!(stability.figure.is_some_and(|f| f < 0.05), "{stability:?}");
}

#[test]
fn plausible_headers_with_a_garbage_body_are_caught_by_the_full_read() {
    let tmp = tempfile::tempdir().unwrap();
    three_images(&tmp.path().join("images"));
    // counts 1 camera / 1 image / 1 point, then 0xff bytes (camera model id -1)
    let colmap = fake_colmap(
        tmp.path(),
        "if [ \"$sub\" = mapper ]; then mkdir -p \"$out/0\"; for f in cameras images points3D; do { printf '\\x01\\x00\\x00\\x00\\x00\\x00\\x00\\x00'; head -c 200 /dev/zero | tr '\\0' '\\377'; } > \"$out/0/$f.bin\"; done; fi\nexit 0",
    );
    let err = reconstruct(
        &tmp.path().join("images"),
        &tmp.path().join("out"),
        &settings_for(colmap),
        &Progress::new(),
    )
    .unwrap_err();
    assert!(matches!(err, ReconstructError::BadModel { .. }), "{err}");
    assert!(err.to_string().contains("cannot be read"), "{err}");
    assert!(!tmp.path().join("out").exists());
}
