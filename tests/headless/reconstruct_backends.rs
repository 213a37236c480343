//! The COLMAP backends against the real tools: Debian's colmap 3.8 detected with its option
//! names, a global mapper it does not have refused before any work, and pycolmap (the venv of
//! `tourlabel setup pycolmap`, which scripts/test makes) giving a model of the fox frames that
//! reads back and lines up with the binary's.

#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

use tourlabel::eval::{align_reconstructions, RansacConfig};
use tourlabel::progress::Progress;
use tourlabel::reconstruct::{
    read_output, reconstruct, reconstruct_from_poses, BackendChoice, ColmapBinary, ColmapSettings,
    MapperChoice, ReconstructError,
};

use crate::common;

/// The pycolmap Python: `TOURLABEL_PYCOLMAP_PYTHON` (scripts/test sets it after
/// `tourlabel setup pycolmap --venv .venv-pycolmap`), else the default venv. Missing is a
/// failure, not a skip.
fn pycolmap_python() -> PathBuf {
    let python = match std::env::var_os("TOURLABEL_PYCOLMAP_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => tourlabel::reconstruct::pycolmap::venv_python(
            &tourlabel::reconstruct::pycolmap::default_venv().unwrap(),
        ),
    };
    assert!(
        python.exists(),
        "{} is missing: run `tourlabel setup pycolmap` (scripts/test does, into .venv-pycolmap)",
        python.display()
    );
    python
}

#[test]
fn debian_colmap_is_detected_with_its_own_option_names() {
    let colmap = ColmapBinary::detect(Path::new("colmap")).unwrap();
    assert_eq!(colmap.version.as_deref(), Some("3.8"), "{colmap:?}");
    for command in ["feature_extractor", "sequential_matcher", "mapper"] {
        assert!(colmap.commands.contains(command), "{command}: {colmap:?}");
    }
    assert!(!colmap.commands.contains("global_mapper"));
    assert!(colmap.options.contains("SiftExtraction.max_image_size"));
    assert!(colmap.options.contains("SiftExtraction.max_num_features"));
    assert!(colmap
        .options
        .contains("SequentialMatching.quadratic_overlap"));
    assert!(!colmap.options.contains("FeatureExtraction.max_image_size"));
}

#[test]
fn a_global_mapper_colmap_lacks_is_refused_before_any_work() {
    let fox = common::fox::fox_model();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let settings = ColmapSettings {
        backend: BackendChoice::Binary,
        mapper: MapperChoice::Global,
        ..ColmapSettings::default()
    };
    let start = std::time::Instant::now();
    let err = reconstruct(&fox.images_dir, &out, &settings, &Progress::new()).unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(err, ReconstructError::NoGlobalMapper { .. }),
        "{text}"
    );
    assert!(
        text.contains("colmap 3.8") && text.contains("setup pycolmap"),
        "{text}"
    );
    assert!(start.elapsed().as_secs() < 30, "it ran COLMAP first");
    assert!(!out.exists());
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_missing_pycolmap_says_how_to_set_it_up() {
    let tmp = tempfile::tempdir().unwrap();
    let settings = ColmapSettings {
        backend: BackendChoice::Pycolmap,
        pycolmap_python: Some(tmp.path().join("no-venv/bin/python3")),
        ..ColmapSettings::default()
    };
    let fox = common::fox::fox_model();
    let err = reconstruct(
        &fox.images_dir,
        &tmp.path().join("out"),
        &settings,
        &Progress::new(),
    )
    .unwrap_err();
    assert!(
        matches!(err, ReconstructError::PycolmapMissing { .. }),
        "{err}"
    );
    assert!(
        err.to_string().contains("tourlabel setup pycolmap"),
        "{err}"
    );
}

/// pycolmap's incremental and global mappers on the 12 fox frames: every stage shows in the
/// progress, the models read back, and their cameras line up with the binary's model (the
/// fox fixture, made by colmap 3.8) under one similarity.
#[test]
fn pycolmap_models_of_the_fox_frames_line_up_with_the_binarys() {
    let fox = common::fox::fox_model();
    let reference = tourlabel::io::colmap::read_model(&fox.sparse_dir).unwrap();
    let python = pycolmap_python();
    for mapper in [MapperChoice::Incremental, MapperChoice::Global] {
        let tmp = tempfile::tempdir().unwrap();
        let settings = ColmapSettings {
            backend: BackendChoice::Pycolmap,
            pycolmap_python: Some(python.clone()),
            mapper,
            max_image_size: 800,
            ..ColmapSettings::default()
        };
        let progress = Progress::new();
        let out = tmp.path().join("original");
        let result = match reconstruct(&fox.images_dir, &out, &settings, &progress) {
            Ok(result) => result,
            // The global mapper's fox models are often partly wrong (5-7 of 12 cameras line up
            // with the binary's, measured before the model checks existed); the checks may now
            // reject such a model (one run here: a path jump), which must then be said.
            Err(e @ ReconstructError::NoModelPassed { .. }) if mapper == MapperChoice::Global => {
                let text = e.to_string();
                println!("pycolmap global mapper on the fox frames, rejected: {text}");
                assert!(text.contains("failed:"), "{text}");
                continue;
            }
            Err(e) => panic!("pycolmap {mapper:?} on the fox frames: {e}"),
        };
        println!("pycolmap {mapper:?} on the fox frames: {result:?}");
        assert!(
            result.backend.starts_with("pycolmap 4.2.1"),
            "{}",
            result.backend
        );
        assert_eq!(result.mapper, mapper);
        assert!(result.registered_images >= 10, "{result:?}");
        assert!(result.points > 500, "{result:?}");
        // extraction, matching, mapping, and the stability probes (other starts or seeds)
        assert_eq!(result.timings.len(), 4, "{:?}", result.timings);
        assert_eq!(result.timings[3].stage, "mapping stability probes");
        assert!(out.join("tourlabel_colmap.py").is_file());
        let model = tourlabel::io::colmap::read_model(&result.model_dir).unwrap();
        assert_eq!(model.images.len() as u64, result.registered_images);
        let aligned = align_reconstructions(&reference, &model, &RansacConfig::default()).unwrap();
        let spread = {
            let c: Vec<_> = reference.images.values().map(|im| im.centre()).collect();
            let mean = c.iter().copied().sum::<glam::DVec3>() / c.len() as f64;
            (c.iter().map(|p| (*p - mean).length_squared()).sum::<f64>() / c.len() as f64).sqrt()
        };
        println!(
            "  aligned to colmap 3.8: {}/{} cameras inliers, rms {:.4} (camera spread {spread:.3})",
            aligned.inliers, aligned.correspondences, aligned.rms
        );
        assert!(aligned.rms < 0.05 * spread, "{aligned:?}");
        // Measured (neither COLMAP's multi-threaded mappers nor the fixture, which colmap 3.8
        // builds at test time, are deterministic): incremental 12/12 cameras within 2% of the
        // scene (rms 0.01) in most runs, 7/12 in one CI run; global 5-7/12. So: half for the
        // incremental mapper, a third (one more than a similarity needs) for the global one.
        let needed = match mapper {
            MapperChoice::Incremental => aligned.correspondences / 2,
            MapperChoice::Global => aligned.correspondences / 3,
        };
        assert!(aligned.inliers >= needed, "{aligned:?}");
    }
}

