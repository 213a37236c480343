//! The Methods tab: pick the paper's methods (csail-colmap, csail-bp, ovseg-colmap, ovseg-bp),
//! run them in the background (per-stage progress, cancel); each result opens as a layer. For
//! back-projection results the votes stay in memory: clicking a point lists its observations
//! (image, pixel, label) with a crop of the image around the pixel.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver};
use std::sync::Arc;

use egui::{Color32, RichText};

use super::colmap_backend::{BackendAction, BackendRow, FoundBackend};
use super::{chip, JobDone, PipelinePanel};
use crate::backproject::{BackprojectSettings, ObservationRecord, VoteMode};
use crate::classify::ColorClassifier;
use crate::dense::{dense_step, DenseSettings, DenseSource, DENSE_PLY};
use crate::labels::LabelId;
use crate::methods::steps::{
    method_reconstruction, run_method_with_provenance, tour_colmap_settings, BackprojectProvenance,
    FilterMode, RunOptions,
};
use crate::methods::{Approach, Method, MethodSummary, SegmenterRole};
use crate::reconstruct::OverlayPoses;
use crate::ui::loader::LoadSource;

/// Half the side of the crop around an observation's pixel (image pixels).
const CROP_HALF: i64 = 24;
/// Shown size of a crop (points).
const CROP_SHOWN: f32 = 96.0;
/// Observations with a crop (the list shows all).
const MAX_CROPS: usize = 48;

/// One finished method.
pub struct MethodDone {
    pub method: Method,
    /// results/<method>/<method>.ply
    pub ply: PathBuf,
    pub summary: MethodSummary,
    pub provenance: Option<Arc<BackprojectProvenance>>,
    /// "51 of 75 frames registered in 2 models" of the COLMAP run it used, and the warning
    /// under 90% (`None` for a tour made with its own model).
    pub reconstruction: Option<(String, Option<String>)>,
}

/// The vote provenance of the clicked point.
pub struct PointProvenance {
    pub method: String,
    pub point_index: usize,
    pub label: LabelId,
    /// (label, votes), most first.
    pub votes: Vec<(LabelId, u32)>,
    pub observations: Vec<ObservationRecord>,
    crops: Vec<Option<egui::TextureHandle>>,
    crop_rx: Option<Receiver<(usize, egui::ColorImage)>>,
}

impl PointProvenance {
    /// How many observations have their crop loaded.
    pub fn crops_loaded(&self) -> usize {
        self.crops.iter().filter(|c| c.is_some()).count()
    }
}

/// State of the Methods tab.
pub struct MethodsTab {
    /// Which of [`Method::ALL`] to run.
    pub selected: [bool; 4],
    pub filter: FilterMode,
    /// Vote settings (the tour's `[backproject]` table when a tour is opened).
    pub backproject: BackprojectSettings,
    /// Colour classifier of the "-colmap" methods (the paper's cosine by default, as the CLI).
    pub classifier: ColorClassifier,
    /// Camera poses of the "-colmap" methods' overlay reconstruction; `None` = tour.toml's
    /// `[settings.colmap] overlay_poses` (own by default).
    pub overlay_poses: Option<OverlayPoses>,
    /// Points the back-projection methods vote on: `None` = tour.toml's `[settings.dense]
    /// use_for_methods`, `Some(true)` the tour's dense cloud, `Some(false)` the sparse model.
    pub dense: Option<bool>,
    /// Folder names under masks/ and overlays/ of the two roles.
    pub csail_segmenter: String,
    pub ovseg_segmenter: String,
    pub results: Vec<MethodDone>,
    pub point: Option<PointProvenance>,
    /// The COLMAP backend the tour's reconstruction resolves to, with the pycolmap setup.
    pub backend: BackendRow,
}

impl Default for MethodsTab {
    fn default() -> Self {
        MethodsTab {
            selected: [false, true, false, false],
            filter: FilterMode::Frame,
            backproject: BackprojectSettings::default(),
            classifier: ColorClassifier::Cosine,
            overlay_poses: None,
            dense: None,
            csail_segmenter: SegmenterRole::Csail.dir_name().into(),
            ovseg_segmenter: SegmenterRole::Ovseg.dir_name().into(),
            results: Vec::new(),
            point: None,
            backend: BackendRow::default(),
        }
    }
}

fn same_file(a: &Path, b: &Path) -> bool {
    a == b
        || matches!(
            (std::fs::canonicalize(a), std::fs::canonicalize(b)),
            (Ok(x), Ok(y)) if x == y
        )
}

