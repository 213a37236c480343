//! The desktop app state: loaded layers with their editable labels, the painting tools, the
//! viewports, settings that persist, background loads, and the commands the menus and shortcuts
//! run (undo, redo, save, accept); file dialogs, Table 1 and the shortcuts live in submodules.
//! Panels and the 3D view draw it.

use std::path::PathBuf;
use std::sync::Arc;

mod closing;
mod dialogs;
mod events;
mod label_questions;
mod segments;
mod shortcuts;
mod table1;

pub use super::format::edits_text;
pub use super::panels::Table1View;
pub use super::panels::{AcceptKind, DialogPurpose};
pub use closing::{CloseAnswer, CloseQuestion, CloseScope};

use super::bridge::ViewerGpu;
use super::loader::{choice_key, GpuTarget, JobPoll, LoadJob, LoadSource, Loaded};
use super::paint::PaintTools;
use super::panels::{Panels, PendingQuestion};
use super::pipeline::PipelineEvent; // pipeline panels
use super::viewports::Viewports;
use crate::labels::LabelTable;
use crate::render::{Bounds, ColorMode, PointCloudRenderer};
use crate::session::{LabellingError, LayerId, NewLayer};

pub use super::settings::ViewerSettings;
use super::settings::{MAX_RECENT, SETTINGS_KEY};

pub use super::layer_view::{Layer, LayerView, Session};

pub use super::viewports::HoverInfo;

/// The app state.
pub struct TourlabelApp {
    /// The wgpu device, queue and renderer the view draws with.
    pub(crate) gpu: GpuHandles,
    /// The layers, their labels, the label table and IoU rules, the messages.
    pub session: Session,
    pub settings: ViewerSettings,
    /// The painting tool, its settings and its selection caches.
    pub tools: PaintTools,
    /// The central view: layout, cameras, hover and highlight.
    pub viewports: Viewports,
    /// The panels and windows with state of their own.
    pub panels: Panels,
    /// Clouds loading in the background and the open file dialog.
    pub loads: Loads,
    /// Quitting and the window title.
    window: WindowState,
}

/// The wgpu device, queue and renderer (eframe's, or a test's).
pub(crate) struct GpuHandles {
    pub(crate) render_state: egui_wgpu::RenderState,
    pub(crate) renderer: Arc<PointCloudRenderer>,
}

/// Work started by the user that answers later: background loads and the file dialog.
#[derive(Default)]
pub struct Loads {
    pub jobs: Vec<LoadJob>,
    /// The file dialog (system or the in-app path field) and what it was opened for.
    pub dialogs: crate::ui::file_dialog::FileDialogs<DialogPurpose>,
}

/// What the app keeps about its window.
struct WindowState {
    /// The user has decided to quit: the next close request goes through.
    quit_confirmed: bool,
    /// The window title last sent (sent again only when it changes).
    sent_title: String,
}

/// The key that picks the background label for painting (digits pick the object labels).
pub const BACKGROUND_KEY: egui::Key = egui::Key::Backtick;

impl TourlabelApp {
    /// Build the app on an egui_wgpu render state (eframe's, or a test's); `sources` are loaded
    /// on background threads (the demo when empty).
    pub fn new(
        render_state: egui_wgpu::RenderState,
        settings: ViewerSettings,
        sources: Vec<LoadSource>,
        ctx: &egui::Context,
    ) -> TourlabelApp {
        let renderer = ViewerGpu::install(&render_state);
        let table = LabelTable::builtin();
        let first_label = table
            .labels()
            .iter()
            .map(|l| l.id)
            .find(|&id| id != crate::labels::UNLABELED)
            .unwrap_or(1);
        let mut tools = PaintTools::default();
        tools.settings = settings.tools.clone();
        tools.label = first_label;
        let mut viewports = Viewports::default();
        viewports.camera.mode = settings.navigation;
        let mut app = TourlabelApp {
            gpu: GpuHandles {
                render_state,
                renderer,
            },
            session: Session::new(table),
            settings,
            tools,
            viewports,
            panels: Panels::default(),
            loads: Loads::default(),
            window: WindowState {
                quit_confirmed: false,
                sent_title: "tourlabel".into(),
            },
        };
        let sources = if sources.is_empty() {
            vec![LoadSource::Demo]
        } else {
            sources
        };
        for s in sources {
            app.open(s, ctx);
        }
        app
    }

    /// From eframe's creation context (needs the wgpu renderer).
    pub fn from_creation_context(
        cc: &eframe::CreationContext<'_>,
        paths: Vec<PathBuf>,
    ) -> anyhow::Result<TourlabelApp> {
        let render_state = cc
            .wgpu_render_state
            .clone()
            .ok_or_else(|| anyhow::anyhow!("tourlabel needs eframe's wgpu renderer"))?;
        let settings = cc
            .storage
            .and_then(ViewerSettings::load)
            .unwrap_or_default();
        let sources = paths.into_iter().map(LoadSource::Path).collect();
        Ok(TourlabelApp::new(
            render_state,
            settings,
            sources,
            &cc.egui_ctx,
        ))
    }

