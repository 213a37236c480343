//! The pycolmap backend: a per-user venv with the pinned pycolmap wheel (made on request by
//! `tourlabel setup pycolmap`, hashes checked by pip) and the project's driver script, run once
//! per stage so progress, cancel and errors work as for the `colmap` binary.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use super::process::{probe_output, Program};
use super::{ColmapSettings, MapperChoice, MatcherChoice, ReconstructError};

/// The pinned pycolmap release.
pub const PYCOLMAP_VERSION: &str = "4.2.1";
/// The driver script (written beside each run's log, so the output folder shows what ran).
pub const DRIVER_SCRIPT: &str = include_str!("../../assets/pycolmap/tourlabel_colmap.py");
/// What the venv holds, with every wheel's sha256 (`pip install --require-hashes`).
pub const REQUIREMENTS: &str = include_str!("../../assets/pycolmap/requirements.txt");
/// The script's file name.
pub const DRIVER_NAME: &str = "tourlabel_colmap.py";

/// `$XDG_CACHE_HOME/tourlabel/pycolmap-VERSION` (or `~/.cache/...`): the venv of the backend.
pub fn default_venv() -> Option<PathBuf> {
    let base = match std::env::var_os("XDG_CACHE_HOME") {
        Some(x) if !x.is_empty() => PathBuf::from(x),
        _ => PathBuf::from(std::env::var_os("HOME")?).join(".cache"),
    };
    Some(
        base.join("tourlabel")
            .join(format!("pycolmap-{PYCOLMAP_VERSION}")),
    )
}

/// The Python of a venv folder.
pub fn venv_python(venv: &Path) -> PathBuf {
    venv.join("bin").join("python3")
}

/// An installed pycolmap: the Python that imports it and the version it reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Pycolmap {
    pub python: PathBuf,
    pub version: String,
}

impl Pycolmap {
    /// The pycolmap of `python` (settings' `pycolmap_python`, else the setup venv's), checked by
    /// importing it; `Err` says why it is not usable and how to set it up.
    pub fn find(python: Option<&Path>) -> Result<Pycolmap, ReconstructError> {
        let python =
            match python {
                Some(p) => p.to_path_buf(),
                None => venv_python(&default_venv().ok_or_else(|| {
                    ReconstructError::PycolmapMissing {
                        reason: "neither XDG_CACHE_HOME nor HOME is set".into(),
                    }
                })?),
            };
        if !python.exists() && python.components().count() > 1 {
            return Err(ReconstructError::PycolmapMissing {
                reason: format!("{} does not exist", python.display()),
            });
        }
        let out = probe_output(
            &python,
            &[
                "-c",
                "import pycolmap; print('pycolmap', pycolmap.__version__)",
            ],
            Duration::from_secs(60),
        )
        .ok_or_else(|| ReconstructError::PycolmapMissing {
            reason: format!("{} cannot be run", python.display()),
        })?;
        let version = out
            .lines()
            .find_map(|l| l.trim().strip_prefix("pycolmap "))
            .map(str::to_string)
            .ok_or_else(|| ReconstructError::PycolmapMissing {
                reason: format!(
                    "{} cannot import pycolmap: {}",
                    python.display(),
                    out.lines().last().unwrap_or("").trim()
                ),
            })?;
        Ok(Pycolmap { python, version })
    }

    /// "pycolmap 4.2.1 (/home/u/.cache/tourlabel/pycolmap-4.2.1/bin/python3)".
    pub fn describe(&self) -> String {
        format!("pycolmap {} ({})", self.version, self.python.display())
    }

    /// Python running the driver script at `script`.
    pub fn program(&self, script: &Path) -> Program {
        Program {
            program: self.python.clone(),
            leading_args: vec!["-u".into(), script.display().to_string()],
        }
    }

    pub fn extract_args(&self, db: &Path, images: &Path, s: &ColmapSettings) -> Vec<String> {
        let mut args = vec![
            "extract".into(),
            "--database".into(),
            db.display().to_string(),
            "--images".into(),
            images.display().to_string(),
            "--camera-model".into(),
            s.camera_model.clone(),
            "--max-image-size".into(),
            s.max_image_size.to_string(),
            "--max-num-features".into(),
            s.max_num_features.to_string(),
            "--first-octave".into(),
            s.first_octave.to_string(),
        ];
        if s.use_gpu {
            args.push("--gpu".into());
        }
        args
    }

    pub fn match_args(&self, db: &Path, matcher: MatcherChoice, s: &ColmapSettings) -> Vec<String> {
        let kind = match matcher {
            MatcherChoice::Exhaustive => "exhaustive",
            MatcherChoice::Sequential | MatcherChoice::Auto => "sequential",
        };
        let mut args = vec![
            "match".into(),
            "--database".into(),
            db.display().to_string(),
            "--matcher".into(),
            kind.into(),
            "--overlap".into(),
            s.sequential_overlap.to_string(),
        ];
        if s.quadratic_overlap {
            args.push("--quadratic".into());
        }
        if s.use_gpu {
            args.push("--gpu".into());
        }
        args
    }

    pub fn map_args(
        &self,
        db: &Path,
        images: &Path,
        sparse: &Path,
        mapper: MapperChoice,
        total: usize,
    ) -> Vec<String> {
        vec![
            "map".into(),
            "--database".into(),
            db.display().to_string(),
            "--images".into(),
            images.display().to_string(),
            "--output".into(),
            sparse.display().to_string(),
            "--mapper".into(),
            match mapper {
                MapperChoice::Incremental => "incremental",
                MapperChoice::Global => "global",
            }
            .into(),
            "--total".into(),
            total.to_string(),
        ]
    }
}

