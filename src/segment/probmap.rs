//! Per-pixel probabilities of the final labels, as a segmenter saw them: one u8 plane per final
//! label id (plane 0 = unlabeled: background, "other" and unmapped classes), at about the model's
//! resolution, stored compactly beside the label map (`<stem>.prob`) and sampled bilinearly by
//! probability back-projection. No ONNX here.

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use super::preprocess::{Layout, Placement};
use super::upsample::ScoreGrid;
use crate::labels::{LabelId, UNLABELED};
use crate::scene::LabelImage;

/// The file magic of a `.prob` file (version 1).
const MAGIC: &[u8; 8] = b"TLPROB1\n";
/// Header: magic, width, height, planes (u32 little-endian each).
const HEADER_LEN: usize = 8 + 12;
/// Most planes a map may hold (label ids 0..=254 fit a u8 label map).
pub const MAX_PLANES: usize = 255;
/// Longest side of a map made from model scores (the model's own grid is finer than its
/// information: DeepLab's logits are an upsampled 65 x 65 grid).
pub const DEFAULT_MAX_SIDE: usize = 256;

/// Errors of reading or writing a probability map.
#[derive(Debug, thiserror::Error)]
pub enum ProbMapError {
    #[error("cannot read probability map {path}: {reason}")]
    Read { path: PathBuf, reason: String },
    #[error("probability map {path}: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("cannot write probability map {path}: {reason}")]
    Write { path: PathBuf, reason: String },
}

/// Probabilities of final labels per pixel: `data[(row * width + col) * planes + label]` is
/// `round(p * 255)`. Pixel (col, row) covers the frame-normalised square
/// `[col/width, (col+1)/width) x [row/height, (row+1)/height)`; its centre is where the value
/// holds exactly.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProbabilityMap {
    pub width: u32,
    pub height: u32,
    pub planes: u32,
    pub data: Vec<u8>,
}

/// Quantise a probability to a u8 step (1/255).
pub fn quantise(p: f32) -> u8 {
    (p.clamp(0.0, 1.0) * 255.0).round() as u8
}

impl ProbabilityMap {
    /// A map whose every pixel is certain of one label (imported masks, tests).
    pub fn one_hot(labels: &LabelImage, planes: u32) -> Self {
        let planes = planes.max(1);
        let mut data = vec![0u8; labels.labels.len() * planes as usize];
        for (px, &l) in labels.labels.iter().enumerate() {
            let l = if (l as u32) < planes { l as usize } else { 0 };
            data[px * planes as usize + l] = 255;
        }
        Self {
            width: labels.width,
            height: labels.height,
            planes,
            data,
        }
    }

    /// The quantised probabilities of one pixel (`None` outside the map).
    pub fn pixel(&self, col: u32, row: u32) -> Option<&[u8]> {
        if col >= self.width || row >= self.height {
            return None;
        }
        let p = self.planes as usize;
        let start = (row as usize * self.width as usize + col as usize) * p;
        self.data.get(start..start + p)
    }