    /// Start loading a source in the background.
    pub fn open(&mut self, source: LoadSource, ctx: &egui::Context) {
        // pipeline panels: a tour folder opens in the pipeline panel
        if let LoadSource::Path(p) = &source {
            if super::pipeline::is_tour_dir(p) {
                // The panel opens the tour and asks for its clouds as layers (OpenLayer events,
                // handled like a method's result), however the tour was opened.
                self.panels.pipeline.open_tour(p);
                return;
            }
        }
        if let LoadSource::Path(p) = &source {
            self.settings.recent.retain(|r| r != p);
            self.settings.recent.insert(0, p.clone());
            self.settings.recent.truncate(MAX_RECENT);
        }
        let remembered = match &source {
            LoadSource::Path(p) => self
                .settings
                .label_meanings
                .get(&choice_key(p).display().to_string())
                .copied(),
            LoadSource::Demo => None,
        };
        let ctx = ctx.clone();
        let job = LoadJob::start(source, remembered, self.gpu_target(), move || {
            ctx.request_repaint()
        });
        self.loads.jobs.push(job);
    }

    /// Where loads upload their draw data.
    pub(crate) fn gpu_target(&self) -> GpuTarget {
        GpuTarget {
            renderer: self.gpu.renderer.clone(),
            device: self.gpu.render_state.device.clone(),
            queue: self.gpu.render_state.queue.clone(),
        }
    }

    /// True while any load is running.
    pub fn is_loading(&self) -> bool {
        !self.loads.jobs.is_empty()
    }

    pub(crate) fn poll_jobs(&mut self) {
        let mut still = Vec::new();
        for job in std::mem::take(&mut self.loads.jobs) {
            match job.poll() {
                JobPoll::Running => still.push(job),
                JobPoll::Done(loaded) => self.add_layer(*loaded),
                JobPoll::Ask(question) => self
                    .panels
                    .label_question
                    .pending
                    .push(PendingQuestion::new(*question)),
                JobPoll::Failed(e) => {
                    if !job.progress.is_cancelled() {
                        self.session.messages.push(e);
                    }
                }
            }
        }
        self.loads.jobs = still;
    }

    fn add_layer(&mut self, loaded: Loaded) {
        let Loaded {
            source,
            cloud,
            ground_truth,
            save,
            note,
            reconstruction,
            bounds,
            up,
            gpu,
            lines,
        } = loaded;
        let name = source.name();
        let has_prediction = cloud.labels.is_some();
        let new = NewLayer {
            name: name.clone(),
            cloud,
            ground_truth,
            save,
            reconstruction,
        };
        let Some(id) = self.session.add_layer(new, |labels| LayerView {
            source,
            visible: true,
            color_mode: if has_prediction {
                ColorMode::Label
            } else if labels.has_ground_truth() {
                ColorMode::Overlay
            } else {
                ColorMode::Rgb
            },
            bounds,
            segments: Default::default(),
        }) else {
            return;
        };
        ViewerGpu::insert_layer(&self.gpu.render_state, id, gpu, lines);
        if let Some(n) = note {
            self.session.messages.push(format!("{name}: {n}"));
        }
        if !self.viewports.fitted_once {
            self.viewports.camera.set_up(up);
            self.fit(4.0 / 3.0);
            self.viewports.fitted_once = true;
        }
    }

    pub(crate) fn remove_layer(&mut self, id: LayerId) {
        self.session.remove_layer(id);
        ViewerGpu::remove_layer(&self.gpu.render_state, id);
        self.viewports.hover = None;
        self.tools.invalidate();
    }

    /// Bounds of every visible layer.
    pub fn scene_bounds(&self) -> Option<Bounds> {
        self.session
            .layers
            .iter()
            .filter(|l| l.view.visible)
            .filter_map(|l| l.view.bounds)
            .reduce(Bounds::union)
    }

    pub fn fit(&mut self, aspect: f32) {
        if let Some(b) = self.scene_bounds() {
            self.viewports.camera.fit(b, aspect);
            for v in &mut self.viewports.cameras {
                v.fit(b, aspect);
            }
        }
    }

    pub fn selected_layer(&self) -> Option<&Layer> {
        self.session.selected_layer()
    }

    pub fn selected_layer_mut(&mut self) -> Option<&mut Layer> {
        self.session.selected_layer_mut()
    }