/// A crop of `image` around pixel `xy` (COLMAP convention: pixel centres at +0.5), padded with
/// black at the borders, the centre pixel's outline marked in red.
fn crop_around(image: &image::RgbImage, xy: [f64; 2]) -> egui::ColorImage {
    let side = (2 * CROP_HALF + 1) as usize;
    let (cx, cy) = (xy[0].floor() as i64, xy[1].floor() as i64);
    let mut rgb = vec![0u8; side * side * 3];
    for dy in -CROP_HALF..=CROP_HALF {
        for dx in -CROP_HALF..=CROP_HALF {
            let (x, y) = (cx + dx, cy + dy);
            let inside = x >= 0 && y >= 0 && x < image.width() as i64 && y < image.height() as i64;
            let ring = dx.abs().max(dy.abs()) == 2;
            let p = if ring {
                [255, 0, 0]
            } else if inside {
                image.get_pixel(x as u32, y as u32).0
            } else {
                [0, 0, 0]
            };
            let i = ((dy + CROP_HALF) as usize * side + (dx + CROP_HALF) as usize) * 3;
            rgb[i..i + 3].copy_from_slice(&p);
        }
    }
    egui::ColorImage::from_rgb([side, side], &rgb)
}

impl MethodsTab {
    pub(super) fn finished(&mut self, done: MethodDone) {
        self.results.retain(|r| r.method != done.method);
        self.results.push(done);
        self.results.sort_by_key(|r| r.method);
    }

    /// Explain point `point_index` of the layer from `source`; false when it is no
    /// back-projection result of this panel.
    pub(super) fn point_clicked(&mut self, source: &LoadSource, point_index: usize) -> bool {
        let LoadSource::Path(path) = source else {
            return false;
        };
        let Some((done, prov)) = self.results.iter().find_map(|r| {
            r.provenance
                .as_ref()
                .filter(|_| same_file(&r.ply, path))
                .map(|p| (r, p.clone()))
        }) else {
            return false;
        };
        let Some(observations) = prov.explain(point_index) else {
            return false;
        };
        let votes = prov
            .result
            .votes
            .get(point_index)
            .map(|v| {
                let mut v = v.votes.clone();
                v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
                v
            })
            .unwrap_or_default();
        let label = prov.result.labels.get(point_index).copied().unwrap_or(0);
        let (tx, rx) = channel();
        let jobs: Vec<(usize, String, [f64; 2])> = observations
            .iter()
            .enumerate()
            .take(MAX_CROPS)
            .filter_map(|(i, o)| o.xy.map(|xy| (i, o.image_name.clone(), xy)))
            .collect();
        let prov_for_thread = prov.clone();
        std::thread::spawn(move || {
            let mut decoded: HashMap<String, Option<image::RgbImage>> = HashMap::new();
            for (i, name, xy) in jobs {
                let img = decoded.entry(name.clone()).or_insert_with(|| {
                    prov_for_thread
                        .image_path(&name)
                        .and_then(|p| crate::segment::labelmap::read_frame(&p).ok())
                });
                if let Some(img) = img {
                    if tx.send((i, crop_around(img, xy))).is_err() {
                        return;
                    }
                }
            }
        });
        self.point = Some(PointProvenance {
            method: done.method.name().to_string(),
            point_index,
            label,
            votes,
            crops: vec![None; observations.len()],
            observations,
            crop_rx: Some(rx),
        });
        true
    }

    /// Turn finished crops into textures.
    pub(super) fn poll(&mut self, ctx: &egui::Context) {
        let Some(p) = &mut self.point else {
            return;
        };
        let Some(rx) = &p.crop_rx else {
            return;
        };
        let mut any = false;
        loop {
            match rx.try_recv() {
                Ok((i, img)) => {
                    any = true;
                    if let Some(slot) = p.crops.get_mut(i) {
                        *slot = Some(ctx.load_texture(
                            format!("observation crop {i}"),
                            img,
                            egui::TextureOptions::NEAREST,
                        ));
                    }
                }
                Err(std::sync::mpsc::TryRecvError::Empty) => {
                    ctx.request_repaint_after(std::time::Duration::from_millis(50));
                    break;
                }
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    p.crop_rx = None;
                    break;
                }
            }
        }
        if any {
            ctx.request_repaint();
        }
    }

    fn options(&self) -> RunOptions {
        RunOptions {
            segmenters: [
                (SegmenterRole::Csail, self.csail_segmenter.clone()),
                (SegmenterRole::Ovseg, self.ovseg_segmenter.clone()),
            ]
            .into_iter()
            .collect(),
            filter: self.filter,
            backproject: self.backproject.clone(),
            classifier: self.classifier,
            // replaced by the tour's [settings.colmap] settings on the worker thread
            colmap: Default::default(),
            dense: self.dense,
        }
    }
}

