//! Helpers for the segmentation tests: the ONNX Runtime library of the test venv and fixture paths.

use std::path::PathBuf;
use std::sync::Once;

static ORT: Once = Once::new();

/// Point ORT_DYLIB_PATH at the venv's onnxruntime wheel library unless the caller set it
/// (scripts/test does); fails loudly when neither exists.
pub fn use_test_onnxruntime() {
    ORT.call_once(|| {
        if std::env::var_os("ORT_DYLIB_PATH").is_some() {
            return;
        }
        let lib_dir = super::root().join(".venv/lib");
        let found = std::fs::read_dir(&lib_dir).ok().and_then(|rd| {
            rd.filter_map(Result::ok).find_map(|py| {
                let capi = py.path().join("site-packages/onnxruntime/capi");
                std::fs::read_dir(&capi)
                    .ok()?
                    .filter_map(Result::ok)
                    .map(|e| e.path())
                    .find(|p| {
                        p.file_name()
                            .and_then(|n| n.to_str())
                            .is_some_and(|n| n.starts_with("libonnxruntime.so."))
                    })
            })
        });
        let lib = found.expect(
            "no libonnxruntime.so.* in .venv: run scripts/setup-test-env or set ORT_DYLIB_PATH",
        );
        std::env::set_var("ORT_DYLIB_PATH", lib);
    });
}

/// tests/fixtures/models/<rel> (made by scripts/make_fixture_models.py, committed).
pub fn fixture_model(rel: &str) -> PathBuf {
    let p = super::root().join("tests/fixtures/models").join(rel);
    assert!(
        p.exists(),
        "{} is missing: run scripts/make_fixture_models.py",
        p.display()
    );
    p
}
