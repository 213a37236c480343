//! Renderer benchmarks: packing a 10M-point cloud for the GPU (`PackedCloud`: colours, labels,
//! LOD order) on the CPU (target < 100 ms), then ms/frame of 1M and 10M point clouds
//! offscreen on whatever adapter wgpu finds (lavapipe in CI: WGPU_BACKEND=vulkan);
//! RENDER_BENCH_FRAMES=N frames per cloud (default 5, 0 = the packing only).

use criterion::{criterion_group, Criterion};

#[path = "cpu_time.rs"]
mod cpu_time;
use tourlabel::demo::generated_cloud;
use tourlabel::render::{PackedCloud, DEFAULT_LOD_POINTS};

fn draw_data(c: &mut Criterion) {
    let cloud = generated_cloud(10_000_000, 2);
    let mut group = c.benchmark_group("draw_data");
    group.sample_size(10);
    group.bench_function("build_10M", |b| {
        b.iter(|| PackedCloud::build(&cloud, None, DEFAULT_LOD_POINTS, 3))
    });
    group.finish();
    cpu_time::report_cpu("draw data 10M", 5, || {
        PackedCloud::build(&cloud, None, DEFAULT_LOD_POINTS, 3)
            .lod_order
            .len()
    });
}

criterion_group!(benches, draw_data);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    let frames = std::env::var("RENDER_BENCH_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    if frames == 0 {
        // RENDER_BENCH_FRAMES=0: only the CPU-side draw-data benchmark.
        return;
    }
    // The frame benchmark is the binary's `render --bench-frames N` (cli is the binary's).
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args([
            "render", "--width", "1280", "--height", "800", "--color", "label",
        ])
        .args(["--camera", "fit", "--point-size", "2", "--bench-frames"])
        .arg(frames.to_string())
        .status();
    match status {
        Ok(s) if s.success() => {}
        other => {
            eprintln!("frame benchmark failed: {other:?}");
            std::process::exit(1);
        }
    }
}
