//! The MiniLM-L6 BERT encoder (6 layers, 384 hidden, 12 heads, GELU, LayerNorm eps 1e-12)
//! read from a safetensors file (u64 LE header length, JSON header, raw little-endian f32),
//! with sentence-transformers' mean pooling and L2 normalisation.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use ndarray::{s, Array1, Array2, ArrayView1, Axis};

use super::EmbedError;

/// all-MiniLM-L6-v2's shape (config.json).
pub const HIDDEN: usize = 384;
pub const LAYERS: usize = 6;
pub const HEADS: usize = 12;
pub const INTERMEDIATE: usize = 1536;
pub const LAYER_NORM_EPS: f32 = 1e-12;

/// The tensors of a safetensors file, as f32 (F32 tensors only; others are skipped).
#[derive(Debug)]
pub struct SafeTensors {
    path: PathBuf,
    tensors: HashMap<String, (Vec<usize>, Vec<f32>)>,
}

#[derive(serde::Deserialize)]
struct TensorInfo {
    dtype: String,
    shape: Vec<usize>,
    data_offsets: [usize; 2],
}

impl SafeTensors {
    /// Read and parse a whole safetensors file.
    pub fn read(path: &Path) -> Result<Self, EmbedError> {
        let bytes = std::fs::read(path).map_err(|source| EmbedError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&bytes, path)
    }

    /// Parse the bytes of a safetensors file (`path` only names it in errors).
    pub fn parse(bytes: &[u8], path: &Path) -> Result<Self, EmbedError> {
        let bad = |reason: String| EmbedError::Safetensors {
            path: path.to_path_buf(),
            reason,
        };
        let len_bytes: [u8; 8] = bytes
            .get(..8)
            .and_then(|b| b.try_into().ok())
            .ok_or_else(|| bad("shorter than the 8-byte header length".into()))?;
        let header_len = usize::try_from(u64::from_le_bytes(len_bytes))
            .map_err(|_| bad("header length does not fit in memory".into()))?;
        let data_start = 8usize
            .checked_add(header_len)
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| bad(format!("header of {header_len} bytes runs past the end")))?;
        let header: HashMap<String, serde_json::Value> =
            serde_json::from_slice(&bytes[8..data_start])
                .map_err(|e| bad(format!("header is not JSON: {e}")))?;
        let data = &bytes[data_start..];
        let mut tensors = HashMap::new();
        for (name, value) in header {
            if name == "__metadata__" {
                continue;
            }
            let info: TensorInfo =
                serde_json::from_value(value).map_err(|e| bad(format!("tensor {name}: {e}")))?;
            if info.dtype != "F32" {
                continue;
            }
            let [begin, end] = info.data_offsets;
            let count: usize = info.shape.iter().product();
            if end < begin || end > data.len() || end - begin != count * 4 {
                return Err(bad(format!(
                    "tensor {name}: data offsets {begin}..{end} do not hold {count} f32 values in {} data bytes",
                    data.len()
                )));
            }
            let values = data[begin..end]
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            tensors.insert(name, (info.shape, values));
        }
        Ok(SafeTensors {
            path: path.to_path_buf(),
            tensors,
        })
    }

    fn take(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, EmbedError> {
        let (got, values) = self
            .tensors
            .remove(name)
            .ok_or_else(|| EmbedError::Safetensors {
                path: self.path.clone(),
                reason: format!("no f32 tensor {name}"),
            })?;
        if got != shape {
            return Err(EmbedError::Safetensors {
                path: self.path.clone(),
                reason: format!("tensor {name} has shape {got:?}, expected {shape:?}"),
            });
        }
        Ok(values)
    }

    fn matrix(&mut self, name: &str, rows: usize, cols: usize) -> Result<Array2<f32>, EmbedError> {
        let v = self.take(name, &[rows, cols])?;
        Array2::from_shape_vec((rows, cols), v).map_err(|e| EmbedError::Safetensors {
            path: self.path.clone(),
            reason: format!("tensor {name}: {e}"),
        })
    }

    fn vector(&mut self, name: &str, len: usize) -> Result<Array1<f32>, EmbedError> {
        Ok(Array1::from(self.take(name, &[len])?))
    }

    /// A linear layer `name.weight` [out, in] + `name.bias` [out], kept as [in, out].
    fn linear(&mut self, name: &str, inputs: usize, outputs: usize) -> Result<Linear, EmbedError> {
        let w = self.matrix(&format!("{name}.weight"), outputs, inputs)?;
        Ok(Linear {
            weight: w.t().as_standard_layout().to_owned(),
            bias: self.vector(&format!("{name}.bias"), outputs)?,
        })
    }

    fn layer_norm(&mut self, name: &str) -> Result<LayerNorm, EmbedError> {
        Ok(LayerNorm {
            gamma: self.vector(&format!("{name}.weight"), HIDDEN)?,
            beta: self.vector(&format!("{name}.bias"), HIDDEN)?,
        })
    }
}

