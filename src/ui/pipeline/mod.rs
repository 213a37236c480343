//! The tour pipeline window: tabs Tour (steps, cue timeline, keywords, frames, label mapping),
//! Segmentation (run a segmenter, page through masks) and Methods (run the paper's methods, show
//! vote provenance). All work runs on background threads with progress and cancel.

mod colmap_backend;
mod images;
mod methods;
mod segmentation;
mod tour;

use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, Sender, TryRecvError};

use egui::{Color32, RichText};

use super::file_dialog::{DialogRequest, FileDialogs, PickKind};
use super::loader::LoadSource;
use crate::keywords::KeywordsFile;
use crate::labels::{LabelId, LabelTable};
use crate::progress::Progress;
use crate::subtitles::Cue;
use crate::tour::Tour;
use crate::video::FramesIndex;

pub use images::ImageCache;
pub use methods::{MethodsTab, PointProvenance};
pub use segmentation::{SegmentationTab, SegmenterPick};
pub use tour::TourTab;

/// What the panel asks the app to do.
#[derive(Debug, Clone, PartialEq)]
pub enum PipelineEvent {
    /// Open (or re-open, replacing a layer of the same path) a result cloud.
    OpenLayer(PathBuf),
}

/// The panel's tabs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PipelineTab {
    Tour,
    Segmentation,
    Methods,
}

/// An open tour and what its steps wrote so far (each part absent until its step ran).
pub struct TourData {
    pub tour: Tour,
    pub table: LabelTable,
    pub frames: Option<FramesIndex>,
    pub cues: Vec<Cue>,
    pub keywords: Option<KeywordsFile>,
}

impl TourData {
    /// Open `dir` and read what is there.
    pub fn load(dir: &Path) -> Result<TourData, crate::tour::TourError> {
        let tour = Tour::open(dir)?;
        let (table, _) = tour.label_table()?;
        let frames = tour.load_frames().ok();
        let cues = tour.load_cues().unwrap_or_default();
        let keywords = if tour.keywords_json().is_file() {
            tour.load_keywords().ok()
        } else {
            None
        };
        Ok(TourData {
            tour,
            table,
            frames,
            cues,
            keywords,
        })
    }

    /// Absolute paths of the frames, in frame order.
    pub fn frame_paths(&self) -> Vec<PathBuf> {
        let dir = self.tour.frames_dir();
        self.frames
            .iter()
            .flat_map(|f| f.frames.iter())
            .map(|f| dir.join(&f.file))
            .collect()
    }
}

/// What a finished piece of background work hands back.
pub enum JobDone {
    /// A tour step ran (or was up to date): reload the tour.
    TourStep(String),
    /// Masks were written into masks/<folder>/.
    Segmented { folder: String, segmented: usize },
    /// A method finished.
    Method(Box<methods::MethodDone>),
    /// The dense step made (or found up to date) this dense cloud.
    Dense { ply: PathBuf, note: String },
    /// pycolmap was set up: the backend the tour's reconstruction now resolves to.
    Backend(colmap_backend::FoundBackend),
}

/// Background work with progress and cancel; it may report several results before it ends.
pub struct Job {
    pub what: String,
    pub progress: Progress,
    rx: Receiver<Result<JobDone, String>>,
}

impl Job {
    /// Run `work` on a new thread; it reports through the sender; errors end the job.
    pub fn start(
        what: impl Into<String>,
        ctx: &egui::Context,
        work: impl FnOnce(&Progress, &Sender<Result<JobDone, String>>) -> anyhow::Result<()>
            + Send
            + 'static,
    ) -> Job {
        let progress = Progress::new();
        let (tx, rx) = channel();
        let (p, ctx) = (progress.clone(), ctx.clone());
        std::thread::spawn(move || {
            if let Err(e) = work(&p, &tx) {
                let _ = tx.send(Err(format!("{e:#}")));
            }
            ctx.request_repaint();
        });
        Job {
            what: what.into(),
            progress,
            rx,
        }
    }
}

/// What a pipeline message says: a step done, a failure, or a note.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MessageKind {
    Done,
    Failed,
    Note,
}

impl MessageKind {
    fn colour(self) -> Color32 {
        match self {
            MessageKind::Done => Color32::from_rgb(110, 200, 120),
            MessageKind::Failed => Color32::from_rgb(235, 95, 95),
            MessageKind::Note => Color32::from_rgb(230, 150, 80),
        }
    }
}

/// Which file dialog is open.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dialog {
    OpenTour,
    NewTourInput { folder: bool },
    NewTourOut,
    SegmentPath,
}

