//! File-format read speed: a 10M-point binary little-endian PLY (x y z float, red green blue
//! uchar, label uint: 19 bytes a point, 190 MB) read from the page cache with `read_ply_path`.
//! Criterion reports the throughput in MB/s (decimal). Set TOURLABEL_BENCH_PLY=/some/file.ply to
//! keep the generated file (e.g. for scripts/bench_ply.py); it is reused if it already exists.
//! On a busy shared machine wall time mostly measures the scheduler: TOURLABEL_BENCH_REPS=N
//! skips criterion and prints, for N reads, wall time and the CPU time all threads of this
//! process spent (summed from /proc/self/task/*/schedstat, Linux only).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use tourlabel::io::ply::{read_ply_path, write_ply_path};
use tourlabel::scene::PointCloud;

const PLY_POINTS: usize = 10_000_000;

/// A deterministic cloud: positions in a 10 m box, colours and NYU40-like labels varying.
fn bench_cloud(n: usize) -> PointCloud {
    let mut cloud = PointCloud::with_capacity(n);
    let mut labels = Vec::with_capacity(n);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        // xorshift64*
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545_f491_4f6c_dd1d)
    };
    for _ in 0..n {
        let r = next();
        let unit = |shift: u32| ((r >> shift) & 0xf_ffff) as f32 / 0xf_ffff as f32;
        cloud
            .positions
            .push([unit(0) * 10.0, unit(20) * 10.0, unit(40) * 3.0]);
        let c = next();
        cloud
            .colors
            .push([c as u8, (c >> 8) as u8, (c >> 16) as u8]);
        labels.push(((c >> 24) % 41) as u32);
    }
    cloud.labels = Some(labels);
    cloud
}

/// The benchmark file: TOURLABEL_BENCH_PLY if set (created when missing), else a temp file.
fn bench_file(tmp: &Path) -> PathBuf {
    let path = match std::env::var_os("TOURLABEL_BENCH_PLY") {
        Some(p) => PathBuf::from(p),
        None => tmp.join("bench-10M.ply"),
    };
    let expected = read_ply_path(&path).map(|c| c.len()).unwrap_or(0);
    if expected != PLY_POINTS {
        write_ply_path(&path, &bench_cloud(PLY_POINTS)).expect("write the benchmark PLY");
    }
    path
}

/// CPU time (ns) used so far by all threads of this process, if /proc tells it.
fn process_cpu_ns() -> Option<u64> {
    let mut total = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// N timed reads with wall and CPU time each, then the best of each.
fn timed_reads(path: &Path, bytes: u64, reps: usize) {
    let (mut best_wall, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
    for i in 0..reps {
        let (w0, c0) = (Instant::now(), process_cpu_ns().unwrap_or(0));
        let cloud = read_ply_path(path).expect("read");
        let wall = w0.elapsed().as_secs_f64();
        let cpu = (process_cpu_ns().unwrap_or(0).saturating_sub(c0)) as f64 * 1e-9;
        drop(cloud);
        best_wall = best_wall.min(wall);
        best_cpu = best_cpu.min(cpu);
        println!("read {i}: wall {wall:.3} s, cpu {cpu:.3} s");
    }
    let mb = bytes as f64 / 1e6;
    println!(
        "ply read {mb:.1} MB: best wall {best_wall:.3} s = {:.0} MB/s, best cpu {best_cpu:.3} s = {:.0} MB/s ({} rayon threads)",
        mb / best_wall,
        mb / best_cpu,
        rayon::current_num_threads()
    );
}

fn ply_read(c: &mut Criterion) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let path = bench_file(tmp.path());
    let bytes = std::fs::metadata(&path).expect("benchmark PLY").len();
    // Warm the page cache and check the content once.
    let cloud = read_ply_path(&path).expect("read the benchmark PLY");
    assert_eq!(cloud.len(), PLY_POINTS);
    drop(cloud);
    if let Some(reps) = std::env::var("TOURLABEL_BENCH_REPS")
        .ok()
        .and_then(|r| r.parse().ok())
    {
        timed_reads(&path, bytes, reps);
        return;
    }

    let mut group = c.benchmark_group("ply");
    group.throughput(Throughput::Bytes(bytes));
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(20));
    group.bench_function("read_ply_path 10M points binary_little_endian", |b| {
        b.iter(|| read_ply_path(&path).expect("read"))
    });
    group.finish();
}

criterion_group!(benches, ply_read);
criterion_main!(benches);
