//! 2D segmentation of tour frames: the [`Segmenter`] trait, the per-frame vocabulary, the cached
//! runner over a tour's frames, label-map PNGs, overlays and mask import. The ONNX-backed
//! segmenters (closed-set ADE20K, open-vocabulary CLIP) need feature `onnx`; nothing else here does.

pub mod bpe;
pub mod choice;
pub mod clip;
pub mod description;
pub mod import;
pub mod labelmap;
pub mod npy;
pub mod overlay;
pub mod preprocess;
pub mod probmap;
pub mod recognise;
mod runner;
pub mod runtime;
pub mod upsample;

#[cfg(feature = "onnx")]
pub mod closed_set;
#[cfg(feature = "onnx")]
pub mod open_vocab;

use std::collections::BTreeSet;
use std::path::PathBuf;

use image::RgbImage;
use serde::{Deserialize, Serialize};

use crate::labels::{LabelId, LabelTable, UNLABELED};
use crate::scene::LabelImage;

pub use runner::{
    list_frames, load_keywords, mask_path, masks_dir, segment_folder, segment_folder_only,
    segment_frames, FolderInputs, FrameInput, MaskSet, RunSummary,
};

/// Everything that can go wrong while segmenting, loading models or masks.
#[derive(Debug, thiserror::Error)]
pub enum SegmentError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error("cannot decode image {path}: {reason}")]
    Image { path: PathBuf, reason: String },
    #[error("model description {path}: {reason}")]
    Description { path: PathBuf, reason: String },
    #[error("model {path}: {reason}")]
    Model { path: PathBuf, reason: String },
    #[error("ONNX Runtime is not available: {0}")]
    Runtime(String),
    #[error("tokenizer {path}: {reason}")]
    Tokenizer { path: PathBuf, reason: String },
    #[error("mask {path}: {reason}")]
    Mask { path: PathBuf, reason: String },
    #[error("frame {frame}: {reason}")]
    Frame { frame: String, reason: String },
    /// A segmenter that cannot be built as chosen (unknown kind, model path missing).
    #[error("{0}")]
    Choice(String),
    #[error(transparent)]
    Cancelled(#[from] crate::progress::Cancelled),
}

/// One word of a frame's vocabulary (a keyword from the subtitles), with its final label when the
/// keyword step already resolved it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct VocabularyWord {
    pub keyword: String,
    #[serde(default, rename = "label")]
    pub final_label: Option<LabelId>,
}

/// The vocabulary of one frame: the keywords said around it.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Vocabulary {
    pub words: Vec<VocabularyWord>,
}