fn start_run(panel: &mut PipelinePanel, ctx: &egui::Context) {
    let Some(data) = &panel.data else {
        return;
    };
    let tour = data.tour.clone();
    let methods: Vec<Method> = Method::ALL
        .iter()
        .zip(panel.methods.selected)
        .filter(|(_, on)| *on)
        .map(|(m, _)| *m)
        .collect();
    if methods.is_empty() {
        panel.note("pick at least one method".into());
        return;
    }
    let mut options = panel.methods.options();
    let overlay_poses = panel.methods.overlay_poses;
    panel.start_job(ctx, "Methods", move |p, tx| {
        options.colmap = tour_colmap_settings(&tour)?;
        if let Some(poses) = overlay_poses {
            options.colmap.overlay_poses = poses;
        }
        for method in methods {
            p.check()?;
            match run_method_with_provenance(&tour, method, &options, p) {
                Ok(run) => {
                    let (ply, _, _) = crate::methods::result_paths(
                        &tour.results_dir().join(method.name()),
                        method.name(),
                    );
                    let _ = tx.send(Ok(JobDone::Method(Box::new(MethodDone {
                        method,
                        ply,
                        summary: run.summary,
                        provenance: run.provenance.map(Arc::new),
                        reconstruction: method_reconstruction(&tour, method, &options)
                            .map(|done| (done.sentence(), done.warning())),
                    }))));
                }
                Err(e) => {
                    let _ = tx.send(Err(format!("{}: {e}", method.name())));
                }
            }
        }
        Ok(())
    });
}

/// The dense step as a background job; its cloud opens as a layer.
fn start_dense(panel: &mut PipelinePanel, ctx: &egui::Context) {
    let Some(data) = &panel.data else {
        return;
    };
    let tour = data.tour.clone();
    panel.start_job(ctx, "Dense cloud", move |p, tx| {
        let settings = DenseSettings::of_tour(&tour)?;
        let source = DenseSource::of_tour(&tour)?;
        let (outcome, summary) = dense_step(&tour, &source, &settings, p)?;
        let how = match outcome {
            crate::tour::StepOutcome::Ran => "made",
            crate::tour::StepOutcome::Skipped => "up to date",
        };
        let _ = tx.send(Ok(JobDone::Dense {
            ply: source.dir(&tour).join(DENSE_PLY),
            note: format!(
                "dense {}: {how}, {} points from {} frames ({:.1} s)",
                source.name(),
                summary.points,
                summary.frames,
                summary.fusion_seconds + summary.tracks_seconds
            ),
        }));
        Ok(())
    });
}

/// `tourlabel setup pycolmap` as a background job; the row then shows the backend found.
fn start_pycolmap_setup(panel: &mut PipelinePanel, ctx: &egui::Context) {
    let settings = panel
        .data
        .as_ref()
        .and_then(|d| tour_colmap_settings(&d.tour).ok())
        .unwrap_or_default();
    panel.start_job(ctx, "Setting up pycolmap", move |p, tx| {
        let venv = crate::reconstruct::pycolmap::default_venv()
            .ok_or(crate::reconstruct::pycolmap::SetupError::NoCacheDir)?;
        p.stage(format!(
            "installing pycolmap {} from PyPI into {} (a minute or two; cannot be cancelled)",
            crate::reconstruct::pycolmap::PYCOLMAP_VERSION,
            venv.display()
        ));
        crate::reconstruct::pycolmap::setup(Path::new("python3"), &venv)?;
        let _ = tx.send(Ok(JobDone::Backend(FoundBackend::resolve(&settings))));
        Ok(())
    });
}

