//! COLMAP model I/O: exact bin <-> txt round trips (random models with every camera model, the
//! synthetic scene, a real COLMAP 3.8 model of the fox frames), agreement with COLMAP's own txt
//! export and model_analyzer, and clear errors (never panics) on truncated or corrupt files.
#![allow(clippy::unwrap_used)]

use crate::common;

use std::fs;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec2, DVec3};
use indexmap::IndexMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tourlabel::io::colmap::{
    consistency_issues, detect_format, parse_cameras_bin, parse_cameras_txt, parse_images_bin,
    parse_images_txt, parse_points3d_bin, parse_points3d_txt, read_cameras_bin, read_images_txt,
    read_model, read_model_as, read_model_checked, read_points3d_bin, write_model_bin,
    write_model_txt, ColmapError, ModelFormat,
};
use tourlabel::scene::{
    Camera, CameraId, CameraModel, Image, ImageId, Keypoint, Point3D, Point3DId, Reconstruction,
    TrackElement,
};

const FILES: [&str; 3] = ["cameras", "images", "points3D"];

/// A consistent random model: one camera of every model (random plausible parameters), images
/// with keypoints (some unmatched, one image with none, names with spaces), points with tracks.
fn random_model(seed: u64, num_images: usize, num_points: usize) -> Reconstruction {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut model = Reconstruction::default();
    for (k, m) in CameraModel::ALL.into_iter().enumerate() {
        let id = CameraId(10 + 3 * k as u32);
        let mut params: Vec<f64> = (0..m.num_params())
            .map(|_| rng.random_range(-0.2..0.2))
            .collect();
        params[0] = rng.random_range(200.0..2000.0);
        params[1] = rng.random_range(200.0..2000.0);
        params[2] = rng.random_range(100.0..900.0);
        if m.num_params() > 3 {
            params[3] = rng.random_range(100.0..900.0);
        }
        let width = rng.random_range(100..5000);
        let height = rng.random_range(100..5000);
        model.cameras.insert(
            id,
            Camera {
                id,
                model: m,
                width,
                height,
                params,
            },
        );
    }
    let camera_ids: Vec<CameraId> = model.cameras.keys().copied().collect();
    // Ids deliberately out of order, so that order preservation is tested.
    for k in 0..num_images {
        let id = ImageId((num_images - k) as u32 * 7);
        let rotation = DQuat::from_xyzw(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let translation = DVec3::new(
            rng.random_range(-9.0..9.0),
            rng.random::<f64>() * 1e-7,
            rng.random::<f64>() * 1e6,
        );
        let n_kp = if k == 1 { 0 } else { rng.random_range(5..60) };
        let keypoints = (0..n_kp)
            .map(|_| Keypoint {
                xy: DVec2::new(rng.random_range(0.0..4000.0), rng.random::<f64>()),
                point3d_id: None,
            })
            .collect();
        let name = if k == 2 {
            format!("dir/with space {k}.jpg")
        } else {
            format!("frame_{k:04}.png")
        };
        let camera_id = camera_ids[k % camera_ids.len()];
        model.images.insert(
            id,
            Image {
                id,
                rotation,
                translation,
                camera_id,
                name,
                keypoints,
            },
        );
    }
    let image_ids: Vec<ImageId> = model.images.keys().copied().collect();
    for k in 0..num_points {
        let id = Point3DId(1_000_000 - 13 * k as u64);
        let mut track = Vec::new();
        for _ in 0..rng.random_range(0..8) {
            let image_id = image_ids[rng.random_range(0..image_ids.len())];
            let image = &mut model.images[&image_id];
            let free: Vec<usize> = (0..image.keypoints.len())
                .filter(|&i| image.keypoints[i].point3d_id.is_none())
                .collect();
            if free.is_empty() {
                continue;
            }
            let idx = free[rng.random_range(0..free.len())];
            image.keypoints[idx].point3d_id = Some(id);
            track.push(TrackElement {
                image_id,
                point2d_idx: idx as u32,
            });
        }
        let xyz = DVec3::new(
            rng.random_range(-50.0..50.0),
            rng.random::<f64>() * 1e-12,
            -rng.random::<f64>() * 1e9,
        );
        let rgb = [rng.random(), rng.random(), rng.random()];
        let error = if k % 5 == 0 {
            0.0
        } else {
            rng.random_range(0.0..3.0)
        };
        model.points3d.insert(
            id,
            Point3D {
                id,
                xyz,
                rgb,
                error,
                track,
            },
        );
    }
    model
}

/// Drops track elements whose keypoint is gone or points elsewhere, then keypoint references
/// that no track lists.
fn make_consistent(model: &mut Reconstruction) {
    for p in model.points3d.values_mut() {
        p.track.retain(|e| {
            model
                .images
                .get(&e.image_id)
                .and_then(|im| im.keypoints.get(e.point2d_idx as usize))
                .and_then(|k| k.point3d_id)
                == Some(p.id)
        });
    }
    let claimed: std::collections::HashSet<_> = model
        .points3d
        .values()
        .flat_map(|p| p.track.iter().map(|e| (e.image_id, e.point2d_idx)))
        .collect();
    for im in model.images.values_mut() {
        for (i, kp) in im.keypoints.iter_mut().enumerate() {
            if !claimed.contains(&(im.id, i as u32)) {
                kp.point3d_id = None;
            }
        }
    }
}

fn bytes_of(dir: &Path, ext: &str) -> Vec<Vec<u8>> {
    FILES
        .iter()
        .map(|f| fs::read(dir.join(format!("{f}.{ext}"))).unwrap())
        .collect()
}

/// bin -> read -> txt -> read -> bin gives the same bytes and the same model, and txt -> bin
/// -> txt the same text.
fn assert_round_trips(model: &Reconstruction) {
    let tmp = tempfile::tempdir().unwrap();
    let (bin1, txt, bin2, txt2) = (
        tmp.path().join("bin1"),
        tmp.path().join("txt"),
        tmp.path().join("bin2"),
        tmp.path().join("txt2"),
    );
    write_model_bin(&bin1, model).unwrap();
    let from_bin = read_model(&bin1).unwrap();
    assert_eq!(&from_bin, model);
    write_model_txt(&txt, &from_bin).unwrap();
    let from_txt = read_model(&txt).unwrap();
    assert_eq!(&from_txt, model);
    write_model_bin(&bin2, &from_txt).unwrap();
    assert_eq!(
        bytes_of(&bin1, "bin"),
        bytes_of(&bin2, "bin"),
        "bin -> txt -> bin changed bytes"
    );
    write_model_txt(&txt2, &read_model(&bin2).unwrap()).unwrap();
    assert_eq!(
        bytes_of(&txt, "txt"),
        bytes_of(&txt2, "txt"),
        "txt -> bin -> txt changed text"
    );
    // Record order is file order, not id order.
    let ids: Vec<_> = from_txt.points3d.keys().collect();
    let expected: Vec<_> = model.points3d.keys().collect();
    assert_eq!(ids, expected);
}

#[test]
fn random_models_with_every_camera_model_round_trip_exactly() {
    for seed in 0..5 {
        let model = random_model(seed, 25, 400);
        assert!(
            consistency_issues(&model).is_empty(),
            "{:?}",
            consistency_issues(&model)
        );
        assert_round_trips(&model);
    }
}

#[test]
fn synthetic_scene_round_trips_exactly_and_is_consistent() {
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig::default());
    let model = &scene.reconstruction;
    assert!(model.points3d.len() > 100);
    assert!(
        consistency_issues(model).is_empty(),
        "{:?}",
        consistency_issues(model)
    );
    assert_round_trips(model);
}