    /// Bilinear probabilities at frame-normalised `(u, v)` (0..1 across the frame; pixel centres
    /// at `(col + 0.5) / width`), edges clamped, into `out` (`planes` values in 0..1).
    /// Returns false (and leaves `out` alone) outside `[0, 1) x [0, 1)` or for an empty map.
    pub fn sample(&self, u: f64, v: f64, out: &mut [f32]) -> bool {
        if !(u >= 0.0 && v >= 0.0 && u < 1.0 && v < 1.0) || self.width == 0 || self.height == 0 {
            return false;
        }
        let p = self.planes as usize;
        let (w, h) = (self.width as usize, self.height as usize);
        if self.data.len() < w * h * p {
            return false;
        }
        let gx = (u * w as f64 - 0.5).clamp(0.0, (w - 1) as f64);
        let gy = (v * h as f64 - 0.5).clamp(0.0, (h - 1) as f64);
        let (x0, y0) = (gx.floor() as usize, gy.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = ((gx - x0 as f64) as f32, (gy - y0 as f64) as f32);
        let taps = [
            ((y0 * w + x0) * p, (1.0 - fx) * (1.0 - fy)),
            ((y0 * w + x1) * p, fx * (1.0 - fy)),
            ((y1 * w + x0) * p, (1.0 - fx) * fy),
            ((y1 * w + x1) * p, fx * fy),
        ];
        for (l, o) in out.iter_mut().take(p).enumerate() {
            let mut s = 0.0f32;
            for &(start, wt) in &taps {
                s += wt * self.data[start + l] as f32;
            }
            *o = s / 255.0;
        }
        true
    }

    /// Probabilities of final labels from a segmentation model's logits: softmax over the
    /// `grid`'s channels per cell, channel `c` adding to plane `to_final[c]` (ids at or past
    /// `planes`, and channels without an entry, add to unlabeled), then resampled bilinearly
    /// over the part of the grid that shows the frame (`placement` in model-input pixels of an
    /// `input_w x input_h` input), at most `max_side` pixels on the longer side.
    pub fn from_logits(
        grid: &ScoreGrid<'_>,
        input_w: usize,
        input_h: usize,
        placement: Placement,
        to_final: &[LabelId],
        planes: usize,
        max_side: usize,
    ) -> Self {
        let planes = planes.clamp(1, MAX_PLANES);
        let (gw, gh, ch) = (grid.width, grid.height, grid.channels);
        let cells = gw * gh;
        if cells == 0 || ch == 0 || grid.data.len() < cells * ch || input_w == 0 || input_h == 0 {
            return Self {
                width: 0,
                height: 0,
                planes: planes as u32,
                data: Vec::new(),
            };
        }
        let plane_of: Vec<usize> = (0..ch)
            .map(|c| match to_final.get(c) {
                Some(&f) if (f as usize) < planes => f as usize,
                _ => UNLABELED as usize,
            })
            .collect();
        // Per cell: label probabilities (softmax mass summed per plane).
        let mut cell_p = vec![0f32; cells * planes];
        use rayon::prelude::*;
        cell_p
            .par_chunks_mut(planes)
            .enumerate()
            .for_each(|(cell, out)| {
                let score = |c: usize| match grid.layout {
                    Layout::NHWC => grid.data[cell * ch + c],
                    Layout::NCHW => grid.data[c * cells + cell],
                };
                let mut best = f32::NEG_INFINITY;
                for c in 0..ch {
                    best = best.max(score(c));
                }
                if !best.is_finite() {
                    out[UNLABELED as usize] = 1.0;
                    return;
                }
                let mut sum = 0f32;
                for c in 0..ch {
                    let e = (score(c) - best).exp();
                    out[plane_of[c]] += e;
                    sum += e;
                }
                for v in out.iter_mut() {
                    *v /= sum;
                }
            });
        // The frame's extent in grid cells.
        let rx = gw as f64 / input_w as f64;
        let ry = gh as f64 / input_h as f64;
        let (cx0, cw) = (placement.x0 * rx, placement.width * rx);
        let (cy0, chh) = (placement.y0 * ry, placement.height * ry);
        let scale = (max_side.max(1) as f64 / cw.max(chh)).min(1.0);
        let width = ((cw * scale).round() as usize).max(1);
        let height = ((chh * scale).round() as usize).max(1);
        let axis = |n: usize, start: f64, extent: f64, size: usize| -> Vec<(usize, usize, f32)> {
            (0..n)
                .map(|i| {
                    let g = (start + (i as f64 + 0.5) * extent / n as f64 - 0.5)
                        .clamp(0.0, (size - 1) as f64);
                    let i0 = g.floor() as usize;
                    (i0, (i0 + 1).min(size - 1), (g - i0 as f64) as f32)
                })
                .collect()
        };
        let xs = axis(width, cx0, cw, gw);
        let ys = axis(height, cy0, chh, gh);
        let mut data = vec![0u8; width * height * planes];
        data.par_chunks_mut(width * planes)
            .enumerate()
            .for_each(|(row, out)| {
                let (y0, y1, fy) = ys[row];
                for (col, &(x0, x1, fx)) in xs.iter().enumerate() {
                    let taps = [
                        (y0 * gw + x0, (1.0 - fx) * (1.0 - fy)),
                        (y0 * gw + x1, fx * (1.0 - fy)),
                        (y1 * gw + x0, (1.0 - fx) * fy),
                        (y1 * gw + x1, fx * fy),
                    ];
                    for l in 0..planes {
                        let p: f32 = taps
                            .iter()
                            .map(|&(cell, wt)| wt * cell_p[cell * planes + l])
                            .sum();
                        out[col * planes + l] = quantise(p);
                    }
                }
            });
        Self {
            width: width as u32,
            height: height as u32,
            planes: planes as u32,
            data,
        }
    }

    /// The file bytes: header, then the planes deflate-compressed.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(HEADER_LEN + self.data.len() / 4);
        out.extend_from_slice(MAGIC);
        for v in [self.width, self.height, self.planes] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        let mut enc = flate2::write::ZlibEncoder::new(out, flate2::Compression::fast());
        // Writing into a Vec cannot fail.
        let _ = enc.write_all(&self.data);
        enc.finish().unwrap_or_default()
    }

