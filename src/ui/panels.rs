//! The side panels, menus and windows of the app: menu bar, layers, painting tools, undo
//! history, label palette (search, keys, counts, hide / show / isolate), selection actions,
//! the live IoU panel, journal recovery and the evaluation window with its charts.

use egui::{Color32, RichText, Sense, Vec2};

use super::app::{color32, thousands, AcceptKind, DialogPurpose, TourlabelApp};
use super::loader::LoadSource;
use super::paint::{Tool, ToolAction};
use crate::eval::Unpainted;
use crate::labels::{LabelId, UNLABELED};
use crate::render::{NavigationMode, UpAxis};

/// Object labels shown with a number key, in palette order (1-9 then 0); background has its own
/// key ([`super::app::BACKGROUND_KEY`], shown as "`").
fn key_hint(index: usize) -> Option<&'static str> {
    ["1", "2", "3", "4", "5", "6", "7", "8", "9", "0"]
        .get(index)
        .copied()
}

fn chip(ui: &mut egui::Ui, colour: [u8; 3], size: f32) -> egui::Response {
    let (rect, r) = ui.allocate_exact_size(Vec2::splat(size), Sense::click());
    ui.painter().rect_filled(rect, 2.0, color32(colour));
    r
}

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
                    self.flush_journals();
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            });
            ui.menu_button("Labels", |ui| {
                let has_layer = self.selected.is_some();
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
            ui.menu_button("Tour", |ui| self.pipeline.menu(ui)); // pipeline panels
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
                        if ui.radio(self.camera.up == up, up.name()).clicked() {
                            self.camera.set_up(up);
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
                self.camera.reset();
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
        self.camera.mode = self.settings.navigation;
        for c in &mut self.viewports.cameras {
            c.mode = self.settings.navigation;
        }
    }

    pub(crate) fn layers_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Layers");
        let mut remove = None;
        for layer in &mut self.layers {
            ui.group(|ui| {
                ui.horizontal(|ui| {
                    ui.checkbox(&mut layer.visible, "").on_hover_text("visible");
                    if ui
                        .selectable_label(
                            self.selected == Some(layer.id),
                            RichText::new(&layer.name).strong(),
                        )
                        .clicked()
                    {
                        self.selected = Some(layer.id);
                    }
                    if ui
                        .small_button("close")
                        .on_hover_text("close layer")
                        .clicked()
                    {
                        remove = Some(layer.id);
                    }
                });
                ui.label(format!("{} points", thousands(layer.cloud.len())));
                if let Some(rec) = &layer.reconstruction {
                    ui.label(format!(
                        "{} images, {} cameras",
                        rec.images.len(),
                        rec.cameras.len()
                    ));
                }
                let modes = layer.color_modes();
                egui::ComboBox::new(("colour", layer.id.0), "colours")
                    .selected_text(layer.color_mode.name())
                    .show_ui(ui, |ui| {
                        for m in modes {
                            ui.selectable_value(&mut layer.color_mode, m, m.name());
                        }
                    });
                let l = &layer.labels;
                let status = match (&l.save.sidecar, l.unsaved_ops) {
                    (None, 0) => "labels: not saved to a file (demo)".to_string(),
                    (None, n) => format!("{n} edits; export to keep them (demo)"),
                    (Some(_), 0) => "labels saved".to_string(),
                    (Some(_), n) => format!("{n} unsaved edits (autosaved to the journal)"),
                };
                ui.label(RichText::new(status).small());
                if let Some(p) = &l.problem {
                    ui.colored_label(Color32::from_rgb(230, 90, 80), p);
                }
            });
        }
        if let Some(id) = remove {
            self.remove_layer(id);
        }
        if self.layers.is_empty() && self.jobs.is_empty() {
            ui.label(
                "No clouds loaded. File > Open, or drop PLY files or COLMAP model folders here.",
            );
        }
        let mut cancel = Vec::new();
        for (i, job) in self.jobs.iter().enumerate() {
            ui.separator();
            ui.label(format!("Loading {}", job.source.name()));
            ui.label(RichText::new(job.progress.stage_text()).small());
            ui.horizontal(|ui| {
                ui.add(
                    egui::ProgressBar::new(job.progress.fraction() as f32)
                        .desired_width(150.0)
                        .show_percentage(),
                );
                if ui.button("Cancel").clicked() {
                    cancel.push(i);
                }
            });
        }
        for i in cancel {
            self.jobs[i].progress.cancel();
        }
        if !self.messages.is_empty() {
            ui.separator();
            for m in self.messages.iter().rev().take(6) {
                ui.label(
                    RichText::new(m)
                        .small()
                        .color(Color32::from_rgb(230, 170, 90)),
                );
            }
            if ui.small_button("dismiss").clicked() {
                self.messages.clear();
            }
        }
    }

    pub(crate) fn tools_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Tools");
        let mut tool = self.tools.settings.tool;
        ui.horizontal_wrapped(|ui| {
            for t in Tool::ALL {
                ui.selectable_value(&mut tool, t, t.name())
                    .on_hover_text(format!("key {}", t.key().name()));
            }
        });
        if tool != self.tools.settings.tool {
            self.set_tool(tool);
        }
        let s = &mut self.tools.settings;
        ui.horizontal(|ui| {
            for a in ToolAction::ALL {
                ui.selectable_value(&mut s.action, a, a.name());
            }
        });
        match s.tool {
            Tool::Navigate => {
                ui.label(RichText::new("Drag rotates, right-drag pans, wheel zooms.").small());
            }
            Tool::Brush => {
                ui.add(
                    egui::Slider::new(&mut s.brush_radius, 2.0..=400.0)
                        .logarithmic(true)
                        .text("radius"),
                );
                ui.label(
                    RichText::new("Wheel or [ ] resize; right-drag rotates; Ctrl+wheel zooms.")
                        .small(),
                );
            }
            Tool::Rect | Tool::Lasso => {
                ui.label(RichText::new("Drag to draw the shape; right-drag rotates.").small());
            }
            Tool::Polygon => {
                ui.label(
                    RichText::new(
                        "Click to add corners; double-click or Enter closes; Esc cancels.",
                    )
                    .small(),
                );
            }
            Tool::Grow => {
                ui.add(
                    egui::Slider::new(&mut s.grow_radius_relative, 0.001..=0.1)
                        .logarithmic(true)
                        .text("radius (x scene)"),
                );
                ui.add(
                    egui::Slider::new(&mut s.grow_max_color_distance, 0.0..=200.0)
                        .text("colour distance"),
                );
                ui.add(
                    egui::Slider::new(&mut s.grow_max_count, 100..=10_000_000)
                        .logarithmic(true)
                        .text("max points"),
                );
                ui.label(RichText::new("Click a point: the region is previewed in cyan.").small());
            }
            Tool::Segment => {
                ui.add(
                    egui::Label::new(
                        RichText::new(
                            "Click paints the highlighted superpoint; drag paints each one it \
                             touches; Shift+click adds similar neighbours.",
                        )
                        .small(),
                    )
                    .wrap(),
                );
            }
        }
        ui.checkbox(&mut s.visible_only, "Visible only")
            .on_hover_text("Only the nearest surface under the shape; off: every point through it");
        ui.checkbox(&mut s.protect_labelled, "Protect labelled")
            .on_hover_text("Do not overwrite points that already have another label");
    }

    pub(crate) fn history_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("History");
        let table = self.table.clone();
        let Some(layer) = self.selected_layer_mut() else {
            ui.label("Select a layer.");
            return;
        };
        let entries = layer.labels.history.entries();
        let mut go_to = None;
        let mut undo = false;
        let mut redo = false;
        ui.horizontal(|ui| {
            undo = ui
                .add_enabled(layer.labels.history.can_undo(), egui::Button::new("Undo"))
                .clicked();
            redo = ui
                .add_enabled(layer.labels.history.can_redo(), egui::Button::new("Redo"))
                .clicked();
            ui.label(
                RichText::new(format!(
                    "{} KiB",
                    layer.labels.history.memory_bytes() / 1024
                ))
                .small(),
            );
        });
        if ui
            .selectable_label(entries.iter().all(|e| !e.applied), "(start)")
            .clicked()
        {
            go_to = Some(0);
        }
        for (k, e) in entries.iter().enumerate().rev().take(50).rev() {
            let text = format!("{} - {} points", e.name, thousands(e.point_count));
            let text = if e.applied {
                RichText::new(text)
            } else {
                RichText::new(text).weak().italics()
            };
            if ui.selectable_label(false, text).clicked() {
                go_to = Some(k + 1);
            }
        }
        if undo {
            layer.labels.undo(&table);
        }
        if redo {
            layer.labels.redo(&table);
        }
        if let Some(n) = go_to {
            layer.labels.go_to(n, &table);
        }
        if undo || redo || go_to.is_some() {
            self.tools.invalidate();
        }
    }

    pub(crate) fn labels_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Labels");
        let table = self.table.clone();
        let active = self.tools.label;
        let search = self.palette_search.to_lowercase();
        let Some(id) = self.selected else {
            ui.label("Select a layer.");
            return;
        };
        let Some(layer) = self.layers.iter().find(|l| l.id == id) else {
            return;
        };
        ui.label(RichText::new(&layer.name).weak());
        let gt_counts = layer.ground_truth_counts();
        let pred_counts = layer.prediction_counts.clone();
        let has_pred = layer.has_prediction();
        let mut visibility = layer.labels.visibility.clone();
        ui.horizontal(|ui| {
            let label = ui.label("Search");
            ui.add(egui::TextEdit::singleline(&mut self.palette_search).desired_width(120.0))
                .labelled_by(label.id);
        });
        let mut picked = None;
        let mut isolate = None;
        egui::Grid::new("palette")
            .striped(true)
            .num_columns(6)
            .show(ui, |ui| {
                ui.label("");
                ui.label("key");
                ui.label("label");
                ui.label("truth");
                ui.label(if has_pred { "predicted" } else { "" });
                ui.label("");
                ui.end_row();
                let mut objects = 0usize;
                for l in table.labels() {
                    let key = if table.is_scored(l.id) {
                        objects += 1;
                        key_hint(objects - 1)
                    } else if Some(l.id) == table.background() {
                        Some("`")
                    } else {
                        None
                    };
                    if !search.is_empty() && !l.name.to_lowercase().contains(&search) {
                        continue;
                    }
                    if chip(ui, l.color, 14.0).clicked() && l.id != UNLABELED {
                        picked = Some(l.id);
                    }
                    ui.label(RichText::new(key.unwrap_or("")).monospace().weak());
                    let name = if l.id == active {
                        RichText::new(&l.name).strong().underline()
                    } else {
                        RichText::new(&l.name)
                    };
                    let hover = if l.background {
                        "paint with this label: known to be none of the labels (wall, floor, ...); \
                         a label predicted here is a false positive"
                    } else {
                        "paint with this label"
                    };
                    if ui
                        .selectable_label(l.id == active, name)
                        .on_hover_text(hover)
                        .clicked()
                        && l.id != UNLABELED
                    {
                        picked = Some(l.id);
                    }
                    ui.label(thousands(
                        gt_counts.get(l.id as usize).copied().unwrap_or(0) as usize,
                    ));
                    ui.label(if has_pred {
                        thousands(pred_counts.get(l.id as usize).copied().unwrap_or(0))
                    } else {
                        String::new()
                    });
                    ui.horizontal(|ui| {
                        let visible = visibility.is_visible(l.id);
                        if ui
                            .small_button(if visible { "hide" } else { "show" })
                            .clicked()
                        {
                            visibility.set_visible(l.id, !visible);
                        }
                        if ui
                            .small_button("only")
                            .on_hover_text("isolate: hide every other label")
                            .clicked()
                        {
                            isolate = Some(l.id);
                        }
                    });
                    ui.end_row();
                }
            });
        if ui.small_button("show all labels").clicked() {
            visibility.show_all();
        }
        if let Some(id) = isolate {
            visibility.isolate(&[id], table.max_id());
        }
        if let Some(id) = picked {
            self.tools.label = id;
        }
        let changed = self
            .layers
            .iter_mut()
            .find(|l| l.id == id)
            .map(|l| {
                let before = l.labels.visibility_generation;
                l.labels.set_visibility(visibility);
                before != l.labels.visibility_generation
            })
            .unwrap_or(false);
        if changed {
            self.tools.invalidate();
        }
        self.selection_panel(ui);
        ui.separator();
        self.iou_panel(ui);
    }

    fn selection_panel(&mut self, ui: &mut egui::Ui) {
        let table = self.table.clone();
        let label = self.tools.label;
        let fill = crate::annotate::PaintOptions {
            protect_labelled: self.tools.settings.protect_labelled,
            continue_stroke: false,
        };
        let label_name = table.name(label);
        let Some(layer) = self.selected_layer_mut() else {
            return;
        };
        let mut result = None;
        if !layer.labels.selection.is_empty() {
            ui.separator();
            ui.label(format!(
                "{} points selected",
                thousands(layer.labels.selection.len())
            ));
            ui.horizontal(|ui| {
                if ui.button(format!("Fill with {label_name}")).clicked() {
                    let sel = std::mem::take(&mut layer.labels.selection);
                    result = Some(
                        layer
                            .labels
                            .paint(&sel, label, fill, "fill selection", &table),
                    );
                }
                if ui.button("Erase").clicked() {
                    let sel = std::mem::take(&mut layer.labels.selection);
                    result = Some(layer.labels.paint(
                        &sel,
                        UNLABELED,
                        Default::default(),
                        "erase selection",
                        &table,
                    ));
                }
                if ui.button("Clear").clicked() {
                    layer.labels.selection.clear();
                }
            });
        }
        // The preview can hold millions of indices: only its length is read per frame.
        if let Some(n) = layer.labels.grow_preview.as_ref().map(Vec::len) {
            ui.separator();
            ui.label(format!("region grow: {} points", thousands(n)));
            ui.horizontal(|ui| {
                if ui.button(format!("Apply as {label_name}")).clicked() {
                    let region = layer.labels.grow_preview.take().unwrap_or_default();
                    result = Some(
                        layer
                            .labels
                            .paint(&region, label, fill, "region grow", &table),
                    );
                }
                if ui.button("Select").clicked() {
                    let region = layer.labels.grow_preview.take().unwrap_or_default();
                    layer.labels.select(&region, false);
                }
                if ui.button("Discard").clicked() {
                    layer.labels.grow_preview = None;
                }
            });
        }
        if let Some(r) = result {
            self.report("fill", r);
        }
    }

    fn iou_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("IoU (live)");
        let Some(layer) = self.selected_layer() else {
            return;
        };
        let Some(scores) = layer.labels.scores.clone() else {
            ui.label("Needs a prediction on this layer (a method's result, or Labels > Import prediction).");
            return;
        };
        let labelled: u64 = layer.ground_truth_counts().iter().skip(1).sum();
        let n = layer.cloud.len().max(1);
        ui.label(
            RichText::new(format!(
                "prediction vs ground truth, TP / (TP + FP + FN); ground truth covers {} of {} points ({:.1} %)",
                thousands(labelled as usize),
                thousands(n),
                100.0 * labelled as f64 / n as f64
            ))
            .small(),
        );
        let mut unpainted_background = self.iou_rules.unpainted == Unpainted::Background;
        let toggled = ui
            .checkbox(&mut unpainted_background, "unpainted = background")
            .on_hover_text(
                "count every unpainted point as background: a label predicted there is a false \
                 positive (for a ground truth that paints objects only)",
            )
            .changed();
        if let Some(rule) = scores.rule_line() {
            ui.label(RichText::new(rule).small().weak());
        }
        if scores.no_background_warning().is_some() {
            ui.label(
                RichText::new(
                    "ground truth has no background points: labels predicted on unpainted \
                     points are not counted (paint background, or tick unpainted = background)",
                )
                .small()
                .color(Color32::from_rgb(220, 160, 60)),
            );
        }
        let mut clicked = None;
        egui::Grid::new("iou")
            .striped(true)
            .num_columns(3)
            .show(ui, |ui| {
                for c in &scores.classes {
                    chip(ui, self.table.color(c.id), 12.0);
                    let name = if self.highlight == Some(c.id) {
                        RichText::new(&c.name).strong().underline()
                    } else {
                        RichText::new(&c.name)
                    };
                    if ui
                        .selectable_label(self.highlight == Some(c.id), name)
                        .on_hover_text(format!(
                            "TP {} FP {} FN {} - click to highlight its errors",
                            c.tp, c.fp, c.fn_
                        ))
                        .clicked()
                    {
                        clicked = Some(c.id);
                    }
                    match c.iou {
                        Some(x) => ui.add(
                            egui::ProgressBar::new(x as f32)
                                .desired_width(110.0)
                                .text(format!("{:.1} %", 100.0 * x)),
                        ),
                        None => ui.label("-"),
                    };
                    ui.end_row();
                }
            });
        match scores.miou {
            Some(m) => ui.label(RichText::new(format!("mIoU {:.1} %", 100.0 * m)).strong()),
            None => ui.label("mIoU -"),
        };
        ui.label(match scores.miou_scannet {
            Some(m) => format!("mIoU ScanNet rule (background ignored) {:.1} %", 100.0 * m),
            None => "mIoU ScanNet rule -".to_string(),
        });
        match scores.accuracy {
            Some(a) => ui.label(format!("accuracy {:.1} %", 100.0 * a)),
            None => ui.label("accuracy -"),
        };
        if let Some(c) = clicked {
            self.highlight_class(Some(c).filter(|&c| self.highlight != Some(c)));
        }
        if toggled {
            let unpainted = if unpainted_background {
                Unpainted::Background
            } else {
                Unpainted::Ignore
            };
            self.set_iou_rules(self.iou_rules.with_unpainted(unpainted));
        }
        ui.horizontal(|ui| {
            if self.highlight.is_some() && ui.button("clear highlight").clicked() {
                self.highlight_class(None);
            }
            if ui.button("Evaluation...").clicked() {
                self.show_evaluation = true;
            }
        });
    }

    /// Score the live IoU of every layer (and Table 1) with these rules.
    pub fn set_iou_rules(&mut self, rules: crate::eval::IouRules) {
        self.iou_rules = rules;
        let table = self.table.clone();
        for l in &mut self.layers {
            l.labels.set_rules(rules, &table);
        }
    }

    /// Highlight one class's TP / FP / FN in the error view (`None`: all classes).
    pub fn highlight_class(&mut self, class: Option<LabelId>) {
        self.highlight = class;
        if class.is_some() {
            if let Some(l) = self.selected_layer_mut() {
                if l.has_prediction() {
                    l.color_mode = crate::render::ColorMode::Error;
                }
            }
        }
    }

    pub(crate) fn recovery_window(&mut self, ctx: &egui::Context) {
        let table = self.table.clone();
        let mut results = Vec::new();
        for layer in &mut self.layers {
            // Not the offer itself: it holds the replayed labels of the whole cloud.
            let Some((journal, edits, warning)) = layer
                .labels
                .recovery
                .as_ref()
                .map(|o| (o.journal.clone(), o.edits, o.warning.clone()))
            else {
                continue;
            };
            egui::Window::new(format!("Recover unsaved edits of {}", layer.name))
                .id(egui::Id::unique(("recovery", layer.id.0)))
                .collapsible(false)
                .show(ctx, |ui| {
                    ui.label(format!(
                        "The autosave journal {} holds {} edits that were never saved.",
                        journal.display(),
                        edits
                    ));
                    if let Some(w) = &warning {
                        ui.label(RichText::new(w).small());
                    }
                    ui.horizontal(|ui| {
                        let recover = ui.button("Recover them");
                        // The offer takes the keyboard once: Enter (or Space) recovers.
                        let asked = egui::Id::unique(("recovery focus", layer.id.0));
                        if !ui.data(|d| d.get_temp::<bool>(asked).unwrap_or(false)) {
                            ui.data_mut(|d| d.insert_temp(asked, true));
                            recover.request_focus();
                        }
                        if recover.clicked() {
                            results.push(layer.labels.accept_recovery(&table));
                        }
                        if ui
                            .button("Discard")
                            .on_hover_text("the journal is kept as .discarded")
                            .clicked()
                        {
                            results.push(layer.labels.discard_recovery());
                        }
                    });
                });
        }
        for r in results {
            self.report("recovery", r);
        }
    }

    pub(crate) fn evaluation_window(&mut self, ctx: &egui::Context) {
        if !self.show_evaluation {
            return;
        }
        let mut open = true;
        let table = self.table.clone();
        let layer = self.selected_layer().map(|l| {
            (
                l.name.clone(),
                l.labels.scores.clone(),
                l.labels.confusion().cloned(),
            )
        });
        let mut score_tour = false;
        egui::Window::new("Evaluation")
            .open(&mut open)
            .default_size([640.0, 560.0])
            .vscroll(true)
            .show(ctx, |ui| {
                match layer {
                    Some((name, Some(scores), Some(m))) => {
                        ui.heading(format!("{name}: prediction vs ground truth"));
                        layer_charts(ui, &name, &scores, &m, &table);
                    }
                    _ => {
                        ui.label("The selected layer needs a prediction and a ground truth.");
                    }
                }
                ui.separator();
                ui.heading("Table 1 of a tour");
                ui.label(
                    RichText::new(
                        "Scores the four methods' results/<method>/<method>.ply against \
                         labels/ground_truth.ply (standard IoU; methods with their own \
                         reconstruction are aligned by Sim(3) and transferred).",
                    )
                    .small(),
                );
                score_tour = ui.button("Score a tour folder...").clicked();
                match &self.table1 {
                    None => {}
                    Some(super::app::Table1View::Running { tour, .. }) => {
                        ui.horizontal(|ui| {
                            ui.spinner();
                            ui.label(format!("scoring {}", tour.display()));
                        });
                    }
                    Some(super::app::Table1View::Failed(e)) => {
                        ui.colored_label(Color32::from_rgb(230, 90, 80), e);
                    }
                    Some(super::app::Table1View::Done { tour, table: t1 }) => {
                        table1_grid(ui, t1);
                        if let Some(r) = t1.rows.iter().find_map(|r| r.report.as_ref()) {
                            ui.label(RichText::new(r.rule_line()).small());
                            if let Some(w) = &r.warning {
                                ui.label(RichText::new(w).small());
                            }
                        }
                        ui.label(
                            RichText::new(format!(
                                "written to {}/results/table1.md, .csv, .json",
                                tour.display()
                            ))
                            .small(),
                        );
                        if ui.button("Copy as Markdown").clicked() {
                            ui.ctx().copy_text(t1.to_markdown());
                        }
                    }
                }
            });
        if score_tour {
            self.open_dialog(DialogPurpose::Table1Tour, true);
        }
        self.show_evaluation = open;
    }
}

