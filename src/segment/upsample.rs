//! From a model's output back to the frame: a low-resolution score grid upsampled to frame pixels
//! as argmax class and confidence (bilinear scores, SIMD-friendly per-cell statistics), or a
//! class map by nearest neighbour. The other direction (frame to model input) is `preprocess`.

use rayon::prelude::*;

use super::preprocess::{Layout, Placement};

/// How a model input maps back onto its frame: the input's size, where the frame lies in it
/// and the frame's size (what the upsamplers need to go from model output to frame pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputToFrame {
    pub input_w: usize,
    pub input_h: usize,
    pub placement: Placement,
    pub frame_w: usize,
    pub frame_h: usize,
}

/// A low-resolution score volume: `channels` scores per cell of a `width x height` grid, element
/// (y, x, c) at `y * stride_y + x * stride_x + c * stride_c`.
#[derive(Debug, Clone, Copy)]
pub struct ScoreGrid<'a> {
    pub data: &'a [f32],
    pub width: usize,
    pub height: usize,
    pub channels: usize,
    pub layout: Layout,
}

/// How the per-pixel confidence is derived from the scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Confidence {
    /// Scores are logits: confidence = softmax probability of the chosen class (bilinearly
    /// interpolated from the grid cells' probabilities).
    Softmax,
    /// Scores are already confidences (e.g. cosine similarities): the interpolated score.
    Score,
}

/// Per frame pixel along one axis: the two grid cells and the weight of the second.
fn axis_samples(
    frame_size: usize,
    grid_size: usize,
    input_size: usize,
    start: f64,
    extent: f64,
) -> Vec<(usize, usize, f32)> {
    let r = grid_size as f64 / input_size as f64;
    (0..frame_size)
        .map(|x| {
            let u = ((start + (x as f64 + 0.5) * extent / frame_size as f64) * r - 0.5)
                .clamp(0.0, (grid_size - 1) as f64);
            let i0 = u.floor() as usize;
            let i1 = (i0 + 1).min(grid_size - 1);
            (i0, i1, (u - i0 as f64) as f32)
        })
        .collect()
}

/// Result of upsampling: class and confidence per frame pixel, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct UpsampledArgmax {
    pub class: Vec<u16>,
    pub confidence: Vec<f32>,
}

/// `exp(x)` for `x <= 0` (larger values are not needed: scores minus their maximum), accurate to
/// a few 1e-7 relative, with plain f32 arithmetic that the compiler vectorises (no libm call):
/// `x = n ln 2 + r`, a degree-6 polynomial for `e^r`, `2^n` from the exponent bits.
#[inline(always)]
fn exp_nonpositive(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    // 1.5 * 2^23: adding and subtracting it rounds to the nearest integer.
    const ROUND: f32 = 12_582_912.0;
    // Not `clamp`/`max`/`as i32`: their NaN and saturation rules keep the loop scalar.
    let x = if x < -87.0 { -87.0 } else { x };
    let t = x * LOG2E + ROUND;
    let n = t - ROUND;
    let r = x - n * LN2_HI - n * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // The low mantissa bits of `t` hold n (two's complement): 2^n from the exponent field.
    let scale = f32::from_bits(
        t.to_bits()
            .wrapping_sub(ROUND.to_bits())
            .wrapping_add(127)
            .wrapping_shl(23),
    );
    p * scale
}

/// Per grid cell: argmax channel, its score, and for softmax the log-sum-exp and the argmax's
/// probability.
#[derive(Clone, Copy)]
struct CellStats {
    class: u16,
    best: f32,
    lse: f32,
    p_best: f32,
}

/// Lanes of the per-cell reductions (independent accumulators the compiler keeps in vectors).
const LANES: usize = 8;

