//! Pixel arithmetic around a segmentation model: fitting a frame into the model input (stretch or
//! letterbox, Pillow-compatible antialiased bilinear resize), normalising it into a tensor, and
//! taking per-pixel argmax of bilinearly upsampled scores at frame resolution. No ONNX here.

use image::RgbImage;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How a frame is fitted into the model's input size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ResizePolicy {
    /// Resize to exactly the input size (aspect ratio not kept).
    #[default]
    Stretch,
    /// Keep the aspect ratio, centre the frame and pad the rest with the pad colour.
    Letterbox,
}

/// Memory layout of an image-like tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Layout {
    #[serde(alias = "nhwc")]
    NHWC,
    #[serde(alias = "nchw")]
    NCHW,
}

/// Where the frame lands inside the model input, in input pixels (x0, y0, width, height).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub x0: f64,
    pub y0: f64,
    pub width: f64,
    pub height: f64,
}

/// The frame resized (and padded) to the model input: RGB bytes, row-major HWC.
#[derive(Debug, Clone)]
pub struct FittedInput {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<u8>,
    pub placement: Placement,
}

/// One output sample's source taps: first index and normalised weights.
struct Taps {
    start: usize,
    weights: Vec<f64>,
}

/// Pillow's antialiased bilinear ("triangle") filter coefficients for resizing `in_size` to `out_size`.
fn triangle_taps(in_size: usize, out_size: usize) -> Vec<Taps> {
    let scale = in_size as f64 / out_size as f64;
    let filterscale = scale.max(1.0);
    let support = filterscale;
    (0..out_size)
        .map(|i| {
            let center = (i as f64 + 0.5) * scale;
            let xmin = ((center - support + 0.5).floor().max(0.0)) as usize;
            let xmax = ((center + support + 0.5).floor() as usize).min(in_size);
            let mut weights: Vec<f64> = (xmin..xmax)
                .map(|x| {
                    let d = ((x as f64 - center + 0.5) / filterscale).abs();
                    if d < 1.0 {
                        1.0 - d
                    } else {
                        0.0
                    }
                })
                .collect();
            let sum: f64 = weights.iter().sum();
            if sum > 0.0 {
                weights.iter_mut().for_each(|w| *w /= sum);
            }
            Taps {
                start: xmin,
                weights,
            }
        })
        .collect()
}

fn round_u8(v: f64) -> u8 {
    (v + 0.5).floor().clamp(0.0, 255.0) as u8
}

/// Resize RGB bytes (HWC) like Pillow's `Image.resize(size, Image.BILINEAR)`: separable triangle
/// filter widened by the scale when shrinking, horizontal pass first, each pass rounded to 8 bits.
pub fn resize_bilinear(
    rgb: &[u8],
    in_w: usize,
    in_h: usize,
    out_w: usize,
    out_h: usize,
) -> Vec<u8> {
    if in_w == out_w && in_h == out_h {
        return rgb.to_vec();
    }
    let xt = triangle_taps(in_w, out_w);
    let yt = triangle_taps(in_h, out_h);
    let mut horizontal = vec![0u8; in_h * out_w * 3];
    horizontal
        .par_chunks_mut(out_w * 3)
        .enumerate()
        .for_each(|(y, row)| {
            let src = &rgb[y * in_w * 3..(y + 1) * in_w * 3];
            for (x, t) in xt.iter().enumerate() {
                let mut acc = [0.0f64; 3];
                for (k, &w) in t.weights.iter().enumerate() {
                    let p = &src[(t.start + k) * 3..(t.start + k) * 3 + 3];
                    acc[0] += p[0] as f64 * w;
                    acc[1] += p[1] as f64 * w;
                    acc[2] += p[2] as f64 * w;
                }
                row[x * 3] = round_u8(acc[0]);
                row[x * 3 + 1] = round_u8(acc[1]);
                row[x * 3 + 2] = round_u8(acc[2]);
            }
        });
    let mut out = vec![0u8; out_h * out_w * 3];
    out.par_chunks_mut(out_w * 3)
        .enumerate()
        .for_each(|(y, row)| {
            let t = &yt[y];
            let mut acc = vec![0.0f64; out_w * 3];
            for (k, &w) in t.weights.iter().enumerate() {
                let src = &horizontal[(t.start + k) * out_w * 3..(t.start + k + 1) * out_w * 3];
                for (a, &s) in acc.iter_mut().zip(src) {
                    *a += s as f64 * w;
                }
            }
            for (o, a) in row.iter_mut().zip(&acc) {
                *o = round_u8(*a);
            }
        });
    out
}

