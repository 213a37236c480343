//! Process CPU time for the benchmarks of parallel code (segment, render): on a machine shared
//! with other work, wall time includes waiting for a core; the CPU time of all threads does not.
//! Included by the bench files with `#[path]`, not a bench of its own.

/// CPU time of every thread of this process so far (ns, from /proc/self/task/*/schedstat), or
/// `None` off Linux. Wall times on a busy machine include waiting for a core; this does not.
pub fn process_cpu_ns() -> Option<u64> {
    let mut total = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// Run `f` `runs` times; print its mean wall and all-thread CPU time per run.
pub fn report_cpu(name: &str, runs: u32, mut f: impl FnMut() -> usize) {
    let cpu0 = process_cpu_ns();
    let t0 = std::time::Instant::now();
    for _ in 0..runs {
        std::hint::black_box(f());
    }
    let wall = t0.elapsed().as_secs_f64() * 1e3 / runs as f64;
    match (cpu0, process_cpu_ns()) {
        (Some(a), Some(b)) => println!(
            "{name}: wall {wall:.0} ms, CPU (all threads) {:.0} ms per run, mean of {runs}",
            (b - a) as f64 / 1e6 / runs as f64
        ),
        _ => println!("{name}: wall {wall:.0} ms per run, mean of {runs}"),
    }
}
