//! The evaluation window: per-layer scores with their charts (per-class IoU bars, Table 1,
//! confusion heatmap).

use egui::{Color32, RichText, Sense, Vec2};

use std::path::PathBuf;
use std::sync::mpsc::Receiver;

use super::UiEvent;
use crate::labels::LabelId;
use crate::ui::format::color32;
use crate::ui::layer_view::Session;

/// Table 1 of a tour in the evaluation window.
pub enum Table1View {
    Running {
        tour: PathBuf,
        rx: Receiver<Result<crate::eval::Table1, String>>,
    },
    Done {
        tour: PathBuf,
        table: crate::eval::Table1,
    },
    Failed(String),
}

/// The evaluation window: whether it is open, and the Table 1 it shows.
#[derive(Default)]
pub struct EvaluationWindow {
    pub open: bool,
    /// Table 1 of a tour, scored on a background thread by the app.
    pub table1: Option<Table1View>,
}

impl EvaluationWindow {
    /// `scheme`: how the viewer colours labels (the bars and chips follow it).
    pub fn show(
        &mut self,
        ctx: &egui::Context,
        session: &Session,
        scheme: crate::labels::ColourScheme,
    ) -> Vec<UiEvent> {
        let mut events = Vec::new();
        if !self.open {
            return events;
        }
        let mut open = true;
        let table = &session.table;
        let layer = session.selected_layer().map(|l| {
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
                        let colours = LabelColours { table, scheme };
                        layer_charts(ui, &name, &scores, &m, &colours);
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
                    Some(Table1View::Running { tour, .. }) => {
                        ui.horizontal(|ui| {
                            ui.spinner();
                            ui.label(format!("scoring {}", tour.display()));
                        });
                    }
                    Some(Table1View::Failed(e)) => {
                        ui.colored_label(Color32::from_rgb(230, 90, 80), e);
                    }
                    Some(Table1View::Done { tour, table: t1 }) => {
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
            events.push(UiEvent::ChooseTourToScore);
        }
        self.open = open;
        events
    }
}

/// Per-class IoU bars, scores and the confusion heatmap of one layer.
fn layer_charts(
    ui: &mut egui::Ui,
    name: &str,
    scores: &crate::eval::Scores,
    m: &crate::eval::ConfusionMatrix,
    colours: &LabelColours<'_>,
) {
    ui.label(format!(
        "Per-class IoU (standard IoU, {}; a class in neither labelling has no bar)",
        scores.rule_line().unwrap_or_default()
    ));
    iou_bars(ui, scores, colours);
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
    confusion_heatmap(ui, m, colours);
    if ui.button("Copy scores as Markdown").clicked() {
        let report = crate::eval::EvalReport::new(
            crate::eval::EvalMode::Standard,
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

/// The table and the scheme the viewer draws labels with.
struct LabelColours<'a> {
    table: &'a crate::labels::LabelTable,
    scheme: crate::labels::ColourScheme,
}

impl LabelColours<'_> {
    fn color(&self, id: LabelId) -> Color32 {
        color32(self.scheme.color(self.table, id))
    }
}

/// One horizontal bar per class, every class named beside its bar (a vertical chart has no
/// room for eleven names under its bars), the IoU written at the bar's end.
fn iou_bars(ui: &mut egui::Ui, scores: &crate::eval::Scores, colours: &LabelColours<'_>) {
    let row = 16.0;
    let font = egui::FontId::proportional(11.0);
    let name_w = scores
        .classes
        .iter()
        .map(|c| {
            ui.painter()
                .layout_no_wrap(c.name.clone(), font.clone(), Color32::WHITE)
                .size()
                .x
        })
        .fold(40.0, f32::max)
        + 8.0;
    let width = ui.available_width().clamp(240.0, 560.0);
    let (rect, response) = ui.allocate_exact_size(
        Vec2::new(width, row * scores.classes.len() as f32),
        Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    let text = ui.visuals().text_color();
    let bar_w = (width - name_w - 48.0).max(40.0);
    for (k, c) in scores.classes.iter().enumerate() {
        let y = rect.top() + row * k as f32;
        painter.text(
            egui::pos2(rect.left() + name_w - 6.0, y + row / 2.0),
            egui::Align2::RIGHT_CENTER,
            &c.name,
            font.clone(),
            text,
        );
        let left = rect.left() + name_w;
        painter.rect_stroke(
            egui::Rect::from_min_size(egui::pos2(left, y + 2.0), Vec2::new(bar_w, row - 4.0)),
            1.0,
            egui::Stroke::new(1.0, ui.visuals().weak_text_color()),
            egui::StrokeKind::Inside,
        );
        let value = match c.iou {
            Some(iou) => {
                let w = bar_w * iou.clamp(0.0, 1.0) as f32;
                painter.rect_filled(
                    egui::Rect::from_min_size(egui::pos2(left, y + 2.0), Vec2::new(w, row - 4.0)),
                    1.0,
                    colours.color(c.id),
                );
                format!("{:.1}", 100.0 * iou)
            }
            None => "-".to_string(),
        };
        painter.text(
            egui::pos2(left + bar_w + 6.0, y + row / 2.0),
            egui::Align2::LEFT_CENTER,
            value,
            font.clone(),
            text,
        );
    }
    if let Some(pos) = response.hover_pos() {
        let k = ((pos.y - rect.top()) / row) as usize;
        if let Some(c) = scores.classes.get(k) {
            response.on_hover_text(match c.iou {
                Some(iou) => format!("{}: IoU {:.1} %", c.name, 100.0 * iou),
                None => format!("{}: in neither labelling", c.name),
            });
        }
    }
}

/// The confusion matrix as a grid of cells shaded by row share, every row and column named
/// (column names upright above their colour chips); hovering a cell gives its count.
fn confusion_heatmap(
    ui: &mut egui::Ui,
    m: &crate::eval::ConfusionMatrix,
    colours: &LabelColours<'_>,
) {
    let n = m.num_labels();
    let cell = 18.0;
    let font = egui::FontId::proportional(10.0);
    let text = ui.visuals().text_color();
    let names: Vec<String> = (0..n).map(|i| colours.table.name(i as LabelId)).collect();
    let widest = names
        .iter()
        .map(|t| {
            ui.painter()
                .layout_no_wrap(t.clone(), font.clone(), text)
                .size()
                .x
        })
        .fold(30.0, f32::max);
    let label_w = widest + 8.0;
    let header = widest + 6.0 + cell;
    let (rect, response) = ui.allocate_exact_size(
        Vec2::new(label_w + cell * n as f32, header + cell * n as f32),
        Sense::hover(),
    );
    let painter = ui.painter_at(rect);
    let top = rect.top() + header;
    for (gt, gt_name) in names.iter().enumerate() {
        let row = m.row_sum(gt as LabelId).max(1) as f32;
        let y = top + cell * gt as f32;
        painter.text(
            egui::pos2(rect.left() + label_w - 4.0, y + cell / 2.0),
            egui::Align2::RIGHT_CENTER,
            gt_name,
            font.clone(),
            text,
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
    for (pred, name) in names.iter().enumerate() {
        let x = rect.left() + label_w + cell * pred as f32;
        let chip = egui::Rect::from_min_size(egui::pos2(x, top - cell), Vec2::splat(cell - 1.0));
        painter.rect_filled(chip, 2.0, colours.color(pred as LabelId));
        // the name reads bottom to top, ending just above its chip
        let galley = painter.layout_no_wrap(name.clone(), font.clone(), text);
        let h = galley.size().y;
        let pos = egui::pos2(x + (cell - h) / 2.0, top - cell - 3.0);
        painter.add(
            egui::epaint::TextShape::new(pos, galley, text)
                .with_angle(-std::f32::consts::FRAC_PI_2),
        );
    }
    if let Some(pos) = response.hover_pos() {
        let col = ((pos.x - rect.left() - label_w) / cell).floor();
        let row = ((pos.y - top) / cell).floor();
        if col >= 0.0 && row >= 0.0 && (col as usize) < n && (row as usize) < n {
            let (gt, pred) = (row as usize, col as usize);
            let count = m.get(gt as LabelId, pred as LabelId);
            let share = count as f64 / m.row_sum(gt as LabelId).max(1) as f64;
            response.on_hover_text(format!(
                "ground truth {}, predicted {}: {count} points ({:.1} % of the row)",
                names[gt],
                names[pred],
                100.0 * share
            ));
        }
    }
}
