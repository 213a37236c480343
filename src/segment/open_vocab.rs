//! The open-vocabulary segmenter (the paper's "OVSeg" role) as dense CLIP: the image encoder's
//! patch tokens, projected, are compared by cosine similarity with prompt embeddings of the frame's
//! keywords ("a photo of a {keyword}." and its synonyms); best keyword per pixel above a threshold.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::value::TensorRef;

use super::bpe::ClipTokenizer;
use super::clip::{ensemble, patch_similarities, ClipDescription, PatchHead};
use super::closed_set::{list_outlets, open_session};
use super::preprocess::{fit_frame, to_f32_tensor, Layout};
use super::upsample::{upsample_argmax, Confidence, InputToFrame, ScoreGrid};
use super::{Frame, SegmentError, Segmentation, Segmenter, Vocabulary};
use crate::labels::LabelTable;
use crate::scene::LabelImage;

/// How to get the CLIP files, for error messages.
pub const HOW_TO_GET_CLIP: &str = "make the folder with scripts/export_clip.py (needs internet once: \
     pip install torch transformers onnx; python scripts/export_clip.py openai/clip-vit-base-patch16 DIR)";

/// Dense-CLIP segmenter over a CLIP model folder.
pub struct OpenVocabSegmenter {
    dir: PathBuf,
    description: ClipDescription,
    vision: Session,
    text: Session,
    tokenizer: ClipTokenizer,
    head: Option<PatchHead>,
    text_cache: HashMap<String, Vec<f32>>,
    table: LabelTable,
    name: String,
    settings_hash: String,
    use_attention_mask: bool,
}

impl std::fmt::Debug for OpenVocabSegmenter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OpenVocabSegmenter")
            .field("dir", &self.dir)
            .finish()
    }
}

impl OpenVocabSegmenter {
    /// Load a CLIP folder (clip.toml optional; see [`ClipDescription`]); `threads` 0 = the
    /// folder's setting, whose 0 = all cores.
    pub fn load(dir: &Path, table: &LabelTable, threads: usize) -> Result<Self, SegmentError> {
        let (description, text) = ClipDescription::load(dir)?;
        let mut hash_input = text;
        for f in description.files(dir) {
            if !f.exists() {
                return Err(SegmentError::Model {
                    path: f,
                    reason: format!("missing from the CLIP folder; {HOW_TO_GET_CLIP}"),
                });
            }
            hash_input.push_str(&super::sha256_file(&f)?);
        }
        let threads = if threads == 0 {
            description.threads
        } else {
            threads
        };
        let vision_path = dir.join(&description.vision.file);
        let text_path = dir.join(&description.text.file);
        let vision = open_session(&vision_path, threads)?;
        let text = open_session(&text_path, threads)?;
        let need =
            |s: &Session, name: &str, inputs: bool, path: &Path| -> Result<(), SegmentError> {
                let outlets = if inputs { s.inputs() } else { s.outputs() };
                if outlets.iter().any(|o| o.name() == name) {
                    Ok(())
                } else {
                    Err(SegmentError::Description {
                        path: dir.join("clip.toml"),
                        reason: format!(
                            "{} has no {} named {name:?}; it has: {}",
                            path.display(),
                            if inputs { "input" } else { "output" },
                            list_outlets(outlets)
                        ),
                    })
                }
            };
        need(&vision, &description.vision.input, true, &vision_path)?;
        need(&vision, &description.vision.output, false, &vision_path)?;
        need(&text, &description.text.input_ids, true, &text_path)?;
        need(&text, &description.text.output, false, &text_path)?;
        let use_attention_mask = description
            .text
            .attention_mask
            .as_ref()
            .is_some_and(|m| text.inputs().iter().any(|o| o.name() == m));
        let tokenizer = ClipTokenizer::load(
            &dir.join(&description.text.vocab),
            &dir.join(&description.text.merges),
        )?;
        let name = description
            .name
            .clone()
            .unwrap_or_else(|| "open-vocab".into());
        Ok(Self {
            dir: dir.to_path_buf(),
            description,
            vision,
            text,
            tokenizer,
            head: None,
            text_cache: HashMap::new(),
            table: table.clone(),
            name,
            settings_hash: super::sha256_hex(hash_input.as_bytes()),
            use_attention_mask,
        })
    }

