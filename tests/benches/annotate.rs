//! Labelling speed: projecting a 10M-point cloud for one view, one brush dab (radius 30 px) on
//! it, region grow of 100k points (with and without building the neighbour grid), and undo of
//! a 1M-point operation.
//!
//! Times are the benchmark thread's own CPU time (Linux /proc/thread-self/schedstat), so a busy
//! machine does not inflate them with time spent waiting for a core; set
//! ANNOTATE_BENCH_WALL=1 to measure wall time instead.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode};
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tourlabel::annotate::{
    GrowParams, History, LabelLayers, PaintOptions, ProjectedView, ProjectionOptions, RegionGrower,
    SelectMode, Shape, StrokeSelection,
};

const VIEWPORT: [u32; 2] = [1920, 1080];

/// CPU time of the calling thread (wall time if unavailable or ANNOTATE_BENCH_WALL is set).
fn thread_time(start: Instant) -> Duration {
    if std::env::var_os("ANNOTATE_BENCH_WALL").is_none() {
        if let Ok(s) = std::fs::read_to_string("/proc/thread-self/schedstat") {
            if let Some(ns) = s
                .split_whitespace()
                .next()
                .and_then(|v| v.parse::<u64>().ok())
            {
                return Duration::from_nanos(ns);
            }
        }
    }
    start.elapsed()
}

/// Time `iters` runs of `f` in thread CPU time.
fn cpu_iter<R>(b: &mut criterion::Bencher<'_>, mut f: impl FnMut() -> R) {
    b.iter_custom(|iters| {
        let origin = Instant::now();
        let t0 = thread_time(origin);
        for _ in 0..iters {
            black_box(f());
        }
        thread_time(origin) - t0
    })
}

/// `n` points on the floor, walls and a few boxes of a 6 x 5 x 2.5 m room.
fn room_cloud(n: usize) -> Vec<[f32; 3]> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..n)
        .map(|_| {
            let (u, v): (f32, f32) = (rng.random(), rng.random());
            match rng.random_range(0..6) {
                0 => [u * 6.0 - 3.0, v * 5.0 - 2.5, 0.0],
                1 => [-3.0, u * 5.0 - 2.5, v * 2.5],
                2 => [3.0, u * 5.0 - 2.5, v * 2.5],
                3 => [u * 6.0 - 3.0, 2.5, v * 2.5],
                4 => [u * 6.0 - 3.0, -2.5, v * 2.5],
                _ => {
                    // a box in the middle of the room, in front of the far wall
                    let k = rng.random_range(0..3);
                    [
                        u * 1.5 - 0.75,
                        if k == 0 { -0.5 } else { v - 0.5 },
                        if k == 0 { v } else { 1.0 },
                    ]
                }
            }
        })
        .collect()
}

fn view_proj() -> glam::Mat4 {
    let view = glam::camera::rh::view::look_at_mat4(
        Vec3::new(0.0, -2.3, 1.5),
        Vec3::new(0.0, 2.5, 1.0),
        Vec3::Z,
    );
    let proj =
        glam::camera::rh::proj::directx::perspective(70f32.to_radians(), 16.0 / 9.0, 0.05, 50.0);
    proj * view
}

