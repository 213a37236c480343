//! Back-projection speed: a synthetic 1M-point model (mean track 6, 200 images with 1000x750
//! label maps), generated directly (no ray casting). Rust (rayon) vs scripts/bench_backproject.py
//! (a per-point NumPy loop and a vectorised NumPy version) on the same data written to disk.
//! Prints the figures the README quotes; checks that Python and Rust agree on every label.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use criterion::{criterion_group, criterion_main, Criterion};
use glam::{DQuat, DVec2, DVec3};
use indexmap::IndexMap;
use rand::{Rng, SeedableRng};
use tourlabel::backproject::{backproject, BackprojectSettings, SubtitleFilter};
use tourlabel::scene::{
    Camera, CameraId, Image, ImageId, Keypoint, LabelImage, Point3D, Point3DId, Reconstruction,
    TrackElement,
};

const POINTS: usize = 1_000_000;
const IMAGES: u32 = 200;
const W: u32 = 1000;
const H: u32 = 750;

struct Data {
    rec: Reconstruction,
    maps: IndexMap<ImageId, LabelImage>,
}

fn generate() -> Data {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(42);
    let mut rec = Reconstruction::default();
    rec.cameras.insert(
        CameraId(1),
        Camera::pinhole(CameraId(1), W as u64, H as u64, 800.0, 800.0, 500.0, 375.0),
    );
    let mut maps = IndexMap::new();
    for i in 1..=IMAGES {
        // label blobs: 25x25-pixel tiles of random labels 0..=11
        let tiles: Vec<u8> = (0..(W / 25) * (H / 25))
            .map(|_| rng.random_range(0..=11))
            .collect();
        let mut m = LabelImage::new(W, H);
        for y in 0..H {
            for x in 0..W {
                m.labels[(y * W + x) as usize] = tiles[((y / 25) * (W / 25) + x / 25) as usize];
            }
        }
        maps.insert(ImageId(i), m);
        rec.images.insert(
            ImageId(i),
            Image {
                id: ImageId(i),
                rotation: DQuat::IDENTITY,
                translation: DVec3::ZERO,
                camera_id: CameraId(1),
                name: format!("{i:04}.jpg"),
                keypoints: Vec::new(),
            },
        );
    }
    for p in 0..POINTS {
        let id = Point3DId(p as u64 + 1);
        let len = rng.random_range(2..=10usize);
        let mut track: Vec<TrackElement> = Vec::with_capacity(len);
        while track.len() < len {
            let image_id = ImageId(rng.random_range(1..=IMAGES));
            if track.iter().any(|t| t.image_id == image_id) {
                continue;
            }
            let Some(im) = rec.images.get_mut(&image_id) else {
                continue;
            };
            let xy = DVec2::new(
                rng.random::<f64>() * W as f64,
                rng.random::<f64>() * H as f64,
            );
            track.push(TrackElement {
                image_id,
                point2d_idx: im.keypoints.len() as u32,
            });
            im.keypoints.push(Keypoint {
                xy,
                point3d_id: Some(id),
            });
        }
        rec.points3d.insert(
            id,
            Point3D {
                id,
                xyz: DVec3::ZERO,
                rgb: [0; 3],
                error: 0.0,
                track,
            },
        );
    }
    Data { rec, maps }
}

