//! The Segmentation tab: pick a segmenter (closed-set ONNX model, open-vocabulary CLIP folder, or
//! import:DIR masks), run it over the tour's frames in the background, and page through the
//! frames with the label map blended over them (opacity slider) and a per-frame class histogram.

use std::path::PathBuf;

use egui::{vec2, Color32, RichText, Sense};

use super::{chip, JobDone, PipelinePanel, TourData};
use crate::labels::LabelId;
use crate::segment::choice::{SegmenterChoice, SegmenterKind};
use crate::segment::{segment_folder, MaskSet};

/// Which segmenter the tab runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SegmenterPick {
    ClosedSet,
    OpenVocab,
    Import,
}

/// The frame on screen: textures and its histogram.
struct Shown {
    key: (String, usize),
    frame: egui::TextureHandle,
    mask: egui::TextureHandle,
    size: [u32; 2],
    /// (label id, pixels) of the labels present, by id.
    histogram: Vec<(LabelId, usize)>,
}

/// State of the Segmentation tab.
pub struct SegmentationTab {
    pub pick: SegmenterPick,
    /// Closed-set model: description .toml or .onnx.
    pub model: String,
    /// Open-vocab: the CLIP folder.
    pub clip_model: String,
    /// Import: the folder of PNG masks.
    pub import_dir: String,
    pub keep_only_keyword_labels: bool,
    /// Closed-set: flip test-time augmentation.
    pub flip: bool,
    /// Also write overlay frames (for the "-colmap" methods).
    pub overlays: bool,
    /// Folders under masks/ that hold label maps.
    pub folders: Vec<String>,
    /// The folder being paged through.
    pub view: Option<String>,
    pub masks: Option<MaskSet>,
    pub page: usize,
    pub opacity: f32,
    shown: Option<Shown>,
    /// The page that failed to load and why.
    shown_error: Option<((String, usize), String)>,
    /// Which path field the open file dialog fills.
    picking: Option<SegmenterPick>,
}

impl Default for SegmentationTab {
    fn default() -> Self {
        SegmentationTab {
            pick: SegmenterPick::ClosedSet,
            model: String::new(),
            clip_model: String::new(),
            import_dir: String::new(),
            keep_only_keyword_labels: false,
            flip: false,
            overlays: true,
            folders: Vec::new(),
            view: None,
            masks: None,
            page: 0,
            opacity: 0.5,
            shown: None,
            shown_error: None,
            picking: None,
        }
    }
}

impl SegmentationTab {
    /// Re-list masks/ after the tour was (re)loaded; keeps the folder on view when it still exists.
    pub(super) fn tour_changed(&mut self, data: &TourData) {
        let masks = data.tour.dir().join("masks");
        let mut folders: Vec<String> = std::fs::read_dir(&masks)
            .map(|rd| {
                rd.filter_map(Result::ok)
                    .filter(|e| e.path().is_dir())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .collect()
            })
            .unwrap_or_default();
        folders.sort();
        self.folders = folders;
        let view = self
            .view
            .clone()
            .filter(|v| self.folders.contains(v))
            .or_else(|| self.folders.first().cloned());
        match view {
            Some(v) => self.view_folder(v, Some(data)),
            None => {
                self.view = None;
                self.masks = None;
                self.shown = None;
            }
        }
    }

    /// Page through masks/<folder>/.
    pub(super) fn view_folder(&mut self, folder: String, data: Option<&TourData>) {
        let Some(data) = data else {
            return;
        };
        self.masks = MaskSet::open(data.tour.dir(), &folder, &data.tour.frames_dir()).ok();
        let n = self.masks.as_ref().map_or(0, MaskSet::len);
        self.page = self.page.min(n.saturating_sub(1));
        self.view = Some(folder);
        self.shown = None;
        self.shown_error = None;
    }

    pub(super) fn path_picked(&mut self, path: PathBuf) {
        let text = path.display().to_string();
        match self.picking.take() {
            Some(SegmenterPick::ClosedSet) => self.model = text,
            Some(SegmenterPick::OpenVocab) => self.clip_model = text,
            Some(SegmenterPick::Import) => self.import_dir = text,
            None => {}
        }
    }

    /// The per-label pixel counts of the frame on screen (label id, pixels), when one is shown.
    pub fn histogram(&self) -> Option<&[(LabelId, usize)]> {
        self.shown.as_ref().map(|s| s.histogram.as_slice())
    }

