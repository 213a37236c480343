//! The one place where the panels' events change the app: each [`UiEvent`] becomes a session
//! command, a tool or view change, and the tools' caches are dropped where labels changed.

use super::{DialogPurpose, TourlabelApp};
use crate::annotate::PaintOptions;
use crate::labels::{LabelId, UNLABELED};
use crate::ui::panels::UiEvent;

impl TourlabelApp {
    /// Apply the events of a panel, in order.
    pub fn apply(&mut self, events: Vec<UiEvent>, ctx: &egui::Context) {
        for event in events {
            self.apply_one(event, ctx);
        }
    }

    fn apply_one(&mut self, event: UiEvent, ctx: &egui::Context) {
        match event {
            UiEvent::Undo => self.undo(),
            UiEvent::Redo => self.redo(),
            UiEvent::GoToHistory(applied) => {
                let table = self.session.table.clone();
                if let Some(l) = self.session.selected_layer_mut() {
                    l.labels.go_to(applied, &table);
                }
                self.tools.invalidate();
            }
            UiEvent::AcceptRecovery(id) => {
                let table = self.session.table.clone();
                if let Some(l) = self.session.layer_mut(id) {
                    let r = l.labels.accept_recovery(&table);
                    self.session.report("recovery", r);
                }
            }
            UiEvent::DiscardRecovery(id) => {
                if let Some(l) = self.session.layer_mut(id) {
                    let r = l.labels.discard_recovery();
                    self.session.report("recovery", r);
                }
            }
            UiEvent::PickLabel(label) => self.tools.label = label,
            UiEvent::SetVisibility(id, visibility) => {
                let changed = self.session.layer_mut(id).is_some_and(|l| {
                    let before = l.labels.visibility_generation;
                    l.labels.set_visibility(visibility);
                    before != l.labels.visibility_generation
                });
                if changed {
                    self.tools.invalidate();
                }
            }
            UiEvent::Highlight(class) => self.highlight_class(class),
            UiEvent::SetIouRules(rules) => self.set_iou_rules(rules),
            UiEvent::ShowEvaluation => self.panels.evaluation.open = true,
            UiEvent::ExportToKeep(id) => {
                self.session.selected = Some(id);
                self.open_dialog(DialogPurpose::ExportPly, false);
            }
            UiEvent::AnswerClose(answer) => self.answer_close_question(answer, ctx),
            UiEvent::ChooseTourToScore => self.open_dialog(DialogPurpose::Table1Tour, true),
            UiEvent::SetLayerVisible(id, visible) => {
                if let Some(l) = self.session.layer_mut(id) {
                    l.view.visible = visible;
                }
            }
            UiEvent::SelectLayer(id) => self.session.selected = Some(id),
            UiEvent::CloseLayer(id) => self.request_close_layer(id),
            UiEvent::SetColorMode(id, mode) => {
                if let Some(l) = self.session.layer_mut(id) {
                    l.view.color_mode = mode;
                }
            }
            UiEvent::CancelLoad(i) => {
                if let Some(job) = self.loads.jobs.get(i) {
                    job.progress.cancel();
                }
            }
            UiEvent::DismissMessages => self.session.messages.clear(),
            UiEvent::SetTool(tool) => self.set_tool(tool),
            UiEvent::FillSelection | UiEvent::EraseSelection | UiEvent::ApplyGrowPreview => {
                self.paint_selection(&event);
            }
            UiEvent::ClearSelection => {
                if let Some(l) = self.session.selected_layer_mut() {
                    l.labels.selection.clear();
                }
            }
            UiEvent::SelectGrowPreview => {
                if let Some(l) = self.session.selected_layer_mut() {
                    let region = l.labels.grow_preview.take().unwrap_or_default();
                    l.labels.select(&region, false);
                }
            }
            UiEvent::DiscardGrowPreview => {
                if let Some(l) = self.session.selected_layer_mut() {
                    l.labels.grow_preview = None;
                }
            }
            UiEvent::SetSegmentLevel(level) => {
                if let Some(l) = self.session.selected_layer_mut() {
                    l.view.segments.set_level(level);
                }
            }
            UiEvent::ShowSegmentColors(show) => {
                if let Some(l) = self.session.selected_layer_mut() {
                    l.view.segments.show_colors = show;
                    l.view.segments.colors_dirty = true;
                }
            }
            UiEvent::ComputeSuperpoints => self.ensure_superpoints(),
            UiEvent::FindPlanes => {
                let up = self.viewports.camera.up.vector().to_array();
                if let Some(l) = self.session.selected_layer_mut() {
                    let cloud = l.cloud.clone();
                    l.view.segments.detect_planes(&cloud, up);
                }
            }
            UiEvent::HoverPlane(plane) => {
                if let Some(l) = self.session.selected_layer_mut() {
                    l.view.segments.hovered_plane = plane;
                }
            }
            UiEvent::PaintPlane(k) => self.paint_plane(k),
            UiEvent::OpenDialog { purpose, folder } => self.open_dialog(purpose, folder),
            UiEvent::Open(source) => self.open(source, ctx),
            UiEvent::Quit => self.request_quit(ctx),
            UiEvent::Save => self.save_selected(),
            UiEvent::CopyPrediction => self.copy_prediction(),
            UiEvent::AcceptPrediction(kind) => self.accept_prediction(kind),
            UiEvent::SetUpAxis(up) => self.viewports.camera.set_up(up),
            UiEvent::SetNavigation(mode) => self.settings.navigation = mode,
            UiEvent::ShowCameras(show) => self.settings.show_cameras = show,
            UiEvent::SetLabelColours(scheme) => self.settings.label_colours = scheme,
            UiEvent::SetMotionPoints(n) => self.settings.motion_points = n,
            UiEvent::SetPointSize(size) => self.settings.point_size = size,
            UiEvent::SetViewportCount(n) => self.set_viewport_count(n),
            UiEvent::LinkCameras(linked) => self.set_cameras_linked(linked),
            UiEvent::Fit => self.fit(4.0 / 3.0),
            UiEvent::ResetCamera => self.viewports.camera.reset(),
            UiEvent::AnswerLabelQuestion { choice, remember } => {
                self.answer_label_question(choice, remember, ctx);
            }
            UiEvent::CancelLabelQuestion => {
                if !self.panels.label_question.pending.is_empty() {
                    self.panels.label_question.pending.remove(0);
                }
            }
        }
    }