    /// Set the colour mode of every layer that supports it (tests, keyboard shortcuts).
    pub fn set_color_mode_all(&mut self, mode: ColorMode) {
        for l in &mut self.session.layers {
            if l.color_modes().contains(&mode) {
                l.view.color_mode = mode;
            }
        }
    }

    /// Report the result of a labelling command in the messages list.
    pub(crate) fn report<T>(&mut self, what: &str, r: Result<T, LabellingError>) -> Option<T> {
        self.session.report(what, r)
    }

    /// Undo the last edit of the selected layer.
    pub fn undo(&mut self) {
        self.session.undo();
        self.tools.invalidate();
    }

    /// Redo the last undone edit of the selected layer.
    pub fn redo(&mut self) {
        self.session.redo();
        self.tools.invalidate();
    }

    /// Save the selected layer's ground truth to its sidecar.
    pub fn save_selected(&mut self) {
        self.session.save_selected();
    }

    /// Copy the selected layer's prediction into its ground truth.
    /// The colour label `id` draws in, in the scheme View > Label colours chose.
    pub fn label_color(&self, id: crate::labels::LabelId) -> [u8; 3] {
        self.settings.label_colours.color(&self.session.table, id)
    }

    pub fn copy_prediction(&mut self) {
        self.session
            .copy_prediction(self.tools.settings.protect_labelled);
    }

    /// Accept the selected layer's prediction into its ground truth for one class (the active
    /// label), the selection, or the points agreeing with their superpoint (computed first if
    /// needed).
    pub fn accept_prediction(&mut self, kind: AcceptKind) {
        use crate::annotate::AcceptScope;
        let protect = self.tools.settings.protect_labelled;
        let label = self.tools.label;
        if kind == AcceptKind::AgreesWithSegment
            && self
                .selected_layer()
                .is_some_and(|l| l.view.segments.superpoints.is_none())
        {
            self.ensure_superpoints();
            self.session.messages.push(
                "accept prediction: computing the superpoints first; choose it again when they are ready"
                    .into(),
            );
            return;
        }
        let Some(l) = self.selected_layer() else {
            return;
        };
        let selection = l.labels.selection.clone();
        let segments = match kind {
            AcceptKind::AgreesWithSegment => l
                .view
                .segments
                .superpoints
                .as_ref()
                .map(|sp| sp.segments_at(l.view.segments.level))
                .unwrap_or_default(),
            _ => Vec::new(),
        };
        let scope = match kind {
            AcceptKind::Class => AcceptScope::Class(label),
            AcceptKind::Selection => AcceptScope::Selection(&selection),
            AcceptKind::AgreesWithSegment => AcceptScope::AgreesWithSegment(&segments),
        };
        self.session.accept_prediction(scope, protect);
    }

    /// Upload the labels changed since the last frame to the GPU.
    pub(crate) fn upload_label_changes(&mut self) {
        for layer in &mut self.session.layers {
            let runs = layer.labels.take_changed_runs();
            if runs.is_empty() {
                continue;
            }
            let gt = layer.labels.layers.ground_truth();
            let pred = layer.labels.layers.prediction();
            for run in runs {
                let first = run.start;
                let values: Vec<u32> = run
                    .map(|i| crate::render::pack_labels(pred.map_or(0, |p| p[i]), gt[i]))
                    .collect();
                ViewerGpu::write_labels(&self.gpu.render_state, layer.id, first, &values);
            }
        }
    }

    /// Show the GPU errors recorded since the last frame; on a device loss, flush every
    /// journal first so no edit depends on the GPU (eframe owns the device and cannot replace
    /// it: the message asks for a restart, which offers to recover the journalled edits).
    pub(crate) fn poll_gpu_errors(&mut self) {
        let (events, dropped) = self.gpu.renderer.take_gpu_errors();
        let lost = events
            .iter()
            .any(|e| e.kind == crate::render::GpuEventKind::DeviceLost);
        self.session
            .messages
            .extend(events.iter().map(|e| e.to_string()));
        if dropped > 0 {
            self.session
                .messages
                .push(format!("{dropped} more GPU errors (see the log)"));
        }
        if lost {
            self.flush_journals();
            self.session.messages.push(
                "The GPU device was lost, so the view cannot draw any more. Every label edit is \
                 in the autosave journal: save, then restart tourlabel to go on."
                    .into(),
            );
        }
    }

