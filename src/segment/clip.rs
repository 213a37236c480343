//! Dense CLIP (MaskCLIP-style) arithmetic and its model folder description (`clip.toml`, defaults
//! = the openai/clip-vit-base-patch16 export of scripts/export_clip.py): patch tokens -> layer norm
//! -> visual projection -> cosine similarity with prompt embeddings. No ONNX here.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::npy::{read_npy, NpyArray};
use super::preprocess::ResizePolicy;
use super::SegmentError;

/// The image encoder.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VisionSection {
    pub file: String,
    pub input: String,
    /// Output with all tokens, [1, prefix + grid*grid, D].
    pub output: String,
    pub size: usize,
    pub patch: usize,
    /// Tokens before the patch tokens (CLS = 1).
    pub prefix_tokens: usize,
    pub mean: [f32; 3],
    pub std: [f32; 3],
    pub resize: ResizePolicy,
    /// D x E float32 .npy applied to every patch token (CLIP's visual_projection.weight transposed).
    pub projection: Option<String>,
    /// CLIP's post_layernorm weight and bias (.npy, D each), applied before the projection.
    /// An empty string (in any of these three) means "none".
    pub layernorm_weight: Option<String>,
    pub layernorm_bias: Option<String>,
    pub layernorm_eps: f32,
}

impl Default for VisionSection {
    fn default() -> Self {
        Self {
            file: "vision_model.onnx".into(),
            input: "pixel_values".into(),
            output: "last_hidden_state".into(),
            size: 224,
            patch: 16,
            prefix_tokens: 1,
            mean: [0.481_454_66, 0.457_827_5, 0.408_210_73],
            std: [0.268_629_54, 0.261_302_6, 0.275_777_1],
            resize: ResizePolicy::Stretch,
            projection: Some("visual_projection.npy".into()),
            layernorm_weight: Some("post_layernorm_weight.npy".into()),
            layernorm_bias: Some("post_layernorm_bias.npy".into()),
            layernorm_eps: 1e-5,
        }
    }
}

/// The text encoder and its tokenizer.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TextSection {
    pub file: String,
    pub input_ids: String,
    pub attention_mask: Option<String>,
    /// Projected text embedding, [1, E].
    pub output: String,
    pub context_length: usize,
    pub vocab: String,
    pub merges: String,
}

impl Default for TextSection {
    fn default() -> Self {
        Self {
            file: "text_model.onnx".into(),
            input_ids: "input_ids".into(),
            attention_mask: Some("attention_mask".into()),
            output: "text_embeds".into(),
            context_length: 77,
            vocab: "vocab.json".into(),
            merges: "merges.txt".into(),
        }
    }
}

/// Prompting and the background threshold.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PromptSection {
    /// `{}` is replaced by the keyword (or a synonym).
    pub template: String,
    /// Pixels whose best cosine similarity is below this are background (unlabeled).
    pub threshold: f32,
}

impl Default for PromptSection {
    fn default() -> Self {
        Self {
            template: "a photo of a {}.".into(),
            threshold: 0.2,
        }
    }
}

/// `clip.toml` in a CLIP model folder (all fields optional).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ClipDescription {
    pub name: Option<String>,
    pub vision: VisionSection,
    pub text: TextSection,
    pub prompt: PromptSection,
    pub threads: usize,
}

/// The per-token head: optional layer norm, then optional projection.
#[derive(Debug, Clone)]
pub struct PatchHead {
    pub dim: usize,
    pub embed_dim: usize,
    pub layernorm: Option<(Vec<f32>, Vec<f32>, f32)>,
    pub projection: Option<NpyArray>,
}

impl ClipDescription {
    /// Read `dir/clip.toml` when present, else the defaults.
    pub fn load(dir: &Path) -> Result<(Self, String), SegmentError> {
        let p = dir.join("clip.toml");
        if !p.exists() {
            return Ok((Self::default(), String::new()));
        }
        let text = std::fs::read_to_string(&p).map_err(|source| SegmentError::Read {
            path: p.clone(),
            source,
        })?;
        let d: Self = toml::from_str(&text).map_err(|e| SegmentError::Description {
            path: p.clone(),
            reason: e.to_string(),
        })?;
        let mut d = d;
        for f in [
            &mut d.vision.projection,
            &mut d.vision.layernorm_weight,
            &mut d.vision.layernorm_bias,
        ] {
            if f.as_deref() == Some("") {
                *f = None;
            }
        }
        if d.vision.patch == 0 || d.vision.size % d.vision.patch != 0 {
            return Err(SegmentError::Description {
                path: p,
                reason: format!(
                    "vision.size {} must be a multiple of vision.patch {}",
                    d.vision.size, d.vision.patch
                ),
            });
        }
        Ok((d, text))
    }

    /// Files this description needs, relative to `dir`.
    pub fn files(&self, dir: &Path) -> Vec<PathBuf> {
        let mut v = vec![
            dir.join(&self.vision.file),
            dir.join(&self.text.file),
            dir.join(&self.text.vocab),
            dir.join(&self.text.merges),
        ];
        for f in [
            &self.vision.projection,
            &self.vision.layernorm_weight,
            &self.vision.layernorm_bias,
        ]
        .into_iter()
        .flatten()
        {
            v.push(dir.join(f));
        }
        v
    }

