//! Saving one layer's labels: the sidecar written atomically, the autosave journal started
//! before the first edit, and the recovery offer of an earlier session's journal (accepted as
//! one undoable operation and saved at once, or set aside as `.discarded`).

use std::path::{Path, PathBuf};

use super::{after_change, LabellingError, LayerEdits};
use crate::io::label_files::{
    journal_has_recoverable_edits, journal_path, read_journal, recover_onto, save_labels,
    table_rows, JournalWriter, LabelFileError,
};
use crate::labels::{LabelId, LabelTable};
use crate::scene::Point3DId;

/// Edits found in the journal of an earlier session that ended without saving.
#[derive(Debug, Clone, PartialEq)]
pub struct RecoveryOffer {
    pub journal: PathBuf,
    pub edits: usize,
    /// Time of the newest edit (unix ms).
    pub last_unix_ms: Option<u64>,
    /// The ground truth with the journal replayed.
    pub(super) labels: Vec<LabelId>,
    pub warning: Option<String>,
}

/// Where and as which save generation the ground truth is saved.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SaveTarget {
    pub sidecar: Option<PathBuf>,
    pub generation: u64,
    pub point_ids: Option<Vec<Point3DId>>,
}

impl LayerEdits {
    /// Look for a journal holding edits newer than the saved labels.
    pub(super) fn find_recovery(&mut self) {
        let Some(sidecar) = &self.save.sidecar else {
            return;
        };
        let journal = journal_path(sidecar);
        if !journal_has_recoverable_edits(&journal, self.save.generation) {
            return;
        }
        match recover_onto(
            self.layers.ground_truth().to_vec(),
            self.save.generation,
            &journal,
        ) {
            Ok((labels, report)) if report.ops_applied > 0 => {
                self.recovery = Some(RecoveryOffer {
                    journal,
                    edits: report.ops_applied,
                    last_unix_ms: report.last_unix_ms,
                    labels,
                    warning: report.warning,
                });
            }
            Ok(_) => {}
            Err(e) => self.problem = Some(format!("could not read the autosave journal: {e}")),
        }
    }

    /// Accept the recovery offer: the replayed labels become one undoable operation and are
    /// saved at once (so the old journal is no longer needed).
    pub fn accept_recovery(&mut self, table: &LabelTable) -> Result<(), LabellingError> {
        let Some(offer) = self.recovery.take() else {
            return Ok(());
        };
        let LayerEdits {
            layers,
            history,
            live,
            dirty,
            problem,
            ..
        } = self;
        if let Some(change) = history.replace_all(layers, &offer.labels, "recovered edits")? {
            let mut no_journal = None;
            after_change(
                &change,
                "recovered edits",
                &mut no_journal,
                live,
                dirty,
                problem,
            );
        }
        self.refresh_scores(table);
        self.save(table)?;
        Ok(())
    }

    /// Decline the recovery offer: the old journal is kept beside, renamed `.discarded`.
    pub fn discard_recovery(&mut self) -> Result<(), LabellingError> {
        if let Some(offer) = self.recovery.take() {
            let mut to = offer.journal.as_os_str().to_owned();
            to.push(".discarded");
            std::fs::rename(&offer.journal, PathBuf::from(to)).map_err(|source| {
                LabelFileError::Io {
                    path: offer.journal.clone(),
                    source,
                }
            })?;
        }
        Ok(())
    }

    /// Start the autosave journal before the first edit (not before: the journal of an
    /// earlier session must survive until the user has answered the recovery offer).
    pub(super) fn ensure_journal(&mut self) {
        if self.journal.is_some() || self.recovery.is_some() {
            return;
        }
        if let Some(sidecar) = &self.save.sidecar {
            match JournalWriter::create(&journal_path(sidecar), self.save.generation) {
                Ok(j) => self.journal = Some(j),
                Err(e) => self.problem = Some(format!("autosave is off: {e}")),
            }
        }
    }

    /// Save the ground truth to the sidecar (atomically) and restart the journal on it.
    pub fn save(&mut self, table: &LabelTable) -> Result<PathBuf, LabellingError> {
        // Saving now would start a new save generation, and the journal's edits (of the older
        // one) would never be offered again: the offer must be answered first.
        if let Some(offer) = &self.recovery {
            return Err(LabellingError::RecoveryPending {
                journal: offer.journal.clone(),
                edits: offer.edits,
            });
        }
        let path = self.save.sidecar.clone().ok_or(LabellingError::NoSidecar)?;
        self.ensure_journal();
        let generation = save_labels(
            &path,
            self.layers.ground_truth(),
            self.save.point_ids.as_deref(),
            &table_rows(table),
            self.save.generation,
            self.journal.as_mut(),
        )?;
        self.save.generation = generation;
        self.history.mark_saved();
        self.problem = None;
        Ok(path)
    }

    /// The user chose to drop this session's unsaved edits (closing without saving): the
    /// journal that holds them is kept beside, renamed `.discarded` (as the recovery offer's
    /// Discard does), so the next session does not offer them again. The labels in memory are
    /// not touched (the layer is about to close).
    pub fn discard_edits(&mut self) -> Result<(), LabellingError> {
        let Some(journal) = self.journal.take() else {
            return Ok(());
        };
        let path = journal.path().to_path_buf();
        // Dropping the writer writes what is queued and stops its flush thread.
        drop(journal);
        let mut to = path.as_os_str().to_owned();
        to.push(".discarded");
        std::fs::rename(&path, PathBuf::from(to))
            .map_err(|source| LabelFileError::Io { path, source })?;
        Ok(())
    }

    /// Flush the journal now (before quitting).
    pub fn flush_journal(&self) -> Result<(), LabellingError> {
        if let Some(j) = &self.journal {
            j.flush()?;
        }
        Ok(())
    }

    /// Number of edits recorded in this session's journal file (for tests and the status line).
    pub fn journal_records(&self) -> Option<usize> {
        let j = self.journal.as_ref()?;
        read_journal(j.path()).ok().map(|c| c.records.len())
    }

    /// The journal path, once started.
    pub fn journal_file(&self) -> Option<&Path> {
        self.journal.as_ref().map(|j| j.path())
    }
}