    /// The whole UI for one frame.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.poll_gpu_errors();
        self.poll_jobs();
        self.poll_dialog(&ctx);
        self.poll_table1();
        self.poll_segments();
        let dropped: Vec<PathBuf> = ctx.input(|i| {
            i.raw
                .dropped_files
                .iter()
                .map(|f| f.path().to_path_buf())
                .filter(|p| !p.as_os_str().is_empty())
                .collect()
        });
        for p in dropped {
            self.open(LoadSource::Path(p), &ctx);
        }
        self.handle_close_request(&ctx);
        // While the unsaved-edits question is open, no shortcut edits or saves behind it.
        if self.panels.close_question.is_none() {
            self.shortcuts(&ctx);
        }
        egui::Panel::top("menu").show(ui, |ui| {
            let p = &mut self.panels;
            let events = p.menu_bar.show(
                ui,
                &self.session,
                &self.settings,
                &self.viewports,
                &mut p.pipeline,
            );
            self.apply(events, &ctx);
        });
        self.viewports.camera.mode = self.settings.navigation;
        for c in &mut self.viewports.cameras {
            c.mode = self.settings.navigation;
        }
        egui::Panel::left("layers")
            .default_size(250.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .id_salt("layers scroll")
                    .show(ui, |ui| {
                        let events = self.panels.layers.show(ui, &self.session, &self.loads.jobs);
                        self.apply(events, &ctx);
                        ui.separator();
                        let events = self.panels.tools.show(ui, &mut self.tools.settings);
                        self.apply(events, &ctx);
                        ui.separator();
                        let label = self.tools.label;
                        let events = self.panels.segments.show(ui, &self.session, label);
                        self.apply(events, &ctx);
                        ui.separator();
                        let events = self.panels.history.show(ui, &self.session);
                        self.apply(events, &ctx);
                    })
            });
        egui::Panel::right("labels")
            .default_size(280.0)
            .show(ui, |ui| {
                // Scrolls, so the IoU table and mIoU stay reachable in small windows.
                egui::ScrollArea::vertical()
                    .id_salt("labels scroll")
                    .show(ui, |ui| {
                        let active = self.tools.label;
                        let scheme = self.settings.label_colours;
                        let events = self.panels.palette.show(ui, &self.session, active, scheme);
                        self.apply(events, &ctx);
                        // The selection and IoU of the selected layer sit below its palette.
                        if self.selected_layer().is_some() {
                            let (label, table) = (self.tools.label, &self.session.table);
                            let label_name = table.name(label);
                            let events = self.panels.selection.show(ui, &self.session, &label_name);
                            self.apply(events, &ctx);
                            ui.separator();
                            let events = self.panels.iou.show(
                                ui,
                                &self.session,
                                self.viewports.highlight,
                                scheme,
                            );
                            self.apply(events, &ctx);
                        }
                    })
            });
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.views(ui));
        let events = self.panels.recovery.show(&ctx, &self.session);
        self.apply(events, &ctx);
        let events = self.panels.label_question.show(&ctx);
        self.apply(events, &ctx);
        let scheme = self.settings.label_colours;
        let events = self.panels.evaluation.show(&ctx, &self.session, scheme);
        self.apply(events, &ctx);
        // pipeline panels: the tour pipeline window; its results open as layers
        for event in self.panels.pipeline.show(&ctx) {
            let PipelineEvent::OpenLayer(path) = event;
            let source = LoadSource::Path(path);
            let old: Vec<LayerId> = self
                .session
                .layers
                .iter()
                .filter(|l| l.view.source == source)
                .map(|l| l.id)
                .collect();
            old.into_iter().for_each(|id| self.remove_layer(id));
            self.open(source, &ctx);
        }
        if let Some(q) = &self.panels.close_question {
            let layers = self.close_question_layers();
            let events = self
                .panels
                .close_question_window
                .show(&ctx, &self.session, q, &layers);
            self.apply(events, &ctx);
        }
        self.close_question_settled(&ctx);
        self.update_title(&ctx);
        self.upload_label_changes();
        if self.is_loading() || self.dialog_open() || self.table1_running() {
            ctx.request_repaint_after(std::time::Duration::from_millis(100));
        }
    }

    /// Switch tools; painting shows the ground truth over the RGB when the layer showed RGB.
    pub fn set_tool(&mut self, tool: super::paint::Tool) {
        self.tools.cancel();
        self.tools.settings.tool = tool;
        if tool == super::paint::Tool::Segment {
            self.ensure_superpoints();
        }
        if tool != super::paint::Tool::Navigate {
            if let Some(l) = self.selected_layer_mut() {
                if matches!(l.view.color_mode, ColorMode::Rgb | ColorMode::Label) {
                    l.view.color_mode = ColorMode::Overlay;
                }
            }
        }
    }

    /// Flush every journal (quitting).
    pub fn flush_journals(&mut self) {
        self.session.flush_journals();
    }
}

impl eframe::App for TourlabelApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        self.settings.tools = self.tools.settings.clone();
        eframe::set_value(storage, SETTINGS_KEY, &self.settings);
    }

    fn on_exit(&mut self) {
        self.flush_journals();
    }
}