#[test]
fn special_floats_survive_the_text_format() {
    let mut model = random_model(9, 3, 5);
    let p = model.points3d.values_mut().next().unwrap();
    p.xyz = DVec3::new(-0.0, f64::MIN_POSITIVE, f64::MAX);
    p.error = f64::INFINITY;
    let cam = model.cameras.values_mut().next().unwrap();
    cam.params[0] = 5e-324;
    cam.params[1] = 1.0 / 3.0;
    assert_round_trips(&model);
}

#[test]
fn empty_model_round_trips() {
    assert_round_trips(&Reconstruction::default());
}

#[test]
fn text_format_matches_colmap_layout() {
    let mut model = random_model(3, 3, 4);
    let im = model.images.values_mut().next().unwrap();
    im.keypoints.truncate(2);
    im.keypoints[0].point3d_id = None;
    make_consistent(&mut model);
    let tmp = tempfile::tempdir().unwrap();
    write_model_txt(tmp.path(), &model).unwrap();
    let cameras = fs::read_to_string(tmp.path().join("cameras.txt")).unwrap();
    let lines: Vec<&str> = cameras.lines().collect();
    assert_eq!(lines[0], "# Camera list with one line of data per camera:");
    assert_eq!(lines[1], "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]");
    assert_eq!(lines[2], "# Number of cameras: 11");
    let cam = model.cameras.values().next().unwrap();
    assert_eq!(
        lines[3],
        format!(
            "{} SIMPLE_PINHOLE {} {} {} {} {}",
            cam.id.0, cam.width, cam.height, cam.params[0], cam.params[1], cam.params[2]
        )
    );
    let images = fs::read_to_string(tmp.path().join("images.txt")).unwrap();
    let lines: Vec<&str> = images.split('\n').collect();
    assert_eq!(lines[0], "# Image list with two lines of data per image:");
    assert_eq!(
        lines[1],
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME"
    );
    assert_eq!(lines[2], "#   POINTS2D[] as (X, Y, POINT3D_ID)");
    assert!(
        lines[3].starts_with("# Number of images: 3, mean observations per image: "),
        "{}",
        lines[3]
    );
    let im = model.images.values().next().unwrap();
    let q = im.rotation;
    assert_eq!(
        lines[4],
        format!(
            "{} {} {} {} {} {} {} {} {} {}",
            im.id.0,
            q.w,
            q.x,
            q.y,
            q.z,
            im.translation.x,
            im.translation.y,
            im.translation.z,
            im.camera_id.0,
            im.name
        )
    );
    let kp = &im.keypoints;
    let pid = |k: &Keypoint| k.point3d_id.map_or("-1".to_string(), |p| p.0.to_string());
    assert_eq!(
        lines[5],
        format!(
            "{} {} -1 {} {} {}",
            kp[0].xy.x,
            kp[0].xy.y,
            kp[1].xy.x,
            kp[1].xy.y,
            pid(&kp[1])
        )
    );
    // The second image has no keypoints: an empty POINTS2D line.
    assert_eq!(lines[7], "");
    assert_eq!(
        lines.len(),
        4 + 2 * 3 + 1,
        "two lines per image and a final newline"
    );
    let points = fs::read_to_string(tmp.path().join("points3D.txt")).unwrap();
    let lines: Vec<&str> = points.lines().collect();
    assert_eq!(lines[0], "# 3D point list with one line of data per point:");
    assert_eq!(
        lines[1],
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)"
    );
    assert!(
        lines[2].starts_with("# Number of points: 4, mean track length: "),
        "{}",
        lines[2]
    );
    let p = model.points3d.values().next().unwrap();
    let mut expected = format!(
        "{} {} {} {} {} {} {} {}",
        p.id.0, p.xyz.x, p.xyz.y, p.xyz.z, p.rgb[0], p.rgb[1], p.rgb[2], p.error
    );
    for e in &p.track {
        expected += &format!(" {} {}", e.image_id.0, e.point2d_idx);
    }
    assert_eq!(lines[3], expected);
}

