//! The Whisper network (openai/whisper `model.py`) on CTranslate2 weights: an audio encoder
//! (two conv1d + GELU, sinusoidal positions, pre-LN transformer) and a text decoder (learned
//! positions, causal self-attention with a KV cache, cross-attention, tied output embedding).

use ndarray::{concatenate, s, Array1, Array2, ArrayView2, Axis};
use rayon::prelude::*;

use super::ct2::{Ct2Error, Ct2Model};
use super::kernels;
use super::mel::N_FRAMES;

/// A linear layer `y = x W^T + b` with W stored `[out, in]` as in the file.
#[derive(Debug, Clone)]
pub struct Linear {
    weight: Array2<f32>,
    bias: Option<Array1<f32>>,
}

impl Linear {
    fn load(m: &Ct2Model, prefix: &str, out: usize, inp: usize) -> Result<Self, Ct2Error> {
        let weight = m.f32_tensor(&format!("{prefix}/weight"), &[out, inp])?;
        let weight =
            Array2::from_shape_vec((out, inp), weight).map_err(|e| shape_err(m, prefix, e))?;
        let bias_name = format!("{prefix}/bias");
        let bias = if m.get(&bias_name).is_ok() {
            Some(Array1::from(m.f32_tensor(&bias_name, &[out])?))
        } else {
            None
        };
        Ok(Linear { weight, bias })
    }

    pub fn out_dim(&self) -> usize {
        self.weight.nrows()
    }

    /// `x [n, in] -> [n, out]`. Long inputs are split over rayon threads by rows; short ones
    /// (decoder steps) by output features, so a single token also uses every core.
    pub fn forward(&self, x: ArrayView2<f32>) -> Array2<f32> {
        let n = x.nrows();
        let mut y = if n >= 32 {
            let chunk = n.div_ceil(rayon::current_num_threads().max(1) * 2).max(16);
            let parts: Vec<Array2<f32>> = (0..n)
                .step_by(chunk)
                .collect::<Vec<_>>()
                .into_par_iter()
                .map(|start| {
                    let end = (start + chunk).min(n);
                    x.slice(s![start..end, ..]).dot(&self.weight.t())
                })
                .collect();
            let views: Vec<_> = parts.iter().map(|p| p.view()).collect();
            concatenate(Axis(0), &views).unwrap_or_else(|_| x.dot(&self.weight.t()))
        } else {
            matmul_t_small(x, self.weight.view())
        };
        if let Some(b) = &self.bias {
            y += b;
        }
        y
    }
}

/// `x W^T` for a few rows of `x` (decoder steps): matrix-vector products over blocks of W's
/// rows on rayon threads ([`kernels::par_gemv`]). Unlike a general matrix product this never
/// copies (packs) W, which for the 51865-row output embedding would cost more than the
/// arithmetic.
fn matmul_t_small(x: ArrayView2<f32>, w: ArrayView2<f32>) -> Array2<f32> {
    let (n, out) = (x.nrows(), w.nrows());
    let Some(w_rows) = w.as_slice() else {
        return x.dot(&w.t());
    };
    let mut y = Array2::<f32>::zeros((n, out));
    for (x_row, mut y_row) in x.axis_iter(Axis(0)).zip(y.axis_iter_mut(Axis(0))) {
        let x_row = x_row.as_standard_layout();
        match (x_row.as_slice(), y_row.as_slice_mut()) {
            (Some(xs), Some(ys)) => kernels::par_gemv(w_rows, w.ncols(), xs, ys),
            _ => y_row.assign(&w.dot(&x_row)),
        }
    }
    y
}

fn shape_err(m: &Ct2Model, name: &str, e: ndarray::ShapeError) -> Ct2Error {
    Ct2Error::Variable {
        path: m.path.clone(),
        name: name.to_string(),
        reason: e.to_string(),
    }
}

/// Layer normalisation over the last axis (eps 1e-5, as torch.nn.LayerNorm).
#[derive(Debug, Clone)]
struct LayerNorm {
    gamma: Array1<f32>,
    beta: Array1<f32>,
}

impl LayerNorm {
    fn load(m: &Ct2Model, prefix: &str, dim: usize) -> Result<Self, Ct2Error> {
        Ok(LayerNorm {
            gamma: Array1::from(m.f32_tensor(&format!("{prefix}/gamma"), &[dim])?),
            beta: Array1::from(m.f32_tensor(&format!("{prefix}/beta"), &[dim])?),
        })
    }

