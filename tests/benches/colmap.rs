//! Benchmark of the COLMAP binary reader: a synthetic 1M-point points3D.bin (mean track length
//! 6, about 100 MB) read from the page cache, reported in MB/s (criterion's throughput). The
//! "cpu" entries time the reading thread's own CPU time (Linux schedstat), which stays
//! meaningful on a machine shared with other jobs, where wall time mostly measures waiting.

use std::hint::black_box;
use std::path::Path;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::DVec3;
use indexmap::IndexMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tourlabel::io::colmap::{parse_points3d_bin, read_points3d_path, write_points3d_bin};
use tourlabel::scene::{ImageId, Point3D, Point3DId, TrackElement};

const NUM_POINTS: u64 = 1_000_000;

fn synthetic_points() -> IndexMap<Point3DId, Point3D> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (1..=NUM_POINTS)
        .map(|id| {
            // Track lengths 2..=10, mean 6.
            let track = (0..rng.random_range(2..=10))
                .map(|_| TrackElement {
                    image_id: ImageId(rng.random_range(1..=300)),
                    point2d_idx: rng.random_range(0..8000),
                })
                .collect();
            let p = Point3D {
                id: Point3DId(id),
                xyz: DVec3::new(rng.random(), rng.random(), rng.random()) * 10.0,
                rgb: [rng.random(), rng.random(), rng.random()],
                error: rng.random_range(0.0..2.0),
                track,
            };
            (p.id, p)
        })
        .collect()
}

/// This thread's CPU time so far (Linux: first field of /proc/thread-self/schedstat, in ns).
fn thread_cpu_time() -> Option<Duration> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: u64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(Duration::from_nanos(ns))
}

fn bench_points3d(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("points3D.bin");
    let points = synthetic_points();
    let mut bytes = Vec::new();
    write_points3d_bin(&mut bytes, &points).expect("encode");
    std::fs::write(&path, &bytes).expect("write points3D.bin");
    drop(points);

    let mut group = c.benchmark_group("colmap points3D.bin 1M points");
    group.sample_size(10);
    group.warm_up_time(Duration::from_secs(1));
    group.measurement_time(Duration::from_secs(5));
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function("read file", |b| {
        b.iter(|| {
            let points = read_points3d_path(black_box(&path)).expect("read");
            assert_eq!(points.len() as u64, NUM_POINTS);
            points
        })
    });
    group.bench_function("parse from memory", |b| {
        b.iter(|| parse_points3d_bin(black_box(&bytes), Path::new("mem")).expect("parse"))
    });
    if thread_cpu_time().is_some() {
        group.bench_function("read file, cpu time", |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    let start = thread_cpu_time().unwrap_or_default();
                    let points = read_points3d_path(black_box(&path)).expect("read");
                    let end = thread_cpu_time().unwrap_or_default();
                    total += end.saturating_sub(start);
                    drop(points);
                }
                total
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_points3d);
criterion_main!(benches);
