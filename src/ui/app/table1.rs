//! Table 1 in the app: a tour's four methods scored on a background thread, the evaluation
//! window showing the table when it is done.

use std::path::PathBuf;
use std::sync::mpsc::channel;

use super::TourlabelApp;
use crate::labels::LabelTable;
use crate::ui::panels::Table1View;

impl TourlabelApp {
    /// Score a tour's four methods (Table 1) on a background thread; the evaluation window
    /// shows the table when it is done.
    pub fn evaluate_tour(&mut self, tour: PathBuf, ctx: &egui::Context) {
        let (tx, rx) = channel();
        let dir = tour.clone();
        let ctx = ctx.clone();
        let options = crate::eval::tour::TourEvalOptions {
            rules: self.session.iou_rules(),
            ..Default::default()
        };
        std::thread::spawn(move || {
            let table = crate::tour::Tour::open(&dir)
                .and_then(|t| t.label_table())
                .map(|(t, _)| t)
                .unwrap_or_else(|_| LabelTable::builtin());
            let result =
                crate::eval::tour::evaluate_tour(&dir, &options, &table).map_err(|e| e.to_string());
            let _ = tx.send(result);
            ctx.request_repaint();
        });
        self.panels.evaluation.table1 = Some(Table1View::Running { tour, rx });
        self.panels.evaluation.open = true;
    }

    /// True while a tour is being scored.
    pub fn table1_running(&self) -> bool {
        matches!(
            self.panels.evaluation.table1,
            Some(Table1View::Running { .. })
        )
    }

    pub(crate) fn poll_table1(&mut self) {
        if let Some(Table1View::Running { tour, rx }) = &self.panels.evaluation.table1 {
            match rx.try_recv() {
                Ok(Ok(table)) => {
                    self.panels.evaluation.table1 = Some(Table1View::Done {
                        tour: tour.clone(),
                        table,
                    })
                }
                Ok(Err(e)) => self.panels.evaluation.table1 = Some(Table1View::Failed(e)),
                Err(std::sync::mpsc::TryRecvError::Empty) => {}
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    self.panels.evaluation.table1 =
                        Some(Table1View::Failed("scoring stopped unexpectedly".into()));
                }
            }
        }
    }
}