#[derive(Debug, Clone)]
struct Linear {
    /// [in, out]
    weight: Array2<f32>,
    bias: Array1<f32>,
}

impl Linear {
    fn forward(&self, x: &Array2<f32>) -> Array2<f32> {
        x.dot(&self.weight) + &self.bias
    }
}

#[derive(Debug, Clone)]
struct LayerNorm {
    gamma: Array1<f32>,
    beta: Array1<f32>,
}

impl LayerNorm {
    fn forward(&self, x: &mut Array2<f32>) {
        for mut row in x.rows_mut() {
            let n = row.len() as f32;
            let mean = row.sum() / n;
            let var = row.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>() / n;
            let inv = 1.0 / (var + LAYER_NORM_EPS).sqrt();
            for ((v, g), b) in row.iter_mut().zip(&self.gamma).zip(&self.beta) {
                *v = (*v - mean) * inv * g + b;
            }
        }
    }
}

#[derive(Debug, Clone)]
struct Layer {
    query: Linear,
    key: Linear,
    value: Linear,
    attention_out: Linear,
    attention_norm: LayerNorm,
    intermediate: Linear,
    output: Linear,
    output_norm: LayerNorm,
}

/// The encoder's weights.
#[derive(Debug, Clone)]
pub struct Encoder {
    word: Array2<f32>,
    position: Array2<f32>,
    token_type: Array2<f32>,
    embedding_norm: LayerNorm,
    layers: Vec<Layer>,
}

impl Encoder {
    /// Load all-MiniLM-L6-v2's model.safetensors.
    pub fn load(path: &Path) -> Result<Self, EmbedError> {
        let mut st = SafeTensors::read(path)?;
        let vocab = st
            .tensors
            .get("embeddings.word_embeddings.weight")
            .map(|(shape, _)| shape.first().copied().unwrap_or(0))
            .unwrap_or(0);
        let max_positions = st
            .tensors
            .get("embeddings.position_embeddings.weight")
            .map(|(shape, _)| shape.first().copied().unwrap_or(0))
            .unwrap_or(0);
        let word = st.matrix("embeddings.word_embeddings.weight", vocab, HIDDEN)?;
        let position = st.matrix(
            "embeddings.position_embeddings.weight",
            max_positions,
            HIDDEN,
        )?;
        let token_type = st.matrix("embeddings.token_type_embeddings.weight", 2, HIDDEN)?;
        let embedding_norm = st.layer_norm("embeddings.LayerNorm")?;
        let mut layers = Vec::with_capacity(LAYERS);
        for l in 0..LAYERS {
            let p = format!("encoder.layer.{l}");
            layers.push(Layer {
                query: st.linear(&format!("{p}.attention.self.query"), HIDDEN, HIDDEN)?,
                key: st.linear(&format!("{p}.attention.self.key"), HIDDEN, HIDDEN)?,
                value: st.linear(&format!("{p}.attention.self.value"), HIDDEN, HIDDEN)?,
                attention_out: st.linear(&format!("{p}.attention.output.dense"), HIDDEN, HIDDEN)?,
                attention_norm: st.layer_norm(&format!("{p}.attention.output.LayerNorm"))?,
                intermediate: st.linear(
                    &format!("{p}.intermediate.dense"),
                    HIDDEN,
                    INTERMEDIATE,
                )?,
                output: st.linear(&format!("{p}.output.dense"), INTERMEDIATE, HIDDEN)?,
                output_norm: st.layer_norm(&format!("{p}.output.LayerNorm"))?,
            });
        }
        Ok(Encoder {
            word,
            position,
            token_type,
            embedding_norm,
            layers,
        })
    }

    /// Vocabulary size of the word embeddings.
    pub fn vocab_size(&self) -> usize {
        self.word.nrows()
    }