pub(super) fn show(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let ctx = ui.ctx().clone();
    let busy = panel.is_busy();
    if let Some(data) = &panel.data {
        let settings = tour_colmap_settings(&data.tour).unwrap_or_default();
        panel.methods.backend.ensure_for(data.tour.dir(), settings);
    }
    if panel.methods.backend.show(ui, busy) == BackendAction::SetUpPycolmap {
        start_pycolmap_setup(panel, &ctx);
    }
    if panel.methods.backend.is_finding() {
        ctx.request_repaint_after(std::time::Duration::from_millis(100));
    }
    let m = &mut panel.methods;
    ui.horizontal_wrapped(|ui| {
        ui.label("Methods:");
        for (i, method) in Method::ALL.iter().enumerate() {
            let hint = match method.approach {
                Approach::Backprojection => {
                    "back-project the masks onto the COLMAP model of the frames"
                }
                Approach::ColmapOnOverlays => {
                    "COLMAP on the overlay frames, then classify point colours"
                }
            };
            ui.checkbox(&mut m.selected[i], method.name())
                .on_hover_text(hint);
        }
    });
    ui.horizontal_wrapped(|ui| {
        ui.label("subtitle filter:");
        ui.radio_value(&mut m.filter, FilterMode::Frame, "frame");
        ui.radio_value(&mut m.filter, FilterMode::Video, "video");
        ui.radio_value(&mut m.filter, FilterMode::None, "none");
        ui.add(
            egui::DragValue::new(&mut m.backproject.min_votes)
                .range(1..=100)
                .prefix("min votes "),
        );
        ui.checkbox(&mut m.backproject.count_unlabeled, "unlabeled pixels vote");
    });
    ui.horizontal_wrapped(|ui| {
        let b = &mut m.backproject;
        ui.label("vote:");
        ui.radio_value(&mut b.vote, VoteMode::Probability, "probability")
            .on_hover_text("each observation adds the label probabilities at its keypoint");
        ui.radio_value(&mut b.vote, VoteMode::Argmax, "argmax (paper)")
            .on_hover_text("one vote for the label map's pixel");
        ui.add_enabled(
            b.vote == VoteMode::Probability,
            egui::DragValue::new(&mut b.unlabeled_weight)
                .range(0.0..=2.0)
                .speed(0.01)
                .prefix("unlabeled weight "),
        );
        ui.add_enabled(
            b.vote == VoteMode::Probability,
            egui::DragValue::new(&mut b.min_score)
                .range(0.0..=1.0)
                .speed(0.01)
                .prefix("min score "),
        );
        ui.add(
            egui::DragValue::new(&mut b.smoothing.neighbours)
                .range(0..=64)
                .prefix("smooth over ")
                .suffix(" neighbours"),
        );
        ui.add_enabled(
            b.smoothing.neighbours > 0,
            egui::DragValue::new(&mut b.smoothing.weight)
                .range(0.0..=1.0)
                .speed(0.01)
                .prefix("weight "),
        );
        if ui
            .button("paper rules")
            .on_hover_text("argmax votes, no smoothing")
            .clicked()
        {
            *b = BackprojectSettings::paper();
        }
        if ui
            .button("defaults")
            .on_hover_text("the built-in defaults, chosen on the real ScanNet benchmark")
            .clicked()
        {
            *b = BackprojectSettings::default();
        }
    });
    ui.horizontal_wrapped(|ui| {
        ui.label("colour classifier (-colmap):");
        ui.radio_value(&mut m.classifier, ColorClassifier::Cosine, "cosine (paper)");
        ui.radio_value(&mut m.classifier, ColorClassifier::lab(), "CIELAB");
    });
    ui.horizontal_wrapped(|ui| {
        ui.label("overlay poses (-colmap):").on_hover_text(
            "where the overlay frames' reconstruction takes its cameras from: its own mapping \
             (the paper's), or the original frames' model (triangulation only: much faster)",
        );
        ui.radio_value(&mut m.overlay_poses, None, "as tour.toml");
        ui.radio_value(
            &mut m.overlay_poses,
            Some(OverlayPoses::Own),
            "own mapping (paper)",
        );
        ui.radio_value(
            &mut m.overlay_poses,
            Some(OverlayPoses::Original),
            "original frames' poses",
        );
    });
    let mut make_dense = false;
    ui.horizontal_wrapped(|ui| {
        ui.label("points (-bp):").on_hover_text(
            "the points the back-projection methods vote on: the sparse model's, or the dense \
             cloud (posed RGB-D tours: their sensor depth fused, made first when missing)",
        );
        ui.radio_value(&mut m.dense, None, "as tour.toml's [settings.dense]");
        ui.radio_value(&mut m.dense, Some(false), "sparse model");
        ui.radio_value(&mut m.dense, Some(true), "dense cloud");
        if ui
            .add_enabled(!busy, egui::Button::new("Make dense cloud"))
            .on_hover_text("tourlabel dense: fuse the frames' depth into TOUR/dense/rgbd/")
            .clicked()
        {
            make_dense = true;
        }
    });
    if make_dense {
        start_dense(panel, &ctx);
    }
    let m = &mut panel.methods;
    ui.horizontal(|ui| {
        ui.label("masks: csail role");
        ui.add(egui::TextEdit::singleline(&mut m.csail_segmenter).desired_width(110.0));
        ui.label("ovseg role");
        ui.add(egui::TextEdit::singleline(&mut m.ovseg_segmenter).desired_width(110.0));
    });
    if ui
        .add_enabled(!busy, egui::Button::new("Run methods"))
        .clicked()
    {
        start_run(panel, &ctx);
    }
    provenance(panel, ui);
    results(panel, ui);
}

