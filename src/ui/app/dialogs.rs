//! File dialogs of the app (`ui::file_dialog`: the system dialog, or the in-app path field where
//! it cannot open), and what each chosen file is used for (open, import ground truth or a prediction, export, score a tour).

use std::path::PathBuf;

use super::{DialogPurpose, TourlabelApp};
use crate::io::label_files::{
    import_labels, table_rows, write_csv_labels, write_kitti_labels, write_label_counts,
    write_label_table, write_labelled_ply,
};
use crate::render::ColorMode;
use crate::session::{label_counts, LabellingError};
use crate::ui::file_dialog::{DialogRequest, PickKind};
use crate::ui::loader::LoadSource;

impl TourlabelApp {
    /// The selected layer's ground truth was just exported: a layer with no sidecar (the demo)
    /// has no other way to keep its labels, so they count as saved. A layer with a sidecar is
    /// saved only by saving it.
    fn labels_kept_by_export(&mut self) {
        if let Some(l) = self.selected_layer_mut() {
            if l.labels.save.sidecar.is_none() {
                l.labels.mark_kept();
            }
        }
    }

    /// Open a file dialog for `purpose` (the system dialog on a helper thread, so the UI keeps
    /// running, or the in-app path field where it cannot open).
    pub(crate) fn open_dialog(&mut self, purpose: DialogPurpose, folder: bool) {
        let default_name = self
            .selected_layer()
            .map(|l| l.name.clone())
            .unwrap_or_else(|| "labels".into());
        // Labels go back into a file of the layer's own format.
        let source_ext = self
            .selected_layer()
            .and_then(|l| l.cloud_file())
            .and_then(|p| p.extension().map(|e| e.to_string_lossy().to_lowercase()))
            .unwrap_or_else(|| "ply".into());
        let request = match purpose {
            DialogPurpose::Table1Tour => {
                DialogRequest::new("Score a tour (Table 1)", PickKind::Folder)
            }
            DialogPurpose::Open if folder => {
                DialogRequest::new("Open a COLMAP model or tour folder", PickKind::Folder)
            }
            DialogPurpose::Open => DialogRequest::new("Open point clouds", PickKind::Files)
                .filter("point clouds", &["ply", "las", "laz", "pcd", "e57"]),
            DialogPurpose::ImportGroundTruth | DialogPurpose::ImportPrediction => {
                DialogRequest::new("Import labels", PickKind::File).filter(
                    "labels",
                    &[
                        "label",
                        "csv",
                        "txt",
                        "ply",
                        "labels",
                        "tourlabel",
                        "las",
                        "laz",
                        "pcd",
                        "e57",
                    ],
                )
            }
            export => {
                let (ext, what) = match export {
                    DialogPurpose::ExportPly => ("ply", "labelled PLY"),
                    DialogPurpose::ExportKitti => ("label", "SemanticKITTI labels"),
                    DialogPurpose::ExportCsv => ("csv", "CSV of point id, label"),
                    DialogPurpose::ExportTable => ("toml", "label table"),
                    DialogPurpose::ExportIntoCloud => {
                        (source_ext.as_str(), "the cloud file with these labels")
                    }
                    _ => ("csv", "per-label counts"),
                };
                DialogRequest::new(format!("Export {what}"), PickKind::Save)
                    .filter(what, &[ext])
                    .file_name(format!("{default_name}.{ext}"))
            }
        };
        self.loads.dialogs.open(purpose, request);
    }

    pub(crate) fn dialog_open(&self) -> bool {
        self.loads.dialogs.is_open()
    }

    /// Poll the system dialog or show the path field; act on what was chosen.
    pub(crate) fn poll_dialog(&mut self, ctx: &egui::Context) {
        let Some((purpose, paths)) = self.loads.dialogs.show(ctx) else {
            return;
        };
        for p in paths {
            self.file_chosen(purpose, p, ctx);
        }
    }