    fn forward(&self, x: ArrayView2<f32>) -> Array2<f32> {
        let mut y = x.to_owned();
        let d = x.ncols() as f32;
        y.axis_iter_mut(Axis(0)).for_each(|mut row| {
            let mean = row.sum() / d;
            let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / d;
            let inv = 1.0 / (var + 1e-5).sqrt();
            for ((v, g), b) in row.iter_mut().zip(&self.gamma).zip(&self.beta) {
                *v = (*v - mean) * inv * g + b;
            }
        });
        y
    }
}

/// erf with |error| < 1.2e-7 (Numerical Recipes' erfc Chebyshev fit), for exact GELU.
fn erf(x: f32) -> f32 {
    let z = f64::from(x).abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let erfc = t * poly.exp();
    let r = 1.0 - erfc;
    (if x >= 0.0 { r } else { -r }) as f32
}

/// GELU as torch's default (`0.5 x (1 + erf(x / sqrt 2))`), which Whisper uses everywhere.
fn gelu_inplace(x: &mut Array2<f32>) {
    let gelu = |v: f32| 0.5 * v * (1.0 + erf(v * std::f32::consts::FRAC_1_SQRT_2));
    match x.as_slice_mut() {
        Some(values) => values.par_iter_mut().for_each(|v| *v = gelu(*v)),
        None => x.mapv_inplace(gelu),
    }
}

/// Row-wise softmax in place.
fn softmax_rows(x: &mut Array2<f32>) {
    x.axis_iter_mut(Axis(0)).for_each(|mut row| {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        row.mapv_inplace(|v| {
            let e = (v - max).exp();
            sum += e;
            e
        });
        row.mapv_inplace(|v| v / sum);
    });
}

/// Scaled dot-product attention of `q [n, d]` over `k, v [m, d]` split into heads; `causal_offset`
/// masks keys after query position i + offset (decoder self-attention).
fn attention(
    q: ArrayView2<f32>,
    k: ArrayView2<f32>,
    v: ArrayView2<f32>,
    heads: usize,
    causal_offset: Option<usize>,
) -> Array2<f32> {
    let (n, d) = q.dim();
    let dh = d / heads;
    // Whisper scales q and k by dh^-0.25 each; the product is the usual 1/sqrt(dh).
    let scale = 1.0 / (dh as f32).sqrt();
    let outs: Vec<Array2<f32>> = (0..heads)
        .into_par_iter()
        .map(|h| {
            let cols = s![.., h * dh..(h + 1) * dh];
            let (kh, vh) = (k.slice(cols), v.slice(cols));
            if n <= SMALL_QUERY_ROWS {
                return few_query_attention(q.slice(cols), kh, vh, scale, causal_offset);
            }
            let mut scores = q.slice(cols).dot(&kh.t());
            scores *= scale;
            if let Some(offset) = causal_offset {
                for (i, mut row) in scores.axis_iter_mut(Axis(0)).enumerate() {
                    let len = row.len();
                    row.slice_mut(s![(i + offset + 1).min(len)..])
                        .fill(f32::NEG_INFINITY);
                }
            }
            softmax_rows(&mut scores);
            scores.dot(&vh)
        })
        .collect();
    let mut out = Array2::<f32>::zeros((n, d));
    for (h, o) in outs.iter().enumerate() {
        out.slice_mut(s![.., h * dh..(h + 1) * dh]).assign(o);
    }
    out
}

/// Decoder steps have one query row (a few for the prompt): below this, attention is done with
/// matrix-vector products and row sums instead of matrix products that copy K and V.
const SMALL_QUERY_ROWS: usize = 8;