    fn choice(&self) -> SegmenterChoice {
        let path = |s: &str| (!s.trim().is_empty()).then(|| PathBuf::from(s.trim()));
        let kind = match self.pick {
            SegmenterPick::ClosedSet => SegmenterKind::ClosedSet {
                model: path(&self.model),
                keep_only_keyword_labels: self.keep_only_keyword_labels,
                flip: self.flip,
            },
            SegmenterPick::OpenVocab => SegmenterKind::OpenVocab {
                clip_model: path(&self.clip_model),
            },
            SegmenterPick::Import => {
                SegmenterKind::Import(path(&self.import_dir).unwrap_or_default())
            }
        };
        SegmenterChoice {
            kind,
            threads: 0,
            name: None,
        }
    }

    /// Load frame + mask of the current page into textures (on the UI thread: one frame).
    fn ensure_shown(&mut self, ctx: &egui::Context, data: &TourData) {
        let (Some(masks), Some(view)) = (&self.masks, &self.view) else {
            return;
        };
        let key = (view.clone(), self.page);
        if self.shown.as_ref().is_some_and(|s| s.key == key)
            || self.shown_error.as_ref().is_some_and(|(k, _)| *k == key)
        {
            return;
        }
        match masks.load(self.page) {
            Ok((frame, labels)) => {
                let size = [frame.width(), frame.height()];
                let frame_img = egui::ColorImage::from_rgb(
                    [size[0] as usize, size[1] as usize],
                    frame.as_raw(),
                );
                let mut rgba = Vec::with_capacity(labels.labels.len() * 4);
                for &l in &labels.labels {
                    let c = data.table.color(LabelId::from(l));
                    let a = if LabelId::from(l) == crate::labels::UNLABELED {
                        0
                    } else {
                        255
                    };
                    rgba.extend_from_slice(&[c[0], c[1], c[2], a]);
                }
                let mask_img = egui::ColorImage::from_rgba_unmultiplied(
                    [labels.width as usize, labels.height as usize],
                    &rgba,
                );
                let counts = crate::segment::labelmap::label_histogram(&labels);
                let histogram = counts
                    .iter()
                    .enumerate()
                    .filter(|(_, &n)| n > 0)
                    .map(|(id, &n)| (id as LabelId, n))
                    .collect();
                self.shown = Some(Shown {
                    key,
                    frame: ctx.load_texture("segment frame", frame_img, Default::default()),
                    mask: ctx.load_texture("segment mask", mask_img, egui::TextureOptions::NEAREST),
                    size,
                    histogram,
                });
                self.shown_error = None;
            }
            Err(e) => {
                self.shown = None;
                self.shown_error = Some((key, e.to_string()));
            }
        }
    }
}

fn start_run(panel: &mut PipelinePanel, ctx: &egui::Context) {
    let Some(data) = &panel.data else {
        return;
    };
    let tour = data.tour.clone();
    let choice = panel.segmentation.choice();
    let overlays = panel.segmentation.overlays;
    panel.start_job(ctx, "Segmentation", move |p, tx| {
        let (table, _) = tour.label_table()?;
        p.stage("loading the segmenter");
        let mut segmenter = choice.build(&table)?;
        let keywords = Some(tour.keywords_json()).filter(|k| k.is_file());
        let summary = segment_folder(
            segmenter.as_mut(),
            &tour.frames_dir(),
            keywords.as_deref(),
            tour.dir(),
            &table,
            p,
            overlays,
        )?;
        let _ = tx.send(Ok(JobDone::Segmented {
            folder: segmenter.name().to_string(),
            segmented: summary.segmented,
        }));
        Ok(())
    });
}