impl Vocabulary {
    /// Vocabulary from bare keywords (labels resolved later through the label table).
    pub fn from_keywords<S: AsRef<str>>(keywords: &[S]) -> Self {
        Self {
            words: keywords
                .iter()
                .map(|k| VocabularyWord {
                    keyword: k.as_ref().trim().to_lowercase(),
                    final_label: None,
                })
                .collect(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.words.is_empty()
    }

    /// Final label of each word: the given one, else the final label of that name, else through the
    /// table's keyword synonyms or ADE20K class names; unmapped words get [`UNLABELED`].
    pub fn resolved_labels(&self, table: &LabelTable) -> Vec<LabelId> {
        self.words
            .iter()
            .map(|w| {
                w.final_label
                    .unwrap_or_else(|| keyword_final_label(&w.keyword, table))
            })
            .collect()
    }

    /// The set of final labels the words name (without unlabeled).
    pub fn named_labels(&self, table: &LabelTable) -> BTreeSet<LabelId> {
        self.resolved_labels(table)
            .into_iter()
            .filter(|&l| l != UNLABELED)
            .collect()
    }
}

/// Final label of a keyword through the label table (unmapped -> [`UNLABELED`]).
pub fn keyword_final_label(keyword: &str, table: &LabelTable) -> LabelId {
    let k = keyword.trim().to_lowercase();
    if let Some(l) = table.label_by_name(&k) {
        return l.id;
    }
    if let Some(classes) = table.keyword_synonyms().get(&k) {
        for c in classes {
            if let Some(a) = table.ade_class_by_name(c) {
                let f = table.ade_to_final(a.index);
                if f != UNLABELED {
                    return f;
                }
            }
        }
    }
    table
        .ade_class_by_name(&k)
        .map(|a| table.ade_to_final(a.index))
        .unwrap_or(UNLABELED)
}

/// One frame handed to a segmenter: its file stem (for matching imported masks) and pixels.
#[derive(Debug, Clone)]
pub struct Frame {
    pub stem: String,
    pub image: RgbImage,
}

/// A segmenter's answer for one frame, at frame resolution (row-major, `width * height`).
#[derive(Debug, Clone, PartialEq)]
pub struct Segmentation {
    pub width: u32,
    pub height: u32,
    /// Final label id per pixel (0 = unlabeled).
    pub final_labels: LabelImage,
    /// The segmenter's own class per pixel (ADE20K index, keyword index + 1, imported id, ...).
    pub source_class: Vec<u16>,
    /// Confidence of the chosen class per pixel in 0..=1 (softmax probability, cosine similarity,
    /// or 1 for class maps and imported masks).
    pub confidence: Vec<f32>,
    /// Name of each source class (index = source class id), for legends and histograms.
    pub source_names: Vec<String>,
    /// Probability of each final label per pixel, at the model's resolution (segmenters whose
    /// model gives scores; `None` for class maps and imported masks).
    pub probabilities: Option<probmap::ProbabilityMap>,
}

impl Segmentation {
    /// Fraction of pixels per source class, largest first (name, fraction).
    pub fn source_fractions(&self) -> Vec<(String, f64)> {
        let mut counts = vec![0usize; self.source_names.len().max(1)];
        for &c in &self.source_class {
            let c = c as usize;
            if c >= counts.len() {
                counts.resize(c + 1, 0);
            }
            counts[c] += 1;
        }
        let total = self.source_class.len().max(1) as f64;
        let mut v: Vec<(String, f64)> = counts
            .iter()
            .enumerate()
            .filter(|(_, &n)| n > 0)
            .map(|(i, &n)| {
                let name = self
                    .source_names
                    .get(i)
                    .cloned()
                    .unwrap_or_else(|| format!("class {i}"));
                (name, n as f64 / total)
            })
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v
    }
}

/// A 2D segmenter: frame + its vocabulary -> per-pixel labels at frame resolution.
pub trait Segmenter: Send {
    /// Short name, used as the cache folder `masks/<name>/`.
    fn name(&self) -> &str;
    /// Hash (hex) of the model files and settings; part of every cached mask's input hash.
    fn settings_hash(&self) -> String;
    fn segment(
        &mut self,
        frame: &Frame,
        vocabulary: &Vocabulary,
    ) -> Result<Segmentation, SegmentError>;
}

/// Hex sha256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// Hex sha256 of a file's contents.
pub fn sha256_file(path: &std::path::Path) -> Result<String, SegmentError> {
    let bytes = std::fs::read(path).map_err(|source| SegmentError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    Ok(sha256_hex(&bytes))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn keyword_labels_through_table() {
        let t = LabelTable::builtin();
        assert_eq!(keyword_final_label("bed", &t), 1);
        assert_eq!(keyword_final_label("TV", &t), 7);
        assert_eq!(keyword_final_label("couch", &t), 4);
        assert_eq!(keyword_final_label("bookcase", &t), 2);
        assert_eq!(keyword_final_label("vase", &t), 0);
        assert_eq!(keyword_final_label("spaceship", &t), 0);
        let mut v = Vocabulary::from_keywords(&["bed", "vase", "rug"]);
        v.words[1].final_label = Some(9);
        assert_eq!(v.resolved_labels(&t), vec![1, 9, 11]);
        assert_eq!(
            v.named_labels(&t).into_iter().collect::<Vec<_>>(),
            vec![1, 9, 11]
        );
    }
}