/// One head's attention for a few query rows: scores = K q, softmax, out = sum_j p_j v_j, on
/// the contiguous head slices of K's and V's rows.
fn few_query_attention(
    q: ArrayView2<f32>,
    k: ArrayView2<f32>,
    v: ArrayView2<f32>,
    scale: f32,
    causal_offset: Option<usize>,
) -> Array2<f32> {
    let mut out = Array2::<f32>::zeros((q.nrows(), v.ncols()));
    let mut scores = Vec::with_capacity(k.nrows());
    for (i, mut out_row) in out.axis_iter_mut(Axis(0)).enumerate() {
        let keys = causal_offset.map_or(k.nrows(), |o| (i + o + 1).min(k.nrows()));
        let q_row = q.row(i).to_vec();
        scores.clear();
        scores.extend(k.slice(s![..keys, ..]).axis_iter(Axis(0)).map(
            |k_row| match k_row.as_slice() {
                Some(ks) => kernels::dot(ks, &q_row),
                None => k_row.dot(&q.row(i)),
            },
        ));
        let max = scores
            .iter()
            .map(|x| x * scale)
            .fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0f32;
        for s in scores.iter_mut() {
            *s = (*s * scale - max).exp();
            sum += *s;
        }
        let out_slice = out_row.as_slice_mut();
        match out_slice {
            Some(o) => {
                for (p, v_row) in scores.iter().zip(v.axis_iter(Axis(0))) {
                    match v_row.as_slice() {
                        Some(vs) => kernels::axpy(p / sum, vs, o),
                        None => o
                            .iter_mut()
                            .zip(v_row.iter())
                            .for_each(|(o, x)| *o += p / sum * x),
                    }
                }
            }
            None => {
                for (p, v_row) in scores.iter().zip(v.axis_iter(Axis(0))) {
                    out_row.scaled_add(p / sum, &v_row);
                }
            }
        }
    }
    out
}

/// Two-layer MLP with GELU and its pre-LN.
#[derive(Debug, Clone)]
struct FeedForward {
    norm: LayerNorm,
    fc1: Linear,
    fc2: Linear,
}

impl FeedForward {
    fn load(m: &Ct2Model, prefix: &str, d: usize) -> Result<Self, Ct2Error> {
        let norm = LayerNorm::load(m, &format!("{prefix}/layer_norm"), d)?;
        let hidden = m
            .get(&format!("{prefix}/linear_0/weight"))?
            .shape
            .first()
            .copied()
            .unwrap_or(0);
        Ok(FeedForward {
            norm,
            fc1: Linear::load(m, &format!("{prefix}/linear_0"), hidden, d)?,
            fc2: Linear::load(m, &format!("{prefix}/linear_1"), d, hidden)?,
        })
    }

    /// `x + mlp(ln(x))`
    fn residual(&self, x: &mut Array2<f32>) {
        let mut h = self.fc1.forward(self.norm.forward(x.view()).view());
        gelu_inplace(&mut h);
        *x += &self.fc2.forward(h.view());
    }
}

/// Self-attention with fused q/k/v (CTranslate2 `linear_0` is `[3d, d]`) and output `linear_1`.
#[derive(Debug, Clone)]
struct SelfAttention {
    norm: LayerNorm,
    qkv: Linear,
    out: Linear,
}

impl SelfAttention {
    fn load(m: &Ct2Model, prefix: &str, d: usize) -> Result<Self, Ct2Error> {
        Ok(SelfAttention {
            norm: LayerNorm::load(m, &format!("{prefix}/layer_norm"), d)?,
            qkv: Linear::load(m, &format!("{prefix}/linear_0"), 3 * d, d)?,
            out: Linear::load(m, &format!("{prefix}/linear_1"), d, d)?,
        })
    }
}

/// Cross-attention: query `linear_0`, fused key/value on the encoder output `linear_1`
/// (`[2d, d]`), output `linear_2`.
#[derive(Debug, Clone)]
struct CrossAttention {
    norm: LayerNorm,
    q: Linear,
    kv: Linear,
    out: Linear,
}

/// The audio encoder.
#[derive(Debug, Clone)]
struct Encoder {
    /// conv1 as a linear map of im2col rows: weight `[d, n_mels * 3]`.
    conv1: Linear,
    /// conv2 likewise: weight `[d, d * 3]`.
    conv2: Linear,
    positions: Array2<f32>, // [1500, d]
    layers: Vec<(SelfAttention, FeedForward)>,
    norm: LayerNorm,
}

/// One decoder layer.
#[derive(Debug, Clone)]
struct DecoderLayer {
    self_attn: SelfAttention,
    cross: CrossAttention,
    ffn: FeedForward,
}

/// The text decoder.
#[derive(Debug, Clone)]
struct Decoder {
    embeddings: Array2<f32>, // [vocab, d], also the output projection
    positions: Array2<f32>,  // [448, d]
    layers: Vec<DecoderLayer>,
    norm: LayerNorm,
}