pub(super) fn show(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let ctx = ui.ctx().clone();
    let busy = panel.is_busy();
    let onnx = cfg!(feature = "onnx");
    let mut pick_dialog = None;
    {
        let s = &mut panel.segmentation;
        ui.horizontal(|ui| {
            ui.label("Segmenter:");
            ui.radio_value(&mut s.pick, SegmenterPick::ClosedSet, "closed-set (ADE20K)");
            ui.radio_value(&mut s.pick, SegmenterPick::OpenVocab, "open-vocab (CLIP)");
            ui.radio_value(&mut s.pick, SegmenterPick::Import, "import:DIR");
        });
        let (field, hint, folder) = match s.pick {
            SegmenterPick::ClosedSet => (&mut s.model, "model .toml or .onnx", false),
            SegmenterPick::OpenVocab => (&mut s.clip_model, "CLIP model folder", true),
            SegmenterPick::Import => (&mut s.import_dir, "folder of PNG masks", true),
        };
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(field)
                    .hint_text(hint)
                    .desired_width(360.0),
            );
            if ui.button("Browse...").clicked() {
                pick_dialog = Some((s.pick, folder));
            }
        });
        if s.pick == SegmenterPick::ClosedSet {
            ui.checkbox(
                &mut s.keep_only_keyword_labels,
                "keep only the labels the frame's keywords name",
            );
            ui.checkbox(
                &mut s.flip,
                "flip test-time augmentation (average with the mirror image; 2x model time)",
            );
        }
        ui.checkbox(
            &mut s.overlays,
            "also write overlay frames (needed by the -colmap methods)",
        );
    }
    if let Some((pick, folder)) = pick_dialog {
        panel.segmentation.picking = Some(pick);
        panel.pick_segment_path(folder, "Pick the segmenter's model or masks");
    }
    let needs_onnx = panel.segmentation.pick != SegmenterPick::Import && !onnx;
    let run = ui
        .add_enabled(
            !busy && !needs_onnx,
            egui::Button::new("Segment all frames"),
        )
        .on_disabled_hover_text(if needs_onnx {
            "this build has no ONNX support (feature `onnx`)"
        } else {
            "busy"
        })
        .clicked();
    if run {
        start_run(panel, &ctx);
    }
    ui.separator();
    let Some(data) = &panel.data else {
        return;
    };
    let s = &mut panel.segmentation;
    if s.folders.is_empty() {
        ui.label("No masks yet: run a segmenter.");
        return;
    }
    let mut switch = None;
    ui.horizontal(|ui| {
        ui.label("Masks:");
        egui::ComboBox::from_id_salt("mask folder")
            .selected_text(s.view.clone().unwrap_or_default())
            .show_ui(ui, |ui| {
                for f in &s.folders {
                    if ui.selectable_label(s.view.as_ref() == Some(f), f).clicked() {
                        switch = Some(f.clone());
                    }
                }
            });
    });
    if let Some(f) = switch {
        s.view_folder(f, Some(data));
    }
    let n = s.masks.as_ref().map_or(0, MaskSet::len);
    if n == 0 {
        ui.label("No frame of this tour has a mask in this folder.");
        return;
    }
    ui.horizontal(|ui| {
        if ui
            .add_enabled(s.page > 0, egui::Button::new("< Prev"))
            .clicked()
        {
            s.page -= 1;
        }
        if ui
            .add_enabled(s.page + 1 < n, egui::Button::new("Next >"))
            .clicked()
        {
            s.page += 1;
        }
        let mut page = s.page + 1;
        if ui
            .add(egui::Slider::new(&mut page, 1..=n).text(format!("of {n}")))
            .changed()
        {
            s.page = page.saturating_sub(1).min(n - 1);
        }
        ui.add(egui::Slider::new(&mut s.opacity, 0.0..=1.0).text("mask opacity"));
    });
    s.ensure_shown(&ctx, data);
    if let Some((_, e)) = &s.shown_error {
        ui.colored_label(Color32::from_rgb(230, 90, 80), e);
    }
    let Some(shown) = &s.shown else {
        return;
    };
    let name = s
        .masks
        .as_ref()
        .and_then(|m| m.entries.get(s.page))
        .and_then(|(f, _)| f.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    ui.label(RichText::new(format!("{name} ({} x {})", shown.size[0], shown.size[1])).strong());
    ui.horizontal_top(|ui| {
        let w = (ui.available_width() - 240.0).clamp(160.0, 640.0);
        let h = w * shown.size[1] as f32 / shown.size[0].max(1) as f32;
        let (rect, _) = ui.allocate_exact_size(vec2(w, h), Sense::hover());
        let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
        let painter = ui.painter_at(rect);
        painter.image(shown.frame.id(), rect, uv, Color32::WHITE);
        let a = (s.opacity.clamp(0.0, 1.0) * 255.0).round() as u8;
        painter.image(shown.mask.id(), rect, uv, Color32::from_white_alpha(a));
        ui.vertical(|ui| {
            ui.label(RichText::new("Pixels per label").strong());
            let total: usize = shown.histogram.iter().map(|(_, n)| n).sum();
            egui::Grid::new("mask histogram")
                .num_columns(3)
                .striped(true)
                .show(ui, |ui| {
                    for &(id, count) in &shown.histogram {
                        chip(
                            ui,
                            data.table.name(id),
                            PipelinePanel::label_color(&data.table, id),
                        );
                        ui.label(format!("{count} px"));
                        let f = count as f32 / total.max(1) as f32;
                        ui.add(
                            egui::ProgressBar::new(f)
                                .desired_width(90.0)
                                .text(format!("{:.1} %", 100.0 * f)),
                        );
                        ui.end_row();
                    }
                });
        });
    });
}