    /// Unit embedding of one prompt (cached).
    pub fn embed_text(&mut self, prompt: &str) -> Result<Vec<f32>, SegmentError> {
        if let Some(e) = self.text_cache.get(prompt) {
            return Ok(e.clone());
        }
        let t = &self.description.text;
        let text_path = self.dir.join(&t.file);
        let err = |reason: String| SegmentError::Model {
            path: text_path.clone(),
            reason,
        };
        let (ids, mask) = self
            .tokenizer
            .encode(prompt, t.context_length)
            .map_err(|reason| SegmentError::Tokenizer {
                path: self.dir.join(&t.vocab),
                reason,
            })?;
        let shape = [1usize, ids.len()];
        let ids_name = t.input_ids.clone();
        let out_name = t.output.clone();
        let ids_value =
            TensorRef::from_array_view((shape, ids.as_slice())).map_err(|e| err(e.to_string()))?;
        let outputs = if self.use_attention_mask {
            let mask_name = t.attention_mask.clone().unwrap_or_default();
            let mask_value = TensorRef::from_array_view((shape, mask.as_slice()))
                .map_err(|e| err(e.to_string()))?;
            self.text
                .run(ort::inputs![ids_name.as_str() => ids_value, mask_name.as_str() => mask_value])
        } else {
            self.text.run(ort::inputs![ids_name.as_str() => ids_value])
        }
        .map_err(|e| err(format!("inference failed: {e}")))?;
        let v = outputs
            .get(&out_name)
            .ok_or_else(|| err(format!("no output {out_name:?}")))?;
        let (_, data) = v
            .try_extract_tensor::<f32>()
            .map_err(|e| err(e.to_string()))?;
        let e = ensemble(&[data.to_vec()]);
        self.text_cache.insert(prompt.to_string(), e.clone());
        Ok(e)
    }

    /// The prompts of a keyword: the keyword and its synonyms from the label table.
    pub fn prompts(&self, keyword: &str) -> Vec<String> {
        let template = &self.description.prompt.template;
        let mut words = vec![keyword.to_string()];
        if let Some(syn) = self.table.keyword_synonyms().get(keyword) {
            words.extend(syn.iter().cloned());
        }
        words.dedup();
        words
            .into_iter()
            .map(|w| template.replace("{}", &w))
            .collect()
    }

    fn patch_tokens(
        &mut self,
        frame: &Frame,
    ) -> Result<(Vec<f32>, usize, usize, super::preprocess::Placement), SegmentError> {
        let v = &self.description.vision;
        let path = self.dir.join(&v.file);
        let err = |reason: String| SegmentError::Model {
            path: path.clone(),
            reason,
        };
        let fitted = fit_frame(&frame.image, v.size, v.size, v.resize, [0, 0, 0]);
        let scale = std::array::from_fn(|c| 1.0 / (255.0 * v.std[c]));
        let offset = std::array::from_fn(|c| -v.mean[c] / v.std[c]);
        let data = to_f32_tensor(&fitted, Layout::NCHW, scale, offset);
        let shape = [1usize, 3, v.size, v.size];
        let input_name = v.input.clone();
        let output_name = v.output.clone();
        let grid = v.size / v.patch;
        let prefix = v.prefix_tokens;
        let value =
            TensorRef::from_array_view((shape, data.as_slice())).map_err(|e| err(e.to_string()))?;
        let outputs = self
            .vision
            .run(ort::inputs![input_name.as_str() => value])
            .map_err(|e| err(format!("inference failed: {e}")))?;
        let out = outputs
            .get(&output_name)
            .ok_or_else(|| err(format!("no output {output_name:?}")))?;
        let (oshape, tokens) = out
            .try_extract_tensor::<f32>()
            .map_err(|e| err(e.to_string()))?;
        let dims: Vec<i64> = oshape.iter().copied().collect();
        if dims.len() != 3 || dims[1] as usize != prefix + grid * grid {
            return Err(err(format!(
                "output {output_name:?} has shape {dims:?}, expected [1, {} (= {prefix} + {grid}x{grid} patches), D]",
                prefix + grid * grid
            )));
        }
        let dim = dims[2] as usize;
        Ok((tokens[prefix * dim..].to_vec(), dim, grid, fitted.placement))
    }
}

