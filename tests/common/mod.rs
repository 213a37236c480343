//! Helpers shared by the integration tests: where ../shared and the test Python live, and
//! fixtures built once per run (one file per area below).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The project root (where Cargo.toml is).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A path under ../shared. Panics (fails the test loudly) when the file is missing: tests that
/// need shared data must not skip silently in CI.
pub fn shared(rel: &str) -> PathBuf {
    let p = root().join("..").join("shared").join(rel);
    assert!(
        p.exists(),
        "test data {} is missing: ../shared must be beside the project",
        p.display()
    );
    p
}

/// The Python interpreter with numpy, onnxruntime, pillow and scipy for independent checks:
/// $TOURLABEL_PYTHON, else .venv/bin/python3 in the project root (made by .ci/run and
/// scripts/setup-test-env).
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("TOURLABEL_PYTHON") {
        return PathBuf::from(p);
    }
    let p = root().join(".venv/bin/python3");
    assert!(
        p.exists(),
        "{} is missing: run scripts/setup-test-env",
        p.display()
    );
    p
}

/// Run the tourlabel binary; (success, stdout + stderr).
pub fn run_tourlabel(args: &[&dyn AsRef<std::ffi::OsStr>]) -> (bool, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args(args.iter().map(|a| a.as_ref()))
        .output()
        .expect("tourlabel runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

/// A scratch folder under target/ that survives the test (for fixtures shared between tests).
pub fn fixture_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::create_dir_all(&dir).expect("create fixture dir");
    dir
}

pub mod eval;
pub mod fox;
pub mod ply;
pub mod segment;
pub mod speech;
pub mod tour;
#[cfg(feature = "gui")]
pub mod ui;