#[test]
fn text_parsing_is_tolerant_of_comments_blank_lines_and_missing_headers() {
    let name = Path::new("hand.txt");
    let cams = parse_cameras_txt("\n# hand written\n\n  1 PINHOLE 640 480 500 500 320 240  \r\n\n2 SIMPLE_PINHOLE 10 10 5 5 5", name)
        .unwrap();
    assert_eq!(cams.len(), 2);
    assert_eq!(cams[&CameraId(1)].params, vec![500.0, 500.0, 320.0, 240.0]);
    // An image with an empty POINTS2D line, then one whose POINTS2D line is missing at the end.
    let text = "# c\n\n1 1 0 0 0 0 0 0 1 a name.jpg\n\n# between\n2 1 0 0 0 1 2 3 1 b.jpg\n";
    let images = read_images_txt(text.as_bytes(), name).unwrap();
    assert_eq!(images.len(), 2);
    assert_eq!(images[&ImageId(1)].name, "a name.jpg");
    assert!(images[&ImageId(1)].keypoints.is_empty() && images[&ImageId(2)].keypoints.is_empty());
    assert_eq!(images[&ImageId(2)].translation, DVec3::new(1.0, 2.0, 3.0));
    let points = parse_points3d_txt("7 1 2 3 255 0 10 0.5\n8 1 2 3 1 2 3 0 1 0 2 5", name).unwrap();
    assert!(points[&Point3DId(7)].track.is_empty());
    assert_eq!(
        points[&Point3DId(8)].track,
        vec![
            TrackElement {
                image_id: ImageId(1),
                point2d_idx: 0
            },
            TrackElement {
                image_id: ImageId(2),
                point2d_idx: 5
            }
        ]
    );
}

#[test]
fn read_model_prefers_bin_and_falls_back_to_txt() {
    let model = random_model(4, 4, 10);
    let tmp = tempfile::tempdir().unwrap();
    write_model_txt(tmp.path(), &model).unwrap();
    assert_eq!(detect_format(tmp.path()).unwrap(), ModelFormat::Txt);
    let mut other = model.clone();
    other.points3d.pop();
    write_model_bin(tmp.path(), &other).unwrap();
    let (read, report) = read_model_checked(tmp.path()).unwrap();
    assert_eq!(report.format, ModelFormat::Bin);
    assert_eq!(read, other);
    assert_eq!(read_model_as(tmp.path(), ModelFormat::Txt).unwrap(), model);
    // A folder with an incomplete binary model still reads the complete text one.
    fs::remove_file(tmp.path().join("images.bin")).unwrap();
    assert_eq!(read_model(tmp.path()).unwrap(), model);
    // COLMAP 4.x extras are ignored.
    fs::write(tmp.path().join("rigs.bin"), b"\x01\x02").unwrap();
    fs::write(tmp.path().join("frames.bin"), b"junk").unwrap();
    fs::write(tmp.path().join("project.ini"), b"[x]").unwrap();
    assert_eq!(read_model(tmp.path()).unwrap(), model);
    let empty = tempfile::tempdir().unwrap();
    let err = read_model(empty.path()).unwrap_err();
    assert!(matches!(err, ColmapError::NoModel { .. }), "{err}");
    assert!(
        err.to_string()
            .contains(&empty.path().display().to_string()),
        "{err}"
    );
    assert!(read_model(&empty.path().join("missing")).is_err());
}

#[test]
fn readers_take_any_read() {
    let model = random_model(5, 5, 30);
    let tmp = tempfile::tempdir().unwrap();
    write_model_bin(tmp.path(), &model).unwrap();
    let bytes = fs::read(tmp.path().join("cameras.bin")).unwrap();
    assert_eq!(
        read_cameras_bin(&bytes[..], Path::new("mem")).unwrap(),
        model.cameras
    );
    let file = fs::File::open(tmp.path().join("points3D.bin")).unwrap();
    assert_eq!(
        read_points3d_bin(std::io::BufReader::new(file), Path::new("p")).unwrap(),
        model.points3d
    );
}

// ---------------------------------------------------------------------------------------------
// Bad input

fn parse_bin(stem: &str, bytes: &[u8], path: &Path) -> Result<usize, ColmapError> {
    match stem {
        "cameras" => parse_cameras_bin(bytes, path).map(|m| m.len()),
        "images" => parse_images_bin(bytes, path).map(|m| m.len()),
        _ => parse_points3d_bin(bytes, path).map(|m| m.len()),
    }
}

fn parse_txt(stem: &str, text: &str, path: &Path) -> Result<usize, ColmapError> {
    match stem {
        "cameras" => parse_cameras_txt(text, path).map(|m| m.len()),
        "images" => parse_images_txt(text, path).map(|m| m.len()),
        _ => parse_points3d_txt(text, path).map(|m| m.len()),
    }
}

/// Cut points: every byte for files up to 4000 bytes, else every byte of the first and last
/// 300 and `spread` evenly spread ones in between.
fn cut_points(len: usize, spread: usize) -> Vec<usize> {
    if len <= 4000 {
        return (0..len).collect();
    }
    let stride = (len / spread).max(1);
    let mut cuts: Vec<usize> = (0..300)
        .chain((300..len - 300).step_by(stride))
        .chain(len - 300..len)
        .collect();
    cuts.dedup();
    cuts
}

/// Every strict prefix of every .bin file is an error naming the file; no panic.
fn assert_bin_truncations_fail(dir: &Path) {
    for stem in FILES {
        let path = dir.join(format!("{stem}.bin"));
        let bytes = fs::read(&path).unwrap();
        assert!(parse_bin(stem, &bytes, &path).is_ok());
        for cut in cut_points(bytes.len(), 1500) {
            match parse_bin(stem, &bytes[..cut], &path) {
                Ok(n) => panic!(
                    "{stem}.bin cut at {cut} of {} parsed as {n} records",
                    bytes.len()
                ),
                Err(e) => {
                    let msg = e.to_string();
                    assert!(
                        msg.contains(&format!("{stem}.bin")),
                        "error does not name the file: {msg}"
                    );
                    assert!(
                        msg.contains("truncated"),
                        "error does not say truncated: {msg}"
                    );
                }
            }
        }
    }
}