    /// Parse file bytes; `path` is only used in messages. The decompressed size is checked
    /// against the header before anything large is allocated.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ProbMapError> {
        let bad = |reason: String| ProbMapError::Format {
            path: path.to_path_buf(),
            reason,
        };
        if bytes.len() < HEADER_LEN || &bytes[..8] != MAGIC {
            return Err(bad(
                "not a tourlabel probability map (missing TLPROB1 header)".into(),
            ));
        }
        let word = |i: usize| {
            let mut b = [0u8; 4];
            b.copy_from_slice(&bytes[8 + 4 * i..12 + 4 * i]);
            u32::from_le_bytes(b)
        };
        let (width, height, planes) = (word(0), word(1), word(2));
        if planes == 0 || planes as usize > MAX_PLANES {
            return Err(bad(format!(
                "header says {planes} planes (1..={MAX_PLANES})"
            )));
        }
        // Saturating: u32 width x height x planes can pass u64 (it is refused just below).
        let expected = (width as u64)
            .saturating_mul(height as u64)
            .saturating_mul(planes as u64);
        // Deflate cannot compress better than about 1032:1, so a header claiming more than that
        // of the file's size is a lie: refuse it before allocating.
        if expected > (bytes.len() as u64).saturating_mul(1100) + 1024 {
            return Err(bad(format!(
                "header says {width} x {height} x {planes}, more than its {} bytes can hold",
                bytes.len()
            )));
        }
        let mut data = Vec::with_capacity(expected as usize);
        flate2::read::ZlibDecoder::new(&bytes[HEADER_LEN..])
            .take(expected + 1)
            .read_to_end(&mut data)
            .map_err(|e| bad(format!("compressed data: {e}")))?;
        if data.len() as u64 != expected {
            return Err(bad(format!(
                "{} bytes of probabilities, header says {width} x {height} x {planes} = {expected}",
                data.len()
            )));
        }
        Ok(Self {
            width,
            height,
            planes,
            data,
        })
    }

    /// Write atomically.
    pub fn write(&self, path: &Path) -> Result<(), ProbMapError> {
        crate::io::atomic::write_bytes_atomic(path, &self.to_bytes()).map_err(|e| {
            ProbMapError::Write {
                path: path.to_path_buf(),
                reason: e.to_string(),
            }
        })
    }

    pub fn read(path: &Path) -> Result<Self, ProbMapError> {
        let bytes = std::fs::read(path).map_err(|e| ProbMapError::Read {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        Self::from_bytes(&bytes, path)
    }

    /// The most likely label per pixel (ties to the smaller id), as a label map.
    pub fn argmax(&self) -> LabelImage {
        let p = self.planes.max(1) as usize;
        let labels = self
            .data
            .chunks_exact(p)
            .map(|px| {
                let mut best = 0usize;
                for (l, &v) in px.iter().enumerate() {
                    if v > px[best] {
                        best = l;
                    }
                }
                best as u8
            })
            .collect();
        LabelImage {
            width: self.width,
            height: self.height,
            labels,
        }
    }
}

/// Planes of the probability maps: one per final label id up to the largest id a segmenter
/// can give (the background label, never predicted, is not one).
pub fn probability_planes(table: &crate::labels::LabelTable) -> usize {
    table
        .labels()
        .iter()
        .filter(|l| Some(l.id) != table.background())
        .map(|l| l.id as usize + 1)
        .max()
        .unwrap_or(1)
}

/// The probability map path beside a label map (`masks/<seg>/<stem>.png` -> `<stem>.prob`).
pub fn prob_path_for_mask(mask: &Path) -> PathBuf {
    mask.with_extension("prob")
}

/// Mirror an image-like tensor left to right in place (flip test-time augmentation).
pub fn mirror_tensor<T: Copy>(data: &mut [T], layout: Layout, width: usize, height: usize) {
    match layout {
        Layout::NHWC => {
            let channels = data.len() / (width * height).max(1);
            for row in data.chunks_exact_mut(width * channels) {
                for x in 0..width / 2 {
                    for c in 0..channels {
                        row.swap(x * channels + c, (width - 1 - x) * channels + c);
                    }
                }
            }
        }
        Layout::NCHW => {
            for row in data.chunks_exact_mut(width) {
                row.reverse();
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn full(w: usize, h: usize) -> Placement {
        Placement {
            x0: 0.0,
            y0: 0.0,
            width: w as f64,
            height: h as f64,
        }
    }

    #[test]
    fn logits_become_label_probabilities_within_rounding() {
        // 4x3 grid, 5 channels: 0 "other", 1 wall (unlabeled), 2 bed, 3 lamp, 4 bed again.
        let (gw, gh, ch) = (4usize, 3usize, 5usize);
        let data: Vec<f32> = (0..gw * gh * ch)
            .map(|i| ((i * 37 % 11) as f32) * 0.4 - 2.0)
            .collect();
        let grid = ScoreGrid {
            data: &data,
            width: gw,
            height: gh,
            channels: ch,
            layout: Layout::NHWC,
        };
        let to_final = [0, 0, 1, 6, 1];
        let m = ProbabilityMap::from_logits(&grid, gw, gh, full(gw, gh), &to_final, 12, 256);
        assert_eq!((m.width, m.height, m.planes), (4, 3, 12));
        for cell in 0..gw * gh {
            let s = &data[cell * ch..(cell + 1) * ch];
            let mx = s.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
            let e: Vec<f64> = s.iter().map(|&v| ((v - mx) as f64).exp()).collect();
            let z: f64 = e.iter().sum();
            let want = [
                (e[0] + e[1]) / z,
                (e[2] + e[4]) / z,
                0.0,
                0.0,
                0.0,
                0.0,
                e[3] / z,
            ];
            let px = m.pixel((cell % gw) as u32, (cell / gw) as u32).unwrap();
            for (l, &w) in want.iter().enumerate() {
                assert!(
                    (px[l] as f64 / 255.0 - w).abs() <= 0.5 / 255.0 + 1e-6,
                    "cell {cell} label {l}: {} vs {w}",
                    px[l]
                );
            }
            // and sampling at the pixel centre gives the stored value back
            let mut out = [0f32; 12];
            let u = ((cell % gw) as f64 + 0.5) / gw as f64;
            let v = ((cell / gw) as f64 + 0.5) / gh as f64;
            assert!(m.sample(u, v, &mut out));
            for l in 0..12 {
                assert!((out[l] - px[l] as f32 / 255.0).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn file_round_trip_and_bad_files() {
        let mut labels = LabelImage::new(7, 5);
        labels.set(3, 2, 4);
        let m = ProbabilityMap::one_hot(&labels, 12);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.prob");
        m.write(&p).unwrap();
        let back = ProbabilityMap::read(&p).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.argmax(), labels);
        let bytes = m.to_bytes();
        for cut in [0, 7, 19, bytes.len() - 1] {
            let e = ProbabilityMap::from_bytes(&bytes[..cut], &p).unwrap_err();
            assert!(e.to_string().contains("a.prob"), "{e}");
        }
        // a tiny file claiming a huge map is refused before allocating
        let mut lie = bytes[..HEADER_LEN].to_vec();
        lie[8..12].copy_from_slice(&1_000_000u32.to_le_bytes());
        lie[12..16].copy_from_slice(&1_000_000u32.to_le_bytes());
        lie.extend_from_slice(&bytes[HEADER_LEN..]);
        let e = ProbabilityMap::from_bytes(&lie, &p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("more than its"), "{e}");
    }

    #[test]
    fn bilinear_sampling_blends_neighbours_and_clamps_edges() {
        let mut labels = LabelImage::new(2, 1);
        labels.set(1, 0, 3);
        let m = ProbabilityMap::one_hot(&labels, 4);
        let mut out = [0f32; 4];
        assert!(m.sample(0.5, 0.5, &mut out)); // halfway between the two pixel centres
        assert!((out[0] - 0.5).abs() < 1e-6 && (out[3] - 0.5).abs() < 1e-6);
        assert!(m.sample(0.0, 0.0, &mut out)); // left edge: clamped to pixel 0
        assert!((out[0] - 1.0).abs() < 1e-6);
        assert!(!m.sample(1.0, 0.5, &mut out));
        assert!(!m.sample(-0.01, 0.5, &mut out));
    }

    #[test]
    fn mirroring_both_layouts() {
        let mut nhwc = vec![1, 2, 3, 4, 5, 6]; // 3 pixels x 2 channels, 1 row
        mirror_tensor(&mut nhwc, Layout::NHWC, 3, 1);
        assert_eq!(nhwc, vec![5, 6, 3, 4, 1, 2]);
        let mut nchw = vec![1, 2, 3, 4, 5, 6]; // 2 channels x 1 row x 3
        mirror_tensor(&mut nchw, Layout::NCHW, 3, 1);
        assert_eq!(nchw, vec![3, 2, 1, 6, 5, 4]);
    }
}
