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
    pub fn show(&mut self, ctx: &egui::Context, session: &Session) -> Vec<UiEvent> {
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
                        layer_charts(ui, &name, &scores, &m, table);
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