/// A cut .txt file is an error naming the file, except a cut inside the comment header before
/// its `# Number of ...` line, which leaves a valid empty file.
fn assert_txt_truncations_fail(dir: &Path, spread: usize) {
    for stem in FILES {
        let path = dir.join(format!("{stem}.txt"));
        let text = fs::read_to_string(&path).unwrap();
        let full = parse_txt(stem, &text, &path).unwrap();
        let header_end = text
            .find("# Number of")
            .map(|i| i + text[i..].find('\n').unwrap() + 1)
            .unwrap();
        for cut in cut_points(text.len(), spread) {
            if !text.is_char_boundary(cut) {
                continue;
            }
            match parse_txt(stem, &text[..cut], &path) {
                Ok(n) if cut < header_end && n == 0 => {}
                Ok(n) => panic!(
                    "{stem}.txt cut at {cut} of {} parsed as {n} of {full} records",
                    text.len()
                ),
                Err(e) => {
                    let msg = e.to_string();
                    assert!(
                        msg.contains(&format!("{stem}.txt")),
                        "error does not name the file: {msg}"
                    );
                }
            }
        }
    }
}

#[test]
fn truncated_files_are_errors_naming_the_file() {
    let model = random_model(6, 6, 60);
    let tmp = tempfile::tempdir().unwrap();
    write_model_bin(tmp.path(), &model).unwrap();
    write_model_txt(tmp.path(), &model).unwrap();
    assert_bin_truncations_fail(tmp.path());
    assert_txt_truncations_fail(tmp.path(), 1500);
    // Through the folder reader too: the message names the path of the cut file.
    let cut = tmp.path().join("images.bin");
    let bytes = fs::read(&cut).unwrap();
    fs::write(&cut, &bytes[..bytes.len() - 5]).unwrap();
    let err = read_model(tmp.path()).unwrap_err().to_string();
    assert!(
        err.contains(&cut.display().to_string()) && err.contains("truncated"),
        "{err}"
    );
}

/// What a byte of a binary model file belongs to, for [`corrupted_bytes_never_panic`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FieldKind {
    /// A record count, keypoint count, track length or name terminator: the reader checks each
    /// against the bytes that follow (and the file's end), so any change is an error.
    Length,
    /// An f64 or a colour byte: every bit pattern is a value, so it may parse.
    Float,
    /// An id, camera model, image size, name byte, track entry or keypoint's point id: may parse
    /// (to a different value) or be refused (unknown model, duplicate id, bad UTF-8).
    Value,
}

/// The fields of a binary model file as (start, end, kind), in file order, from the model it was
/// written from (the layout of `write_*_bin`).
fn bin_fields(stem: &str, model: &Reconstruction) -> Vec<(usize, usize, FieldKind)> {
    use FieldKind::*;
    let mut fields = Vec::new();
    let mut at = 0;
    let mut push = |len: usize, kind: FieldKind| {
        fields.push((at, at + len, kind));
        at += len;
    };
    push(8, Length);
    match stem {
        "cameras" => {
            for cam in model.cameras.values() {
                push(4, Value); // id
                push(4, Value); // model id
                push(8, Value); // width
                push(8, Value); // height
                for _ in &cam.params {
                    push(8, Float);
                }
            }
        }
        "images" => {
            for im in model.images.values() {
                push(4, Value);
                for _ in 0..7 {
                    push(8, Float); // quaternion wxyz, translation
                }
                push(4, Value); // camera id
                if !im.name.is_empty() {
                    push(im.name.len(), Value);
                }
                push(1, Length); // the name's NUL
                push(8, Length); // keypoint count
                for _ in &im.keypoints {
                    push(8, Float);
                    push(8, Float);
                    push(8, Value); // point3D id (u64::MAX: none)
                }
            }
        }
        _ => {
            for p in model.points3d.values() {
                push(8, Value);
                for _ in 0..3 {
                    push(8, Float);
                }
                for _ in 0..3 {
                    push(1, Float); // rgb: every byte is a colour
                }
                push(8, Float); // error
                push(8, Length); // track length
                for _ in &p.track {
                    push(4, Value);
                    push(4, Value);
                }
            }
        }
    }
    fields
}

/// Every scalar of a parsed file in record order (floats by their bits), to find which values a
/// corruption changed.
fn cameras_flat(m: &IndexMap<CameraId, Camera>) -> Vec<String> {
    let mut v = Vec::new();
    for c in m.values() {
        v.push(format!("{:?}", c.id));
        v.push(format!("{:?}", c.model));
        v.push(c.width.to_string());
        v.push(c.height.to_string());
        v.extend(c.params.iter().map(|p| p.to_bits().to_string()));
    }
    v
}

fn images_flat(m: &IndexMap<ImageId, Image>) -> Vec<String> {
    let mut v = Vec::new();
    for im in m.values() {
        v.push(format!("{:?}", im.id));
        let q = im.rotation;
        for f in [
            q.w,
            q.x,
            q.y,
            q.z,
            im.translation.x,
            im.translation.y,
            im.translation.z,
        ] {
            v.push(f.to_bits().to_string());
        }
        v.push(format!("{:?}", im.camera_id));
        v.push(format!("{:?}", im.name));
        v.push(im.keypoints.len().to_string());
        for kp in &im.keypoints {
            v.push(kp.xy.x.to_bits().to_string());
            v.push(kp.xy.y.to_bits().to_string());
            v.push(format!("{:?}", kp.point3d_id));
        }
    }
    v
}