    /// Fill or erase the selection, or apply the region-grow preview, of the selected layer.
    fn paint_selection(&mut self, event: &UiEvent) {
        let table = self.session.table.clone();
        let fill = PaintOptions {
            protect_labelled: self.tools.settings.protect_labelled,
            continue_stroke: false,
        };
        let label = self.tools.label;
        let Some(layer) = self.session.selected_layer_mut() else {
            return;
        };
        let labels = &mut layer.labels;
        let r = match event {
            UiEvent::FillSelection => {
                let sel = std::mem::take(&mut labels.selection);
                labels.paint(&sel, label, fill, "fill selection", &table)
            }
            UiEvent::EraseSelection => {
                let sel = std::mem::take(&mut labels.selection);
                labels.paint(
                    &sel,
                    UNLABELED,
                    Default::default(),
                    "erase selection",
                    &table,
                )
            }
            _ => {
                let region = labels.grow_preview.take().unwrap_or_default();
                labels.paint(&region, label, fill, "region grow", &table)
            }
        };
        self.session.report("fill", r);
    }

    /// Paint plane `k` of the selected layer with the active label (visible labels only).
    fn paint_plane(&mut self, k: usize) {
        let table = self.session.table.clone();
        let label = self.tools.label;
        let options = PaintOptions {
            protect_labelled: self.tools.settings.protect_labelled,
            continue_stroke: false,
        };
        let Some(layer) = self.session.selected_layer_mut() else {
            return;
        };
        let points = layer
            .view
            .segments
            .planes
            .as_ref()
            .and_then(|p| p.get(k))
            .map(|p| p.points.clone())
            .unwrap_or_default();
        let mask = layer.labels.point_mask();
        let points: Vec<u32> = match &mask {
            Some(m) => points.into_iter().filter(|&i| m[i as usize]).collect(),
            None => points,
        };
        let name = format!("plane {}", k + 1);
        let r = layer.labels.paint(&points, label, options, &name, &table);
        self.session.report("plane", r);
    }

    /// Score the live IoU of every layer (and Table 1) with these rules.
    pub fn set_iou_rules(&mut self, rules: crate::eval::IouRules) {
        self.session.set_iou_rules(rules);
    }

    /// Highlight one class's TP / FP / FN in the error view (`None`: all classes).
    pub fn highlight_class(&mut self, class: Option<LabelId>) {
        self.viewports.highlight = class;
        if class.is_some() {
            if let Some(l) = self.selected_layer_mut() {
                if l.has_prediction() {
                    l.view.color_mode = crate::render::ColorMode::Error;
                }
            }
        }
    }
}
