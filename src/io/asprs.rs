//! The ASPRS table: final labels <-> LAS classification codes for `--label-mapping asprs`,
//! loaded from `assets/asprs.toml` (built in) or a user-edited copy, with names checked
//! against the label table. Codes outside the table are an error, never re-meant.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::labels::{LabelId, LabelTable};

/// The built-in table text (assets/asprs.toml).
pub const BUILTIN_ASPRS_TOML: &str = include_str!("../../assets/asprs.toml");

/// Errors while loading an ASPRS table or mapping codes with it.
#[derive(Debug, thiserror::Error)]
pub enum AsprsError {
    #[error("cannot read ASPRS table {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("ASPRS table {path}: {source}")]
    Parse {
        path: PathBuf,
        source: Box<toml::de::Error>,
    },
    #[error("ASPRS table {path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error(
        "{path}: ASPRS classes {codes} are not in the ASPRS table {table} (add them to \
         [asprs_to_final], or open with another --label-mapping)"
    )]
    UnknownCodes {
        path: PathBuf,
        codes: String,
        table: PathBuf,
    },
    #[error("label {label} has no ASPRS class in the ASPRS table {table} ([final_to_asprs])")]
    UnknownLabel { label: String, table: PathBuf },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AsprsFile {
    final_to_asprs: BTreeMap<String, u8>,
    #[serde(default)]
    asprs_to_final: BTreeMap<String, String>,
}

/// Final label <-> ASPRS class, both directions.
#[derive(Debug, Clone, PartialEq)]
pub struct AsprsTable {
    /// Where the table came from (for messages).
    pub path: PathBuf,
    to_asprs: BTreeMap<LabelId, u8>,
    to_final: BTreeMap<u8, LabelId>,
}

impl AsprsTable {
    /// The built-in table, checked against `labels`.
    pub fn builtin(labels: &LabelTable) -> Result<Self, AsprsError> {
        Self::parse(
            BUILTIN_ASPRS_TOML,
            Path::new("<built-in asprs.toml>"),
            labels,
        )
    }

    /// A user's table file.
    pub fn load(path: &Path, labels: &LabelTable) -> Result<Self, AsprsError> {
        let text = std::fs::read_to_string(path).map_err(|source| AsprsError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path, labels)
    }

    pub fn parse(text: &str, path: &Path, labels: &LabelTable) -> Result<Self, AsprsError> {
        let file: AsprsFile = toml::from_str(text).map_err(|e| AsprsError::Parse {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        let invalid = |reason: String| AsprsError::Invalid {
            path: path.to_path_buf(),
            reason,
        };
        let id_of = |name: &str| {
            // by name, the background label too (label_by_name leaves it out for predictions)
            labels
                .labels()
                .iter()
                .find(|l| l.name.eq_ignore_ascii_case(name))
                .map(|l| l.id)
                .ok_or_else(|| invalid(format!("no label named {name:?} in the label table")))
        };
        let mut to_asprs = BTreeMap::new();
        let mut to_final = BTreeMap::new();
        for (name, &code) in &file.final_to_asprs {
            let id = id_of(name)?;
            to_asprs.insert(id, code);
            if let Some(&other) = to_final.get(&code) {
                return Err(invalid(format!(
                    "ASPRS class {code} is given to both {} and {name:?}",
                    labels.name(other)
                )));
            }
            to_final.insert(code, id);
        }
        for (code, name) in &file.asprs_to_final {
            let code: u8 = code.parse().map_err(|_| {
                invalid(format!(
                    "[asprs_to_final] key {code:?} is not a class 0-255"
                ))
            })?;
            if to_final.contains_key(&code) {
                return Err(invalid(format!(
                    "ASPRS class {code} is in both [final_to_asprs] and [asprs_to_final]"
                )));
            }
            to_final.insert(code, id_of(name)?);
        }
        Ok(Self {
            path: path.to_path_buf(),
            to_asprs,
            to_final,
        })
    }

    /// Final label ids of a file's ASPRS classes (`file` names the file in the error).
    pub fn to_final(&self, codes: &[u32], file: &Path) -> Result<Vec<LabelId>, AsprsError> {
        let mut unknown = std::collections::BTreeSet::new();
        let out: Vec<LabelId> = codes
            .iter()
            .map(|&c| {
                u8::try_from(c)
                    .ok()
                    .and_then(|c| self.to_final.get(&c).copied())
                    .unwrap_or_else(|| {
                        unknown.insert(c);
                        0
                    })
            })
            .collect();
        if unknown.is_empty() {
            return Ok(out);
        }
        let list: Vec<String> = unknown.iter().take(12).map(|c| c.to_string()).collect();
        let more = if unknown.len() > 12 { ", ..." } else { "" };
        Err(AsprsError::UnknownCodes {
            path: file.to_path_buf(),
            codes: format!("{}{more}", list.join(", ")),
            table: self.path.clone(),
        })
    }

    /// ASPRS classes of final label ids.
    pub fn to_asprs(&self, labels: &[LabelId], table: &LabelTable) -> Result<Vec<u32>, AsprsError> {
        labels
            .iter()
            .map(|&l| {
                self.to_asprs.get(&l).map(|&c| u32::from(c)).ok_or_else(|| {
                    AsprsError::UnknownLabel {
                        label: format!("{} ({l})", table.name(l)),
                        table: self.path.clone(),
                    }
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_round_trips_every_final_label() {
        let labels = LabelTable::builtin();
        let t = AsprsTable::builtin(&labels).expect("built-in table");
        let ids: Vec<LabelId> = labels.labels().iter().map(|l| l.id).collect();
        let codes = t.to_asprs(&ids, &labels).expect("every label mapped");
        assert_eq!(t.to_final(&codes, Path::new("x.las")).expect("back"), ids);
        // ground reads as background, and an unknown class is an error naming it
        assert_eq!(
            t.to_final(&[2], Path::new("x.las")).expect("ground"),
            vec![12]
        );
        let e = t.to_final(&[2, 40, 41], Path::new("x.las")).unwrap_err();
        assert!(e.to_string().contains("x.las") && e.to_string().contains("40, 41"));
    }

    #[test]
    fn bad_names_and_duplicates_are_errors() {
        let labels = LabelTable::builtin();
        let e = AsprsTable::parse(
            "[final_to_asprs]\nsofa = 64\n",
            Path::new("a.toml"),
            &labels,
        )
        .unwrap_err();
        assert!(e.to_string().contains("sofa"), "{e}");
        let e = AsprsTable::parse(
            "[final_to_asprs]\nbed = 64\nchair = 64\n",
            Path::new("a.toml"),
            &labels,
        )
        .unwrap_err();
        assert!(e.to_string().contains("64"), "{e}");
    }
}
