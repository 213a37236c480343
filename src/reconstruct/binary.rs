//! The `colmap` binary backend: which COLMAP is installed (its version, commands and option
//! names, read from its own help) and the command lines of each stage for that version, so a
//! 3.8 from Debian and a 3.12+ build with renamed options both run.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::time::Duration;

use super::process::{probe_output, Program};
use super::{ColmapSettings, MapperChoice, MatcherChoice, ReconstructError};

/// How long a help probe may take.
const PROBE_TIMEOUT: Duration = Duration::from_secs(20);

/// What an installed `colmap` offers.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ColmapBinary {
    pub program: PathBuf,
    /// "3.8", "3.12.3", ... (`None` when its help names no version, e.g. a wrapper script).
    pub version: Option<String>,
    /// Commands its `help` lists (feature_extractor, global_mapper, ...).
    pub commands: BTreeSet<String>,
    /// Options of feature_extractor, matchers and mapper (`SiftExtraction.use_gpu`, ...).
    pub options: BTreeSet<String>,
    /// GLOMAP's `glomap` on PATH (a global mapper for COLMAP versions without one).
    pub glomap: Option<PathBuf>,
}

/// "COLMAP 3.8 -- Structure-from-Motion ..." -> "3.8".
pub fn parse_version(help: &str) -> Option<String> {
    help.lines().find_map(|line| {
        let rest = line.trim().strip_prefix("COLMAP ")?;
        let v = rest.split_whitespace().next()?;
        v.chars()
            .next()
            .is_some_and(|c| c.is_ascii_digit())
            .then(|| v.trim_end_matches(',').to_string())
    })
}

/// Every `--Section.name` option a help text lists.
pub fn parse_options(help: &str) -> BTreeSet<String> {
    help.split_whitespace()
        .filter_map(|w| w.strip_prefix("--"))
        .map(|w| w.trim_end_matches([',', ':']).to_string())
        .filter(|w| w.contains('.'))
        .collect()
}

/// Command names a `colmap help` lists (lines of one lowercase word with underscores).
fn parse_commands(help: &str) -> BTreeSet<String> {
    help.lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty()
                && l.chars()
                    .all(|c| c.is_ascii_lowercase() || c == '_' || c.is_ascii_digit())
        })
        .map(str::to_string)
        .collect()
}

impl ColmapBinary {
    /// Ask `program` what it is. A program that cannot start is [`ReconstructError::ColmapMissing`];
    /// one whose help says nothing useful is taken as COLMAP 3.8 (Debian's) in how options are named.
    pub fn detect(program: &Path) -> Result<ColmapBinary, ReconstructError> {
        let help = probe_output(program, &["help"], PROBE_TIMEOUT).ok_or_else(|| {
            ReconstructError::ColmapMissing {
                program: program.to_path_buf(),
            }
        })?;
        let mut options = BTreeSet::new();
        for command in [
            "feature_extractor",
            "exhaustive_matcher",
            "sequential_matcher",
            "mapper",
        ] {
            if let Some(text) = probe_output(program, &[command, "-h"], PROBE_TIMEOUT) {
                options.extend(parse_options(&text));
            }
        }
        Ok(ColmapBinary {
            program: program.to_path_buf(),
            version: parse_version(&help),
            commands: parse_commands(&help),
            options,
            glomap: which("glomap"),
        })
    }

    /// "colmap 3.8 (/usr/bin/colmap)".
    pub fn describe(&self) -> String {
        format!(
            "colmap {} ({})",
            self.version.as_deref().unwrap_or("of unknown version"),
            self.program.display()
        )
    }