/// Model sizes read from the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    pub n_mels: usize,
    pub d_model: usize,
    pub heads: usize,
    pub encoder_layers: usize,
    pub decoder_layers: usize,
    pub vocab: usize,
    pub max_text_positions: usize,
}

/// A loaded Whisper model.
#[derive(Debug, Clone)]
pub struct Whisper {
    pub dims: Dims,
    encoder: Encoder,
    decoder: Decoder,
}

/// Encoder output of one window with the cross-attention keys/values of every layer.
#[derive(Debug, Clone)]
pub struct AudioFeatures {
    cross_kv: Vec<(Array2<f32>, Array2<f32>)>,
}

/// The decoder's self-attention cache: keys and values of every position so far, per layer.
#[derive(Debug, Clone, Default)]
pub struct KvCache {
    layers: Vec<(Array2<f32>, Array2<f32>)>,
    len: usize,
}

impl KvCache {
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

fn count_layers(m: &Ct2Model, prefix: &str) -> usize {
    (0..)
        .take_while(|i| {
            m.get(&format!("{prefix}/layer_{i}/ffn/linear_0/weight"))
                .is_ok()
        })
        .count()
}

fn matrix(m: &Ct2Model, name: &str, rows: usize, cols: usize) -> Result<Array2<f32>, Ct2Error> {
    let v = m.f32_tensor(name, &[rows, cols])?;
    Array2::from_shape_vec((rows, cols), v).map_err(|e| shape_err(m, name, e))
}

impl Whisper {
    /// Map a CTranslate2 `WhisperSpec` file onto the network.
    pub fn from_ct2(m: &Ct2Model) -> Result<Self, Ct2Error> {
        if m.spec != "WhisperSpec" {
            return Err(Ct2Error::Format {
                path: m.path.clone(),
                reason: format!("spec is {}, not WhisperSpec", m.spec),
            });
        }
        let conv1 = m.get("encoder/conv1/weight")?;
        let [d_model, n_mels, 3] = conv1.shape[..] else {
            return Err(Ct2Error::Variable {
                path: m.path.clone(),
                name: "encoder/conv1/weight".into(),
                reason: format!("shape {:?} is not [d, mels, 3]", conv1.shape),
            });
        };
        let heads = m.scalar("encoder/num_heads")? as usize;
        if heads == 0 || d_model % heads != 0 {
            return Err(Ct2Error::Variable {
                path: m.path.clone(),
                name: "encoder/num_heads".into(),
                reason: format!("{heads} heads do not divide width {d_model}"),
            });
        }
        let vocab = m
            .get("decoder/embeddings/weight")?
            .shape
            .first()
            .copied()
            .filter(|&v| v > 0)
            .ok_or_else(|| Ct2Error::Variable {
                path: m.path.clone(),
                name: "decoder/embeddings/weight".into(),
                reason: "no token embeddings".into(),
            })?;
        let max_text_positions = m
            .get("decoder/position_encodings/encodings")?
            .shape
            .first()
            .copied()
            .unwrap_or(0);
        let d = d_model;
        let mut enc_layers = Vec::new();
        for i in 0..count_layers(m, "encoder") {
            let p = format!("encoder/layer_{i}");
            enc_layers.push((
                SelfAttention::load(m, &format!("{p}/self_attention"), d)?,
                FeedForward::load(m, &format!("{p}/ffn"), d)?,
            ));
        }
        let mut dec_layers = Vec::new();
        for i in 0..count_layers(m, "decoder") {
            let p = format!("decoder/layer_{i}");
            let a = format!("{p}/attention");
            dec_layers.push(DecoderLayer {
                self_attn: SelfAttention::load(m, &format!("{p}/self_attention"), d)?,
                cross: CrossAttention {
                    norm: LayerNorm::load(m, &format!("{a}/layer_norm"), d)?,
                    q: Linear::load(m, &format!("{a}/linear_0"), d, d)?,
                    kv: Linear::load(m, &format!("{a}/linear_1"), 2 * d, d)?,
                    out: Linear::load(m, &format!("{a}/linear_2"), d, d)?,
                },
                ffn: FeedForward::load(m, &format!("{p}/ffn"), d)?,
            });
        }
        let encoder = Encoder {
            conv1: Linear {
                weight: reshape3(m, "encoder/conv1/weight", d, n_mels)?,
                bias: Some(Array1::from(m.f32_tensor("encoder/conv1/bias", &[d])?)),
            },
            conv2: Linear {
                weight: reshape3(m, "encoder/conv2/weight", d, d)?,
                bias: Some(Array1::from(m.f32_tensor("encoder/conv2/bias", &[d])?)),
            },
            positions: matrix(m, "encoder/position_encodings/encodings", N_FRAMES / 2, d)?,
            layers: enc_layers,
            norm: LayerNorm::load(m, "encoder/layer_norm", d)?,
        };
        let decoder = Decoder {
            embeddings: matrix(m, "decoder/embeddings/weight", vocab, d)?,
            positions: matrix(
                m,
                "decoder/position_encodings/encodings",
                max_text_positions,
                d,
            )?,
            layers: dec_layers,
            norm: LayerNorm::load(m, "decoder/layer_norm", d)?,
        };
        Ok(Whisper {
            dims: Dims {
                n_mels,
                d_model,
                heads,
                encoder_layers: encoder.layers.len(),
                decoder_layers: decoder.layers.len(),
                vocab,
                max_text_positions,
            },
            encoder,
            decoder,
        })
    }

