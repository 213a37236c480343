//! Open vocabulary: a keyword the label table does not know ("torchiere", "coverlet") goes to
//! the indoor ADE20K class with the closest MiniLM embedding of one of its WordNet names, when
//! the cosine reaches a threshold. Name embeddings are computed once per table and kept in
//! memory and in a cache file beside the model.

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
    /// (ADE20K index, unit embedding of each of its names)
    classes: Vec<(u32, Vec<Vec<f32>>)>,
    threshold: f32,
    memo: Mutex<HashMap<String, ClassMatch>>,
}

/// ADE20K classes (first names) a house-tour keyword never means: outdoor scenery and
/// vehicles. Left out of the candidates, they would catch rare words by their word pieces
/// ("rocker" -> rock, "skylight" -> sky, "watercolour" -> water).
pub const OUTDOOR_CLASSES: &[&str] = &[
    "building",
    "sky",
    "tree",
    "road",
    "grass",
    "sidewalk",
    "earth",
    "mountain",
    "car",
    "water",
    "sea",
    "field",
    "fence",
    "rock",
    "sand",
    "skyscraper",
    "grandstand",
    "path",
    "runway",
    "river",
    "bridge",
    "hill",
    "palm",
    "boat",
    "hovel",
    "bus",
    "truck",
    "tower",
    "awning",
    "streetlight",
    "booth",
    "airplane",
    "dirt track",
    "pole",
    "land",
    "escalator",
    "stage",
    "van",
    "ship",
    "fountain",
    "conveyer belt",
    "canopy",
    "swimming pool",
    "waterfall",
    "tent",
    "minibike",
    "lake",
    "traffic light",
    "pier",
    "house",
    "signboard",
    "trade name",
    "tank",
    "barrel",
    "arcade machine",
];

impl ClassMapper {
    /// Embed every ADE20K class of `table` (or read them from the cache beside the model).
    pub fn new(model: MiniLm, table: &LabelTable, threshold: f32) -> Result<Self, EmbedError> {
        let texts: Vec<(u32, String)> = table
            .ade20k()
            .iter()
            .filter(|c| !OUTDOOR_CLASSES.contains(&c.name()))
            .flat_map(|c| c.names.iter().map(|n| (c.index, n.clone())))
            .collect();
        let cache = cache_file(&model, &texts);
        let vectors = match read_cache(&cache, texts.len()) {
            Some(v) => v,
            None => {
                let mut v = Vec::with_capacity(texts.len());
                for (_, text) in &texts {
                    v.push(model.embed(text)?);
                }
                write_cache(&cache, &v);
                v
            }
        };
        let mut classes: Vec<(u32, Vec<Vec<f32>>)> = Vec::new();
        for ((index, _), v) in texts.iter().zip(vectors) {
            match classes.last_mut() {
                Some((i, names)) if i == index => names.push(v),
                _ => classes.push((*index, vec![v])),
            }
        }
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
            .map(|(i, names)| {
                let s = names
                    .iter()
                    .map(|n| cosine(&e, n))
                    .fold(f32::NEG_INFINITY, f32::max);
                (*i, s)
            })
            .fold(
                (0, f32::NEG_INFINITY),
                |best, x| if x.1 > best.1 { x } else { best },
            );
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

/// `<model dir>/classes-<sha256 of the model size and the class names>.f32`.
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
fn write_cache(path: &std::path::Path, vectors: &[Vec<f32>]) {
    let bytes: Vec<u8> = vectors
        .iter()
        .flat_map(|v| v.iter().flat_map(|x| x.to_le_bytes()))
        .collect();
    if let Err(e) = crate::io::atomic::write_bytes_atomic(path, &bytes) {
        log::warn!(
            "cannot write the class embedding cache {}: {e}",
            path.display()
        );
    }
}
