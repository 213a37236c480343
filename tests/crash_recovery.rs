//! A real crash test of the app: the `tourlabel` binary runs in a real window under Xvfb
//! (wgpu on lavapipe), xdotool paints brush strokes on a PLY, the process gets SIGKILL at a
//! random moment (no Drop, no exit handler runs), and the restarted app must offer the autosave
//! journal, restore on Enter every edit it had applied more than 1 s before the kill, and
//! restore exactly what was painted up to some moment (a prefix of the edits, nothing else).
//!
//! What the app really did comes from its own debug log (`RUST_LOG=tourlabel::edits=debug`):
//! one line per applied edit with the time the app applied it and every changed point. An edit
//! is "older than 1 s" when the app applied it more than 1 s before the test sent SIGKILL. The
//! runs chain: the app restarted after run k (which recovered run k's edits) is painted on in
//! run k+1, so every run also checks recovery onto a saved sidecar of a later generation.
#![cfg(all(unix, feature = "gui"))]

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use rand::{Rng, SeedableRng};
use tourlabel::io::label_files::{
    journal_has_recoverable_edits, journal_path, read_sidecar, sidecar_path,
};
use tourlabel::labels::LabelId;

/// Kill runs (the issue asks for at least 20).
const RUNS: usize = 20;
/// The journal's promise: an edit older than this survives SIGKILL.
const MAX_LOSS: Duration = Duration::from_secs(1);
/// Screen and window size (the window opens at 1280 x 800 points).
const SCREEN: &str = "1280x800x24";
/// Grid of points of the PLY (a flat square the camera fits into the central view).
const GRID: usize = 120;
/// The strokes: screen rows (y) swept from `STROKE_X.0` to `STROKE_X.1` in 10 px steps. Rows are
/// 70 px apart, wider than the 40 px brush, so strokes do not overlap.
const STROKE_ROWS: [i32; 4] = [250, 320, 390, 460];
const STROKE_X: (i32, i32) = (450, 770);
/// Kill moments are drawn from [0.1 s, this] after the painting starts (the strokes take about
/// 3 s, so some kills fall after the last stroke).
const KILL_WINDOW_S: f64 = 4.5;
const TIMEOUT: Duration = Duration::from_secs(90);

fn unix_ms_now() -> u128 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis())
}