fn bench_select(c: &mut Criterion) {
    let positions = room_cloud(10_000_000);
    let vp = view_proj();
    let opts = ProjectionOptions::default();
    let mut g = c.benchmark_group("select_10M");
    g.sampling_mode(SamplingMode::Flat);
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    g.bench_function("project_view", |b| {
        cpu_iter(b, || {
            ProjectedView::new(&positions, None, vp, VIEWPORT, &opts)
        })
    });
    let view = ProjectedView::new(&positions, None, vp, VIEWPORT, &opts);
    eprintln!(
        "projected {} of {} points",
        view.projected_count(),
        positions.len()
    );
    g.finish();

    let mut g = c.benchmark_group("brush_dab_r30_10M");
    g.sampling_mode(SamplingMode::Flat);
    g.sample_size(50);
    let mut out = Vec::new();
    let centres: Vec<Vec2> = (0..64)
        .map(|k| {
            Vec2::new(
                200.0 + 25.0 * k as f32,
                540.0 + 200.0 * (k as f32 * 0.3).sin(),
            )
        })
        .collect();
    for mode in [SelectMode::VisibleOnly, SelectMode::Through] {
        let mut k = 0;
        let mut sizes = 0usize;
        g.bench_function(format!("select_{mode:?}"), |b| {
            cpu_iter(b, || {
                out.clear();
                k = (k + 1) % centres.len();
                view.select_into(
                    &Shape::Brush {
                        centre: centres[k],
                        radius: 30.0,
                    },
                    mode,
                    &mut out,
                );
                sizes = sizes.max(out.len());
                black_box(out.len())
            })
        });
        eprintln!("{mode:?}: dabs selected up to {sizes} points");
    }
    // A full stroke update: dab, dedupe against the stroke, paint the new points (one operation).
    let mut layers = LabelLayers::new(positions.len());
    let mut history = History::new();
    let mut stroke = StrokeSelection::new(positions.len());
    let opts = PaintOptions {
        protect_labelled: false,
        continue_stroke: true,
    };
    let mut t = 0f32;
    g.bench_function("stroke_dab_and_paint", |b| {
        cpu_iter(b, || {
            t += 3.0;
            if t > 1700.0 {
                t = 0.0;
                stroke.clear();
                history.end_stroke();
            }
            let centre = Vec2::new(100.0 + t, 540.0 + 150.0 * (t * 0.01).sin());
            let new = stroke
                .add_dab(&view, centre, 30.0, SelectMode::VisibleOnly)
                .to_vec();
            black_box(
                history
                    .paint(&mut layers, &new, 3, opts, "brush")
                    .ok()
                    .flatten()
                    .map(|c| c.len()),
            )
        })
    });
    g.finish();
}

fn bench_grow(c: &mut Criterion) {
    // A 1000 x 1000 grid, 1 cm spacing jittered by up to 2 mm (as a scanned floor), one
    // colour: grow stops at 100k points.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let positions: Vec<[f32; 3]> = (0..1_000_000)
        .map(|i| {
            let j = |r: &mut ChaCha8Rng| r.random_range(-0.002f32..0.002);
            [
                (i % 1000) as f32 * 0.01 + j(&mut rng),
                (i / 1000) as f32 * 0.01 + j(&mut rng),
                j(&mut rng),
            ]
        })
        .collect();
    let colors = vec![[120u8, 100, 90]; positions.len()];
    let grower = RegionGrower::new(&positions).expect("tree");
    let params = GrowParams {
        radius: 0.015,
        max_color_distance: 30.0,
        max_count: 100_000,
    };
    let mut g = c.benchmark_group("region_grow");
    g.sampling_mode(SamplingMode::Flat);
    g.sample_size(20);
    g.bench_function("grow_100k", |b| {
        cpu_iter(b, || {
            let r = grower
                .grow(&positions, &colors, 500_500, &params, None)
                .expect("grow");
            assert_eq!(r.len(), 100_000);
            black_box(r.len())
        })
    });
    // The same with a new grower each time: includes building the neighbour grid (what the
    // first grow at a new radius costs).
    g.bench_function("grow_100k_with_grid_build", |b| {
        cpu_iter(b, || {
            let fresh = RegionGrower::new(&positions).expect("grower");
            let r = fresh
                .grow(&positions, &colors, 500_500, &params, None)
                .expect("grow");
            assert_eq!(r.len(), 100_000);
            black_box(r.len())
        })
    });
    g.finish();
}

fn bench_undo(c: &mut Criterion) {
    let n = 10_000_000usize;
    let mut layers = LabelLayers::new(n);
    let mut history = History::new();
    // 1M points scattered over the cloud.
    let indices: Vec<u32> = (0..1_000_000u64)
        .map(|k| ((k * 7_919_993) % n as u64) as u32)
        .collect();
    let changed = history
        .paint(&mut layers, &indices, 5, PaintOptions::default(), "fill")
        .expect("paint")
        .map(|c| c.len());
    assert_eq!(changed, Some(1_000_000));
    let mut g = c.benchmark_group("history");
    g.sampling_mode(SamplingMode::Flat);
    g.sample_size(30);
    g.bench_function("undo_1M_point_operation", |b| {
        b.iter_custom(|iters| {
            let origin = Instant::now();
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                history.redo(&mut layers);
                let t = thread_time(origin);
                black_box(history.undo(&mut layers).map(|c| c.len()));
                total += thread_time(origin) - t;
            }
            total
        })
    });
    g.finish();
}

criterion_group!(benches, bench_select, bench_grow, bench_undo);
criterion_main!(benches);