    /// Encode one 30 s window of log-mel frames `[n_mels, 3000]`.
    pub fn encode(&self, mel: ArrayView2<f32>) -> AudioFeatures {
        let enc = &self.encoder;
        let heads = self.dims.heads;
        // conv1: kernel 3, stride 1, padding 1, as im2col rows [frames, mels*3] (index c*3+k).
        let mut x = conv1d(mel.t(), &enc.conv1, 1);
        gelu_inplace(&mut x);
        // conv2: kernel 3, stride 2, padding 1 -> 1500 frames of 20 ms.
        let mut x = conv1d(x.view(), &enc.conv2, 2);
        gelu_inplace(&mut x);
        let n = x.nrows().min(enc.positions.nrows());
        let mut x = x.slice(s![..n, ..]).to_owned();
        x += &enc.positions.slice(s![..n, ..]);
        let d = self.dims.d_model;
        for (attn, ffn) in &enc.layers {
            let h = attn.norm.forward(x.view());
            let qkv = attn.qkv.forward(h.view());
            let a = attention(
                qkv.slice(s![.., ..d]),
                qkv.slice(s![.., d..2 * d]),
                qkv.slice(s![.., 2 * d..]),
                heads,
                None,
            );
            x += &attn.out.forward(a.view());
            ffn.residual(&mut x);
        }
        let x = enc.norm.forward(x.view());
        let cross_kv = self
            .decoder
            .layers
            .iter()
            .map(|l| {
                let kv = l.cross.kv.forward(x.view());
                (
                    kv.slice(s![.., ..d]).to_owned(),
                    kv.slice(s![.., d..]).to_owned(),
                )
            })
            .collect();
        AudioFeatures { cross_kv }
    }

