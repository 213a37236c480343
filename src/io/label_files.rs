//! Label files: which format a file is by its extension (`LabelFileKind`, `read_label_file`,
//! `import_labels`), and every label-file item under one path. Each format lives in its own
//! module: `sidecar`, `journal`, `kitti`, `text_labels`, `csv_labels`, `label_table_file`,
//! `labelled_ply`; readers return new vectors and never touch labels in memory.

use std::path::Path;

use crate::labels::LabelId;
use crate::scene::Point3DId;

pub use crate::io::csv_labels::{parse_csv_labels, read_csv_labels, write_csv_labels};
pub use crate::io::journal::{
    journal_has_recoverable_edits, journal_path, parse_journal, read_journal, recover,
    recover_onto, replay_journal, save_labels, JournalContents, JournalRecord, JournalWriter,
    RecoveryReport, JOURNAL_FLUSH_INTERVAL,
};
pub use crate::io::kitti::{
    parse_kitti_words, read_kitti_labels, read_kitti_labels_with_instances, write_kitti_labels,
};
pub use crate::io::label_common::{crc32, LabelFileError};
pub use crate::io::label_table_file::{
    read_label_counts, read_label_table, write_label_counts, write_label_table,
};
pub use crate::io::labelled_ply::{read_ply_labels, write_labelled_ply};
pub use crate::io::sidecar::{
    new_generation, read_sidecar, sidecar_path, table_rows, write_sidecar, LabelSidecar,
    MatchReport,
};
pub use crate::io::text_labels::{parse_text_labels, read_text_labels, write_text_labels};

use crate::io::kitti::read_kitti_words;

/// Labels without positions, by extension: `.label` (SemanticKITTI) and `.txt` (ScanNet-style
/// text, one integer label per line, as evaluate_semantic_label.py reads).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelFileKind {
    /// `.label`: SemanticKITTI binary.
    Kitti,
    /// `.txt`: one label per line.
    Text,
}

impl LabelFileKind {
    /// The kind of a path by its extension, if it is such a label file.
    pub fn of(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "label" => Some(Self::Kitti),
            "txt" => Some(Self::Text),
            _ => None,
        }
    }
}

/// Read a `.label` (classes, lower 16 bits) or `.txt` label file of any length (for scoring
/// labels that come without a cloud); other extensions are read as text.
pub fn read_label_file(path: &Path) -> Result<Vec<LabelId>, LabelFileError> {
    match LabelFileKind::of(path) {
        Some(LabelFileKind::Kitti) => Ok(read_kitti_words(path)?
            .into_iter()
            .map(|v| v & 0xFFFF)
            .collect()),
        _ => read_text_labels(path),
    }
}

/// Import labels for a cloud of `expected` points from any supported label file, chosen by
/// extension: `.label` (SemanticKITTI), `.csv`, `.ply` (labelled PLY), `.labels` /
/// `.tourlabel` (sidecar). The result
/// is a new vector; nothing in memory changes on failure.
pub fn import_labels(
    path: &Path,
    expected: usize,
    point_ids: Option<&[Point3DId]>,
) -> Result<Vec<LabelId>, LabelFileError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "label" => read_kitti_labels(path, expected),
        "csv" => read_csv_labels(path, expected, point_ids),
        "ply" => read_ply_labels(path, expected),
        "labels" | "tourlabel" => Ok(read_sidecar(path)?.labels_for(path, expected, point_ids)?.0),
        _ => Err(LabelFileError::Unsupported {
            path: path.to_path_buf(),
            reason: "unknown label file type (expected .label, .csv, .ply, .labels or .tourlabel)"
                .into(),
        }),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn kitti_and_text_files_of_any_length() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.label");
        write_kitti_labels(&p, &[0, 3, 11, 65535], None).unwrap();
        assert_eq!(read_label_file(&p).unwrap(), vec![0, 3, 11, 65535]);
        // instance ids in the upper half are dropped
        std::fs::write(&p, (7u32 << 16 | 4).to_le_bytes()).unwrap();
        assert_eq!(read_label_file(&p).unwrap(), vec![4]);
        std::fs::write(&p, [1u8, 2, 3]).unwrap();
        let e = read_label_file(&p).unwrap_err().to_string();
        assert!(e.contains("a.label") && e.contains("3 bytes"), "{e}");

        let t = dir.path().join("a.txt");
        write_text_labels(&t, &[1, 0, 7]).unwrap();
        assert_eq!(read_label_file(&t).unwrap(), vec![1, 0, 7]);
        std::fs::write(&t, "1\n 2 \n\nbed\n").unwrap();
        let e = read_label_file(&t).unwrap_err().to_string();
        assert!(
            e.contains("a.txt") && e.contains("line 4") && e.contains("bed"),
            "{e}"
        );
        assert_eq!(
            LabelFileKind::of(Path::new("x.LABEL")),
            Some(LabelFileKind::Kitti)
        );
        assert_eq!(LabelFileKind::of(Path::new("x.ply")), None);
    }
}