fn points_flat(m: &IndexMap<Point3DId, Point3D>) -> Vec<String> {
    let mut v = Vec::new();
    for p in m.values() {
        v.push(format!("{:?}", p.id));
        for f in [p.xyz.x, p.xyz.y, p.xyz.z] {
            v.push(f.to_bits().to_string());
        }
        v.extend(p.rgb.iter().map(|c| c.to_string()));
        v.push(p.error.to_bits().to_string());
        v.push(p.track.len().to_string());
        for e in &p.track {
            v.push(format!("{:?}", e.image_id));
            v.push(e.point2d_idx.to_string());
        }
    }
    v
}

fn parse_bin_flat(stem: &str, bytes: &[u8], path: &Path) -> Result<Vec<String>, ColmapError> {
    match stem {
        "cameras" => parse_cameras_bin(bytes, path).map(|m| cameras_flat(&m)),
        "images" => parse_images_bin(bytes, path).map(|m| images_flat(&m)),
        _ => parse_points3d_bin(bytes, path).map(|m| points_flat(&m)),
    }
}

fn parse_txt_flat(stem: &str, bytes: &[u8], path: &Path) -> Result<Vec<String>, ColmapError> {
    let text = String::from_utf8(bytes.to_vec()).map_err(|_| ColmapError::NonUtf8Text {
        path: path.to_path_buf(),
        line: 0,
    })?;
    match stem {
        "cameras" => parse_cameras_txt(&text, path).map(|m| cameras_flat(&m)),
        "images" => parse_images_txt(&text, path).map(|m| images_flat(&m)),
        _ => parse_points3d_txt(&text, path).map(|m| points_flat(&m)),
    }
}

/// How many values differ (None: a different number of values, i.e. records or lists changed).
fn values_changed(a: &[String], b: &[String]) -> Option<usize> {
    (a.len() == b.len()).then(|| a.iter().zip(b).filter(|(x, y)| x != y).count())
}

fn corrupt_byte(rng: &mut ChaCha8Rng, old: u8) -> u8 {
    loop {
        let new = match rng.random_range(0..4) {
            0 => 0xff,
            1 => 0,
            2 => old ^ (1 << rng.random_range(0..8)),
            _ => rng.random(),
        };
        if new != old {
            return new;
        }
    }
}

/// Corruptions are classified by the field they land in. Binary files: 1-4 bytes of one field
/// changed; a length-checked field (count, keypoint count, track length, name terminator) must
/// be an error, any other field may parse, and then exactly that one value differs. Text files:
/// one byte changed; an error or a parse that differs in at most one value (a comment or a digit
/// below f64 precision changes none). Errors name the file; nothing panics.
#[test]
fn corrupted_bytes_never_panic() {
    let model = random_model(7, 5, 40);
    let tmp = tempfile::tempdir().unwrap();
    write_model_bin(tmp.path(), &model).unwrap();
    write_model_txt(tmp.path(), &model).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let mut tally: IndexMap<String, (usize, usize)> = IndexMap::new();
    for stem in FILES {
        let path = tmp.path().join(format!("{stem}.bin"));
        let original = fs::read(&path).unwrap();
        let fields = bin_fields(stem, &model);
        assert_eq!(
            fields.last().unwrap().1,
            original.len(),
            "{stem}.bin layout"
        );
        let clean = parse_bin_flat(stem, &original, &path).unwrap();
        // A third of the corruptions hit each kind of field (a file has few length fields).
        let by_kind: Vec<Vec<(usize, usize, FieldKind)>> =
            [FieldKind::Length, FieldKind::Float, FieldKind::Value]
                .iter()
                .map(|k| fields.iter().copied().filter(|f| f.2 == *k).collect())
                .collect();
        for trial in 0..1500 {
            let of_kind = &by_kind[trial % 3];
            let (start, end, kind) = of_kind[rng.random_range(0..of_kind.len())];
            let mut bytes = original.clone();
            for _ in 0..rng.random_range(1..5) {
                let i = rng.random_range(start..end);
                bytes[i] = corrupt_byte(&mut rng, original[i]);
            }
            let result = parse_bin_flat(stem, &bytes, &path);
            let entry = tally.entry(format!("{stem}.bin {kind:?}")).or_default();
            match result {
                Err(e) => {
                    entry.1 += 1;
                    assert!(e.to_string().contains(&format!("{stem}.bin")), "{e}");
                }
                Ok(values) => {
                    entry.0 += 1;
                    assert_ne!(
                        kind,
                        FieldKind::Length,
                        "{stem}.bin: bytes {start}..{end} (a length) corrupted but it parsed"
                    );
                    assert_eq!(
                        values_changed(&clean, &values),
                        Some(1),
                        "{stem}.bin: bytes {start}..{end} ({kind:?}) corrupted: not exactly that value changed"
                    );
                }
            }
        }
        let path = tmp.path().join(format!("{stem}.txt"));
        let original = fs::read(&path).unwrap();
        let clean = parse_txt_flat(stem, &original, &path).unwrap();
        for _ in 0..1500 {
            let i = rng.random_range(0..original.len());
            let mut bytes = original.clone();
            bytes[i] = corrupt_byte(&mut rng, original[i]);
            let entry = tally.entry(format!("{stem}.txt")).or_default();
            match parse_txt_flat(stem, &bytes, &path) {
                Err(e) => {
                    entry.1 += 1;
                    assert!(e.to_string().contains(&format!("{stem}.txt")), "{e}");
                }
                Ok(values) => {
                    entry.0 += 1;
                    let changed = values_changed(&clean, &values);
                    assert!(
                        changed.is_some_and(|n| n <= 1),
                        "{stem}.txt: byte {i} {:?} -> {:?} changed {changed:?} values",
                        original[i] as char,
                        bytes[i] as char
                    );
                }
            }
        }
    }
    // (parsed, refused) per file and field kind, for the README.
    println!("corruptions (parsed, refused): {tally:?}");
    for stem in FILES {
        for kind in ["Length", "Float", "Value"] {
            let (parsed, refused) = tally[&format!("{stem}.bin {kind}")];
            assert_eq!(parsed + refused, 500, "{stem}.bin {kind}");
        }
    }
}