/// Minimal .npy (version 1.0) writer.
fn write_npy(path: &Path, dtype: &str, shape: &[usize], bytes: &[u8]) {
    let shape_txt = match shape {
        [n] => format!("({n},)"),
        s => format!(
            "({})",
            s.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let mut header =
        format!("{{'descr': '{dtype}', 'fortran_order': False, 'shape': {shape_txt}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).expect("create npy"));
    f.write_all(b"\x93NUMPY\x01\x00").expect("write npy");
    f.write_all(&(header.len() as u16).to_le_bytes())
        .expect("write npy");
    f.write_all(header.as_bytes()).expect("write npy");
    f.write_all(bytes).expect("write npy");
}

fn write_for_python(data: &Data, dir: &Path) {
    std::fs::create_dir_all(dir).expect("bench dir");
    let mut maps = Vec::with_capacity((IMAGES * W * H) as usize);
    for m in data.maps.values() {
        maps.extend_from_slice(&m.labels);
    }
    write_npy(
        &dir.join("maps.npy"),
        "|u1",
        &[IMAGES as usize, H as usize, W as usize],
        &maps,
    );
    let cam_wh: Vec<u8> = [W as f64, H as f64]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    write_npy(&dir.join("cam_wh.npy"), "<f8", &[2], &cam_wh);
    let index: std::collections::HashMap<ImageId, usize> = data
        .rec
        .images
        .keys()
        .enumerate()
        .map(|(i, id)| (*id, i))
        .collect();
    let mut kp_offsets = vec![0i64];
    let mut kp_xy = Vec::new();
    for im in data.rec.images.values() {
        for k in &im.keypoints {
            kp_xy.extend_from_slice(&k.xy.x.to_le_bytes());
            kp_xy.extend_from_slice(&k.xy.y.to_le_bytes());
        }
        kp_offsets.push(kp_offsets.last().copied().unwrap_or(0) + im.keypoints.len() as i64);
    }
    let total_kp = *kp_offsets.last().unwrap_or(&0) as usize;
    write_npy(
        &dir.join("kp_offsets.npy"),
        "<i8",
        &[kp_offsets.len()],
        bytemuck::cast_slice(&kp_offsets),
    );
    write_npy(&dir.join("kp_xy.npy"), "<f8", &[total_kp, 2], &kp_xy);
    let mut point_offsets = vec![0i64];
    let mut obs_image: Vec<i64> = Vec::new();
    let mut obs_p2d: Vec<i64> = Vec::new();
    for p in data.rec.points3d.values() {
        for t in &p.track {
            obs_image.push(index[&t.image_id] as i64);
            obs_p2d.push(t.point2d_idx as i64);
        }
        point_offsets.push(obs_image.len() as i64);
    }
    write_npy(
        &dir.join("point_offsets.npy"),
        "<i8",
        &[point_offsets.len()],
        bytemuck::cast_slice(&point_offsets),
    );
    write_npy(
        &dir.join("obs_image.npy"),
        "<i8",
        &[obs_image.len()],
        bytemuck::cast_slice(&obs_image),
    );
    write_npy(
        &dir.join("obs_p2d.npy"),
        "<i8",
        &[obs_p2d.len()],
        bytemuck::cast_slice(&obs_p2d),
    );
}

fn python() -> PathBuf {
    std::env::var_os("TOURLABEL_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv/bin/python3"))
}

fn read_npy_u32(path: &Path) -> Vec<u32> {
    let bytes = std::fs::read(path).expect("labels_python.npy");
    let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    bytes[10 + header_len..]
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

fn bench(c: &mut Criterion) {
    let t = Instant::now();
    let data = generate();
    let stats = data.rec.stats();
    println!(
        "synthetic model: {} points, mean track {:.2}, {} images of {W}x{H} label maps (generated in {:.1} s)",
        stats.points,
        stats.mean_track_length,
        stats.images,
        t.elapsed().as_secs_f64()
    );
    let settings = BackprojectSettings::default();
    let t = Instant::now();
    let result = backproject(&data.rec, &data.maps, &SubtitleFilter::None, &settings);
    let rust_once = t.elapsed().as_secs_f64();
    let mut group = c.benchmark_group("backproject");
    group.sample_size(10);
    group.bench_function("1M points, track 6, 200 maps 1000x750", |b| {
        b.iter(|| backproject(&data.rec, &data.maps, &SubtitleFilter::None, &settings))
    });
    group.finish();
    let t = Instant::now();
    let rust_once_again = {
        let r = backproject(&data.rec, &data.maps, &SubtitleFilter::None, &settings);
        std::hint::black_box(&r);
        t.elapsed().as_secs_f64()
    };
    let rust_s = rust_once.min(rust_once_again);

    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bench-backproject");
    write_for_python(&data, &dir);
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/bench_backproject.py");
    let limit = std::env::var("BENCH_PY_LOOP_POINTS").unwrap_or_else(|_| POINTS.to_string());
    let out = std::process::Command::new(python())
        .arg(&script)
        .arg(&dir)
        .arg(&limit)
        .output();
    match out {
        Ok(o) if o.status.success() => {
            let text = String::from_utf8_lossy(&o.stdout);
            let v: serde_json::Value =
                serde_json::from_str(text.trim()).expect("python prints JSON");
            let loop_s = v["loop_s_per_1m"].as_f64().unwrap_or(f64::NAN);
            let vec_s = v["vectorised_s"].as_f64().unwrap_or(f64::NAN);
            let py_labels = read_npy_u32(&dir.join("labels_python.npy"));
            assert_eq!(py_labels, result.labels, "Python and Rust labels differ");
            println!(
                "back-projection of 1M points: Rust {:.3} s; NumPy loop {:.1} s ({}x, loop over {} points scaled to 1M); \
                 NumPy vectorised {:.2} s ({:.1}x); labels identical",
                rust_s,
                loop_s,
                (loop_s / rust_s).round(),
                v["loop_points"],
                vec_s,
                vec_s / rust_s
            );
        }
        Ok(o) => println!(
            "python baseline failed: {}",
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => println!("python baseline not run ({}): {e}", python().display()),
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
