//! PNG charts of an evaluation for the CLI: a confusion-matrix heatmap (cells coloured by the
//! row-normalised count, rows and columns marked with label-colour chips) and a per-class IoU bar
//! chart. Pixels only, no text; the GUI draws its own with egui_plot.

use std::path::Path;

use image::{ImageEncoder, Rgb, RgbImage};

use super::confusion::ConfusionMatrix;
use super::iou::ClassScore;
use super::EvalError;
use crate::io::atomic::write_bytes_atomic;
use crate::labels::LabelTable;

const CELL: u32 = 20;
const CHIP: u32 = 12;
const MARGIN: u32 = 8;
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const GRID: Rgb<u8> = Rgb([210, 210, 210]);
const INK: Rgb<u8> = Rgb([30, 30, 30]);

fn fill(img: &mut RgbImage, x: u32, y: u32, w: u32, h: u32, c: Rgb<u8>) {
    for yy in y..(y + h).min(img.height()) {
        for xx in x..(x + w).min(img.width()) {
            img.put_pixel(xx, yy, c);
        }
    }
}

/// White (0) to dark blue (1).
fn heat(v: f64) -> Rgb<u8> {
    let v = v.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * v).round() as u8;
    Rgb([lerp(255.0, 8.0), lerp(255.0, 48.0), lerp(255.0, 107.0)])
}

/// Heatmap of a confusion matrix: row i = ground-truth label i, column j = predicted label j,
/// each cell shaded by M[i][j] / sum of row i (rows without points are grey). Label-colour chips
/// mark the rows (left) and columns (top); the diagonal is outlined.
pub fn confusion_heatmap(m: &ConfusionMatrix, table: &LabelTable) -> RgbImage {
    let n = m.num_labels() as u32;
    let origin = MARGIN + CHIP + 2;
    let size = origin + n * CELL + MARGIN;
    let mut img = RgbImage::from_pixel(size, size, WHITE);
    for i in 0..n {
        let chip = Rgb(table.color(i));
        fill(
            &mut img,
            MARGIN,
            origin + i * CELL + (CELL - CHIP) / 2,
            CHIP,
            CHIP,
            chip,
        );
        fill(
            &mut img,
            origin + i * CELL + (CELL - CHIP) / 2,
            MARGIN,
            CHIP,
            CHIP,
            chip,
        );
        let row = m.row_sum(i);
        for j in 0..n {
            let c = if row == 0 {
                Rgb([235, 235, 235])
            } else {
                heat(m.get(i, j) as f64 / row as f64)
            };
            fill(
                &mut img,
                origin + j * CELL,
                origin + i * CELL,
                CELL,
                CELL,
                c,
            );
        }
    }
    for k in 0..=n {
        fill(&mut img, origin + k * CELL, origin, 1, n * CELL, GRID);
        fill(&mut img, origin, origin + k * CELL, n * CELL + 1, 1, GRID);
    }
    for i in 0..n {
        let (x, y) = (origin + i * CELL, origin + i * CELL);
        fill(&mut img, x, y, CELL, 1, INK);
        fill(&mut img, x, y + CELL - 1, CELL, 1, INK);
        fill(&mut img, x, y, 1, CELL, INK);
        fill(&mut img, x + CELL - 1, y, 1, CELL, INK);
    }
    img
}