fn cell_stats(scores: &[f32], softmax: bool) -> CellStats {
    // The maximum (order-free, so lane-wise), then its first index: the same as a scan with `>`.
    let mut lane_max = [f32::NEG_INFINITY; LANES];
    let chunks = scores.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for k in 0..LANES {
            lane_max[k] = lane_max[k].max(c[k]);
        }
    }
    let mut best_v = f32::NEG_INFINITY;
    for &v in lane_max.iter().chain(rest) {
        if v > best_v {
            best_v = v;
        }
    }
    let class = if best_v == f32::NEG_INFINITY {
        0
    } else {
        scores.iter().position(|&v| v == best_v).unwrap_or(0)
    };
    let (lse, p_best) = if softmax {
        let mut lane_sum = [0f32; LANES];
        let chunks = scores.chunks_exact(LANES);
        let rest = chunks.remainder();
        for c in chunks {
            for k in 0..LANES {
                lane_sum[k] += exp_nonpositive(c[k] - best_v);
            }
        }
        let sum: f32 = lane_sum.iter().sum::<f32>()
            + rest
                .iter()
                .map(|&v| exp_nonpositive(v - best_v))
                .sum::<f32>();
        (best_v + sum.ln(), 1.0 / sum)
    } else {
        (0.0, 0.0)
    };
    CellStats {
        class: class as u16,
        best: best_v,
        lse,
        p_best,
    }
}

/// Argmax over channels of the scores bilinearly upsampled to `frame_w x frame_h` (half-pixel
/// centres, edges clamped, like `align_corners=False`). `input_w/h` is the model input size the
/// grid covers and `placement` where the frame lies in it. Never materialises the upsampled
/// volume: per grid cell the argmax, its score and log-sum-exp are computed once; where the four
/// cells around a pixel share their argmax, that class is the argmax of any convex blend of them
/// (exact shortcut, and its softmax probability is the blend of the cells' own); only the other
/// pixels blend all channels of their four cells.
pub fn upsample_argmax(
    grid: ScoreGrid<'_>,
    fit: InputToFrame,
    confidence: Confidence,
    min_score: Option<f32>,
) -> UpsampledArgmax {
    let InputToFrame {
        input_w,
        input_h,
        placement,
        frame_w,
        frame_h,
    } = fit;
    let cells = grid.width * grid.height;
    let ch = grid.channels;
    if cells == 0 || ch == 0 || grid.data.len() < cells * ch {
        return UpsampledArgmax {
            class: vec![0; frame_w * frame_h],
            confidence: vec![0.0; frame_w * frame_h],
        };
    }
    // Channels of a cell contiguous (NHWC); an NCHW grid is transposed once.
    let transposed: Vec<f32>;
    let data: &[f32] = match grid.layout {
        Layout::NHWC => &grid.data[..cells * ch],
        Layout::NCHW => {
            let mut t = vec![0f32; cells * ch];
            t.par_chunks_mut(ch).enumerate().for_each(|(cell, out)| {
                for (c, v) in out.iter_mut().enumerate() {
                    *v = grid.data[c * cells + cell];
                }
            });
            transposed = t;
            &transposed
        }
    };
    let softmax = confidence == Confidence::Softmax;
    let stats: Vec<CellStats> = data
        .par_chunks(ch)
        .with_min_len(256)
        .map(|scores| cell_stats(scores, softmax))
        .collect();
    let xs = axis_samples(frame_w, grid.width, input_w, placement.x0, placement.width);
    let ys = axis_samples(
        frame_h,
        grid.height,
        input_h,
        placement.y0,
        placement.height,
    );
    let mut class = vec![0u16; frame_w * frame_h];
    let mut conf = vec![0f32; frame_w * frame_h];
    class
        .par_chunks_mut(frame_w.max(1))
        .zip(conf.par_chunks_mut(frame_w.max(1)))
        .enumerate()
        .for_each(|(y, (crow, frow))| {
            let (y0, y1, wy) = ys[y];
            let mut scratch = vec![0f32; ch];
            for (x, &(x0, x1, wx)) in xs.iter().enumerate() {
                let idx = [
                    y0 * grid.width + x0,
                    y0 * grid.width + x1,
                    y1 * grid.width + x0,
                    y1 * grid.width + x1,
                ];
                let w = [
                    (1.0 - wy) * (1.0 - wx),
                    (1.0 - wy) * wx,
                    wy * (1.0 - wx),
                    wy * wx,
                ];
                let st = idx.map(|i| stats[i]);
                let c0 = st[0].class;
                let (c, score, confidence_value) = if st.iter().all(|s| s.class == c0) {
                    let score: f32 = (0..4).map(|k| w[k] * st[k].best).sum();
                    let conf = match confidence {
                        Confidence::Score => score,
                        Confidence::Softmax => (0..4).map(|k| w[k] * st[k].p_best).sum(),
                    };
                    (c0 as usize, score, conf)
                } else {
                    scratch.iter_mut().for_each(|v| *v = 0.0);
                    for k in 0..4 {
                        let src = &data[idx[k] * ch..(idx[k] + 1) * ch];
                        for (v, &s) in scratch.iter_mut().zip(src) {
                            *v += w[k] * s;
                        }
                    }
                    let mut best = 0usize;
                    let mut best_v = f32::NEG_INFINITY;
                    for (c, &v) in scratch.iter().enumerate() {
                        if v > best_v {
                            best_v = v;
                            best = c;
                        }
                    }
                    let conf = match confidence {
                        Confidence::Score => best_v,
                        Confidence::Softmax => (0..4)
                            .map(|k| w[k] * (data[idx[k] * ch + best] - st[k].lse).exp())
                            .sum(),
                    };
                    (best, best_v, conf)
                };
                match min_score {
                    Some(t) if score < t => {
                        crow[x] = u16::MAX;
                        frow[x] = score;
                    }
                    _ => {
                        crow[x] = c as u16;
                        frow[x] = confidence_value;
                    }
                }
            }
        });
    UpsampledArgmax {
        class,
        confidence: conf,
    }
}

