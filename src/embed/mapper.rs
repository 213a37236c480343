//! Open vocabulary: a keyword the label table does not know ("credenza", "hutch") goes to the
//! ADE20K class whose names (all of them, joined) have the closest MiniLM embedding, when the
//! cosine reaches a threshold. Class embeddings are computed once per table and kept in memory
//! and in a cache file beside the model.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;

use sha2::{Digest, Sha256};

use super::{cosine, EmbedError, MiniLm};
use crate::keywords::{ClassMatch, OpenVocabulary};
use crate::labels::LabelTable;

/// Cosine below which a keyword stays unmapped (see [`crate::keywords::DEFAULT_EMBEDDING_THRESHOLD`]).
pub const DEFAULT_THRESHOLD: f32 = crate::keywords::DEFAULT_EMBEDDING_THRESHOLD;

/// Maps words to ADE20K classes by embedding similarity.
#[derive(Debug)]
pub struct ClassMapper {
    model: MiniLm,
    /// (ADE20K index, unit embedding of its joined names)
    classes: Vec<(u32, Vec<f32>)>,
    threshold: f32,
    memo: Mutex<HashMap<String, ClassMatch>>,
}

/// The text embedded for an ADE20K class: its WordNet names joined ("chest of drawers, chest,
/// bureau, dresser").
pub fn class_text(names: &[String]) -> String {
    names.join(", ")
}

impl ClassMapper {
    /// Embed every ADE20K class of `table` (or read them from the cache beside the model).
    pub fn new(model: MiniLm, table: &LabelTable, threshold: f32) -> Result<Self, EmbedError> {
        let texts: Vec<(u32, String)> = table
            .ade20k()
            .iter()
            .map(|c| (c.index, class_text(&c.names)))
            .collect();
        let cache = cache_file(&model, &texts);
        let classes = match read_cache(&cache, texts.len()) {
            Some(vectors) => texts.iter().map(|t| t.0).zip(vectors).collect(),
            None => {
                let mut classes = Vec::with_capacity(texts.len());
                for (index, text) in &texts {
                    classes.push((*index, model.embed(text)?));
                }
                write_cache(&cache, &classes);
                classes
            }
        };
        Ok(ClassMapper {
            model,
            classes,
            threshold,
            memo: Mutex::new(HashMap::new()),
        })
    }

    /// The threshold in use.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The closest class of `text` and its cosine, whatever the threshold.
    pub fn best(&self, text: &str) -> Result<ClassMatch, EmbedError> {
        if let Some(m) = self.memo.lock().ok().and_then(|m| m.get(text).copied()) {
            return Ok(m);
        }
        let e = self.model.embed(text)?;
        let (index, score) = self
            .classes
            .iter()
            .map(|(i, c)| (*i, cosine(&e, c)))
            .fold((0, f32::NEG_INFINITY), |best, x| if x.1 > best.1 { x } else { best });
        let m = ClassMatch { index, score };
        if let Ok(mut memo) = self.memo.lock() {
            memo.insert(text.to_string(), m);
        }
        Ok(m)
    }

    /// The closest class when its cosine reaches the threshold.
    pub fn map(&self, text: &str) -> Result<Option<ClassMatch>, EmbedError> {
        let m = self.best(text)?;
        Ok((m.score >= self.threshold).then_some(m))
    }
}

impl OpenVocabulary for ClassMapper {
    fn closest_class(
        &self,
        text: &str,
    ) -> Result<Option<ClassMatch>, Box<dyn std::error::Error + Send + Sync>> {
        Ok(self.map(text)?)
    }

    fn threshold(&self) -> f32 {
        self.threshold
    }
}

/// `<model dir>/classes-<sha256 of the model size and the class texts>.f32`.
fn cache_file(model: &MiniLm, texts: &[(u32, String)]) -> PathBuf {
    let mut sha = Sha256::new();
    let size = std::fs::metadata(model.dir().join(super::MODEL_FILE)).map_or(0, |m| m.len());
    sha.update(size.to_le_bytes());
    for (i, t) in texts {
        sha.update(i.to_le_bytes());
        sha.update(t.as_bytes());
        sha.update([0]);
    }
    let hex: String = sha.finalize()[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    model.dir().join(format!("classes-{hex}.f32"))
}

fn read_cache(path: &std::path::Path, count: usize) -> Option<Vec<Vec<f32>>> {
    let bytes = std::fs::read(path).ok()?;
    let dim = super::model::HIDDEN;
    if bytes.len() != count * dim * 4 {
        return None;
    }
    let values: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Some(values.chunks_exact(dim).map(<[f32]>::to_vec).collect())
}

/// Best effort: a cache that cannot be written is only slower next time.
fn write_cache(path: &std::path::Path, classes: &[(u32, Vec<f32>)]) {
    let bytes: Vec<u8> = classes
        .iter()
        .flat_map(|(_, v)| v.iter().flat_map(|x| x.to_le_bytes()))
        .collect();
    if let Err(e) = crate::io::atomic::write_bytes_atomic(path, &bytes) {
        log::warn!("cannot write the class embedding cache {}: {e}", path.display());
    }
}