    /// The first of `names` this COLMAP has; when it listed no options at all (a help it could
    /// not print), the last name, which is COLMAP 3.8's.
    fn option(&self, names: &[&'static str]) -> Option<&'static str> {
        if self.options.is_empty() {
            return names.last().copied();
        }
        names.iter().copied().find(|n| self.options.contains(*n))
    }

    fn push(&self, args: &mut Vec<String>, names: &[&'static str], value: String) {
        if let Some(name) = self.option(names) {
            args.push(format!("--{name}"));
            args.push(value);
        }
    }

    /// The program run for every stage.
    pub fn program(&self) -> Program {
        Program {
            program: self.program.clone(),
            leading_args: Vec::new(),
        }
    }

    /// feature_extractor's arguments.
    pub fn extract_args(&self, db: &Path, images: &Path, s: &ColmapSettings) -> Vec<String> {
        let gpu = if s.use_gpu { "1" } else { "0" };
        let mut args = vec![
            "feature_extractor".into(),
            "--database_path".into(),
            db.display().to_string(),
            "--image_path".into(),
            images.display().to_string(),
            "--ImageReader.single_camera".into(),
            "1".into(),
            "--ImageReader.camera_model".into(),
            s.camera_model.clone(),
        ];
        self.push(
            &mut args,
            &["FeatureExtraction.use_gpu", "SiftExtraction.use_gpu"],
            gpu.into(),
        );
        self.push(
            &mut args,
            &[
                "FeatureExtraction.max_image_size",
                "SiftExtraction.max_image_size",
            ],
            s.max_image_size.to_string(),
        );
        self.push(
            &mut args,
            &["SiftExtraction.max_num_features"],
            s.max_num_features.to_string(),
        );
        self.push(
            &mut args,
            &["SiftExtraction.first_octave"],
            s.first_octave.to_string(),
        );
        if !s.use_gpu {
            self.push(
                &mut args,
                &[
                    "FeatureExtraction.num_threads",
                    "SiftExtraction.num_threads",
                ],
                "-1".into(),
            );
        }
        args
    }

    /// The matcher's arguments.
    pub fn match_args(&self, db: &Path, matcher: MatcherChoice, s: &ColmapSettings) -> Vec<String> {
        let mut args = match matcher {
            MatcherChoice::Sequential | MatcherChoice::Auto => {
                let mut a = vec![
                    "sequential_matcher".to_string(),
                    "--SequentialMatching.overlap".into(),
                    s.sequential_overlap.to_string(),
                ];
                if s.quadratic_overlap {
                    a.push("--SequentialMatching.quadratic_overlap".into());
                    a.push("1".into());
                }
                a
            }
            MatcherChoice::Exhaustive => vec!["exhaustive_matcher".to_string()],
        };
        args.extend(["--database_path".into(), db.display().to_string()]);
        let gpu = if s.use_gpu { "1" } else { "0" };
        self.push(
            &mut args,
            &["FeatureMatching.use_gpu", "SiftMatching.use_gpu"],
            gpu.into(),
        );
        args
    }

    /// Whether it has a global mapper: COLMAP's `global_mapper` (3.14+) or a `glomap` found beside it.
    pub fn has_global_mapper(&self) -> bool {
        self.commands.contains("global_mapper") || self.glomap.is_some()
    }

    /// `point_triangulator`'s arguments: points from the poses of the model in `start` (whose
    /// ids are the database's), written to `output`.
    pub fn triangulate_args(
        &self,
        db: &Path,
        images: &Path,
        start: &Path,
        output: &Path,
    ) -> Vec<String> {
        // The start model holds no points, so nothing needs `--clear_points` (not in every
        // version).
        vec![
            "point_triangulator".to_string(),
            "--database_path".into(),
            db.display().to_string(),
            "--image_path".into(),
            images.display().to_string(),
            "--input_path".into(),
            start.display().to_string(),
            "--output_path".into(),
            output.display().to_string(),
        ]
    }

    /// The mapper's program and arguments: `mapper`, or for the global mapper COLMAP's own
    /// `global_mapper` (3.14+) or GLOMAP's `glomap mapper`.
    pub fn map_command(
        &self,
        db: &Path,
        images: &Path,
        sparse: &Path,
        mapper: MapperChoice,
    ) -> Result<(Program, Vec<String>), ReconstructError> {
        let paths = [
            "--database_path".to_string(),
            db.display().to_string(),
            "--image_path".into(),
            images.display().to_string(),
            "--output_path".into(),
            sparse.display().to_string(),
        ];
        match mapper {
            MapperChoice::Incremental => {
                let mut args = vec!["mapper".to_string()];
                args.extend(paths);
                Ok((self.program(), args))
            }
            MapperChoice::Global if self.commands.contains("global_mapper") => {
                let mut args = vec!["global_mapper".to_string()];
                args.extend(paths);
                Ok((self.program(), args))
            }
            MapperChoice::Global => match &self.glomap {
                Some(glomap) => {
                    let mut args = vec!["mapper".to_string()];
                    args.extend(paths);
                    Ok((
                        Program {
                            program: glomap.clone(),
                            leading_args: Vec::new(),
                        },
                        args,
                    ))
                }
                None => Err(ReconstructError::NoGlobalMapper {
                    colmap: self.describe(),
                }),
            },
        }
    }
}

/// `name` found on PATH.
pub fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const HELP_3_8: &str = "COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo\n              (Commit Unknown on Unknown without CUDA)\n\nUsage:\n  colmap [command] [options]\n\nAvailable commands:\n  help\n  gui\n  automatic_reconstructor\n  feature_extractor\n  mapper\n";
    const EXTRACT_3_8: &str = "Options can either be specified via command-line or by defining\n  -h [ --help ]\n  --database_path arg\n  --SiftExtraction.use_gpu arg (=1)\n  --SiftExtraction.max_image_size arg (=3200)\n  --SiftExtraction.num_threads arg (=-1)\n";
    const EXTRACT_3_12: &str = "  --FeatureExtraction.use_gpu arg (=1)\n  --FeatureExtraction.max_image_size arg (=3200)\n  --FeatureExtraction.num_threads arg (=-1)\n  --SiftExtraction.max_num_features arg (=8192)\n  --SiftExtraction.first_octave arg (=-1)\n  --SiftExtraction.peak_threshold arg\n";

    fn binary(help: &str, options: &str) -> ColmapBinary {
        ColmapBinary {
            program: PathBuf::from("colmap"),
            version: parse_version(help),
            commands: parse_commands(help),
            options: parse_options(options),
            glomap: None,
        }
    }

    #[test]
    fn reads_the_version_and_commands_from_help() {
        let b = binary(HELP_3_8, EXTRACT_3_8);
        assert_eq!(b.version.as_deref(), Some("3.8"));
        assert!(b.commands.contains("feature_extractor"));
        assert!(b.commands.contains("mapper"));
        assert!(!b.commands.contains("global_mapper"));
        assert!(b.options.contains("SiftExtraction.use_gpu"));
        assert_eq!(b.describe(), "colmap 3.8 (colmap)");
    }

    #[test]
    fn uses_the_option_names_its_version_has() {
        let s = ColmapSettings::default();
        let old = binary(HELP_3_8, EXTRACT_3_8).extract_args(Path::new("db"), Path::new("im"), &s);
        assert!(
            old.contains(&"--SiftExtraction.max_image_size".to_string()),
            "{old:?}"
        );
        let new = binary("COLMAP 3.12.3 -- x\n", EXTRACT_3_12).extract_args(
            Path::new("db"),
            Path::new("im"),
            &s,
        );
        assert!(
            new.contains(&"--FeatureExtraction.max_image_size".to_string()),
            "{new:?}"
        );
        assert!(
            !new.iter()
                .any(|a| a.starts_with("--SiftExtraction.use_gpu")),
            "{new:?}"
        );
        // A help without options (a wrapper script): COLMAP 3.8's names.
        let unknown = binary("", "").extract_args(Path::new("db"), Path::new("im"), &s);
        assert!(unknown.contains(&"--SiftExtraction.use_gpu".to_string()));
    }

    #[test]
    fn passes_the_feature_count_where_its_help_lists_it() {
        let s = ColmapSettings {
            max_num_features: 4096,
            first_octave: 0,
            ..ColmapSettings::default()
        };
        let new = binary("COLMAP 3.12.3 -- x\n", EXTRACT_3_12).extract_args(
            Path::new("db"),
            Path::new("im"),
            &s,
        );
        let at = new
            .iter()
            .position(|a| a == "--SiftExtraction.max_num_features")
            .unwrap();
        assert_eq!(new[at + 1], "4096", "{new:?}");
        let at = new
            .iter()
            .position(|a| a == "--SiftExtraction.first_octave")
            .unwrap();
        assert_eq!(new[at + 1], "0", "{new:?}");
        // A help that lists options without it: not passed (COLMAP refuses unknown options).
        let old = binary(HELP_3_8, EXTRACT_3_8).extract_args(Path::new("db"), Path::new("im"), &s);
        assert!(
            !old.iter().any(|a| a.contains("max_num_features")),
            "{old:?}"
        );
    }

    #[test]
    fn global_mapper_needs_global_mapper_or_glomap() {
        let b = binary(HELP_3_8, EXTRACT_3_8);
        let err = b
            .map_command(
                Path::new("d"),
                Path::new("i"),
                Path::new("s"),
                MapperChoice::Global,
            )
            .unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains("colmap 3.8") && text.contains("pycolmap"),
            "{text}"
        );
        let mut with = b.clone();
        with.commands.insert("global_mapper".into());
        let (_, args) = with
            .map_command(
                Path::new("d"),
                Path::new("i"),
                Path::new("s"),
                MapperChoice::Global,
            )
            .unwrap();
        assert_eq!(args[0], "global_mapper");
        let mut glomap = b;
        glomap.glomap = Some(PathBuf::from("/opt/glomap"));
        let (program, args) = glomap
            .map_command(
                Path::new("d"),
                Path::new("i"),
                Path::new("s"),
                MapperChoice::Global,
            )
            .unwrap();
        assert_eq!(program.program, PathBuf::from("/opt/glomap"));
        assert_eq!(args[0], "mapper");
    }
}