/// The Xvfb server, killed on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        let mut n = 200 + std::process::id() % 500;
        for _ in 0..20 {
            n += 1;
            if Path::new(&format!("/tmp/.X{n}-lock")).exists() {
                continue;
            }
            let display = format!(":{n}");
            let mut child = Command::new("Xvfb")
                .args([
                    &display,
                    "-screen",
                    "0",
                    SCREEN,
                    "-nolisten",
                    "tcp",
                    "-noreset",
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("Xvfb runs (scripts/setup-test-env installs the xvfb package)");
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(20) {
                if child.try_wait().ok().flatten().is_some() {
                    break; // display taken: try the next one
                }
                let up = Command::new("xdotool")
                    .arg("getdisplaygeometry")
                    .env("DISPLAY", &display)
                    .stderr(Stdio::null())
                    .output()
                    .expect("xdotool runs (scripts/setup-test-env installs it)");
                if up.status.success() {
                    return Xvfb { child, display };
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
        panic!("no free X display for Xvfb");
    }

    /// Run xdotool with `args`; its output, or an error text.
    fn xdo(&self, args: &[String]) -> Result<String, String> {
        let out = Command::new("xdotool")
            .args(args)
            .env("DISPLAY", &self.display)
            .output()
            .map_err(|e| format!("xdotool: {e}"))?;
        if out.status.success() {
            Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
        } else {
            Err(format!(
                "xdotool {args:?}: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ))
        }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn args(s: &str) -> Vec<String> {
    s.split_whitespace().map(String::from).collect()
}

/// One edit the app logged: when it applied it (unix ms) and the new label of each point.
#[derive(Debug, Clone)]
struct Edit {
    name: String,
    unix_ms: u128,
    points: Vec<(usize, LabelId)>,
}

/// Parse `... edit "NAME" at UNIX_MS I:L I:L ...` (an env_logger line of `tourlabel::edits`).
fn parse_edit(line: &str) -> Option<Edit> {
    let rest = &line[line.find("tourlabel::edits] edit \"")? + 24..];
    let (name, rest) = rest.split_once("\" at ")?;
    let mut words = rest.split_whitespace();
    let unix_ms = words.next()?.parse().ok()?;
    let points = words
        .map(|w| {
            let (i, l) = w.split_once(':')?;
            Some((i.parse().ok()?, l.parse().ok()?))
        })
        .collect::<Option<Vec<_>>>()?;
    Some(Edit {
        name: name.to_string(),
        unix_ms,
        points,
    })
}

/// What the app's stderr reader collected.
#[derive(Default)]
struct AppLog {
    edits: Vec<Edit>,
    /// The last lines that are not edits (for failure messages).
    other: Vec<String>,
}

/// The real binary on the cloud, with its own HOME (no eframe settings carry over) and its
/// stderr read by a thread.
struct App {
    child: Child,
    log: Arc<Mutex<AppLog>>,
    reader: Option<JoinHandle<()>>,
    window: String,
}

impl App {
    fn start(x: &Xvfb, dir: &Path, cloud: &str, launch: usize) -> App {
        let home = dir.join(format!("home-{launch}"));
        let runtime = home.join("run");
        std::fs::create_dir_all(&runtime).expect("home dir");
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&runtime, std::fs::Permissions::from_mode(0o700))
                .expect("runtime dir mode");
        }
        let mut child = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
            .args(["view", cloud])
            .current_dir(dir)
            .env("DISPLAY", &x.display)
            .env_remove("WAYLAND_DISPLAY")
            .env("HOME", &home)
            .env("XDG_CONFIG_HOME", home.join("config"))
            .env("XDG_DATA_HOME", home.join("data"))
            .env("XDG_CACHE_HOME", home.join("cache"))
            .env("XDG_RUNTIME_DIR", &runtime)
            .env(
                "WGPU_BACKEND",
                std::env::var("WGPU_BACKEND").unwrap_or_else(|_| "vulkan".into()),
            )
            .env("RUST_LOG", "warn,tourlabel::edits=debug")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the tourlabel binary starts");
        let log = Arc::new(Mutex::new(AppLog::default()));
        let stderr = child.stderr.take().expect("piped stderr");
        let sink = Arc::clone(&log);
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                let Ok(mut log) = sink.lock() else { break };
                match parse_edit(&line) {
                    Some(e) => log.edits.push(e),
                    None => {
                        log.other.push(line);
                        let n = log.other.len();
                        if n > 40 {
                            log.other.drain(..n - 40);
                        }
                    }
                }
            }
        });
        let mut app = App {
            child,
            log,
            reader: Some(reader),
            window: String::new(),
        };
        // The window of this process (an earlier one may still be closing).
        let pid = app.child.id().to_string();
        let start = Instant::now();
        loop {
            if let Ok(w) = x.xdo(&["search".into(), "--pid".into(), pid.clone()]) {
                if let Some(w) = w.lines().last() {
                    app.window = w.to_string();
                    if x.xdo(&["windowfocus".into(), "--sync".into(), app.window.clone()])
                        .is_ok()
                    {
                        break;
                    }
                }
            }
            if let Ok(Some(status)) = app.child.try_wait() {
                panic!(
                    "the app exited ({status}) before its window opened:\n{}",
                    app.tail()
                );
            }
            assert!(
                start.elapsed() < TIMEOUT,
                "no app window within {TIMEOUT:?}:\n{}",
                app.tail()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        app
    }

    fn tail(&self) -> String {
        self.log
            .lock()
            .map(|l| l.other.join("\n"))
            .unwrap_or_default()
    }

    /// Edits logged so far (the "recovered edits" of an accepted offer are not painting).
    fn edits(&self) -> Vec<Edit> {
        self.log
            .lock()
            .map(|l| {
                l.edits
                    .iter()
                    .filter(|e| e.name != "recovered edits")
                    .cloned()
                    .collect()
            })
            .unwrap_or_default()
    }

    fn clear_edits(&self) {
        if let Ok(mut l) = self.log.lock() {
            l.edits.clear();
        }
    }

    /// SIGKILL (what `Child::kill` sends on unix); waits for the process and reads its stderr
    /// to the end. Returns the unix ms just before the signal was sent.
    fn kill(mut self) -> (u128, Vec<Edit>) {
        let at = unix_ms_now();
        self.child.kill().expect("SIGKILL the app");
        let _ = self.child.wait();
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        (at, self.edits())
    }
}

/// Press keys / a key chain in the app's window until `done` holds (the app may still be
/// loading, so one press can go unseen); panics after `TIMEOUT`.
fn press_until(x: &Xvfb, app: &App, keys: &str, mut done: impl FnMut() -> bool, what: &str) {
    let start = Instant::now();
    while !done() {
        assert!(
            start.elapsed() < TIMEOUT,
            "{what}: nothing after {TIMEOUT:?} of pressing {keys}:\n{}",
            app.tail()
        );
        let _ = x.xdo(&["windowfocus".into(), app.window.clone()]);
        let _ = x.xdo(&args(&format!("key {keys}")));
        std::thread::sleep(Duration::from_millis(400));
    }
}

/// The xdotool command chain of stroke `s` of run `run`: brush tool, a label key, then a drag
/// along the stroke's row in 10 px steps (a quarter of the brush width).
fn stroke_chain(run: usize, s: usize) -> Vec<String> {
    let digit = 1 + (run + s) % 9;
    let y = STROKE_ROWS[s];
    let mut c = format!(
        "key b sleep 0.05 key {digit} sleep 0.05 mousemove {} {y} sleep 0.05 mousedown 1 sleep 0.1",
        STROKE_X.0
    );
    let mut xpos = STROKE_X.0;
    while xpos < STROKE_X.1 {
        xpos += 10;
        c.push_str(&format!(" mousemove {xpos} {y} sleep 0.015"));
    }
    c.push_str(" sleep 0.05 mouseup 1 sleep 0.1");
    args(&c)
}

/// A flat square grid of coloured points, written as ASCII PLY.
fn write_grid_ply(path: &Path) {
    let mut s = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
         end_header\n",
        GRID * GRID
    );
    for i in 0..GRID {
        for j in 0..GRID {
            let f = |k: usize| k as f32 / (GRID - 1) as f32 * 2.0 - 1.0;
            s.push_str(&format!(
                "{} {} 0 {} 120 {}\n",
                f(i),
                f(j),
                100 + 100 * (i % 2),
                100 + 100 * (j % 2)
            ));
        }
    }
    std::fs::write(path, s).expect("write the PLY");
}

fn sidecar_generation(path: &Path) -> Option<u64> {
    read_sidecar(path).ok().map(|s| s.generation)
}

/// What one kill run found.
struct RunResult {
    kill_after_s: f64,
    applied: usize,
    recovered: usize,
    /// Edits the app applied more than 1 s before the kill.
    old: usize,
    /// Age at the kill of the oldest edit that was not recovered (ms).
    oldest_lost_ms: Option<u128>,
}

#[test]
fn sigkill_at_random_moments_loses_no_edit_older_than_one_second() {
    let seed: u64 = std::env::var("TOURLABEL_CRASH_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(17);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path();
    let cloud = "grid.ply";
    write_grid_ply(&dir.join(cloud));
    let sidecar = sidecar_path(&dir.join(cloud));
    let journal = journal_path(&sidecar);
    let x = Xvfb::start();

    // First launch: Ctrl+S saves once the cloud is loaded (all unlabeled).
    let mut launch = 0;
    let mut app = App::start(&x, dir, cloud, launch);
    press_until(
        &x,
        &app,
        "ctrl+s",
        || sidecar.exists(),
        "the first save of the loaded cloud",
    );
    let mut generation = sidecar_generation(&sidecar).expect("the sidecar reads");
    let mut labels: Vec<LabelId> = read_sidecar(&sidecar).expect("sidecar").labels;
    assert_eq!(labels.len(), GRID * GRID);
    assert!(labels.iter().all(|&l| l == 0), "nothing painted yet");

    let mut results = Vec::new();
    for run in 0..RUNS {
        app.clear_edits();
        let kill_after = Duration::from_secs_f64(rng.random_range(0.1..KILL_WINDOW_S));
        let stop = Arc::new(AtomicBool::new(false));
        let painter = {
            let stop = Arc::clone(&stop);
            let display = x.display.clone();
            let window = app.window.clone();
            std::thread::spawn(move || {
                let xdo = |a: &[String]| {
                    let _ = Command::new("xdotool")
                        .args(a)
                        .env("DISPLAY", &display)
                        .stderr(Stdio::null())
                        .status();
                };
                xdo(&["windowfocus".into(), window]);
                for s in 0..STROKE_ROWS.len() {
                    if stop.load(Ordering::SeqCst) {
                        break;
                    }
                    xdo(&stroke_chain(run, s));
                }
            })
        };
        std::thread::sleep(kill_after);
        let (kill_ms, edits) = app.kill();
        stop.store(true, Ordering::SeqCst);
        painter.join().expect("painter thread");

        // Restart on the same file. The offer is expected exactly when the journal holds edits
        // of this save (the app decides with the same function); Enter accepts it (the
        // "Recover them" button has the keyboard) and the app saves the result at once.
        launch += 1;
        let offer = journal_has_recoverable_edits(&journal, generation);
        app = App::start(&x, dir, cloud, launch);
        let before = generation;
        let changed = || sidecar_generation(&sidecar).is_some_and(|g| g != before);
        if offer {
            press_until(&x, &app, "Return", changed, "accepting the recovery offer");
        } else {
            press_until(&x, &app, "ctrl+s", changed, "saving (no offer expected)");
        }
        let saved = read_sidecar(&sidecar).expect("the saved sidecar reads");
        generation = saved.generation;
        let recovered = saved.labels;

        // The recovered labels must be the labels after some prefix of the applied edits, and
        // that prefix must hold every edit older than 1 s.
        let mut state = labels.clone();
        let mut prefix = (state == recovered).then_some(0);
        for (k, e) in edits.iter().enumerate() {
            for &(i, l) in &e.points {
                state[i] = l;
            }
            if state == recovered {
                prefix = Some(k + 1);
            }
        }
        let old = edits
            .iter()
            .filter(|e| e.unix_ms + MAX_LOSS.as_millis() < kill_ms)
            .count();
        let Some(recovered_n) = prefix else {
            let wrong = (0..recovered.len())
                .filter(|&i| recovered[i] != state[i])
                .count();
            panic!(
                "run {run}: the recovered labels are not what was painted up to any moment \
                 ({} edits applied, {wrong} points differ from all of them)",
                edits.len()
            );
        };
        let oldest_lost_ms = edits[recovered_n..]
            .iter()
            .map(|e| kill_ms.saturating_sub(e.unix_ms))
            .max();
        println!(
            "run {run:2}: kill after {:.2} s: {} edits applied, {} older than 1 s, {} recovered, \
             oldest lost edit {}",
            kill_after.as_secs_f64(),
            edits.len(),
            old,
            recovered_n,
            oldest_lost_ms.map_or("-".into(), |ms| format!("{ms} ms"))
        );
        results.push(RunResult {
            kill_after_s: kill_after.as_secs_f64(),
            applied: edits.len(),
            recovered: recovered_n,
            old,
            oldest_lost_ms,
        });
        assert!(
            recovered_n >= old,
            "run {run}: {} edits older than 1 s were lost (recovered {recovered_n} of {} \
             applied, {old} older than 1 s)",
            old - recovered_n,
            edits.len()
        );
        labels = recovered;
    }
    let (_, _) = app.kill();

    let lost: usize = results.iter().map(|r| r.applied - r.recovered).sum();
    let applied: usize = results.iter().map(|r| r.applied).sum();
    let old: usize = results.iter().map(|r| r.old).sum();
    let worst = results.iter().filter_map(|r| r.oldest_lost_ms).max();
    println!(
        "crash test (seed {seed}): {RUNS} kill -9 runs, {applied} edits applied, {old} of them \
         older than 1 s at the kill, {lost} edits lost (all younger than 1 s; oldest lost {})",
        worst.map_or("-".into(), |ms| format!("{ms} ms"))
    );
    // Not vacuous: most runs painted, and many edits were old enough to be required.
    let painted = results
        .iter()
        .filter(|r| r.kill_after_s > 2.0 && r.applied > 0)
        .count();
    let late = results.iter().filter(|r| r.kill_after_s > 2.0).count();
    assert_eq!(painted, late, "every run killed after 2 s had painted");
    assert!(
        old > 0,
        "no run had edits older than 1 s: nothing was checked"
    );
}
