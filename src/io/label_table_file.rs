//! The files written beside an export: the label table used (TOML `[[label]]` rows as
//! assets/labels.toml, or JSON `{"label":[...]}`) and per-label point counts (CSV
//! `label_id,name,count`).

use std::path::Path;

use crate::io::atomic::write_bytes_atomic;
use crate::io::label_common::{corrupt, read_file, LabelFileError};
use crate::labels::{FinalLabel, LabelId};

#[derive(serde::Serialize, serde::Deserialize)]
struct TableFile {
    label: Vec<FinalLabel>,
}

/// Write the label table used: TOML (`[[label]]` id/name/color, as assets/labels.toml) when the
/// file ends in `.toml`, JSON (`{"label":[...]}`) otherwise.
pub fn write_label_table(path: &Path, table: &[FinalLabel]) -> Result<(), LabelFileError> {
    let file = TableFile {
        label: table.to_vec(),
    };
    let text = if path.extension().is_some_and(|e| e == "toml") {
        toml::to_string(&file).map_err(|e| corrupt(path, e.to_string()))?
    } else {
        serde_json::to_string_pretty(&file).map_err(|e| corrupt(path, e.to_string()))?
    };
    write_bytes_atomic(path, text.as_bytes())?;
    Ok(())
}

/// Read a label table written by `write_label_table` (TOML or JSON by extension).
pub fn read_label_table(path: &Path) -> Result<Vec<FinalLabel>, LabelFileError> {
    let text = String::from_utf8(read_file(path)?).map_err(|_| corrupt(path, "not UTF-8 text"))?;
    let file: TableFile = if path.extension().is_some_and(|e| e == "toml") {
        toml::from_str(&text).map_err(|e| corrupt(path, e.to_string()))?
    } else {
        serde_json::from_str(&text).map_err(|e| corrupt(path, e.to_string()))?
    };
    Ok(file.label)
}

/// Write per-label point counts: CSV `label_id,name,count`, one row per table label and per
/// other label present.
pub fn write_label_counts(
    path: &Path,
    labels: &[LabelId],
    table: &[FinalLabel],
) -> Result<(), LabelFileError> {
    let mut counts = std::collections::BTreeMap::<LabelId, u64>::new();
    for t in table {
        counts.insert(t.id, 0);
    }
    for &l in labels {
        *counts.entry(l).or_insert(0) += 1;
    }
    let mut out = String::from("label_id,name,count\n");
    for (id, c) in counts {
        let name = table
            .iter()
            .find(|t| t.id == id)
            .map(|t| t.name.clone())
            .unwrap_or_else(|| format!("label {id}"));
        out.push_str(&format!("{id},{},{c}\n", name.replace(',', " ")));
    }
    write_bytes_atomic(path, out.as_bytes())?;
    Ok(())
}

/// Read per-label counts written by `write_label_counts`: (label id, name, count).
pub fn read_label_counts(path: &Path) -> Result<Vec<(LabelId, String, u64)>, LabelFileError> {
    let text = String::from_utf8(read_file(path)?).map_err(|_| corrupt(path, "not UTF-8 text"))?;
    let mut rows = Vec::new();
    for (line_no, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let bad = || {
            corrupt(
                path,
                format!(
                    "line {}: expected `label_id,name,count`: `{line}`",
                    line_no + 1
                ),
            )
        };
        let mut parts = line.split(',');
        let (Some(id), Some(name), Some(count), None) =
            (parts.next(), parts.next(), parts.next(), parts.next())
        else {
            return Err(bad());
        };
        rows.push((
            id.trim().parse().map_err(|_| bad())?,
            name.to_string(),
            count.trim().parse().map_err(|_| bad())?,
        ));
    }
    Ok(rows)
}