#[test]
fn model_folder_is_found_below_a_tour_folder() {
    use tourlabel::io::colmap::find_model_dir;
    let tmp = tempfile::tempdir().unwrap();
    let original = tmp.path().join("colmap/original");
    // COLMAP's mapper output: sparse/0 (small) and sparse/1 (the largest).
    let small = random_model(3, 2, 5);
    let large = random_model(4, 6, 5);
    fs::create_dir_all(original.join("sparse/0")).unwrap();
    fs::create_dir_all(original.join("sparse/1")).unwrap();
    write_model_bin(&original.join("sparse/0"), &small).unwrap();
    write_model_txt(&original.join("sparse/1"), &large).unwrap();
    assert_eq!(
        find_model_dir(&original).unwrap(),
        original.join("sparse/1")
    );
    assert_eq!(
        find_model_dir(&original.join("sparse")).unwrap(),
        original.join("sparse/1")
    );
    // A single model, and a folder that is the model itself.
    fs::remove_dir_all(original.join("sparse/1")).unwrap();
    assert_eq!(
        find_model_dir(&original).unwrap(),
        original.join("sparse/0")
    );
    let model = original.join("sparse/0");
    assert_eq!(find_model_dir(&model).unwrap(), model);
    let read = read_model(&find_model_dir(&original).unwrap()).unwrap();
    assert_eq!(read.images.len(), small.images.len());
    // No model anywhere: the folder itself, so reading it says "no COLMAP model".
    let empty = tmp.path().join("empty");
    fs::create_dir_all(&empty).unwrap();
    assert_eq!(find_model_dir(&empty).unwrap(), empty);
    assert!(read_model(&empty)
        .unwrap_err()
        .to_string()
        .contains("no COLMAP model"));
}

/// Writes `bytes` as `stem.bin` next to a valid model and returns the folder reader's error.
fn model_error(stem: &str, edit: impl FnOnce(&mut Vec<u8>)) -> String {
    let model = random_model(8, 4, 20);
    let tmp = tempfile::tempdir().unwrap();
    write_model_bin(tmp.path(), &model).unwrap();
    let path = tmp.path().join(format!("{stem}.bin"));
    let mut bytes = fs::read(&path).unwrap();
    edit(&mut bytes);
    fs::write(&path, &bytes).unwrap();
    let err = read_model(tmp.path()).unwrap_err().to_string();
    assert!(err.contains(&path.display().to_string()), "{err}");
    err
}

#[test]
fn corrupt_binary_records_are_named_in_errors() {
    // cameras.bin: count 8 bytes, then id 4, model id 4.
    let err = model_error("cameras", |b| {
        b[12..16].copy_from_slice(&99i32.to_le_bytes())
    });
    assert!(
        err.contains("camera record 0 (id 10)") && err.contains("unknown camera model id 99"),
        "{err}"
    );
    // An absurd count is rejected before allocating for it.
    for stem in FILES {
        let err = model_error(stem, |b| {
            b[0..8].copy_from_slice(&(1u64 << 50).to_le_bytes())
        });
        assert!(
            err.contains("1125899906842624") && err.contains("count corrupt"),
            "{err}"
        );
        let err = model_error(stem, |b| b[0..8].copy_from_slice(&u64::MAX.to_le_bytes()));
        assert!(err.contains("count corrupt"), "{err}");
    }
    // images.bin: first name at 8 + 4 + 56 + 4 = 72.
    let err = model_error("images", |b| b[72] = 0xff);
    assert!(
        err.contains("image record 0 (id 28)") && err.contains("not valid UTF-8"),
        "{err}"
    );
    let err = model_error("images", |b| {
        b[0..8].copy_from_slice(&1u64.to_le_bytes());
        b.truncate(100);
        b[72..].fill(b'a');
    });
    assert!(err.contains("no terminating NUL"), "{err}");
    // A keypoint count that the file cannot hold.
    let err = model_error("images", |b| {
        let nul = 72 + b[72..].iter().position(|&x| x == 0).unwrap();
        b[nul + 1..nul + 9].copy_from_slice(&(u64::MAX / 3).to_le_bytes());
    });
    assert!(
        err.contains("image record 0 (id 28)") && err.contains("keypoints declared"),
        "{err}"
    );
    // points3D.bin: track length of the first point at 8 + 43.
    let err = model_error("points3D", |b| {
        b[51..59].copy_from_slice(&(1u64 << 60).to_le_bytes())
    });
    assert!(
        err.contains("point3D record 0 (id 1000000)") && err.contains("track elements"),
        "{err}"
    );
    // Extra bytes after the last record.
    let err = model_error("points3D", |b| b.extend_from_slice(&[1, 2, 3]));
    assert!(err.contains("3 unexpected bytes"), "{err}");
    // A duplicate id.
    let err = model_error("cameras", |b| {
        let second = 8 + 24 + 3 * 8;
        let first_id = [b[8], b[9], b[10], b[11]];
        b[second..second + 4].copy_from_slice(&first_id);
    });
    assert!(err.contains("duplicate camera id 10"), "{err}");
    // An image whose camera is not in the model.
    let err = model_error("images", |b| {
        b[68..72].copy_from_slice(&4242u32.to_le_bytes())
    });
    assert!(
        err.contains("image record 0 (id 28)") && err.contains("camera id 4242"),
        "{err}"
    );
}