    /// Load the patch head for tokens of width `dim`.
    pub fn patch_head(&self, dir: &Path, dim: usize) -> Result<PatchHead, SegmentError> {
        let layernorm = match (&self.vision.layernorm_weight, &self.vision.layernorm_bias) {
            (Some(w), Some(b)) => {
                let (wp, bp) = (dir.join(w), dir.join(b));
                let (w, b) = (read_npy(&wp)?, read_npy(&bp)?);
                for (a, p) in [(&w, &wp), (&b, &bp)] {
                    if a.data.len() != dim {
                        return Err(SegmentError::Model {
                            path: p.clone(),
                            reason: format!("has {} values, the tokens have {dim}", a.data.len()),
                        });
                    }
                }
                Some((w.data, b.data, self.vision.layernorm_eps))
            }
            _ => None,
        };
        let projection = match &self.vision.projection {
            Some(f) => {
                let p = dir.join(f);
                let a = read_npy(&p)?;
                if a.shape.len() != 2 || a.shape[0] != dim {
                    return Err(SegmentError::Model {
                        path: p,
                        reason: format!(
                            "projection shape {:?} must be [{dim}, E] (token width {dim})",
                            a.shape
                        ),
                    });
                }
                Some(a)
            }
            None => None,
        };
        let embed_dim = projection.as_ref().map(|p| p.shape[1]).unwrap_or(dim);
        Ok(PatchHead {
            dim,
            embed_dim,
            layernorm,
            projection,
        })
    }
}

fn normalise(v: &mut [f32]) {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n > 0.0 {
        v.iter_mut().for_each(|x| *x /= n);
    }
}

impl PatchHead {
    /// Unit-length embedding of one token.
    pub fn embed(&self, token: &[f32]) -> Vec<f32> {
        let mut t = token.to_vec();
        if let Some((w, b, eps)) = &self.layernorm {
            let n = t.len() as f32;
            let mean = t.iter().sum::<f32>() / n;
            let var = t.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / n;
            let inv = 1.0 / (var + eps).sqrt();
            for (i, x) in t.iter_mut().enumerate() {
                *x = (*x - mean) * inv * w[i] + b[i];
            }
        }
        let mut e = match &self.projection {
            Some(p) => {
                let e_dim = p.shape[1];
                let mut e = vec![0f32; e_dim];
                for (i, &x) in t.iter().enumerate() {
                    let row = &p.data[i * e_dim..(i + 1) * e_dim];
                    for (o, &w) in e.iter_mut().zip(row) {
                        *o += x * w;
                    }
                }
                e
            }
            None => t,
        };
        normalise(&mut e);
        e
    }
}

/// Cosine similarity of every patch token with every (unit) text embedding: row-major
/// [patches, keywords]. `tokens` is [patches, dim].
pub fn patch_similarities(head: &PatchHead, tokens: &[f32], texts: &[Vec<f32>]) -> Vec<f32> {
    use rayon::prelude::*;
    let k = texts.len();
    let mut out = vec![0f32; tokens.len() / head.dim.max(1) * k];
    out.par_chunks_mut(k.max(1))
        .zip(tokens.par_chunks(head.dim.max(1)))
        .for_each(|(o, tok)| {
            let e = head.embed(tok);
            for (j, t) in texts.iter().enumerate() {
                o[j] = e.iter().zip(t).map(|(a, b)| a * b).sum();
            }
        });
    out
}

/// Mean of unit prompt embeddings, renormalised (CLIP prompt ensembling over synonyms).
pub fn ensemble(embeddings: &[Vec<f32>]) -> Vec<f32> {
    let dim = embeddings.first().map(Vec::len).unwrap_or(0);
    let mut m = vec![0f32; dim];
    for e in embeddings {
        let mut u = e.clone();
        normalise(&mut u);
        for (a, b) in m.iter_mut().zip(&u) {
            *a += b;
        }
    }
    normalise(&mut m);
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_projects_and_normalises() {
        let head = PatchHead {
            dim: 2,
            embed_dim: 3,
            layernorm: None,
            projection: Some(NpyArray {
                shape: vec![2, 3],
                data: vec![1., 0., 0., 0., 2., 0.],
            }),
        };
        let e = head.embed(&[3.0, 2.0]);
        assert!((e[0] - 0.6).abs() < 1e-6 && (e[1] - 0.8).abs() < 1e-6 && e[2] == 0.0);
        let s = patch_similarities(
            &head,
            &[1.0, 0.0, 0.0, 1.0],
            &[vec![1.0, 0.0, 0.0], vec![0.0, 1.0, 0.0]],
        );
        assert_eq!(s, vec![1.0, 0.0, 0.0, 1.0]);
        let m = ensemble(&[vec![2.0, 0.0], vec![0.0, 5.0]]);
        assert!((m[0] - m[1]).abs() < 1e-6);
        let d = ClipDescription::default();
        assert_eq!(d.text.context_length, 77);
        assert_eq!(d.vision.size / d.vision.patch, 14);
    }
}