/// The pipeline window's state.
pub struct PipelinePanel {
    pub open: bool,
    pub tab: PipelineTab,
    pub data: Option<TourData>,
    pub job: Option<Job>,
    /// Errors and notes, newest last.
    pub messages: Vec<String>,
    /// What the newest message is (its colour: done green, failed red, a note orange).
    pub last_message: MessageKind,
    pub tour_tab: TourTab,
    pub segmentation: SegmentationTab,
    pub methods: MethodsTab,
    pub images: ImageCache,
    events: Vec<PipelineEvent>,
    /// The file dialog (system or the in-app path field) and what it was opened for.
    pub dialogs: FileDialogs<Dialog>,
    new_tour_input: Option<PathBuf>,
}

impl Default for PipelinePanel {
    fn default() -> Self {
        PipelinePanel {
            open: false,
            tab: PipelineTab::Tour,
            data: None,
            job: None,
            messages: Vec::new(),
            last_message: MessageKind::Note,
            tour_tab: TourTab::default(),
            segmentation: SegmentationTab::default(),
            methods: MethodsTab::default(),
            images: ImageCache::default(),
            events: Vec::new(),
            dialogs: FileDialogs::default(),
            new_tour_input: None,
        }
    }
}

/// Whether `path` is a tour folder (has tour.toml).
pub fn is_tour_dir(path: &Path) -> bool {
    path.join("tour.toml").is_file()
}

/// The clouds a tour folder holds, in layer order: the reconstruction of the original frames
/// (`colmap/original`, with the ground truth painted on it in its sidecar), each method's result
/// (`results/<method>/<method>.ply`, by method name) and labelled PLYs in `labels/`.
pub fn tour_layer_paths(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let original = dir.join("colmap").join("original");
    if original.is_dir() && crate::io::colmap::find_model_dir(&original).is_ok() {
        out.push(original);
    }
    // Every dense cloud the dense step made (dense/<source>/dense.ply).
    let mut dense: Vec<PathBuf> = std::fs::read_dir(dir.join("dense"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path().join(crate::dense::DENSE_PLY))
        .filter(|p| p.is_file())
        .collect();
    dense.sort();
    out.extend(dense);
    let plys_in = |folder: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(folder)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ply")))
            .collect();
        v.sort();
        v
    };
    let mut methods: Vec<PathBuf> = std::fs::read_dir(dir.join("results"))
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    methods.sort();
    for m in methods {
        let own = m.join(format!(
            "{}.ply",
            m.file_name().unwrap_or_default().to_string_lossy()
        ));
        if own.is_file() {
            out.push(own);
        } else {
            out.extend(plys_in(&m));
        }
    }
    out.extend(plys_in(&dir.join("labels")));
    out
}

impl PipelinePanel {
    /// Open a tour folder in the panel (and show the panel).
    pub fn open_tour(&mut self, dir: &Path) {
        match TourData::load(dir) {
            Ok(data) => {
                self.tour_tab = TourTab::default();
                self.segmentation.tour_changed(&data);
                self.methods = MethodsTab::default();
                match crate::methods::steps::tour_backproject_settings(&data.tour) {
                    Ok(s) => self.methods.backproject = s,
                    Err(e) => self.fail(e.to_string()),
                }
                self.images.clear();
                self.data = Some(data);
                self.open = true;
                // Its clouds open as layers in the viewer: the reconstruction to paint and every
                // method's result (the app replaces a layer of the same path).
                let clouds = tour_layer_paths(dir);
                if clouds.is_empty() {
                    self.note(format!(
                        "{}: no reconstruction or result yet; run the steps below to make them",
                        dir.display()
                    ));
                }
                self.events
                    .extend(clouds.into_iter().map(PipelineEvent::OpenLayer));
            }
            Err(e) => self.fail(e.to_string()),
        }
    }

    /// Re-read the open tour after a step wrote something.
    pub fn reload(&mut self) {
        let Some(dir) = self.data.as_ref().map(|d| d.tour.dir().to_path_buf()) else {
            return;
        };
        match TourData::load(&dir) {
            Ok(data) => {
                self.segmentation.tour_changed(&data);
                self.data = Some(data);
            }
            Err(e) => self.fail(e.to_string()),
        }
    }

    /// True while background work runs.
    pub fn is_busy(&self) -> bool {
        self.job.is_some()
    }

    /// Colour of a final label as egui wants it.
    pub fn label_color(table: &LabelTable, id: LabelId) -> Color32 {
        let c = table.color(id);
        Color32::from_rgb(c[0], c[1], c[2])
    }