#[test]
fn bad_text_lines_are_named_with_their_line_number() {
    let name = PathBuf::from("/m/cameras.txt");
    let cases: [(&str, &str, &str); 6] = [
        (
            "cameras",
            "# c\n1 PINHOLE 640 480 1 2 3\n",
            "line 2 (camera id 1): camera 1: model PINHOLE takes 4 parameters, got 3",
        ),
        (
            "cameras",
            "\n\n1 FISH 640 480 1 2 3\n",
            "line 3: unknown camera model \"FISH\"",
        ),
        (
            "cameras",
            "1 PINHOLE 640 x 1 2 3 4\n",
            "line 1: bad HEIGHT: \"x\"",
        ),
        (
            "images",
            "1 1 0 0 0 0 0 0 1 a.jpg\n1.5 2.5 -2\n",
            "line 2: bad keypoint 0 POINT3D_ID: \"-2\"",
        ),
        ("images", "1 1 0 0 0 0 0 0 1\n\n", "line 1: missing NAME"),
        (
            "points3D",
            "# Number of points: 1\n5 1 2 3 4 5 6 0.5 1\n",
            "line 2: missing track POINT2D_IDX",
        ),
    ];
    for (stem, text, expected) in cases {
        let path = name.with_file_name(format!("{stem}.txt"));
        let err = parse_txt(stem, text, &path).unwrap_err().to_string();
        assert!(
            err.contains(expected) && err.contains(&path.display().to_string()),
            "{err}"
        );
    }
    let err = parse_points3d_txt(
        "# Number of points: 3\n5 1 2 3 4 5 6 0.5\n",
        Path::new("p.txt"),
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("header says 3 points but the file holds 1"),
        "{err}"
    );
    let err = parse_cameras_txt(
        "1 PINHOLE 2 2 1 1 1 1\n1 PINHOLE 2 2 1 1 1 1\n",
        Path::new("c.txt"),
    )
    .unwrap_err();
    assert!(err.to_string().contains("duplicate camera id 1"), "{err}");
    let err = tourlabel::io::colmap::read_cameras_txt(&b"1 PINHOLE \xff"[..], Path::new("c.txt"))
        .unwrap_err();
    assert!(
        err.to_string().contains("c.txt: line 1: not UTF-8"),
        "{err}"
    );
}

#[test]
fn unwritable_models_are_refused_before_writing() {
    let tmp = tempfile::tempdir().unwrap();
    let mut model = random_model(10, 3, 3);
    model.images[0].name = "two\nlines.jpg".into();
    let err = write_model_txt(tmp.path(), &model).unwrap_err().to_string();
    assert!(
        err.contains("images.txt") && err.contains("line break"),
        "{err}"
    );
    write_model_bin(tmp.path(), &model).unwrap();
    model.cameras[0].params.pop();
    let err = write_model_bin(&tmp.path().join("x"), &model)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cameras.bin") && err.contains("parameters"),
        "{err}"
    );
    assert!(!tmp.path().join("x/images.bin").exists());
}

#[test]
fn inconsistent_tracks_are_reported_not_fatal() {
    let mut model = random_model(11, 6, 80);
    let (pid, first) = {
        let p = model
            .points3d
            .values()
            .find(|p| p.track.len() >= 2)
            .unwrap();
        (p.id, p.track[0])
    };
    // The keypoint forgets its point; another track element points past the keypoints; a
    // third names a missing image; a keypoint names a missing point.
    model.images[&first.image_id].keypoints[first.point2d_idx as usize].point3d_id = None;
    model.points3d[&pid].track[1].point2d_idx = 100_000;
    model.points3d[&pid].track.push(TrackElement {
        image_id: ImageId(999_999),
        point2d_idx: 0,
    });
    let last = model.images.last_mut().unwrap().1;
    last.keypoints.push(Keypoint {
        xy: DVec2::ZERO,
        point3d_id: Some(Point3DId(5)),
    });
    let tmp = tempfile::tempdir().unwrap();
    write_model_bin(tmp.path(), &model).unwrap();
    let (read, report) = read_model_checked(tmp.path()).unwrap();
    assert_eq!(read, model);
    let issues = report.issues.join("\n");
    assert!(report.issues.len() >= 4, "{issues}");
    assert!(
        issues.contains(&format!(
            "point3D {} lists keypoint {} of image {}, which points at no point3D",
            pid.0, first.point2d_idx, first.image_id.0
        )),
        "{issues}"
    );
    assert!(
        issues.contains("keypoint 100000")
            && issues.contains("image 999999, which is not in the model"),
        "{issues}"
    );
    assert!(
        issues.contains("points at point3D 5, which is not in the model"),
        "{issues}"
    );

    // A thoroughly broken model is summarised, not listed point by point.
    for im in model.images.values_mut() {
        im.keypoints.clear();
    }
    let issues = consistency_issues(&model);
    assert_eq!(issues.len(), 101);
    assert!(
        issues[100].starts_with("... and ") && issues[100].ends_with("more inconsistencies"),
        "{}",
        issues[100]
    );
}

// ---------------------------------------------------------------------------------------------
// The real model: COLMAP 3.8 on 12 fox frames

fn model_analyzer(dir: &Path) -> IndexMap<String, String> {
    let out = common::fox::colmap(&["model_analyzer", "--path", dir.to_str().unwrap()]);
    let mut values = IndexMap::new();
    for line in out.lines() {
        // glog prefix "I1214 17:11:00.123 model.cc:123] Cameras: 1"
        let line = line.rsplit("] ").next().unwrap_or(line);
        if let Some((key, value)) = line.split_once(": ") {
            values.insert(key.trim().to_string(), value.trim().to_string());
        }
    }
    values
}

