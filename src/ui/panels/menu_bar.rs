//! The menu bar: File (open, save, import / export labels), View (viewports, navigation, up axis,
//! colour modes) and the other menus.

use super::UiEvent;
use crate::render::{NavigationMode, UpAxis};
use crate::ui::layer_view::Session;
use crate::ui::loader::LoadSource;
use crate::ui::pipeline::PipelinePanel;
use crate::ui::settings::ViewerSettings;
use crate::ui::viewports::Viewports;

/// What a file dialog that is open was opened for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DialogPurpose {
    Open,
    ImportGroundTruth,
    ImportPrediction,
    ExportPly,
    ExportKitti,
    ExportCsv,
    ExportTable,
    ExportCounts,
    /// The ground truth written into the layer's own cloud file (LAS/LAZ, PCD, PLY).
    ExportIntoCloud,
    /// A tour folder to score (Table 1).
    Table1Tour,
}

/// Which predicted labels "Accept prediction" takes (see `annotate::AcceptScope`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AcceptKind {
    Class,
    Selection,
    AgreesWithSegment,
}

/// The menu bar (no state of its own; the Tour menu is the pipeline panel's).
#[derive(Debug, Default)]
pub struct MenuBar;

impl MenuBar {
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        session: &Session,
        settings: &ViewerSettings,
        viewports: &Viewports,
        pipeline: &mut PipelinePanel,
    ) -> Vec<UiEvent> {
        let mut events = Vec::new();
        let ev = &mut events;
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open cloud, model or tour...").clicked() {
                    ev.push(UiEvent::OpenDialog {
                        purpose: DialogPurpose::Open,
                        folder: false,
                    });
                    ui.close();
                }
                if ui.button("Open COLMAP model folder...").clicked() {
                    ev.push(UiEvent::OpenDialog {
                        purpose: DialogPurpose::Open,
                        folder: true,
                    });
                    ui.close();
                }
                if ui.button("Open demo room").clicked() {
                    ev.push(UiEvent::Open(LoadSource::Demo));
                    ui.close();
                }
                ui.menu_button("Recent", |ui| {
                    if settings.recent.is_empty() {
                        ui.label("(none yet)");
                    }
                    for p in &settings.recent {
                        if ui.button(p.display().to_string()).clicked() {
                            ev.push(UiEvent::Open(LoadSource::Path(p.clone())));
                            ui.close();
                        }
                    }
                });
                ui.separator();
                if ui.button("Quit").clicked() {
                    // Asks first when a layer has unsaved edits.
                    ev.push(UiEvent::Quit);
                    ui.close();
                }
            });
            ui.menu_button("Labels", |ui| {
                let has_layer = session.selected.is_some();
                if ui
                    .add_enabled(has_layer, egui::Button::new("Save ground truth (Ctrl+S)"))
                    .clicked()
                {
                    ev.push(UiEvent::Save);
                    ui.close();
                }
                ui.separator();
                let items = [
                    (DialogPurpose::ImportGroundTruth, "Import ground truth..."),
                    (DialogPurpose::ImportPrediction, "Import prediction..."),
                ];
                for (purpose, text) in items {
                    if ui.add_enabled(has_layer, egui::Button::new(text)).clicked() {
                        ev.push(UiEvent::OpenDialog {
                            purpose,
                            folder: false,
                        });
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
                            ev.push(UiEvent::OpenDialog {
                                purpose,
                                folder: false,
                            });
                            ui.close();
                        }
                    }
                });
                ui.separator();
                let has_pred = session.selected_layer().is_some_and(|l| l.has_prediction());
                if ui
                    .add_enabled(
                        has_pred,
                        egui::Button::new("Copy prediction into ground truth"),
                    )
                    .clicked()
                {
                    ev.push(UiEvent::CopyPrediction);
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
                                ev.push(UiEvent::AcceptPrediction(kind));
                                ui.close();
                            }
                        }
                    });
                });
            });
            ui.menu_button("Tour", |ui| pipeline.menu(ui)); // pipeline panels
            ui.menu_button("Edit", |ui| {
                let (can_undo, can_redo) = session.selected_layer().map_or((false, false), |l| {
                    (l.labels.history.can_undo(), l.labels.history.can_redo())
                });
                if ui
                    .add_enabled(can_undo, egui::Button::new("Undo (Ctrl+Z)"))
                    .clicked()
                {
                    ev.push(UiEvent::Undo);
                }
                if ui
                    .add_enabled(can_redo, egui::Button::new("Redo (Ctrl+Shift+Z)"))
                    .clicked()
                {
                    ev.push(UiEvent::Redo);
                }
            });
            ui.menu_button("View", |ui| {
                ui.menu_button("Up axis", |ui| {
                    for up in UpAxis::ALL {
                        if ui.radio(viewports.camera.up == up, up.name()).clicked() {
                            ev.push(UiEvent::SetUpAxis(up));
                            ui.close();
                        }
                    }
                });
                ui.separator();
                let mut navigation = settings.navigation;
                ui.radio_value(
                    &mut navigation,
                    NavigationMode::Orbit,
                    "Orbit (drag rotates, right-drag pans)",
                );
                ui.radio_value(
                    &mut navigation,
                    NavigationMode::Fly,
                    "Fly (WASD, Q/E down/up, drag looks)",
                );
                if navigation != settings.navigation {
                    ev.push(UiEvent::SetNavigation(navigation));
                }
                let mut show_cameras = settings.show_cameras;
                if ui
                    .checkbox(&mut show_cameras, "Camera frustums and path")
                    .changed()
                {
                    ev.push(UiEvent::ShowCameras(show_cameras));
                }
                ui.menu_button("Label colours", |ui| {
                    for scheme in crate::labels::ColourScheme::ALL {
                        if ui
                            .radio(settings.label_colours == scheme, scheme.name())
                            .clicked()
                        {
                            ev.push(UiEvent::SetLabelColours(scheme));
                            ui.close();
                        }
                    }
                });
                let mut motion_points = settings.motion_points;
                ui.add(
                    egui::Slider::new(&mut motion_points, 10_000..=2_000_000)
                        .logarithmic(true)
                        .text("points while moving"),
                );
                if motion_points != settings.motion_points {
                    ev.push(UiEvent::SetMotionPoints(motion_points));
                }
                ui.separator();
                ui.label("Viewports");
                let mut count = viewports.count;
                for n in [1, 2, 4] {
                    ui.radio_value(&mut count, n, format!("{n} side by side"));
                }
                if count != viewports.count {
                    ev.push(UiEvent::SetViewportCount(count));
                }
                let mut linked = viewports.linked;
                ui.checkbox(&mut linked, "Link viewport cameras");
                if linked != viewports.linked {
                    ev.push(UiEvent::LinkCameras(linked));
                }
            });
            ui.separator();
            if ui
                .button("Fit")
                .on_hover_text("Show the whole scene (F)")
                .clicked()
            {
                ev.push(UiEvent::Fit);
            }
            if ui
                .button("Reset")
                .on_hover_text("Back to the last fitted view (R)")
                .clicked()
            {
                ev.push(UiEvent::ResetCamera);
            }
            let mut point_size = settings.point_size;
            ui.add(egui::Slider::new(&mut point_size, 1.0..=12.0).text("point size"));
            if point_size != settings.point_size {
                ev.push(UiEvent::SetPointSize(point_size));
            }
            for n in [1usize, 2, 4] {
                if ui
                    .selectable_label(
                        viewports.count == n,
                        format!("{n} view{}", if n > 1 { "s" } else { "" }),
                    )
                    .clicked()
                {
                    ev.push(UiEvent::SetViewportCount(n));
                }
            }
        });
        events
    }
}