impl Segmenter for OpenVocabSegmenter {
    fn name(&self) -> &str {
        &self.name
    }

    fn settings_hash(&self) -> String {
        self.settings_hash.clone()
    }

    fn segment(
        &mut self,
        frame: &Frame,
        vocabulary: &Vocabulary,
    ) -> Result<Segmentation, SegmentError> {
        let (w, h) = frame.image.dimensions();
        let n = (w * h) as usize;
        let mut names = vec!["background".to_string()];
        names.extend(vocabulary.words.iter().map(|wd| wd.keyword.clone()));
        if vocabulary.is_empty() {
            return Ok(Segmentation {
                width: w,
                height: h,
                final_labels: LabelImage::new(w, h),
                source_class: vec![0; n],
                confidence: vec![0.0; n],
                source_names: names,
                probabilities: None,
            });
        }
        let mut texts = Vec::with_capacity(vocabulary.words.len());
        for word in &vocabulary.words {
            let prompts = self.prompts(&word.keyword);
            let mut embs = Vec::with_capacity(prompts.len());
            for p in prompts {
                embs.push(self.embed_text(&p)?);
            }
            texts.push(ensemble(&embs));
        }
        let (tokens, dim, grid, placement) = self.patch_tokens(frame)?;
        if self.head.as_ref().map(|hd| hd.dim) != Some(dim) {
            self.head = Some(self.description.patch_head(&self.dir, dim)?);
        }
        let head = self.head.as_ref().ok_or_else(|| SegmentError::Model {
            path: self.dir.clone(),
            reason: "no patch head".into(),
        })?;
        if let Some(t) = texts.first() {
            if t.len() != head.embed_dim {
                return Err(SegmentError::Model {
                    path: self.dir.clone(),
                    reason: format!(
                        "text embeddings have {} values but projected patch tokens have {}",
                        t.len(),
                        head.embed_dim
                    ),
                });
            }
        }
        let sims = patch_similarities(head, &tokens, &texts);
        let size = self.description.vision.size;
        let grid_scores = ScoreGrid {
            data: &sims,
            width: grid,
            height: grid,
            channels: texts.len(),
            layout: Layout::NHWC,
        };
        let threshold = self.description.prompt.threshold;
        let fit = InputToFrame {
            input_w: size,
            input_h: size,
            placement,
            frame_w: w as usize,
            frame_h: h as usize,
        };
        let up = upsample_argmax(grid_scores, fit, Confidence::Score, Some(threshold));
        let finals = vocabulary.resolved_labels(&self.table);
        let mut source = Vec::with_capacity(n);
        let mut labels = Vec::with_capacity(n);
        for &c in &up.class {
            if c == u16::MAX {
                source.push(0);
                labels.push(0);
            } else {
                source.push(c + 1);
                labels.push(finals.get(c as usize).copied().unwrap_or(0) as u8);
            }
        }
        Ok(Segmentation {
            width: w,
            height: h,
            final_labels: LabelImage {
                width: w,
                height: h,
                labels,
            },
            source_class: source,
            confidence: up.confidence.iter().map(|c| c.clamp(0.0, 1.0)).collect(),
            source_names: names,
            probabilities: None,
        })
    }
}