    /// The entries of the app's "Tour" menu.
    pub fn menu(&mut self, ui: &mut egui::Ui) {
        if ui.button("Open tour folder...").clicked() {
            self.pick(Dialog::OpenTour, "Open a tour folder (with tour.toml)");
            ui.close();
        }
        if ui.button("New tour from video...").clicked() {
            self.pick(
                Dialog::NewTourInput { folder: false },
                "Pick the tour video",
            );
            ui.close();
        }
        if ui.button("New tour from frames folder...").clicked() {
            self.pick(
                Dialog::NewTourInput { folder: true },
                "Pick the frames folder",
            );
            ui.close();
        }
        if ui
            .add_enabled(
                self.data.is_some(),
                egui::Button::new("Show pipeline panel"),
            )
            .clicked()
        {
            self.open = true;
            ui.close();
        }
    }

    fn pick(&mut self, dialog: Dialog, title: &'static str) {
        let request = match dialog {
            Dialog::NewTourInput { folder: false } => DialogRequest::new(title, PickKind::File)
                .filter("videos", &["mp4", "mkv", "mov", "webm", "avi"]),
            Dialog::SegmentPath => DialogRequest::new(title, PickKind::File),
            _ => DialogRequest::new(title, PickKind::Folder),
        };
        self.dialogs.open(dialog, request);
    }

    /// Ask for a path for the segmentation tab (model file or folder).
    pub(crate) fn pick_segment_path(&mut self, folder: bool, title: &'static str) {
        if folder {
            self.dialogs.open(
                Dialog::SegmentPath,
                DialogRequest::new(title, PickKind::Folder),
            );
        } else {
            self.pick(Dialog::SegmentPath, title);
        }
    }

    fn poll_dialog(&mut self, ctx: &egui::Context) {
        let Some((dialog, paths)) = self.dialogs.show(ctx) else {
            return;
        };
        let Some(path) = paths.into_iter().next() else {
            return;
        };
        match dialog {
            Dialog::OpenTour => self.open_tour(&path),
            Dialog::NewTourInput { .. } => {
                self.new_tour_input = Some(path);
                self.pick(Dialog::NewTourOut, "Pick an empty folder for the new tour");
            }
            Dialog::NewTourOut => {
                if let Some(input) = self.new_tour_input.take() {
                    match Tour::create(&input, &path) {
                        Ok(t) => self.open_tour(t.dir()),
                        Err(e) => self.fail(e.to_string()),
                    }
                }
            }
            Dialog::SegmentPath => self.segmentation.path_picked(path),
        }
    }