fn results(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let Some(data) = &panel.data else {
        return;
    };
    let table = &data.table;
    let m = &mut panel.methods;
    let mut reopen = None;
    if !m.results.is_empty() {
        ui.separator();
        ui.label(RichText::new("Results").strong());
        for r in &m.results {
            ui.horizontal_wrapped(|ui| {
                let labelled: usize = r
                    .summary
                    .label_counts
                    .iter()
                    .filter(|(n, _)| n.as_str() != "unlabeled")
                    .map(|(_, n)| n)
                    .sum();
                ui.label(
                    RichText::new(format!(
                        "{}: {} points, {labelled} labelled",
                        r.method.name(),
                        r.summary.points
                    ))
                    .strong(),
                );
                for (name, n) in r.summary.label_counts.iter().filter(|(_, n)| **n > 0) {
                    let id = table.label_by_name(name).map_or(0, |l| l.id);
                    chip(
                        ui,
                        format!("{name} {n}"),
                        PipelinePanel::label_color(table, id),
                    );
                }
                if ui.small_button("show layer").clicked() {
                    reopen = Some(r.ply.clone());
                }
            });
            if let Some((sentence, warning)) = &r.reconstruction {
                ui.label(RichText::new(format!("reconstruction: {sentence}")).small());
                if let Some(w) = warning {
                    ui.colored_label(ui.visuals().warn_fg_color, RichText::new(w).small());
                }
            }
            if r.provenance.is_some() {
                ui.label(
                    RichText::new("click a point of this layer in the 3D view for its votes")
                        .small()
                        .weak(),
                );
            }
        }
    }
    if let Some(p) = reopen {
        panel.events.push(super::PipelineEvent::OpenLayer(p));
    }
}

fn provenance(panel: &PipelinePanel, ui: &mut egui::Ui) {
    let Some(data) = &panel.data else {
        return;
    };
    let table = &data.table;
    let Some(p) = &panel.methods.point else {
        return;
    };
    ui.separator();
    ui.horizontal_wrapped(|ui| {
        ui.label(RichText::new(format!("Point {} of {}:", p.point_index, p.method)).strong());
        chip(
            ui,
            table.name(p.label),
            PipelinePanel::label_color(table, p.label),
        );
        ui.label("votes:");
        for (l, n) in &p.votes {
            chip(
                ui,
                format!("{} {n}", table.name(*l)),
                PipelinePanel::label_color(table, *l),
            );
        }
    });
    ui.label(format!("{} observations", p.observations.len()));
    egui::Grid::new("observations")
        .striped(true)
        .num_columns(6)
        .show(ui, |ui| {
            ui.label("crop");
            ui.label("image");
            ui.label("pixel");
            ui.label("label");
            ui.label("probabilities");
            ui.label("vote");
            ui.end_row();
            for (i, o) in p.observations.iter().enumerate() {
                match p.crops.get(i).and_then(|c| c.as_ref()) {
                    Some(t) => {
                        ui.add(
                            egui::Image::from_texture(t)
                                .fit_to_exact_size(egui::vec2(CROP_SHOWN, CROP_SHOWN)),
                        );
                    }
                    None => {
                        ui.label("-");
                    }
                }
                ui.label(&o.image_name);
                ui.label(match (o.map_pixel, o.xy) {
                    (Some([c, r]), _) => format!("{c}, {r}"),
                    (None, Some([x, y])) => format!("({x:.1}, {y:.1}) outside"),
                    (None, None) => "-".into(),
                });
                match o.label {
                    Some(l) => {
                        chip(ui, table.name(l), PipelinePanel::label_color(table, l));
                    }
                    None => {
                        ui.label("-");
                    }
                }
                ui.horizontal(|ui| {
                    if o.probabilities.is_empty() {
                        ui.label("-");
                    }
                    for &(l, p) in &o.probabilities {
                        let text = format!("{} {:.0}%", table.name(l), p * 100.0);
                        if o.filtered.contains(&l) {
                            ui.label(RichText::new(text).strikethrough().weak())
                                .on_hover_text("not allowed by the subtitle filter: dropped");
                        } else {
                            chip(ui, text, PipelinePanel::label_color(table, l));
                        }
                    }
                });
                match o.dropped {
                    None => ui.label("voted"),
                    Some(r) => ui.colored_label(
                        Color32::from_rgb(220, 150, 80),
                        format!("dropped: {r:?}").to_lowercase(),
                    ),
                };
                ui.end_row();
            }
        });
}
