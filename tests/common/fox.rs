//! The real COLMAP fixture: a sparse model made by Debian's COLMAP 3.8 (CPU SIFT) from every
//! second frame of ../shared/data/fox (12 frames, scaled to 800 px on the long side), built once
//! per target dir and shared by every test that calls [`fox_model`]. Needs `colmap` on PATH.
//!
//! Stable API for other tests: `fox_model()` returns [`FoxModel`] whose `images_dir` holds the 12
//! scaled frames (`0001.jpg`, `0003.jpg`, ... as named in the model) and whose `sparse_dir` is
//! the mapper's `sparse/0` (cameras.bin, images.bin, points3D.bin). Treat both as read-only.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{SystemTime, UNIX_EPOCH};

/// Where the fixture lies. All paths are absolute and stay valid for the whole test run.
#[derive(Debug, Clone)]
pub struct FoxModel {
    /// The 12 frames COLMAP saw, JPEG, 450x800.
    pub images_dir: PathBuf,
    /// The reconstruction (`.../sparse/0`): cameras.bin, images.bin, points3D.bin.
    pub sparse_dir: PathBuf,
    /// COLMAP's database (features and matches), for tests that run further COLMAP steps.
    pub database_path: PathBuf,
}

/// Long side of the frames given to COLMAP, in pixels.
pub const FOX_MAX_SIDE: u32 = 800;

/// The fox model, building it on first use (about 20-60 s of COLMAP on 2 cores). Later calls,
/// in this or any later test process using the same target dir, reuse the finished folder.
/// Panics with COLMAP's output when a step fails.
pub fn fox_model() -> FoxModel {
    static MODEL: OnceLock<FoxModel> = OnceLock::new();
    MODEL.get_or_init(build_or_reuse).clone()
}

fn layout(root: &Path) -> FoxModel {
    FoxModel {
        images_dir: root.join("images"),
        sparse_dir: root.join("sparse").join("0"),
        database_path: root.join("database.db"),
    }
}

/// Builds into a private scratch folder, then renames it to `ready` in one step, so a
/// concurrent test process either sees no `ready` folder or a complete one.
fn build_or_reuse() -> FoxModel {
    let base = super::fixture_dir("fox-colmap");
    let ready = base.join("ready");
    if ready.join("sparse/0/points3D.bin").is_file() {
        return layout(&ready);
    }
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let scratch = base.join(format!("build-{}-{nanos}", std::process::id()));
    fs::create_dir_all(&scratch).expect("create fox scratch folder");
    build(&scratch);
    match fs::rename(&scratch, &ready) {
        Ok(()) => {}
        // Another process finished first: use its model, drop ours.
        Err(_) if ready.join("sparse/0/points3D.bin").is_file() => {
            let _ = fs::remove_dir_all(&scratch);
        }
        Err(e) => panic!(
            "cannot move {} to {}: {e}",
            scratch.display(),
            ready.display()
        ),
    }
    layout(&ready)
}

/// The frames COLMAP uses: every second one of the sorted frame list (index 0, 2, 4, ...).
pub fn fox_frames() -> Vec<PathBuf> {
    let dir = super::shared("data/fox");
    let mut frames: Vec<PathBuf> = fs::read_dir(&dir)
        .expect("read ../shared/data/fox")
        .map(|e| e.expect("fox dir entry").path())
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("jpg")))
        .collect();
    frames.sort();
    frames.into_iter().step_by(2).collect()
}

fn build(root: &Path) {
    let model = layout(root);
    fs::create_dir_all(&model.images_dir).expect("create fox images dir");
    let frames = fox_frames();
    assert_eq!(frames.len(), 12, "expected 12 of the 24 fox frames");
    for src in &frames {
        let img = image::open(src).unwrap_or_else(|e| panic!("decode {}: {e}", src.display()));
        let small = img.resize(
            FOX_MAX_SIDE,
            FOX_MAX_SIDE,
            image::imageops::FilterType::Triangle,
        );
        let dst = model
            .images_dir
            .join(src.file_name().expect("frame file name"));
        let file = fs::File::create(&dst).expect("create scaled frame");
        let encoder =
            image::codecs::jpeg::JpegEncoder::new_with_quality(std::io::BufWriter::new(file), 95);
        small
            .to_rgb8()
            .write_with_encoder(encoder)
            .unwrap_or_else(|e| panic!("encode {}: {e}", dst.display()));
    }
    let db = model
        .database_path
        .to_str()
        .expect("utf-8 path")
        .to_string();
    let images = model.images_dir.to_str().expect("utf-8 path").to_string();
    let sparse = root.join("sparse");
    fs::create_dir_all(&sparse).expect("create sparse dir");
    let sparse = sparse.to_str().expect("utf-8 path").to_string();
    let max_side = FOX_MAX_SIDE.to_string();
    colmap(&[
        "feature_extractor",
        "--database_path",
        &db,
        "--image_path",
        &images,
        "--ImageReader.single_camera",
        "1",
        "--ImageReader.camera_model",
        "SIMPLE_RADIAL",
        "--SiftExtraction.use_gpu",
        "0",
        "--SiftExtraction.max_image_size",
        &max_side,
    ]);
    colmap(&[
        "exhaustive_matcher",
        "--database_path",
        &db,
        "--SiftMatching.use_gpu",
        "0",
    ]);
    colmap(&[
        "mapper",
        "--database_path",
        &db,
        "--image_path",
        &images,
        "--output_path",
        &sparse,
    ]);
    assert!(
        model.sparse_dir.join("points3D.bin").is_file(),
        "colmap mapper wrote no model to {}",
        model.sparse_dir.display()
    );
}

/// Runs `colmap ARGS`, returning its stdout + stderr; panics with them when it fails.
pub fn colmap(args: &[&str]) -> String {
    let out = Command::new("colmap")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run colmap (install it: scripts/setup-test-env): {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    if !out.status.success() {
        let tail: String = text
            .chars()
            .rev()
            .take(3000)
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        panic!("colmap {} failed ({}):\n{tail}", args.join(" "), out.status);
    }
    text
}