    fn poll_job(&mut self) {
        let Some(job) = &self.job else {
            return;
        };
        let mut finished = false;
        let mut done = Vec::new();
        loop {
            match job.rx.try_recv() {
                Ok(Ok(d)) => done.push(d),
                Ok(Err(e)) => {
                    if !job.progress.is_cancelled() {
                        self.messages.push(format!("{}: {e}", job.what));
                        self.last_message = MessageKind::Failed;
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    finished = true;
                    break;
                }
            }
        }
        if finished {
            if job.progress.is_cancelled() {
                let text = format!("{}: cancelled", job.what);
                self.note(text);
            }
            self.job = None;
        }
        for d in done {
            match d {
                JobDone::TourStep(note) => {
                    self.done(note);
                    self.reload();
                    self.tour_tab.table_edit = None;
                }
                JobDone::Segmented { folder, segmented } => {
                    self.done(format!("{folder}: {segmented} frames segmented"));
                    self.reload();
                    self.segmentation.view_folder(folder, self.data.as_ref());
                }
                JobDone::Method(m) => {
                    self.events.push(PipelineEvent::OpenLayer(m.ply.clone()));
                    self.methods.finished(*m);
                }
                JobDone::Dense { ply, note } => {
                    self.done(note);
                    self.events.push(PipelineEvent::OpenLayer(ply));
                }
                JobDone::Backend(found) => {
                    self.done(format!(
                        "COLMAP backend: {}",
                        found.description.as_deref().unwrap_or("none")
                    ));
                    self.methods.backend.set(found);
                }
            }
        }
    }

    /// A message saying a step is done (green).
    pub(crate) fn done(&mut self, text: String) {
        self.messages.push(text);
        self.last_message = MessageKind::Done;
    }

    /// A message saying something failed (red).
    pub(crate) fn fail(&mut self, text: String) {
        self.messages.push(text);
        self.last_message = MessageKind::Failed;
    }

    /// A note or warning (orange).
    pub(crate) fn note(&mut self, text: String) {
        self.messages.push(text);
        self.last_message = MessageKind::Note;
    }

    /// Start background work unless some is running.
    pub(crate) fn start_job(
        &mut self,
        ctx: &egui::Context,
        what: impl Into<String>,
        work: impl FnOnce(&Progress, &Sender<Result<JobDone, String>>) -> anyhow::Result<()>
            + Send
            + 'static,
    ) {
        if self.job.is_none() {
            self.job = Some(Job::start(what, ctx, work));
        }
    }

    /// A primary click on point `point_index` of the layer loaded from `layer_source`: when the
    /// layer is a back-projection result of this panel, show that point's vote provenance.
    pub fn point_clicked(&mut self, layer_source: &LoadSource, point_index: usize) {
        if self.methods.point_clicked(layer_source, point_index) {
            self.open = true;
            self.tab = PipelineTab::Methods;
        }
    }

    /// Show the window (when open); returns what the app should do.
    pub fn show(&mut self, ctx: &egui::Context) -> Vec<PipelineEvent> {
        self.poll_dialog(ctx);
        self.poll_job();
        self.images.poll(ctx);
        self.methods.poll(ctx);
        if self.job.is_some() || self.dialogs.is_open() || self.images.is_loading() {
            ctx.request_repaint_after(std::time::Duration::from_millis(100));
        }
        let mut open = self.open;
        egui::Window::new("Tour pipeline")
            .open(&mut open)
            .default_pos([260.0, 40.0])
            .default_size([760.0, 600.0])
            .resizable(true)
            .vscroll(false)
            .show(ctx, |ui| self.window_contents(ui));
        self.open = open;
        std::mem::take(&mut self.events)
    }

    fn window_contents(&mut self, ui: &mut egui::Ui) {
        let title = match &self.data {
            Some(d) => d.tour.dir().display().to_string(),
            None => "no tour open (Tour > Open tour folder...)".into(),
        };
        ui.label(RichText::new(title).weak());
        ui.horizontal(|ui| {
            ui.selectable_value(&mut self.tab, PipelineTab::Tour, "Tour");
            ui.selectable_value(&mut self.tab, PipelineTab::Segmentation, "Segmentation");
            ui.selectable_value(&mut self.tab, PipelineTab::Methods, "Methods");
        });
        self.job_row(ui);
        if !self.messages.is_empty() {
            let mut clear = false;
            ui.horizontal_wrapped(|ui| {
                if let Some(m) = self.messages.last() {
                    ui.colored_label(self.last_message.colour(), m);
                }
                if ui.small_button("dismiss").clicked() {
                    clear = true;
                }
            });
            if clear {
                self.messages.clear();
            }
        }
        ui.separator();
        if self.data.is_none() {
            ui.label("Open a tour folder (Tour > Open tour folder..., drag and drop, or `tourlabel view TOUR`).");
            return;
        }
        egui::ScrollArea::vertical()
            .id_salt("pipeline scroll")
            .auto_shrink([false, false])
            .show(ui, |ui| match self.tab {
                PipelineTab::Tour => tour::show(self, ui),
                PipelineTab::Segmentation => segmentation::show(self, ui),
                PipelineTab::Methods => methods::show(self, ui),
            });
    }

    fn job_row(&mut self, ui: &mut egui::Ui) {
        let Some(job) = &self.job else {
            return;
        };
        ui.horizontal(|ui| {
            ui.label(RichText::new(&job.what).strong());
            ui.add(
                egui::ProgressBar::new(job.progress.fraction() as f32)
                    .desired_width(180.0)
                    .show_percentage(),
            );
            if ui.button("Cancel").clicked() {
                job.progress.cancel();
            }
        });
        ui.label(RichText::new(job.progress.stage_text()).small());
    }
}

/// A small coloured chip with a label (text black or white for contrast), sized to its text
/// wherever it is placed (grid cells do not stretch it).
pub fn chip(ui: &mut egui::Ui, text: impl Into<String>, fill: Color32) -> egui::Response {
    let text = text.into();
    let [r, g, b, _] = fill.to_array();
    let light = 0.299 * r as f32 + 0.587 * g as f32 + 0.114 * b as f32 > 140.0;
    let fg = if light {
        Color32::BLACK
    } else {
        Color32::WHITE
    };
    let font = egui::TextStyle::Small.resolve(ui.style());
    let galley = ui.painter().layout_no_wrap(text.clone(), font, fg);
    let margin = egui::vec2(4.0, 1.0);
    let (rect, response) =
        ui.allocate_exact_size(galley.size() + 2.0 * margin, egui::Sense::hover());
    if ui.is_rect_visible(rect) {
        ui.painter().rect_filled(rect, 4.0, fill);
        ui.painter().galley(rect.min + margin, galley, fg);
    }
    response.widget_info(|| egui::WidgetInfo::labeled(egui::Role::Label, true, &text));
    response
}
