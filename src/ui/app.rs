//! The desktop app: layers panel (visibility, colour mode, point count), label palette with
//! counts and the IoU of prediction vs ground truth, and the central 3D view (orbit / fly camera,
//! fit / reset, up axis, camera frustums, hover picking). Files load on background threads.

use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;

use egui::{Color32, RichText, Sense, Vec2};
use glam::Vec2 as GVec2;

use super::bridge::{LayerId, ViewCallback, ViewId, ViewerGpu};
use super::loader::{JobPoll, LoadJob, LoadSource, Loaded};
use super::pipeline::{PipelineEvent, PipelinePanel}; // pipeline panels
use crate::labels::{LabelId, LabelTable};
use crate::render::picking::{pick_point, Pick};
use crate::render::{
    Bounds, CameraView, ColorMode, DrawSettings, NavigationMode, OrbitCamera, Palette,
    PointCloudRenderer, UpAxis,
};
use crate::scene::{PointCloud, Reconstruction};

/// Key under which settings are kept in eframe storage.
const SETTINGS_KEY: &str = "tourlabel-viewer";
/// Seconds after the last camera change during which frames draw the LOD subsample.
const MOTION_SECONDS: f64 = 0.25;
const MAX_RECENT: usize = 10;

/// Settings that survive restarts (eframe storage; egui keeps panel sizes, eframe the window).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ViewerSettings {
    pub recent: Vec<PathBuf>,
    pub point_size: f32,
    pub show_cameras: bool,
    pub navigation: NavigationMode,
    /// Points drawn per layer while the camera moves.
    pub motion_points: usize,
}

impl Default for ViewerSettings {
    fn default() -> Self {
        ViewerSettings {
            recent: Vec::new(),
            point_size: 3.0,
            show_cameras: true,
            navigation: NavigationMode::Orbit,
            motion_points: 150_000,
        }
    }
}

/// One loaded cloud.
pub struct Layer {
    pub id: LayerId,
    pub name: String,
    pub source: LoadSource,
    pub visible: bool,
    pub color_mode: ColorMode,
    pub cloud: Arc<PointCloud>,
    pub ground_truth: Option<Arc<Vec<LabelId>>>,
    pub reconstruction: Option<Arc<Reconstruction>>,
    pub bounds: Option<Bounds>,
    /// Per-label point counts of the prediction and of the ground truth (index = label id).
    pub counts: (Vec<usize>, Vec<usize>),
    /// Per-class IoU of prediction vs ground truth (index = label id), when both exist.
    pub iou: Option<Vec<Option<f64>>>,
}

impl Layer {
    pub fn has_labels(&self) -> bool {
        self.cloud.labels.is_some()
    }

    /// Colour modes this layer can show.
    pub fn color_modes(&self) -> Vec<ColorMode> {
        let mut m = vec![ColorMode::Rgb];
        if self.has_labels() {
            m.push(ColorMode::Label);
        }
        if self.ground_truth.is_some() {
            m.push(ColorMode::GroundTruth);
        }
        if self.has_labels() && self.ground_truth.is_some() {
            m.push(ColorMode::Error);
        }
        m
    }
}

/// What the hover tooltip shows.
#[derive(Debug, Clone, PartialEq)]
pub struct HoverInfo {
    pub layer: LayerId,
    pub pick: Pick,
}

/// The app state.
pub struct TourlabelApp {
    render_state: egui_wgpu::RenderState,
    renderer: Arc<PointCloudRenderer>,
    pub layers: Vec<Layer>,
    pub selected: Option<LayerId>,
    pub camera: OrbitCamera,
    pub table: LabelTable,
    pub settings: ViewerSettings,
    pub jobs: Vec<LoadJob>,
    pub messages: Vec<String>,
    pub hover: Option<HoverInfo>,
    next_id: u64,
    moving_until: f64,
    fitted_once: bool,
    dialog: Option<Receiver<Vec<PathBuf>>>,
    last_hover_query: Option<(GVec2, glam::Mat4)>,
    pub pipeline: PipelinePanel, // pipeline panels
}

/// Label counts per id up to `max_id`.
fn label_counts(labels: Option<&[LabelId]>, max_id: LabelId) -> Vec<usize> {
    let mut c = vec![0usize; max_id as usize + 1];
    for &l in labels.unwrap_or(&[]) {
        if let Some(n) = c.get_mut(l as usize) {
            *n += 1;
        }
    }
    c
}