    /// The last hidden state [tokens, HIDDEN] of one sequence of token ids (ids past the
    /// vocabulary and positions past the table are errors).
    pub fn hidden_states(&self, ids: &[u32]) -> Result<Array2<f32>, EmbedError> {
        if ids.len() > self.position.nrows() {
            return Err(EmbedError::TooLong {
                tokens: ids.len(),
                max: self.position.nrows(),
            });
        }
        let mut x = Array2::<f32>::zeros((ids.len(), HIDDEN));
        for (t, &id) in ids.iter().enumerate() {
            let id = id as usize;
            if id >= self.word.nrows() {
                return Err(EmbedError::BadToken {
                    id: id as u32,
                    vocab: self.word.nrows(),
                });
            }
            let mut row = x.row_mut(t);
            row += &self.word.row(id);
            row += &self.position.row(t);
            row += &self.token_type.row(0);
        }
        self.embedding_norm.forward(&mut x);
        for layer in &self.layers {
            x = layer.forward(x);
        }
        Ok(x)
    }

    /// Mean-pooled, L2-normalised sentence embedding of one sequence.
    pub fn embed_ids(&self, ids: &[u32]) -> Result<Vec<f32>, EmbedError> {
        let h = self.hidden_states(ids)?;
        let mean = h
            .mean_axis(Axis(0))
            .unwrap_or_else(|| Array1::zeros(HIDDEN));
        Ok(l2_normalised(mean.view()))
    }
}

impl Layer {
    fn forward(&self, x: Array2<f32>) -> Array2<f32> {
        let q = self.query.forward(&x);
        let k = self.key.forward(&x);
        let v = self.value.forward(&x);
        let head = HIDDEN / HEADS;
        let scale = 1.0 / (head as f32).sqrt();
        let mut context = Array2::<f32>::zeros(x.raw_dim());
        for h in 0..HEADS {
            let cols = s![.., h * head..(h + 1) * head];
            let mut scores = q.slice(cols).dot(&k.slice(cols).t()) * scale;
            for mut row in scores.rows_mut() {
                let max = row.fold(f32::NEG_INFINITY, |m, &v| m.max(v));
                row.mapv_inplace(|v| (v - max).exp());
                let sum = row.sum();
                row.mapv_inplace(|v| v / sum);
            }
            context.slice_mut(cols).assign(&scores.dot(&v.slice(cols)));
        }
        let mut a = self.attention_out.forward(&context) + &x;
        self.attention_norm.forward(&mut a);
        let mut inner = self.intermediate.forward(&a);
        inner.mapv_inplace(gelu);
        let mut out = self.output.forward(&inner) + &a;
        self.output_norm.forward(&mut out);
        out
    }
}

/// GELU with the exact erf (BERT's "gelu").
fn gelu(x: f32) -> f32 {
    let x = f64::from(x);
    (0.5 * x * (1.0 + erf(x / std::f64::consts::SQRT_2))) as f32
}

/// erf by Abramowitz and Stegun 7.1.26 (absolute error below 1.5e-7).
fn erf(x: f64) -> f64 {
    let sign = if x < 0.0 { -1.0 } else { 1.0 };
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736
                + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    sign * (1.0 - poly * (-x * x).exp())
}

/// `v / |v|` (zeros stay zeros).
pub fn l2_normalised(v: ArrayView1<f32>) -> Vec<f32> {
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    v.iter().map(|x| x / norm).collect()
}

/// Dot product of two embeddings (their cosine, both being unit vectors).
pub fn cosine(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn erf_and_gelu_match_known_values() {
        assert!((erf(0.5) - 0.520_499_877_8).abs() < 2e-7);
        assert!((erf(-1.5) + 0.966_105_146_5).abs() < 2e-7);
        assert!((gelu(1.0) - 0.841_344_7).abs() < 1e-6);
    }

    #[test]
    fn safetensors_header_is_checked() {
        let header = br#"{"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}}"#;
        let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
        bytes.extend_from_slice(header);
        bytes.extend_from_slice(&1.5f32.to_le_bytes());
        bytes.extend_from_slice(&(-2.0f32).to_le_bytes());
        let mut st = SafeTensors::parse(&bytes, Path::new("m.safetensors")).unwrap();
        assert_eq!(st.take("a", &[2]).unwrap(), [1.5, -2.0]);
        let err = SafeTensors::parse(&bytes[..bytes.len() - 1], Path::new("m.safetensors"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("m.safetensors") && err.contains("tensor a"),
            "{err}"
        );
        let err = SafeTensors::parse(&bytes[..4], Path::new("m.safetensors")).unwrap_err();
        assert!(err.to_string().contains("8-byte"), "{err}");
    }
}