/// Fit a frame into a `width x height` model input by `policy`; letterbox padding uses `pad`.
pub fn fit_frame(
    frame: &RgbImage,
    width: usize,
    height: usize,
    policy: ResizePolicy,
    pad: [u8; 3],
) -> FittedInput {
    let (fw, fh) = (frame.width() as usize, frame.height() as usize);
    match policy {
        ResizePolicy::Stretch => FittedInput {
            width,
            height,
            rgb: resize_bilinear(frame.as_raw(), fw, fh, width, height),
            placement: Placement {
                x0: 0.0,
                y0: 0.0,
                width: width as f64,
                height: height as f64,
            },
        },
        ResizePolicy::Letterbox => {
            let s = (width as f64 / fw as f64).min(height as f64 / fh as f64);
            let sw = ((fw as f64 * s).round() as usize).clamp(1, width);
            let sh = ((fh as f64 * s).round() as usize).clamp(1, height);
            let x0 = (width - sw) / 2;
            let y0 = (height - sh) / 2;
            let small = resize_bilinear(frame.as_raw(), fw, fh, sw, sh);
            let mut rgb = Vec::with_capacity(width * height * 3);
            for _ in 0..width * height {
                rgb.extend_from_slice(&pad);
            }
            for y in 0..sh {
                let dst = ((y0 + y) * width + x0) * 3;
                rgb[dst..dst + sw * 3].copy_from_slice(&small[y * sw * 3..(y + 1) * sw * 3]);
            }
            FittedInput {
                width,
                height,
                rgb,
                placement: Placement {
                    x0: x0 as f64,
                    y0: y0 as f64,
                    width: sw as f64,
                    height: sh as f64,
                },
            }
        }
    }
}

/// Float tensor `value = byte * scale[c] + offset[c]` in `layout` (batch 1).
pub fn to_f32_tensor(
    input: &FittedInput,
    layout: Layout,
    scale: [f32; 3],
    offset: [f32; 3],
) -> Vec<f32> {
    let n = input.width * input.height;
    match layout {
        Layout::NHWC => {
            let mut out = vec![0f32; n * 3];
            out.par_chunks_mut(input.width * 3)
                .zip(input.rgb.par_chunks(input.width * 3))
                .for_each(|(o, s)| {
                    for (i, (ov, &sv)) in o.iter_mut().zip(s).enumerate() {
                        let c = i % 3;
                        *ov = sv as f32 * scale[c] + offset[c];
                    }
                });
            out
        }
        Layout::NCHW => {
            let mut out = vec![0f32; n * 3];
            out.par_chunks_mut(n).enumerate().for_each(|(c, plane)| {
                for (i, v) in plane.iter_mut().enumerate() {
                    *v = input.rgb[i * 3 + c] as f32 * scale[c] + offset[c];
                }
            });
            out
        }
    }
}

/// Byte tensor of the raw RGB values in `layout` (batch 1).
pub fn to_u8_tensor(input: &FittedInput, layout: Layout) -> Vec<u8> {
    match layout {
        Layout::NHWC => input.rgb.clone(),
        Layout::NCHW => {
            let n = input.width * input.height;
            let mut out = vec![0u8; n * 3];
            for c in 0..3 {
                for i in 0..n {
                    out[c * n + i] = input.rgb[i * 3 + c];
                }
            }
            out
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn identity_resize_and_box_average_when_halving() {
        let rgb: Vec<u8> = (0..4 * 2 * 3).map(|i| (i * 10) as u8).collect();
        assert_eq!(resize_bilinear(&rgb, 4, 2, 4, 2), rgb);
        // Halving a constant image keeps the constant.
        let c = vec![100u8; 8 * 8 * 3];
        assert!(resize_bilinear(&c, 8, 8, 4, 4).iter().all(|&v| v == 100));
        // Triangle taps at scale 2 span four pixels with weights 1/8, 3/8, 3/8, 1/8.
        let t = triangle_taps(8, 4);
        assert_eq!(t[1].start, 1);
        let w: Vec<f64> = t[1].weights.iter().map(|w| (w * 8.0).round()).collect();
        assert_eq!(w, vec![1.0, 3.0, 3.0, 1.0]);
    }

    #[test]
    fn letterbox_places_frame_centred() {
        let frame = RgbImage::from_pixel(20, 10, image::Rgb([200, 10, 10]));
        let f = fit_frame(&frame, 8, 8, ResizePolicy::Letterbox, [1, 2, 3]);
        assert_eq!(
            f.placement,
            Placement {
                x0: 0.0,
                y0: 2.0,
                width: 8.0,
                height: 4.0
            }
        );
        assert_eq!(&f.rgb[0..3], &[1, 2, 3]);
        assert_eq!(&f.rgb[(2 * 8) * 3..(2 * 8) * 3 + 3], &[200, 10, 10]);
        let t = to_f32_tensor(&f, Layout::NCHW, [1.0; 3], [0.0, 0.0, -3.0]);
        assert_eq!(t[0], 1.0);
        assert_eq!(t[64], 2.0);
        assert_eq!(t[128], 0.0);
    }
}