    /// Run what a dialog was opened for on `path` (also used by tests, without a dialog).
    pub fn file_chosen(&mut self, purpose: DialogPurpose, path: PathBuf, ctx: &egui::Context) {
        if purpose == DialogPurpose::Open {
            self.open(LoadSource::Path(path), ctx);
            return;
        }
        if purpose == DialogPurpose::Table1Tour {
            self.evaluate_tour(path, ctx);
            return;
        }
        let table = self.session.table.clone();
        if purpose == DialogPurpose::ExportIntoCloud {
            let result = self.export_into_cloud(&path);
            if result.is_ok() {
                self.labels_kept_by_export();
            }
            self.session.messages.push(result.unwrap_or_else(|e| e));
            return;
        }
        // Labels of cloud files (PLY, LAS/LAZ, PCD, E57) are read with what their ids mean
        // (imports only: an export's file need not exist yet).
        let importing = matches!(
            purpose,
            DialogPurpose::ImportGroundTruth | DialogPurpose::ImportPrediction
        );
        let from_cloud = importing && crate::io::cloud::CloudFormat::of(&path).is_some();
        let cloud_labels = if from_cloud {
            match self.cloud_file_labels(&path) {
                Ok(l) => Some(l),
                Err(e) => {
                    self.session.messages.push(e);
                    return;
                }
            }
        } else {
            None
        };
        let Some(layer) = self.selected_layer_mut() else {
            return;
        };
        let n = layer.cloud.len();
        let ids = layer.cloud.point_ids.clone();
        let import = |path: &std::path::Path| match &cloud_labels {
            Some(l) if l.len() == n => Ok(l.clone()),
            Some(l) => Err(LabellingError::Import(format!(
                "{}: {} labels for {n} points",
                path.display(),
                l.len()
            ))),
            None => import_labels(path, n, ids.as_deref()).map_err(LabellingError::from),
        };
        let gt = layer.labels.layers.ground_truth().to_vec();
        let rows = table_rows(&table);
        let result: Result<String, LabellingError> = match purpose {
            DialogPurpose::ImportGroundTruth => import(&path)
                .and_then(|labels| {
                    layer
                        .labels
                        .replace_ground_truth(&labels, "import ground truth", &table)
                })
                .map(|k| format!("imported {}: {k} labels changed", path.display())),
            DialogPurpose::ImportPrediction => import(&path)
                .and_then(|labels| {
                    layer.prediction_counts = label_counts(Some(&labels), table.max_id());
                    layer.labels.set_prediction(labels, &table)
                })
                .map(|_| format!("imported {} as the prediction", path.display())),
            DialogPurpose::ExportPly => write_labelled_ply(&path, &layer.cloud, &gt)
                .map_err(Into::into)
                .map(|_| format!("exported {}", path.display())),
            DialogPurpose::ExportKitti => write_kitti_labels(&path, &gt, None)
                .map_err(Into::into)
                .map(|_| format!("exported {}", path.display())),
            DialogPurpose::ExportCsv => write_csv_labels(&path, &gt, ids.as_deref())
                .map_err(Into::into)
                .map(|_| format!("exported {}", path.display())),
            DialogPurpose::ExportTable => write_label_table(&path, &rows)
                .map_err(Into::into)
                .map(|_| format!("exported {}", path.display())),
            DialogPurpose::ExportCounts => write_label_counts(&path, &gt, &rows)
                .map_err(Into::into)
                .map(|_| format!("exported {}", path.display())),
            DialogPurpose::Open | DialogPurpose::Table1Tour | DialogPurpose::ExportIntoCloud => {
                Ok(String::new())
            }
        };
        if purpose == DialogPurpose::ImportPrediction && result.is_ok() {
            layer.view.color_mode = ColorMode::Label;
        }
        let keeps_labels = matches!(
            purpose,
            DialogPurpose::ExportPly | DialogPurpose::ExportKitti | DialogPurpose::ExportCsv
        );
        if keeps_labels && result.is_ok() {
            self.labels_kept_by_export();
        }
        let failed = result.is_err();
        if let Some(text) = self.report("labels", result) {
            self.session.messages.push(text);
        }
        // An export asked for from the unsaved-edits question says there why it failed.
        if failed && keeps_labels {
            let last = self.session.messages.last().cloned();
            if let Some(q) = &mut self.panels.close_question {
                q.problem = last;
            }
        }
        self.tools.invalidate();
    }
}
