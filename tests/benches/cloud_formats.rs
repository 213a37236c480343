//! LAS/LAZ/PCD load speed against the format crates' own readers: the files named by
//! TOURLABEL_BENCH_LAS, TOURLABEL_BENCH_LAZ and TOURLABEL_BENCH_PCD (10M points from
//! `scripts/bench_cloud_formats.py`, which also times laspy). Each reader runs
//! TOURLABEL_BENCH_REPS times (default 3) from the page cache; best wall and CPU time printed.
//! `cargo bench --no-default-features --bench cloud_formats`

use std::path::Path;
use std::time::Instant;

#[allow(dead_code)] // report_cpu is for the other benches
#[path = "cpu_time.rs"]
mod cpu_time;

use tourlabel::io::cloud::read_cloud_path;
use tourlabel::progress::Progress;

fn best(name: &str, reps: usize, mut f: impl FnMut() -> usize) {
    let (mut wall, mut cpu, mut n) = (f64::INFINITY, f64::INFINITY, 0);
    for _ in 0..reps {
        let (t0, c0) = (Instant::now(), cpu_time::process_cpu_ns().unwrap_or(0));
        n = std::hint::black_box(f());
        wall = wall.min(t0.elapsed().as_secs_f64());
        let c = cpu_time::process_cpu_ns().unwrap_or(0).saturating_sub(c0) as f64 * 1e-9;
        cpu = cpu.min(c);
    }
    println!("{name:<44} {n:>9} points  best wall {wall:6.2} s  cpu {cpu:6.2} s");
}

fn las_crate(path: &Path) -> usize {
    // the las crate's own way: every point decoded into a `las::Point`
    let mut reader = las::Reader::from_path(path).expect("las reader");
    let data = reader.read_all().expect("read");
    let mut n = 0;
    for p in data.points() {
        std::hint::black_box(p.expect("point"));
        n += 1;
    }
    n
}

fn pcd_crate(path: &Path) -> usize {
    let reader: pcd_rs::DynReader<_> = pcd_rs::DynReader::open(path).expect("pcd reader");
    let mut n = 0;
    for r in reader {
        std::hint::black_box(r.expect("record"));
        n += 1;
    }
    n
}

fn main() {
    let reps = std::env::var("TOURLABEL_BENCH_REPS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(3);
    for (var, crate_name) in [
        ("TOURLABEL_BENCH_LAS", "las"),
        ("TOURLABEL_BENCH_LAZ", "las (laz)"),
        ("TOURLABEL_BENCH_PCD", "pcd-rs"),
    ] {
        let Some(path) = std::env::var_os(var) else {
            println!("{var} not set: skipped");
            continue;
        };
        let path = Path::new(&path);
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        best(&format!("tourlabel read_cloud_path {name}"), reps, || {
            read_cloud_path(path, &Progress::new())
                .expect("read")
                .cloud
                .len()
        });
        best(&format!("{crate_name} crate reader {name}"), reps, || {
            if crate_name == "pcd-rs" {
                pcd_crate(path)
            } else {
                las_crate(path)
            }
        });
    }
}