#[test]
fn fox_model_reads_consistently_and_matches_colmap() {
    let fox = common::fox::fox_model();
    let (model, report) = read_model_checked(&fox.sparse_dir).unwrap();
    assert_eq!(report.format, ModelFormat::Bin);
    let stats = model.stats();
    assert!(stats.images >= 10, "{stats:?}");
    assert!(stats.points > 1000, "{stats:?}");
    assert!(report.issues.is_empty(), "{:?}", report.issues);
    for im in model.images.values() {
        assert!(fox.images_dir.join(&im.name).is_file(), "{}", im.name);
    }
    let cam = model.cameras.values().next().unwrap();
    assert_eq!(
        (cam.model, cam.width.max(cam.height)),
        (CameraModel::SimpleRadial, 800)
    );

    // Counts equal COLMAP's own model_analyzer.
    let analyzer = model_analyzer(&fox.sparse_dir);
    let get = |k: &str| {
        analyzer
            .get(k)
            .unwrap_or_else(|| panic!("model_analyzer printed no {k:?}: {analyzer:?}"))
    };
    assert_eq!(get("Cameras").parse::<usize>().unwrap(), stats.cameras);
    assert_eq!(get("Images").parse::<usize>().unwrap(), stats.images);
    assert_eq!(
        get("Registered images").parse::<usize>().unwrap(),
        stats.images
    );
    assert_eq!(get("Points").parse::<usize>().unwrap(), stats.points);
    assert_eq!(
        get("Observations").parse::<usize>().unwrap(),
        stats.observations
    );
    let mean: f64 = get("Mean track length").parse().unwrap();
    assert!(
        (mean - stats.mean_track_length).abs() < 1e-5,
        "{mean} vs {}",
        stats.mean_track_length
    );

    // Our bin -> our txt -> bin is byte-identical to COLMAP's files.
    let tmp = tempfile::tempdir().unwrap();
    write_model_txt(&tmp.path().join("txt"), &model).unwrap();
    let from_txt = read_model(&tmp.path().join("txt")).unwrap();
    assert_eq!(from_txt, model);
    // COLMAP itself reads our text files as the same model.
    let ours = model_analyzer(&tmp.path().join("txt"));
    for key in [
        "Cameras",
        "Images",
        "Registered images",
        "Points",
        "Observations",
        "Mean track length",
        "Mean reprojection error",
    ] {
        assert!(
            ours.contains_key(key),
            "model_analyzer printed no {key:?}: {ours:?}"
        );
        assert_eq!(
            ours.get(key),
            analyzer.get(key),
            "{key}: COLMAP on our txt vs on its bin"
        );
    }
    write_model_bin(&tmp.path().join("bin"), &from_txt).unwrap();
    assert_eq!(
        bytes_of(&tmp.path().join("bin"), "bin"),
        bytes_of(&fox.sparse_dir, "bin")
    );

    // COLMAP's own text export reads as the same model (up to float formatting).
    let colmap_txt = tmp.path().join("colmap-txt");
    fs::create_dir_all(&colmap_txt).unwrap();
    common::fox::colmap(&[
        "model_converter",
        "--input_path",
        fox.sparse_dir.to_str().unwrap(),
        "--output_path",
        colmap_txt.to_str().unwrap(),
        "--output_type",
        "TXT",
    ]);
    let theirs = read_model_as(&colmap_txt, ModelFormat::Txt).unwrap();
    assert_models_close(&theirs, &model);
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

/// Same records by id (any order), floats equal to 12 significant digits.
fn assert_models_close(a: &Reconstruction, b: &Reconstruction) {
    assert_eq!(a.cameras.len(), b.cameras.len());
    for (id, ca) in &a.cameras {
        let cb = &b.cameras[id];
        assert_eq!(
            (ca.model, ca.width, ca.height),
            (cb.model, cb.width, cb.height)
        );
        assert!(
            ca.params.iter().zip(&cb.params).all(|(x, y)| close(*x, *y)),
            "{ca:?} vs {cb:?}"
        );
    }
    assert_eq!(a.images.len(), b.images.len());
    for (id, ia) in &a.images {
        let ib = &b.images[id];
        assert_eq!(
            (&ia.name, ia.camera_id, ia.keypoints.len()),
            (&ib.name, ib.camera_id, ib.keypoints.len())
        );
        let (qa, qb) = (ia.rotation.to_array(), ib.rotation.to_array());
        assert!(qa.iter().zip(&qb).all(|(x, y)| close(*x, *y)), "{id:?}");
        assert!(ia
            .translation
            .to_array()
            .iter()
            .zip(&ib.translation.to_array())
            .all(|(x, y)| close(*x, *y)));
        for (ka, kb) in ia.keypoints.iter().zip(&ib.keypoints) {
            assert_eq!(ka.point3d_id, kb.point3d_id);
            assert!(close(ka.xy.x, kb.xy.x) && close(ka.xy.y, kb.xy.y));
        }
    }
    assert_eq!(a.points3d.len(), b.points3d.len());
    for (id, pa) in &a.points3d {
        let pb = &b.points3d[id];
        assert_eq!((pa.rgb, &pa.track), (pb.rgb, &pb.track));
        assert!(pa
            .xyz
            .to_array()
            .iter()
            .zip(&pb.xyz.to_array())
            .all(|(x, y)| close(*x, *y)));
        assert!(close(pa.error, pb.error));
    }
}

#[test]
fn fox_truncated_files_are_errors_naming_the_file() {
    let fox = common::fox::fox_model();
    assert_bin_truncations_fail(&fox.sparse_dir);
    let tmp = tempfile::tempdir().unwrap();
    write_model_txt(tmp.path(), &read_model(&fox.sparse_dir).unwrap()).unwrap();
    assert_txt_truncations_fail(tmp.path(), 200);
}

/// tests/data/colmap-4.2.1 holds a COLMAP 4.x model (with its rigs and frames files) that
/// pycolmap 4.2.1 wrote, in both encodings, from `random_model(42, 6, 40)` as our binary writer
/// wrote it: `r = pycolmap.Reconstruction(src); r.write_binary(bin); r.write_text(txt)`.
/// pycolmap orders records by id, so the comparison is by id.
#[test]
fn colmap_4x_models_read_as_the_model_they_were_made_from() {
    let source = random_model(42, 6, 40);
    for sub in ["bin", "txt"] {
        let dir = common::root().join("tests/data/colmap-4.2.1").join(sub);
        assert!(
            dir.join("rigs.".to_string() + sub).is_file()
                && dir.join("frames.".to_string() + sub).is_file()
        );
        let (model, report) = read_model_checked(&dir).unwrap();
        assert!(report.issues.is_empty(), "{:?}", report.issues);
        assert_models_close(&model, &source);
    }
}