/// `max_num_features` reaches both backends: with 1,024 features per image no image of the fox
/// model holds more than 2,048 keypoints (COLMAP keeps that many SIFT points, each with up to
/// two orientations; a model lists every keypoint of an image, matched or not), while the
/// default (8,192) gives more than that.
#[test]
fn the_feature_count_limits_the_keypoints_of_both_backends() {
    let fox = common::fox::fox_model();
    let python = pycolmap_python();
    for backend in [BackendChoice::Binary, BackendChoice::Pycolmap] {
        let tmp = tempfile::tempdir().unwrap();
        let settings = ColmapSettings {
            backend,
            pycolmap_python: Some(python.clone()),
            mapper: MapperChoice::Incremental,
            max_image_size: 800,
            max_num_features: 1024,
            ..ColmapSettings::default()
        };
        let out = tmp.path().join("original");
        let result = reconstruct(&fox.images_dir, &out, &settings, &Progress::new()).unwrap();
        let most = most_keypoints(&result.model_dir);
        println!("{backend:?} with 1024 features: {result:?}, at most {most} keypoints an image");
        assert!(most <= 2 * 1024, "{backend:?}: {most} keypoints");
        assert!(most > 500, "{backend:?}: {most} keypoints");
        assert!(result.registered_images >= 8, "{result:?}");
    }
    let most = most_keypoints(&fox.sparse_dir);
    assert!(
        most > 2 * 1024,
        "the fox fixture (default features): {most}"
    );
}

/// Both backends triangulate the fox frames from the fox model's camera poses (COLMAP's point
/// triangulator, no mapper): every image of that model registers with exactly its pose and
/// intrinsics, points are found, and reconstruct.json names the poses' model.
#[test]
fn both_backends_triangulate_the_fox_frames_from_known_poses() {
    let fox = common::fox::fox_model();
    let reference = tourlabel::io::colmap::read_model(&fox.sparse_dir).unwrap();
    let python = pycolmap_python();
    for backend in [BackendChoice::Binary, BackendChoice::Pycolmap] {
        let tmp = tempfile::tempdir().unwrap();
        let settings = ColmapSettings {
            backend,
            pycolmap_python: Some(python.clone()),
            max_image_size: 800,
            ..ColmapSettings::default()
        };
        let out = tmp.path().join("posed");
        let progress = Progress::new();
        let result =
            reconstruct_from_poses(&fox.images_dir, &fox.sparse_dir, &out, &settings, &progress)
                .unwrap();
        println!("{backend:?} from the fox model's poses: {result:?}");
        assert_eq!(result.registered_images, reference.images.len() as u64);
        assert!(result.points > 500, "{result:?}");
        let stages: Vec<&str> = result.timings.iter().map(|t| t.stage.as_str()).collect();
        assert_eq!(
            stages,
            [
                "feature extraction",
                "matching",
                "triangulation (known poses)"
            ]
        );
        let model = tourlabel::io::colmap::read_model(&result.model_dir).unwrap();
        for image in model.images.values() {
            let truth = reference
                .images
                .values()
                .find(|r| r.name == image.name)
                .unwrap();
            let moved = (image.centre() - truth.centre()).length();
            assert!(moved < 1e-9, "{}: moved {moved}", image.name);
            // Compared by the quaternions' dot product: an angle from acos of a dot within
            // rounding of 1 is ~1e-8 even for equal rotations.
            let same = 1.0 - image.rotation.dot(truth.rotation).abs();
            assert!(same < 1e-12, "{}: rotation differs by {same}", image.name);
            assert_eq!(
                model.cameras[&image.camera_id].params,
                reference.cameras[&truth.camera_id].params
            );
        }
        let again = read_output(&out).unwrap();
        assert_eq!(
            again.known_poses,
            Some(std::path::absolute(&fox.sparse_dir).unwrap())
        );
    }
}

/// The most keypoints any image of the model in `dir` lists.
fn most_keypoints(dir: &Path) -> usize {
    let model = tourlabel::io::colmap::read_model(dir).unwrap();
    model
        .images
        .values()
        .map(|im| im.keypoints.len())
        .max()
        .unwrap()
}