/// Nearest-neighbour upsampling of a class map (`width x height`, row-major) to frame size.
pub fn upsample_nearest(
    classes: &[u16],
    width: usize,
    height: usize,
    fit: InputToFrame,
) -> Vec<u16> {
    let InputToFrame {
        input_w,
        input_h,
        placement,
        frame_w,
        frame_h,
    } = fit;
    let index =
        |frame_size: usize, grid: usize, input: usize, start: f64, extent: f64| -> Vec<usize> {
            let r = grid as f64 / input as f64;
            (0..frame_size)
                .map(|x| {
                    let u = (start + (x as f64 + 0.5) * extent / frame_size as f64) * r;
                    (u.floor().max(0.0) as usize).min(grid - 1)
                })
                .collect()
        };
    let xs = index(frame_w, width, input_w, placement.x0, placement.width);
    let ys = index(frame_h, height, input_h, placement.y0, placement.height);
    let mut out = vec![0u16; frame_w * frame_h];
    out.par_chunks_mut(frame_w)
        .enumerate()
        .for_each(|(y, row)| {
            let src = &classes[ys[y] * width..(ys[y] + 1) * width];
            for (o, &x) in row.iter_mut().zip(&xs) {
                *o = src[x];
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upsampled_argmax_matches_full_interpolation() {
        // 3x2 grid, 3 channels, random-ish logits; compare with brute-force interpolation.
        let data: Vec<f32> = (0..18)
            .map(|i| ((i * 37 % 11) as f32) * 0.3 - 1.0)
            .collect();
        let grid = ScoreGrid {
            data: &data,
            width: 3,
            height: 2,
            channels: 3,
            layout: Layout::NHWC,
        };
        let pl = Placement {
            x0: 0.0,
            y0: 0.0,
            width: 3.0,
            height: 2.0,
        };
        let out = upsample_argmax(
            grid,
            InputToFrame {
                input_w: 3,
                input_h: 2,
                placement: pl,
                frame_w: 13,
                frame_h: 7,
            },
            Confidence::Softmax,
            None,
        );
        for y in 0..7 {
            for x in 0..13 {
                let u = (((x as f64 + 0.5) * 3.0 / 13.0) - 0.5).clamp(0.0, 2.0);
                let v = (((y as f64 + 0.5) * 2.0 / 7.0) - 0.5).clamp(0.0, 1.0);
                let (x0, y0) = (u.floor() as usize, v.floor() as usize);
                let (x1, y1) = ((x0 + 1).min(2), (y0 + 1).min(1));
                let (wx, wy) = ((u - x0 as f64) as f32, (v - y0 as f64) as f32);
                let at = |yy: usize, xx: usize, c: usize| data[(yy * 3 + xx) * 3 + c];
                let s: Vec<f32> = (0..3)
                    .map(|c| {
                        (1.0 - wy) * ((1.0 - wx) * at(y0, x0, c) + wx * at(y0, x1, c))
                            + wy * ((1.0 - wx) * at(y1, x0, c) + wx * at(y1, x1, c))
                    })
                    .collect();
                let best = (0..3).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap();
                assert_eq!(out.class[y * 13 + x] as usize, best, "pixel {x},{y}");
                let c = out.confidence[y * 13 + x];
                assert!(c > 0.0 && c <= 1.0);
            }
        }
        // The same grid in NCHW gives the same answer.
        let mut nchw = vec![0f32; 18];
        for cell in 0..6 {
            for c in 0..3 {
                nchw[c * 6 + cell] = data[cell * 3 + c];
            }
        }
        let g2 = ScoreGrid {
            data: &nchw,
            width: 3,
            height: 2,
            channels: 3,
            layout: Layout::NCHW,
        };
        assert_eq!(
            upsample_argmax(
                g2,
                InputToFrame {
                    input_w: 3,
                    input_h: 2,
                    placement: pl,
                    frame_w: 13,
                    frame_h: 7
                },
                Confidence::Softmax,
                None
            ),
            out
        );
    }

    #[test]
    fn nearest_upsampling_of_class_maps() {
        let classes = vec![1u16, 2, 3, 4];
        let pl = Placement {
            x0: 0.0,
            y0: 0.0,
            width: 2.0,
            height: 2.0,
        };
        let out = upsample_nearest(
            &classes,
            2,
            2,
            InputToFrame {
                input_w: 2,
                input_h: 2,
                placement: pl,
                frame_w: 4,
                frame_h: 2,
            },
        );
        assert_eq!(out, vec![1, 1, 2, 2, 3, 3, 4, 4]);
    }

    #[test]
    fn fast_exp_matches_libm() {
        let mut worst = 0f32;
        // Down to -87 (below that the result is clamped to about 1.6e-38, negligible in a sum
        // that contains exp(0) = 1).
        for i in 0..174_000 {
            let x = -(i as f32) * 0.0005;
            let (a, b) = (exp_nonpositive(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 1e-6, "relative error {worst}");
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert!(exp_nonpositive(-1000.0) < 1e-37);
    }

    #[test]
    fn cell_stats_take_the_first_maximum_and_the_softmax() {
        let scores: Vec<f32> = (0..151)
            .map(|c| ((c * 53 % 17) as f32) * 0.7 - 3.0)
            .collect();
        let st = cell_stats(&scores, true);
        let best = scores.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let first = scores.iter().position(|&v| v == best).unwrap();
        assert_eq!((st.class as usize, st.best), (first, best));
        let sum: f64 = scores.iter().map(|&v| ((v - best) as f64).exp()).sum();
        assert!((st.lse as f64 - (best as f64 + sum.ln())).abs() < 1e-5);
        assert!((st.p_best as f64 - 1.0 / sum).abs() < 1e-6);
    }
}
