//! The menu bar: File (open, save, import / export labels), View (viewports, navigation, up axis,
//! colour modes) and the other menus.

use crate::render::{NavigationMode, UpAxis};
use crate::ui::app::{AcceptKind, DialogPurpose, TourlabelApp};
use crate::ui::loader::LoadSource;

impl TourlabelApp {
    pub(crate) fn menu_bar(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open PLY...").clicked() {
                    self.open_dialog(DialogPurpose::Open, false);
                    ui.close();
                }
                if ui.button("Open COLMAP model folder...").clicked() {
                    self.open_dialog(DialogPurpose::Open, true);
                    ui.close();
                }
                if ui.button("Open demo room").clicked() {
                    self.open(LoadSource::Demo, &ctx);
                    ui.close();
                }
                ui.menu_button("Recent", |ui| {
                    if self.settings.recent.is_empty() {
                        ui.label("(none yet)");
                    }
                    for p in self.settings.recent.clone() {
                        if ui.button(p.display().to_string()).clicked() {
                            self.open(LoadSource::Path(p), &ctx);
                            ui.close();
                        }
                    }
                });
                ui.separator();
                if ui.button("Quit").clicked() {
                    // Asks first when a layer has unsaved edits.
                    self.request_quit(&ctx);
                    ui.close();
                }
            });
            ui.menu_button("Labels", |ui| {
                let has_layer = self.session.selected.is_some();
                if ui
                    .add_enabled(has_layer, egui::Button::new("Save ground truth (Ctrl+S)"))
                    .clicked()
                {
                    self.save_selected();
                    ui.close();
                }
                ui.separator();
                let items = [
                    (DialogPurpose::ImportGroundTruth, "Import ground truth..."),
                    (DialogPurpose::ImportPrediction, "Import prediction..."),
                ];
                for (purpose, text) in items {
                    if ui.add_enabled(has_layer, egui::Button::new(text)).clicked() {
                        self.open_dialog(purpose, false);
                        ui.close();
                    }
                }
                ui.menu_button("Export ground truth", |ui| {
                    let items = [
                        (DialogPurpose::ExportPly, "labelled PLY (label property)"),
                        (DialogPurpose::ExportKitti, "SemanticKITTI .label"),
                        (DialogPurpose::ExportCsv, "CSV (point id, label)"),
                        (DialogPurpose::ExportTable, "label table (TOML)"),
                        (DialogPurpose::ExportCounts, "per-label counts (CSV)"),
                        (
                            DialogPurpose::ExportIntoCloud,
                            "into the cloud file (LAS/LAZ, PCD, PLY)",
                        ),
                    ];
                    for (purpose, text) in items {
                        if ui.add_enabled(has_layer, egui::Button::new(text)).clicked() {
                            self.open_dialog(purpose, false);
                            ui.close();
                        }
                    }
                });
                ui.separator();
                let has_pred = self.selected_layer().is_some_and(|l| l.has_prediction());
                if ui
                    .add_enabled(
                        has_pred,
                        egui::Button::new("Copy prediction into ground truth"),
                    )
                    .clicked()
                {
                    self.copy_prediction();
                    ui.close();
                }
                ui.add_enabled_ui(has_pred, |ui| {
                    ui.menu_button("Accept prediction", |ui| {
                        let items = [
                            (AcceptKind::Class, "for the active label"),
                            (AcceptKind::Selection, "for the selection"),
                            (
                                AcceptKind::AgreesWithSegment,
                                "where it agrees with its superpoint",
                            ),
                        ];
                        for (kind, text) in items {
                            if ui.button(text).clicked() {
                                self.accept_prediction(kind);
                                ui.close();
                            }
                        }
                    });
                });
            });
            ui.menu_button("Tour", |ui| self.panels.pipeline.menu(ui)); // pipeline panels
            ui.menu_button("Edit", |ui| {
                let (can_undo, can_redo) = self.selected_layer().map_or((false, false), |l| {
                    (l.labels.history.can_undo(), l.labels.history.can_redo())
                });
                if ui
                    .add_enabled(can_undo, egui::Button::new("Undo (Ctrl+Z)"))
                    .clicked()
                {
                    self.undo();
                }
                if ui
                    .add_enabled(can_redo, egui::Button::new("Redo (Ctrl+Shift+Z)"))
                    .clicked()
                {
                    self.redo();
                }
            });
            ui.menu_button("View", |ui| {
                ui.menu_button("Up axis", |ui| {
                    for up in UpAxis::ALL {
                        if ui
                            .radio(self.viewports.camera.up == up, up.name())
                            .clicked()
                        {
                            self.viewports.camera.set_up(up);
                            ui.close();
                        }
                    }
                });
                ui.separator();
                ui.radio_value(
                    &mut self.settings.navigation,
                    NavigationMode::Orbit,
                    "Orbit (drag rotates, right-drag pans)",
                );
                ui.radio_value(
                    &mut self.settings.navigation,
                    NavigationMode::Fly,
                    "Fly (WASD, Q/E down/up, drag looks)",
                );
                ui.checkbox(&mut self.settings.show_cameras, "Camera frustums and path");
                ui.add(
                    egui::Slider::new(&mut self.settings.motion_points, 10_000..=2_000_000)
                        .logarithmic(true)
                        .text("points while moving"),
                );
                ui.separator();
                ui.label("Viewports");
                let mut count = self.viewports.count;
                for n in [1, 2, 4] {
                    ui.radio_value(&mut count, n, format!("{n} side by side"));
                }
                self.set_viewport_count(count);
                let mut linked = self.viewports.linked;
                ui.checkbox(&mut linked, "Link viewport cameras");
                self.set_cameras_linked(linked);
            });
            ui.separator();
            if ui
                .button("Fit")
                .on_hover_text("Show the whole scene (F)")
                .clicked()
            {
                self.fit(4.0 / 3.0);
            }
            if ui
                .button("Reset")
                .on_hover_text("Back to the last fitted view (R)")
                .clicked()
            {
                self.viewports.camera.reset();
            }
            ui.add(egui::Slider::new(&mut self.settings.point_size, 1.0..=12.0).text("point size"));
            for n in [1usize, 2, 4] {
                if ui
                    .selectable_label(
                        self.viewports.count == n,
                        format!("{n} view{}", if n > 1 { "s" } else { "" }),
                    )
                    .clicked()
                {
                    self.set_viewport_count(n);
                }
            }
        });
        self.viewports.camera.mode = self.settings.navigation;
        for c in &mut self.viewports.cameras {
            c.mode = self.settings.navigation;
        }
    }
}