impl Pycolmap {
    /// The driver's `triangulate` arguments: points from the poses of the model in `start`
    /// (whose ids are the database's), written to `output`.
    pub fn triangulate_args(
        &self,
        db: &Path,
        images: &Path,
        start: &Path,
        output: &Path,
    ) -> Vec<String> {
        [
            "triangulate",
            "--database",
            &db.display().to_string(),
            "--images",
            &images.display().to_string(),
            "--input",
            &start.display().to_string(),
            "--output",
            &output.display().to_string(),
        ]
        .map(String::from)
        .to_vec()
    }
}

/// Errors of `tourlabel setup pycolmap`.
#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error("cannot place the pycolmap venv: neither XDG_CACHE_HOME nor HOME is set")]
    NoCacheDir,
    #[error("{what} ({program}) failed: {reason}")]
    Step {
        what: &'static str,
        program: PathBuf,
        reason: String,
    },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("the venv {venv} was made but pycolmap does not import: {reason}")]
    Check { venv: PathBuf, reason: String },
}

/// Make (or reuse) the venv at `venv` with `python -m venv` and install [`REQUIREMENTS`] into it
/// with hashes required. Idempotent: a venv that already imports pycolmap
/// [`PYCOLMAP_VERSION`] is kept as it is.
pub fn setup(python: &Path, venv: &Path) -> Result<(Pycolmap, bool), SetupError> {
    let venv_py = venv_python(venv);
    if let Ok(found) = Pycolmap::find(Some(&venv_py)) {
        if found.version == PYCOLMAP_VERSION {
            return Ok((found, false));
        }
    }
    let run = |what: &'static str, program: &Path, args: &[&std::ffi::OsStr]| {
        let out = Command::new(program)
            .args(args)
            .output()
            .map_err(|e| SetupError::Step {
                what,
                program: program.to_path_buf(),
                reason: e.to_string(),
            })?;
        if out.status.success() {
            Ok(())
        } else {
            let text = String::from_utf8_lossy(&out.stderr);
            let tail: Vec<&str> = text.lines().rev().take(8).collect();
            Err(SetupError::Step {
                what,
                program: program.to_path_buf(),
                reason: tail.into_iter().rev().collect::<Vec<_>>().join("\n"),
            })
        }
    };
    if !venv_py.exists() {
        run(
            "making the venv (python3 -m venv; on Debian: apt-get install python3-venv)",
            python,
            &["-m".as_ref(), "venv".as_ref(), venv.as_os_str()],
        )?;
    }
    let req = venv.join("requirements.txt");
    std::fs::write(&req, REQUIREMENTS).map_err(|source| SetupError::Io {
        path: req.clone(),
        source,
    })?;
    run(
        "pip install --require-hashes (needs PyPI once)",
        &venv_py,
        &[
            "-m".as_ref(),
            "pip".as_ref(),
            "install".as_ref(),
            "--quiet".as_ref(),
            "--require-hashes".as_ref(),
            "-r".as_ref(),
            req.as_os_str(),
        ],
    )?;
    let found = Pycolmap::find(Some(&venv_py)).map_err(|e| SetupError::Check {
        venv: venv.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok((found, true))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn requirements_pin_every_package_with_hashes() {
        let mut package = None;
        for line in REQUIREMENTS.lines().map(str::trim) {
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if let Some(hash) = line.strip_prefix("--hash=sha256:") {
                let hash = hash.trim_end_matches(" \\").trim_end_matches('\\').trim();
                assert_eq!(hash.len(), 64, "{line}");
                assert!(package.is_some(), "hash before a package: {line}");
            } else {
                let spec = line.trim_end_matches('\\').trim();
                assert!(spec.contains("=="), "not pinned: {line}");
                package = Some(spec.to_string());
            }
        }
        assert!(REQUIREMENTS.contains(&format!("pycolmap=={PYCOLMAP_VERSION}")));
    }

    #[test]
    fn extraction_gets_the_size_and_feature_count() {
        let p = Pycolmap {
            python: PathBuf::from("python3"),
            version: PYCOLMAP_VERSION.into(),
        };
        let s = ColmapSettings {
            max_image_size: 1000,
            max_num_features: 4096,
            first_octave: 0,
            ..ColmapSettings::default()
        };
        let args = p.extract_args(Path::new("db"), Path::new("im"), &s);
        let value = |flag: &str| {
            let at = args.iter().position(|a| a == flag).unwrap();
            args[at + 1].clone()
        };
        assert_eq!(value("--max-image-size"), "1000");
        assert_eq!(value("--max-num-features"), "4096");
        assert_eq!(value("--first-octave"), "0");
        // The driver script reads the flag it is given.
        assert!(DRIVER_SCRIPT.contains("\"--max-num-features\""));
        assert!(DRIVER_SCRIPT.contains("sift.max_num_features = args.max_num_features"));
        assert!(DRIVER_SCRIPT.contains("sift.first_octave = args.first_octave"));
    }

    #[test]
    fn a_python_without_pycolmap_says_so() {
        let err = Pycolmap::find(Some(Path::new("/no/such/python3"))).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("/no/such/python3") && text.contains("setup pycolmap"),
            "{text}"
        );
    }
}
