//! The Methods tab's COLMAP row: which backend `reconstruct` will use for the tour (found off the
//! UI thread: finding pycolmap starts Python), and, where only the colmap binary is there, a
//! button that sets up pycolmap (`tourlabel setup pycolmap`) as a background job.

use std::sync::mpsc::{channel, Receiver};

use egui::{Color32, RichText};

use crate::reconstruct::{pycolmap, Backend, ColmapSettings};

/// What was found: the backend `reconstruct` resolves to, or why there is none.
#[derive(Debug, Clone, PartialEq)]
pub struct FoundBackend {
    /// "pycolmap 4.2.1 (...)" or "colmap 3.8 (colmap)"; `None` when neither runs.
    pub description: Option<String>,
    /// Whether it is pycolmap (its global mapper is the last retry on real walks).
    pub is_pycolmap: bool,
    /// Why neither backend runs.
    pub error: Option<String>,
}

impl FoundBackend {
    /// Resolve `settings` as `tourlabel reconstruct` would (blocking: starts Python).
    pub fn resolve(settings: &ColmapSettings) -> FoundBackend {
        match Backend::resolve(settings) {
            Ok(b) => FoundBackend {
                description: Some(b.describe()),
                is_pycolmap: matches!(b, Backend::Pycolmap(_)),
                error: None,
            },
            Err(e) => FoundBackend {
                description: None,
                is_pycolmap: false,
                error: Some(e.to_string()),
            },
        }
    }
}

/// What the row asks the tab to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BackendAction {
    None,
    /// Start the pycolmap setup job.
    SetUpPycolmap,
}

/// The row's state: nothing asked yet, being found, or found.
#[derive(Default)]
pub struct BackendRow {
    /// The tour folder the answer is for.
    tour: Option<std::path::PathBuf>,
    finding: Option<Receiver<FoundBackend>>,
    found: Option<FoundBackend>,
}

impl BackendRow {
    /// Find the backend of `tour` (its `[settings.colmap]`) unless it is found or being found.
    pub fn ensure_for(&mut self, tour: &std::path::Path, settings: ColmapSettings) {
        if self.tour.as_deref() != Some(tour) {
            self.tour = Some(tour.to_path_buf());
            self.refresh(settings);
        }
    }

    /// Take an answer found elsewhere (the setup job's).
    pub fn set(&mut self, found: FoundBackend) {
        self.finding = None;
        self.found = Some(found);
    }

    /// Find the backend for `settings` again (a tour was opened, or pycolmap was set up).
    pub fn refresh(&mut self, settings: ColmapSettings) {
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let _ = tx.send(FoundBackend::resolve(&settings));
        });
        self.finding = Some(rx);
        self.found = None;
    }

    /// Take the search's answer when it has come.
    pub fn poll(&mut self) {
        if let Some(rx) = &self.finding {
            match rx.try_recv() {
                Ok(found) => {
                    self.found = Some(found);
                    self.finding = None;
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => {}
                Err(std::sync::mpsc::TryRecvError::Disconnected) => self.finding = None,
            }
        }
    }

    /// Whether the answer is still out.
    pub fn is_finding(&self) -> bool {
        self.finding.is_some()
    }

    /// The answer, once in.
    pub fn found(&self) -> Option<&FoundBackend> {
        self.found.as_ref()
    }

    /// The row: the backend, and the setup button where pycolmap is missing.
    pub fn show(&mut self, ui: &mut egui::Ui, busy: bool) -> BackendAction {
        self.poll();
        let mut action = BackendAction::None;
        ui.horizontal_wrapped(|ui| {
            ui.label("COLMAP:");
            match &self.found {
                None if self.finding.is_some() => {
                    ui.spinner();
                    ui.label("finding the backend...");
                }
                None => {
                    ui.label(RichText::new("open a tour to see its backend").weak());
                }
                Some(f) => {
                    match (&f.description, &f.error) {
                        (Some(d), _) if f.is_pycolmap => {
                            ui.label(d).on_hover_text(
                                "reconstruct uses pycolmap: its global mapper is the last retry \
                                 when a real walk splits",
                            );
                        }
                        (Some(d), _) => {
                            ui.label(d);
                            ui.label(
                                RichText::new("only the binary: real walks often split")
                                    .color(Color32::from_rgb(220, 160, 40)),
                            )
                            .on_hover_text(
                                "colmap 3.8's incremental mapper kept 14 of 38 frames of a real \
                                 ScanNet clip where pycolmap kept 38 of 38 \
                                 (scripts/bench_real_walks, docs/methods.md#real-walks)",
                            );
                        }
                        (None, e) => {
                            ui.label(
                                RichText::new(e.as_deref().unwrap_or("no COLMAP found"))
                                    .color(Color32::from_rgb(230, 90, 90)),
                            );
                        }
                    }
                    if !f.is_pycolmap {
                        let venv = pycolmap::default_venv()
                            .map(|v| v.display().to_string())
                            .unwrap_or_else(|| "the user cache".into());
                        if ui
                            .add_enabled(!busy, egui::Button::new("Set up pycolmap"))
                            .on_hover_text(format!(
                                "tourlabel setup pycolmap: a Python venv at {venv} with pycolmap \
                                 {} from PyPI (once; needs python3-venv and internet)",
                                pycolmap::PYCOLMAP_VERSION
                            ))
                            .clicked()
                        {
                            action = BackendAction::SetUpPycolmap;
                        }
                    }
                }
            }
        });
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_colmap_and_pycolmap_say_why() {
        let settings = ColmapSettings {
            colmap: "/nonexistent/colmap".into(),
            pycolmap_python: Some("/nonexistent/python3".into()),
            ..ColmapSettings::default()
        };
        let found = FoundBackend::resolve(&settings);
        assert_eq!(found.description, None);
        assert!(!found.is_pycolmap);
        let error = found.error.unwrap();
        assert!(error.contains("/nonexistent/colmap"), "{error}");
    }
}