/// Per-class IoU bars (egui_plot), scores and the confusion heatmap of one layer.
fn layer_charts(
    ui: &mut egui::Ui,
    name: &str,
    scores: &crate::eval::Scores,
    m: &crate::eval::confusion::ConfusionMatrix,
    table: &crate::labels::LabelTable,
) {
    ui.label(format!(
        "Per-class IoU (standard IoU, {}; a class in neither labelling has no bar)",
        scores.rule_line().unwrap_or_default()
    ));
    let bars: Vec<egui_plot::Bar> = scores
        .classes
        .iter()
        .enumerate()
        .map(|(k, c)| {
            egui_plot::Bar::new(k as f64, 100.0 * c.iou.unwrap_or(0.0))
                .name(&c.name)
                .fill(color32(table.color(c.id)))
        })
        .collect();
    let names: Vec<String> = scores.classes.iter().map(|c| c.name.clone()).collect();
    egui_plot::Plot::new("iou bars")
        .height(200.0)
        .include_y(0.0)
        .include_y(100.0)
        .allow_drag(false)
        .allow_zoom(false)
        .allow_scroll(false)
        .x_grid_spacer(egui_plot::uniform_grid_spacer(|_| [1.0, 5.0, 10.0]))
        .x_axis_formatter(move |mark, _| {
            let k = mark.value.round();
            if (mark.value - k).abs() < 1e-6 && k >= 0.0 {
                names.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_axis_label("IoU %")
        .show(ui, |plot| {
            plot.bar_chart(egui_plot::BarChart::new("IoU", bars))
        });
    ui.label(match (scores.miou, scores.accuracy) {
        (Some(m), Some(a)) => format!("mIoU {:.1} %, accuracy {:.1} %", 100.0 * m, 100.0 * a),
        _ => "mIoU -".to_string(),
    });
    if let Some(m) = scores.miou_scannet {
        ui.label(format!(
            "mIoU ScanNet rule (background ignored) {:.1} %",
            100.0 * m
        ));
    }
    ui.label("Confusion matrix (rows: ground truth, columns: prediction; shade = row share)");
    confusion_heatmap(ui, m, table);
    if ui.button("Copy scores as Markdown").clicked() {
        let report = crate::eval::report::EvalReport::new(
            crate::eval::report::EvalMode::Standard,
            format!("{name} prediction"),
            format!("{name} ground truth"),
            scores.clone(),
            None,
        );
        ui.ctx().copy_text(report.to_markdown());
    }
}

/// Table 1 as a grid: one row per method, IoU per class and mIoU.
fn table1_grid(ui: &mut egui::Ui, t1: &crate::eval::Table1) {
    egui::ScrollArea::horizontal().show(ui, |ui| {
        egui::Grid::new("table1").striped(true).show(ui, |ui| {
            ui.label(RichText::new("method").strong());
            for c in &t1.classes {
                ui.label(RichText::new(c).strong());
            }
            ui.label(RichText::new("mIoU").strong());
            ui.label(RichText::new("mIoU ScanNet rule").strong())
                .on_hover_text(
                    "background ground truth ignored like unlabeled, as ScanNet's script",
                );
            ui.end_row();
            let pct = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{:.1}", 100.0 * x));
            for row in &t1.rows {
                ui.label(&row.method);
                match &row.report {
                    Some(r) => {
                        for c in &t1.classes {
                            let v = r.classes.iter().find(|s| &s.name == c).and_then(|s| s.iou);
                            ui.label(pct(v));
                        }
                        ui.label(RichText::new(pct(r.miou)).strong());
                        ui.label(pct(r.miou_scannet));
                    }
                    None => {
                        let why = row.missing.clone().unwrap_or_default();
                        ui.label("n/a").on_hover_text(why);
                        for _ in 0..=t1.classes.len() {
                            ui.label("");
                        }
                    }
                }
                ui.end_row();
            }
        });
    });
}

/// The confusion matrix as a grid of cells shaded by row share.
fn confusion_heatmap(
    ui: &mut egui::Ui,
    m: &crate::eval::confusion::ConfusionMatrix,
    table: &crate::labels::LabelTable,
) {
    let n = m.num_labels();
    let cell = 18.0;
    let label_w = 70.0;
    let (rect, _) = ui.allocate_exact_size(
        Vec2::new(label_w + cell * n as f32, cell * (n as f32 + 1.0)),
        Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    let font = egui::FontId::proportional(10.0);
    for gt in 0..n {
        let row = m.row_sum(gt as LabelId).max(1) as f32;
        let y = rect.top() + cell * (gt as f32 + 1.0);
        painter.text(
            egui::pos2(rect.left() + label_w - 4.0, y + cell / 2.0),
            egui::Align2::RIGHT_CENTER,
            table.name(gt as LabelId),
            font.clone(),
            ui.visuals().text_color(),
        );
        for pred in 0..n {
            let v = m.get(gt as LabelId, pred as LabelId) as f32 / row;
            let x = rect.left() + label_w + cell * pred as f32;
            let shade = (v.sqrt() * 255.0) as u8;
            let fill = if gt == pred {
                Color32::from_rgb(shade / 3, shade, shade / 3)
            } else {
                Color32::from_rgb(shade, shade / 4, shade / 4)
            };
            let r = egui::Rect::from_min_size(egui::pos2(x, y), Vec2::splat(cell - 1.0));
            painter.rect_filled(r, 1.0, fill);
        }
    }
    for pred in 0..n {
        let x = rect.left() + label_w + cell * pred as f32;
        let r = egui::Rect::from_min_size(egui::pos2(x, rect.top()), Vec2::splat(cell - 1.0));
        painter.rect_filled(r, 2.0, color32(table.color(pred as LabelId)));
    }
}
