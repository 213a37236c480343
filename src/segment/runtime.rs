//! Finding and loading the ONNX Runtime shared library (ort's `load-dynamic`): `ORT_DYLIB_PATH`,
//! then the per-user cache filled by `tourlabel setup onnxruntime`, then system library folders;
//! otherwise an error that says how to get it. Also the one process-wide ort environment.

use std::path::{Path, PathBuf};

use super::SegmentError;

/// The onnxruntime release the pinned `ort` (=2.0.0-rc.15, API 31) is used with.
pub const ONNXRUNTIME_VERSION: &str = "1.32.0";
/// Tried by the setup when the pinned release cannot be downloaded.
pub const ONNXRUNTIME_FALLBACK_VERSION: &str = "1.31.1";

/// File name of the library on this platform's wheels.
pub const LIBRARY_PREFIX: &str = "libonnxruntime.so";

/// Per-user cache folder: `$XDG_CACHE_HOME/tourlabel/onnxruntime`, else `~/.cache/tourlabel/onnxruntime`.
pub fn cache_dir() -> Option<PathBuf> {
    let base = match std::env::var_os("XDG_CACHE_HOME") {
        Some(x) if !x.is_empty() => PathBuf::from(x),
        _ => PathBuf::from(std::env::var_os("HOME")?).join(".cache"),
    };
    Some(base.join("tourlabel").join("onnxruntime"))
}

/// The newest `libonnxruntime.so*` in a folder (versioned names sort after the bare one).
fn library_in(dir: &Path) -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(LIBRARY_PREFIX))
                && p.is_file()
        })
        .collect();
    found.sort();
    found.pop()
}

/// System folders searched last.
fn system_dirs() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = std::env::var_os("LD_LIBRARY_PATH")
        .map(|v| std::env::split_paths(&v).collect())
        .unwrap_or_default();
    for d in [
        "/usr/local/lib",
        "/usr/lib",
        "/usr/lib/x86_64-linux-gnu",
        "/usr/lib/aarch64-linux-gnu",
        "/usr/lib64",
        "/opt/onnxruntime/lib",
    ] {
        dirs.push(PathBuf::from(d));
    }
    dirs
}

/// What to do when no library is found.
pub fn how_to_get() -> String {
    let cache = cache_dir()
        .map(|d| d.display().to_string())
        .unwrap_or_else(|| "~/.cache/tourlabel/onnxruntime".into());
    format!(
        "run `tourlabel setup onnxruntime` (or scripts/setup-onnxruntime), which downloads the PyPI wheel \
         onnxruntime=={ONNXRUNTIME_VERSION} with pip and unpacks onnxruntime/capi/{LIBRARY_PREFIX}.{ONNXRUNTIME_VERSION} \
         into {cache}; or set ORT_DYLIB_PATH to an existing {LIBRARY_PREFIX} (version >= 1.31), e.g. the one inside a \
         `pip install onnxruntime=={ONNXRUNTIME_VERSION}` (site-packages/onnxruntime/capi/)"
    )
}

/// Where the ONNX Runtime library is: `ORT_DYLIB_PATH`, the user cache, then system folders.
pub fn find_library() -> Result<PathBuf, SegmentError> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(SegmentError::Runtime(format!(
                "ORT_DYLIB_PATH={} is not a file; {}",
                p.display(),
                how_to_get()
            )))
        };
    }
    if let Some(found) = cache_dir().as_deref().and_then(library_in) {
        return Ok(found);
    }
    for d in system_dirs() {
        if let Some(found) = library_in(&d) {
            return Ok(found);
        }
    }
    Err(SegmentError::Runtime(format!(
        "no {LIBRARY_PREFIX} found; {}",
        how_to_get()
    )))
}

#[cfg(feature = "onnx")]
static ENVIRONMENT: std::sync::OnceLock<Result<ort::environment::Environment, String>> =
    std::sync::OnceLock::new();

/// The process-wide ort environment, loading the library on first use (ort allows one per process).
#[cfg(feature = "onnx")]
pub fn environment() -> Result<ort::environment::Environment, SegmentError> {
    ENVIRONMENT
        .get_or_init(|| {
            let lib = find_library().map_err(|e| e.to_string())?;
            let builder = ort::init_from(&lib)
                .map_err(|e| format!("cannot load {}: {e}; {}", lib.display(), how_to_get()))?;
            builder
                .with_name("tourlabel")
                .build()
                .map_err(|e| format!("cannot start ONNX Runtime from {}: {e}", lib.display()))
        })
        .clone()
        .map_err(|e| {
            SegmentError::Runtime(
                e.trim_start_matches("ONNX Runtime is not available: ")
                    .to_string(),
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn library_search_prefers_versioned_file() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(library_in(dir.path()), None);
        std::fs::write(dir.path().join("libonnxruntime.so"), b"x").unwrap();
        std::fs::write(dir.path().join("libonnxruntime.so.1.32.0"), b"x").unwrap();
        std::fs::write(dir.path().join("other.so"), b"x").unwrap();
        assert_eq!(
            library_in(dir.path()),
            Some(dir.path().join("libonnxruntime.so.1.32.0"))
        );
        assert!(how_to_get().contains("tourlabel setup onnxruntime"));
        assert!(how_to_get().contains(ONNXRUNTIME_VERSION));
    }
}