/// The IoU table the right panel shows (one swappable function: `eval` will replace it).
pub fn layer_iou(
    ground_truth: &[LabelId],
    prediction: &[LabelId],
    table: &LabelTable,
) -> Vec<Option<f64>> {
    crate::demo::per_class_iou(ground_truth, prediction, table.max_id() as usize + 1)
}

fn color32(c: [u8; 3]) -> Color32 {
    Color32::from_rgb(c[0], c[1], c[2])
}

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
        let mut app = TourlabelApp {
            render_state,
            renderer,
            layers: Vec::new(),
            selected: None,
            camera: OrbitCamera {
                mode: settings.navigation,
                ..OrbitCamera::default()
            },
            table: LabelTable::builtin(),
            settings,
            jobs: Vec::new(),
            messages: Vec::new(),
            hover: None,
            next_id: 1,
            moving_until: 0.0,
            fitted_once: false,
            dialog: None,
            last_hover_query: None,
            pipeline: PipelinePanel::default(), // pipeline panels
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
            .and_then(|s| eframe::get_value::<ViewerSettings>(s, SETTINGS_KEY))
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
                self.pipeline.open_tour(p);
                return;
            }
        }
        if let LoadSource::Path(p) = &source {
            self.settings.recent.retain(|r| r != p);
            self.settings.recent.insert(0, p.clone());
            self.settings.recent.truncate(MAX_RECENT);
        }
        let ctx = ctx.clone();
        let job = LoadJob::start(
            source,
            self.renderer.clone(),
            self.render_state.device.clone(),
            self.render_state.queue.clone(),
            move || ctx.request_repaint(),
        );
        self.jobs.push(job);
    }

    /// True while any load is running.
    pub fn is_loading(&self) -> bool {
        !self.jobs.is_empty()
    }

    fn poll_jobs(&mut self) {
        let mut still = Vec::new();
        for job in std::mem::take(&mut self.jobs) {
            match job.poll() {
                JobPoll::Running => still.push(job),
                JobPoll::Done(loaded) => self.add_layer(*loaded),
                JobPoll::Failed(e) => {
                    if !job.progress.is_cancelled() {
                        self.messages.push(e);
                    }
                }
            }
        }
        self.jobs = still;
    }

    fn add_layer(&mut self, loaded: Loaded) {
        let id = LayerId(self.next_id);
        self.next_id += 1;
        let Loaded {
            source,
            cloud,
            ground_truth,
            reconstruction,
            bounds,
            up,
            gpu,
            lines,
        } = loaded;
        ViewerGpu::insert_layer(&self.render_state, id, gpu, lines);
        let max_id = self.table.max_id();
        let counts = (
            label_counts(cloud.labels.as_deref(), max_id),
            label_counts(ground_truth.as_deref().map(|v| v.as_slice()), max_id),
        );
        let iou = match (&ground_truth, &cloud.labels) {
            (Some(gt), Some(pred)) => Some(layer_iou(gt, pred, &self.table)),
            _ => None,
        };
        let color_mode = if cloud.labels.is_some() {
            ColorMode::Label
        } else {
            ColorMode::Rgb
        };
        let name = source.name();
        self.layers.push(Layer {
            id,
            name,
            source,
            visible: true,
            color_mode,
            cloud,
            ground_truth,
            reconstruction,
            bounds,
            counts,
            iou,
        });
        if self.selected.is_none() {
            self.selected = Some(id);
        }
        if !self.fitted_once {
            self.camera.set_up(up);
            self.fit(4.0 / 3.0);
            self.fitted_once = true;
        }
    }

    fn remove_layer(&mut self, id: LayerId) {
        ViewerGpu::remove_layer(&self.render_state, id);
        self.layers.retain(|l| l.id != id);
        if self.selected == Some(id) {
            self.selected = self.layers.first().map(|l| l.id);
        }
        self.hover = None;
    }

    /// Bounds of every visible layer.
    pub fn scene_bounds(&self) -> Option<Bounds> {
        self.layers
            .iter()
            .filter(|l| l.visible)
            .filter_map(|l| l.bounds)
            .reduce(Bounds::union)
    }

    pub fn fit(&mut self, aspect: f32) {
        if let Some(b) = self.scene_bounds() {
            self.camera.fit(b, aspect);
        }
    }

    pub fn selected_layer(&self) -> Option<&Layer> {
        self.selected
            .and_then(|id| self.layers.iter().find(|l| l.id == id))
    }

    /// Set the colour mode of every layer that supports it (tests, keyboard shortcuts).
    pub fn set_color_mode_all(&mut self, mode: ColorMode) {
        for l in &mut self.layers {
            if l.color_modes().contains(&mode) {
                l.color_mode = mode;
            }
        }
    }

    /// Pick PLY files (or a COLMAP model folder) on a helper thread, so the UI keeps running.
    fn open_dialog(&mut self, folder: bool) {
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            let picked = if folder {
                rfd::FileDialog::new()
                    .set_title("Open a COLMAP model folder")
                    .pick_folder()
                    .map(|f| vec![f])
            } else {
                rfd::FileDialog::new()
                    .add_filter("point clouds", &["ply"])
                    .set_title("Open point clouds")
                    .pick_files()
            };
            let _ = tx.send(picked.unwrap_or_default());
        });
        self.dialog = Some(rx);
    }

    /// The whole UI for one frame.
    pub fn show(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        self.poll_jobs();
        if let Some(rx) = &self.dialog {
            if let Ok(paths) = rx.try_recv() {
                self.dialog = None;
                for p in paths {
                    self.open(LoadSource::Path(p), &ctx);
                }
            }
        }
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
        egui::Panel::top("menu").show(ui, |ui| self.menu_bar(ui));
        egui::Panel::left("layers")
            .default_size(250.0)
            .show(ui, |ui| {
                egui::ScrollArea::vertical()
                    .id_salt("layers scroll")
                    .show(ui, |ui| self.layers_panel(ui))
            });
        egui::Panel::right("labels")
            .default_size(260.0)
            .show(ui, |ui| {
                // Scrolls, so the IoU table and mIoU stay reachable in small windows.
                egui::ScrollArea::vertical()
                    .id_salt("labels scroll")
                    .show(ui, |ui| self.labels_panel(ui))
            });
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.view_3d(ui));
        // pipeline panels: the tour pipeline window; its results open as layers
        for event in self.pipeline.show(&ctx) {
            let PipelineEvent::OpenLayer(path) = event;
            let source = LoadSource::Path(path);
            let old: Vec<LayerId> = self
                .layers
                .iter()
                .filter(|l| l.source == source)
                .map(|l| l.id)
                .collect();
            old.into_iter().for_each(|id| self.remove_layer(id));
            self.open(source, &ctx);
        }
        if self.is_loading() || self.dialog.is_some() {
            ctx.request_repaint_after(std::time::Duration::from_millis(100));
        }
    }

    fn menu_bar(&mut self, ui: &mut egui::Ui) {
        let ctx = ui.ctx().clone();
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("File", |ui| {
                if ui.button("Open PLY...").clicked() {
                    self.open_dialog(false);
                    ui.close();
                }
                if ui.button("Open COLMAP model folder...").clicked() {
                    self.open_dialog(true);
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
                    ctx.send_viewport_cmd(egui::ViewportCommand::Close);
                }
            });
            ui.menu_button("Tour", |ui| self.pipeline.menu(ui)); // pipeline panels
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
        });
        self.camera.mode = self.settings.navigation;
    }

    fn layers_panel(&mut self, ui: &mut egui::Ui) {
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
                egui::ComboBox::from_id_salt(("colour", layer.id.0))
                    .selected_text(layer.color_mode.name())
                    .show_ui(ui, |ui| {
                        for m in modes {
                            ui.selectable_value(&mut layer.color_mode, m, m.name());
                        }
                    });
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
            let mut clear = false;
            for m in &self.messages {
                ui.colored_label(Color32::from_rgb(230, 90, 80), m);
            }
            if ui.small_button("dismiss").clicked() {
                clear = true;
            }
            if clear {
                self.messages.clear();
            }
        }
    }

    fn labels_panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("Labels");
        let Some(layer) = self.selected_layer() else {
            ui.label("Select a layer.");
            return;
        };
        ui.label(RichText::new(&layer.name).weak());
        egui::Grid::new("palette")
            .striped(true)
            .num_columns(4)
            .show(ui, |ui| {
                ui.label("");
                ui.label("label");
                ui.label("predicted");
                ui.label("truth");
                ui.end_row();
                for l in self.table.labels() {
                    let (rect, _) = ui.allocate_exact_size(Vec2::splat(14.0), Sense::hover());
                    ui.painter().rect_filled(rect, 2.0, color32(l.color));
                    ui.label(&l.name);
                    ui.label(thousands(
                        layer.counts.0.get(l.id as usize).copied().unwrap_or(0),
                    ));
                    ui.label(if layer.ground_truth.is_some() {
                        thousands(layer.counts.1.get(l.id as usize).copied().unwrap_or(0))
                    } else {
                        "-".into()
                    });
                    ui.end_row();
                }
            });
        ui.separator();
        ui.heading("IoU");
        match &layer.iou {
            None => {
                ui.label("Needs a prediction and a ground truth on this layer.");
            }
            Some(iou) => {
                ui.label(
                    RichText::new("prediction vs ground truth, per class TP / (TP + FP + FN)")
                        .small(),
                );
                egui::Grid::new("iou")
                    .striped(true)
                    .num_columns(3)
                    .show(ui, |ui| {
                        for l in self.table.labels().iter().filter(|l| l.id != 0) {
                            let v = iou.get(l.id as usize).copied().flatten();
                            let (rect, _) =
                                ui.allocate_exact_size(Vec2::splat(12.0), Sense::hover());
                            ui.painter().rect_filled(rect, 2.0, color32(l.color));
                            ui.label(&l.name);
                            match v {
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
                match crate::demo::mean_iou(iou) {
                    Some(m) => ui.label(RichText::new(format!("mIoU {:.1} %", 100.0 * m)).strong()),
                    None => ui.label("mIoU -"),
                };
            }
        }
    }

    fn handle_camera_input(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: egui::Rect,
    ) -> bool {
        let before = self.camera;
        let size = GVec2::new(rect.width(), rect.height());
        let (drag, scroll, pointer, dt, keys) = ui.input(|i| {
            let keys = [
                egui::Key::W,
                egui::Key::S,
                egui::Key::A,
                egui::Key::D,
                egui::Key::Q,
                egui::Key::E,
            ]
            .map(|k| i.key_down(k));
            (
                i.pointer.delta(),
                i.smooth_scroll_delta.y,
                i.pointer.hover_pos(),
                i.stable_dt.min(0.1),
                keys,
            )
        });
        if response.dragged_by(egui::PointerButton::Primary) && !ui.input(|i| i.modifiers.shift) {
            self.camera.rotate(drag.x, drag.y);
        } else if response.dragged_by(egui::PointerButton::Secondary)
            || response.dragged_by(egui::PointerButton::Middle)
            || response.dragged_by(egui::PointerButton::Primary)
        {
            self.camera.pan(drag.x, drag.y, size.y);
        }
        if response.hovered() && scroll != 0.0 {
            if let Some(p) = pointer {
                let cursor = GVec2::new(p.x - rect.left(), p.y - rect.top());
                self.camera.zoom_at((-scroll * 0.002).exp(), cursor, size);
            }
        }
        if response.has_focus() || response.hovered() {
            let [w, s, a, d, q, e] = keys;
            let axis = |p: bool, n: bool| (p as i32 - n as i32) as f32;
            let (f, r, u) = (axis(w, s), axis(d, a), axis(e, q));
            if (f, r, u) != (0.0, 0.0, 0.0) && self.camera.mode == NavigationMode::Fly {
                self.camera.fly(f, r, u, dt);
            }
            if ui.input(|i| i.key_pressed(egui::Key::F)) {
                self.fit(size.x / size.y.max(1.0));
            }
            if ui.input(|i| i.key_pressed(egui::Key::R)) {
                self.camera.reset();
            }
        }
        self.camera != before
    }

    fn view_3d(&mut self, ui: &mut egui::Ui) {
        let rect = ui.available_rect_before_wrap();
        let response = ui.allocate_rect(rect, Sense::click_and_drag());
        if response.clicked() {
            response.request_focus();
        }
        let now = ui.input(|i| i.time);
        if self.handle_camera_input(ui, &response, rect) {
            self.moving_until = now + MOTION_SECONDS;
        }
        let moving = now < self.moving_until;
        if moving {
            ui.ctx().request_repaint();
        }
        let ppp = ui.ctx().pixels_per_point();
        let size_px = [
            (rect.width() * ppp).round().max(1.0) as u32,
            (rect.height() * ppp).round().max(1.0) as u32,
        ];
        let bounds = self.scene_bounds();
        let view = self.camera.view(size_px[0], size_px[1], bounds);
        let point_size = self.settings.point_size * ppp;
        let max_points = moving.then_some(self.settings.motion_points);
        let layers: Vec<(LayerId, DrawSettings)> = self
            .layers
            .iter()
            .filter(|l| l.visible)
            .map(|l| {
                (
                    l.id,
                    DrawSettings {
                        color_mode: l.color_mode,
                        point_size,
                        max_points,
                    },
                )
            })
            .collect();
        let line_layers = if self.settings.show_cameras {
            self.layers
                .iter()
                .filter(|l| l.visible && l.reconstruction.is_some())
                .map(|l| l.id)
                .collect()
        } else {
            Vec::new()
        };
        let callback = ViewCallback {
            view_id: ViewId(0),
            view_proj: view.view_proj(),
            size_px,
            layers,
            line_layers,
            palette: Palette::from_table(&self.table, &[]),
            background: [0.06, 0.06, 0.08, 1.0],
        };
        ui.painter()
            .add(egui_wgpu::Callback::new_paint_callback(rect, callback));
        if self.layers.is_empty() {
            ui.painter().text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                if self.is_loading() {
                    "Loading..."
                } else {
                    "Open a PLY file (File > Open or drag and drop)"
                },
                egui::FontId::proportional(18.0),
                Color32::GRAY,
            );
        }
        self.update_hover(ui, &response, rect, &view, point_size, moving);
        // pipeline panels: a click (no drag) on a point shows its vote provenance
        if let Some((source, index)) =
            self.hover
                .as_ref()
                .filter(|_| response.clicked())
                .and_then(|h| {
                    let layer = self.layers.iter().find(|l| l.id == h.layer)?;
                    Some((layer.source.clone(), h.pick.index))
                })
        {
            self.pipeline.point_clicked(&source, index);
        }
        if let Some(h) = self.hover.clone() {
            response.on_hover_ui_at_pointer(|ui| self.hover_tooltip(ui, &h));
        }
    }

    fn update_hover(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        rect: egui::Rect,
        view: &CameraView,
        point_size: f32,
        moving: bool,
    ) {
        let Some(pos) = response
            .hover_pos()
            .filter(|_| !moving && !response.dragged())
        else {
            self.hover = None;
            self.last_hover_query = None;
            return;
        };
        let ppp = ui.ctx().pixels_per_point();
        let cursor = GVec2::new((pos.x - rect.left()) * ppp, (pos.y - rect.top()) * ppp);
        let key = (cursor, view.view_proj());
        if self.last_hover_query == Some(key) {
            return;
        }
        self.last_hover_query = Some(key);
        self.hover = self
            .layers
            .iter()
            .filter(|l| l.visible)
            .filter_map(|l| {
                pick_point(&l.cloud.positions, view, cursor, point_size, |_| true).map(|p| {
                    HoverInfo {
                        layer: l.id,
                        pick: p,
                    }
                })
            })
            .min_by(|a, b| a.pick.depth.total_cmp(&b.pick.depth));
    }

    fn hover_tooltip(&self, ui: &mut egui::Ui, h: &HoverInfo) {
        let Some(layer) = self.layers.iter().find(|l| l.id == h.layer) else {
            return;
        };
        let i = h.pick.index;
        let p = layer.cloud.positions[i];
        let c = layer.cloud.colors.get(i).copied().unwrap_or([0; 3]);
        ui.label(RichText::new(format!("{} - point {}", layer.name, i)).strong());
        if let Some(id) = layer.cloud.point_ids.as_ref().and_then(|ids| ids.get(i)) {
            ui.label(format!("point3D id {}", id.0));
        }
        ui.label(format!("xyz {:.3}, {:.3}, {:.3}", p[0], p[1], p[2]));
        ui.horizontal(|ui| {
            let (rect, _) = ui.allocate_exact_size(Vec2::splat(12.0), Sense::hover());
            ui.painter().rect_filled(rect, 2.0, color32(c));
            ui.label(format!("rgb {} {} {}", c[0], c[1], c[2]));
        });
        if let Some(l) = layer.cloud.labels.as_ref().and_then(|v| v.get(i)) {
            ui.label(format!("predicted: {}", self.table.name(*l)));
        }
        if let Some(l) = layer.ground_truth.as_ref().and_then(|v| v.get(i)) {
            ui.label(format!("ground truth: {}", self.table.name(*l)));
        }
    }
}

fn thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(' ');
        }
        out.push(ch);
    }
    out
}

impl eframe::App for TourlabelApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.show(ui);
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        eframe::set_value(storage, SETTINGS_KEY, &self.settings);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(1234567), "1 234 567");
        assert_eq!(thousands(100), "100");
    }

    #[test]
    fn label_counts_ignore_unknown_ids() {
        assert_eq!(label_counts(Some(&[0, 2, 2, 9]), 3), vec![1, 0, 2, 0]);
    }
}