    /// Run the decoder on `tokens` following what `cache` already holds and return the logits
    /// `[tokens, vocab]` (float32) of the new positions. Past `max_text_positions` this returns
    /// `None` (the caller stops decoding).
    pub fn decode(
        &self,
        tokens: &[u32],
        audio: &AudioFeatures,
        cache: &mut KvCache,
    ) -> Option<Array2<f32>> {
        let dec = &self.decoder;
        let d = self.dims.d_model;
        let offset = cache.len;
        if offset + tokens.len() > dec.positions.nrows() || tokens.is_empty() {
            return None;
        }
        let mut x = Array2::<f32>::zeros((tokens.len(), d));
        for (i, &t) in tokens.iter().enumerate() {
            let t = (t as usize).min(dec.embeddings.nrows() - 1);
            let mut row = x.row_mut(i);
            row.assign(&dec.embeddings.row(t));
            row += &dec.positions.row(offset + i);
        }
        if cache.layers.len() != dec.layers.len() {
            cache.layers = vec![(Array2::zeros((0, d)), Array2::zeros((0, d))); dec.layers.len()];
        }
        for (layer, ((k_cache, v_cache), (cross_k, cross_v))) in dec
            .layers
            .iter()
            .zip(cache.layers.iter_mut().zip(&audio.cross_kv))
        {
            let h = layer.self_attn.norm.forward(x.view());
            let qkv = layer.self_attn.qkv.forward(h.view());
            let k_all =
                concatenate(Axis(0), &[k_cache.view(), qkv.slice(s![.., d..2 * d])]).ok()?;
            let v_all = concatenate(Axis(0), &[v_cache.view(), qkv.slice(s![.., 2 * d..])]).ok()?;
            let a = attention(
                qkv.slice(s![.., ..d]),
                k_all.view(),
                v_all.view(),
                self.dims.heads,
                Some(offset),
            );
            *k_cache = k_all;
            *v_cache = v_all;
            x += &layer.self_attn.out.forward(a.view());
            let h = layer.cross.norm.forward(x.view());
            let q = layer.cross.q.forward(h.view());
            let a = attention(
                q.view(),
                cross_k.view(),
                cross_v.view(),
                self.dims.heads,
                None,
            );
            x += &layer.cross.out.forward(a.view());
            layer.ffn.residual(&mut x);
        }
        cache.len += tokens.len();
        let x = dec.norm.forward(x.view());
        // Tied output embedding: logits = x E^T (CTranslate2 aliases decoder/projection to it).
        Some(matmul_t_small(x.view(), dec.embeddings.view()))
    }
}

/// A `[out, in, 3]` conv weight as `[out, in*3]`.
fn reshape3(m: &Ct2Model, name: &str, out: usize, inp: usize) -> Result<Array2<f32>, Ct2Error> {
    let v = m.f32_tensor(name, &[out, inp, 3])?;
    Array2::from_shape_vec((out, inp * 3), v).map_err(|e| shape_err(m, name, e))
}

/// Conv1d with kernel 3 and padding 1 over time-major input `[t, c]` -> `[t / stride, out]`,
/// by im2col and one matrix product per row block.
fn conv1d(x: ArrayView2<f32>, conv: &Linear, stride: usize) -> Array2<f32> {
    let (t_in, c) = x.dim();
    let t_out = (t_in + 2 - 3) / stride + 1;
    let width = c * 3;
    let mut cols = vec![0f32; t_out * width];
    cols.par_chunks_mut(width.max(1))
        .enumerate()
        .for_each(|(t, row)| {
            for k in 0..3 {
                let src = (t * stride + k) as isize - 1;
                if src < 0 || src as usize >= t_in {
                    continue;
                }
                for (ch, v) in x.row(src as usize).iter().enumerate() {
                    row[ch * 3 + k] = *v;
                }
            }
        });
    let cols = Array2::from_shape_vec((t_out, width), cols)
        .unwrap_or_else(|_| Array2::zeros((t_out, width)));
    conv.forward(cols.view())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erf_matches_known_values() {
        for (x, want) in [
            (0.0, 0.0),
            (0.5, 0.520_499_9),
            (1.0, 0.842_700_8),
            (-2.0, -0.995_322_3),
        ] {
            assert!((erf(x) - want).abs() < 1e-6, "erf({x})");
        }
    }

    #[test]
    fn conv1d_matches_direct_sum() {
        // 4 frames, 2 channels in, 1 channel out.
        let x = Array2::from_shape_vec((4, 2), vec![1., 2., 3., 4., 5., 6., 7., 8.]).unwrap();
        // weight[o=0][c][k] flattened as c*3+k
        let w = Array2::from_shape_vec((1, 6), vec![1., 0., -1., 0.5, 0.5, 0.5]).unwrap();
        let conv = Linear {
            weight: w.clone(),
            bias: Some(Array1::from(vec![0.25])),
        };
        let y = conv1d(x.view(), &conv, 1);
        for t in 0..4 {
            let mut want = 0.25;
            for c in 0..2 {
                for k in 0..3 {
                    let src = t as isize + k as isize - 1;
                    if (0..4).contains(&src) {
                        want += w[[0, c * 3 + k]] * x[[src as usize, c]];
                    }
                }
            }
            assert!((y[[t, 0]] - want).abs() < 1e-6, "t={t}");
        }
        let y2 = conv1d(x.view(), &conv, 2);
        assert_eq!(y2.dim(), (2, 1));
        assert!((y2[[1, 0]] - y[[2, 0]]).abs() < 1e-6);
    }
}