/// Bar chart of per-class IoU: one bar per class in its label colour (height = IoU, gridlines at
/// 0.25 steps), a colour chip under each bar, a short grey tick for classes without an IoU, and a
/// dark horizontal line at the mIoU.
pub fn iou_bars(classes: &[ClassScore], miou: Option<f64>, table: &LabelTable) -> RgbImage {
    const BAR: u32 = 24;
    const GAP: u32 = 8;
    const HEIGHT: u32 = 200;
    let n = classes.len() as u32;
    let width = 2 * MARGIN + n * (BAR + GAP) + GAP;
    let top = MARGIN;
    let base = top + HEIGHT;
    let mut img = RgbImage::from_pixel(width, base + CHIP + 2 * MARGIN, WHITE);
    for q in 0..=4u32 {
        fill(
            &mut img,
            MARGIN,
            base - q * HEIGHT / 4,
            width - 2 * MARGIN,
            1,
            GRID,
        );
    }
    for (k, c) in classes.iter().enumerate() {
        let x = MARGIN + GAP + k as u32 * (BAR + GAP);
        let colour = Rgb(table.color(c.id));
        match c.iou {
            Some(v) => {
                let h = (v.clamp(0.0, 1.0) * HEIGHT as f64).round() as u32;
                fill(&mut img, x, base - h, BAR, h, colour);
            }
            None => fill(
                &mut img,
                x + BAR / 2 - 1,
                base - 6,
                3,
                6,
                Rgb([150, 150, 150]),
            ),
        }
        fill(
            &mut img,
            x + (BAR - CHIP) / 2,
            base + MARGIN / 2,
            CHIP,
            CHIP,
            colour,
        );
    }
    fill(&mut img, MARGIN, base, width - 2 * MARGIN, 1, INK);
    if let Some(m) = miou {
        let y = base - (m.clamp(0.0, 1.0) * HEIGHT as f64).round() as u32;
        let mut x = MARGIN;
        while x < width - MARGIN {
            fill(&mut img, x, y.saturating_sub(1), 6, 2, INK);
            x += 10;
        }
    }
    img
}

/// The heatmap (when there is a confusion matrix: standard mode) and the bar chart side by side.
pub fn report_chart(
    matrix: Option<&ConfusionMatrix>,
    classes: &[ClassScore],
    miou: Option<f64>,
    table: &LabelTable,
) -> RgbImage {
    let bars = iou_bars(classes, miou, table);
    let Some(m) = matrix else { return bars };
    let heat = confusion_heatmap(m, table);
    let mut img = RgbImage::from_pixel(
        heat.width() + bars.width(),
        heat.height().max(bars.height()),
        WHITE,
    );
    for (x, y, p) in heat.enumerate_pixels() {
        img.put_pixel(x, y, *p);
    }
    for (x, y, p) in bars.enumerate_pixels() {
        img.put_pixel(heat.width() + x, y, *p);
    }
    img
}

/// Encode as PNG and write atomically.
pub fn save_png(path: &Path, img: &RgbImage) -> Result<(), EvalError> {
    let chart_err = |reason: String| EvalError::Chart {
        path: path.to_path_buf(),
        reason,
    };
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| chart_err(e.to_string()))?;
    write_bytes_atomic(path, &bytes).map_err(|e| chart_err(e.to_string()))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::eval::Scores;

    #[test]
    fn heatmap_shades_rows_and_bars_have_heights() {
        let t = LabelTable::builtin();
        let m = ConfusionMatrix::from_labels(&[1, 1, 1, 1, 2], &[1, 1, 1, 2, 2], 12).unwrap();
        let img = confusion_heatmap(&m, &t);
        let origin = MARGIN + CHIP + 2;
        let at = |i: u32, j: u32| {
            *img.get_pixel(origin + j * CELL + CELL / 2, origin + i * CELL + CELL / 2)
        };
        assert_eq!(at(1, 1), heat(0.75));
        assert_eq!(at(1, 2), heat(0.25));
        assert_eq!(at(2, 2), heat(1.0));
        assert_eq!(at(3, 3), Rgb([235, 235, 235]));
        // row chip of label 1 in its colour
        assert_eq!(
            *img.get_pixel(MARGIN + 1, origin + CELL + CELL / 2),
            Rgb(t.color(1))
        );
        let s = Scores::from_confusion(&m, &t, Default::default());
        let bars = iou_bars(&s.classes, s.miou, &t);
        // bed IoU 0.75 -> bar up to 150 px above the base
        let x = MARGIN + 8 + 2;
        let base = MARGIN + 200;
        assert_eq!(*bars.get_pixel(x, base - 149), Rgb(t.color(1)));
        assert_eq!(*bars.get_pixel(x, base - 160), WHITE);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("chart.png");
        save_png(&path, &report_chart(Some(&m), &s.classes, s.miou, &t)).unwrap();
        let back = image::open(&path).unwrap();
        assert_eq!(back.width(), img.width() + bars.width());
    }
}
