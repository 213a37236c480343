//! Overlay frames for the COLMAP-on-masks methods: label colours blended over the frame,
//! `out = round(frame * (1 - alpha) + colour * alpha)` per channel (alpha 0.5 as in the paper);
//! unlabeled pixels keep the original frame colour. Not a renderer: plain pixel arithmetic.

use image::RgbImage;

use super::SegmentError;
use crate::labels::{LabelTable, UNLABELED};
use crate::scene::LabelImage;

/// The paper's overlay opacity.
pub const PAPER_ALPHA: f32 = 0.5;

/// Blend label colours over `frame` with opacity `alpha` (0..=1); unlabeled pixels stay as they are.
pub fn overlay(
    frame: &RgbImage,
    labels: &LabelImage,
    table: &LabelTable,
    alpha: f32,
) -> Result<RgbImage, SegmentError> {
    if frame.width() != labels.width || frame.height() != labels.height {
        return Err(SegmentError::Frame {
            frame: format!("{}x{}", frame.width(), frame.height()),
            reason: format!(
                "label map is {}x{}, the frame must have the same size",
                labels.width, labels.height
            ),
        });
    }
    let a = alpha.clamp(0.0, 1.0);
    let palette: Vec<[u8; 3]> = (0..=255u32).map(|id| table.color(id)).collect();
    let mut out = frame.clone();
    for (px, &l) in out.pixels_mut().zip(&labels.labels) {
        if l as u32 == UNLABELED {
            continue;
        }
        let c = palette[l as usize];
        for (p, &ck) in px.0.iter_mut().zip(&c) {
            let v = *p as f32 * (1.0 - a) + ck as f32 * a;
            *p = v.round().clamp(0.0, 255.0) as u8;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_alpha_is_rounded_mean_and_unlabeled_untouched() {
        let t = LabelTable::builtin();
        let frame = RgbImage::from_fn(12, 2, |x, y| {
            image::Rgb([(x * 21) as u8, (y * 100 + 3) as u8, 77])
        });
        let mut labels = LabelImage::new(12, 2);
        for x in 0..12 {
            labels.set(x, 0, x as u8);
        }
        let o = overlay(&frame, &labels, &t, PAPER_ALPHA).unwrap();
        for x in 0..12 {
            let f = frame.get_pixel(x, 0).0;
            let c = t.color(x);
            let want: [u8; 3] = if x == 0 {
                f
            } else {
                std::array::from_fn(|k| ((f[k] as u32 + c[k] as u32 + 1) / 2) as u8)
            };
            assert_eq!(o.get_pixel(x, 0).0, want, "pixel {x}");
            assert_eq!(o.get_pixel(x, 1), frame.get_pixel(x, 1));
        }
        assert!(overlay(&frame, &LabelImage::new(3, 3), &t, 0.5).is_err());
    }
}
