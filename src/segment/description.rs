//! Closed-set model descriptions (TOML): which tensor is the input (name, layout, size, resize
//! policy, dtype, normalisation), what the output is (logits or class map, layout) and how each
//! class maps to a final label. Also finds the description for a bare .onnx file. No ONNX here.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::preprocess::{Layout, ResizePolicy};
use super::recognise::ModelSignature;
use super::SegmentError;
use crate::labels::{LabelId, LabelTable, UNLABELED};

/// The description shipped for ../shared/models/ade20k-deeplabv3-mnv2/model.onnx.
pub const ADE20K_MNV2_TOML: &str = include_str!("../../assets/models/ade20k-deeplabv3-mnv2.toml");

/// Built-in presets: (sha256 of the .onnx file, description text).
pub const PRESETS: &[(&str, &str)] = &[(
    "01aba480f44fadace5ffe2090e76ea15c6655371c2c0cc07cdae8c65253c850f",
    ADE20K_MNV2_TOML,
)];

/// Element type of the input tensor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputDtype {
    F32,
    U8,
}

/// What the output tensor holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputKind {
    /// One score per class per cell (argmax after bilinear upsampling).
    Logits,
    /// One class index per cell (nearest-neighbour upsampling).
    ClassMap,
}

/// A scalar or one value per RGB channel.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum PerChannel {
    One(f32),
    Three([f32; 3]),
}

impl PerChannel {
    fn get(self) -> [f32; 3] {
        match self {
            PerChannel::One(v) => [v; 3],
            PerChannel::Three(v) => v,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// The .onnx file, relative to the description (ignored for presets: the given file is used).
    pub file: Option<String>,
    /// Segmenter name: the cache folder masks/<name>/.
    pub name: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSection {
    pub name: String,
    pub layout: Layout,
    pub width: usize,
    pub height: usize,
    #[serde(default)]
    pub resize: ResizePolicy,
    #[serde(default)]
    pub pad: [u8; 3],
    pub dtype: InputDtype,
    /// value = byte * scale + offset (f32 inputs) ...
    pub scale: Option<PerChannel>,
    pub offset: Option<PerChannel>,
    /// ... or value = (byte / 255 - mean) / std.
    pub mean: Option<[f32; 3]>,
    pub std: Option<[f32; 3]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    pub name: String,
    pub kind: OutputKind,
    /// Layout of logits (NHWC: [1, H, W, C]; NCHW: [1, C, H, W]); class maps are [1, H, W],
    /// [1, 1, H, W], [1, H, W, 1] or [H, W].
    #[serde(default = "default_layout")]
    pub layout: Layout,
}

fn default_layout() -> Layout {
    Layout::NHWC
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassSection {
    /// Number of classes (logit channels / largest class id + 1).
    pub count: usize,
    /// Class index forced to unlabeled ("other", background).
    pub background: Option<usize>,
    /// Class i is ADE20K class i + offset (0 for exports with "other" at 0, 1 for 150-class exports).
    pub ade20k_index_offset: Option<i64>,
    /// Class names (index = class); mapped to final labels by final-label name, then ADE20K name.
    pub names: Option<Vec<String>>,
    /// Same as `names`, one per line in a text file beside the description.
    pub names_file: Option<String>,
    /// Explicit class index -> final label name; overrides the name mapping.
    #[serde(default, rename = "final")]
    pub final_labels: BTreeMap<String, String>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettingsSection {
    /// Keep only the final labels the frame's keywords name (others become unlabeled).
    #[serde(default)]
    pub keep_only_keyword_labels: bool,
    /// ONNX Runtime intra-op threads (0 = all cores).
    #[serde(default)]
    pub threads: usize,
}

/// A parsed closed-set model description.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelDescription {
    pub model: ModelSection,
    pub input: InputSection,
    pub output: OutputSection,
    pub classes: ClassSection,
    #[serde(default)]
    pub settings: SettingsSection,
}

/// Source classes resolved against a label table.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedClasses {
    pub names: Vec<String>,
    pub to_final: Vec<LabelId>,
}

/// A description together with the files it names.
#[derive(Debug, Clone)]
pub struct LoadedDescription {
    pub description: ModelDescription,
    pub model_path: PathBuf,
    /// Where the description came from (a .toml path, or "built-in preset ...").
    pub origin: String,
    /// The description text (part of the settings hash).
    pub text: String,
    pub classes: ResolvedClasses,
}

impl ModelDescription {
    /// Parse description text; `path` is only used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SegmentError> {
        let d: ModelDescription = toml::from_str(text).map_err(|e| SegmentError::Description {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        d.check(path)?;
        Ok(d)
    }

    fn check(&self, path: &Path) -> Result<(), SegmentError> {
        let bad = |reason: String| SegmentError::Description {
            path: path.to_path_buf(),
            reason,
        };
        if self.input.width == 0 || self.input.height == 0 {
            return Err(bad("input width and height must be positive".into()));
        }
        if self.classes.count == 0 || self.classes.count > u16::MAX as usize {
            return Err(bad(format!(
                "classes.count {} must be in 1..=65535",
                self.classes.count
            )));
        }
        let has_affine = self.input.scale.is_some() || self.input.offset.is_some();
        let has_meanstd = self.input.mean.is_some() || self.input.std.is_some();
        if has_affine && has_meanstd {
            return Err(bad(
                "give either scale/offset or mean/std for the input, not both".into(),
            ));
        }
        if self.input.mean.is_some() != self.input.std.is_some() {
            return Err(bad("input mean and std must be given together".into()));
        }
        if let Some(std) = self.input.std {
            if std.contains(&0.0) {
                return Err(bad("input std must not be 0".into()));
            }
        }
        if self.input.dtype == InputDtype::U8 && (has_affine || has_meanstd) {
            return Err(bad(
                "u8 inputs take raw bytes: remove scale/offset/mean/std".into(),
            ));
        }
        if self.classes.names.is_some() && self.classes.names_file.is_some() {
            return Err(bad(
                "give classes.names or classes.names_file, not both".into()
            ));
        }
        if let Some(names) = &self.classes.names {
            if names.len() != self.classes.count {
                return Err(bad(format!(
                    "classes.names has {} entries but classes.count is {}",
                    names.len(),
                    self.classes.count
                )));
            }
        }
        if let Some(b) = self.classes.background {
            if b >= self.classes.count {
                return Err(bad(format!(
                    "classes.background {b} is not below classes.count {}",
                    self.classes.count
                )));
            }
        }
        for k in self.classes.final_labels.keys() {
            match k.parse::<usize>() {
                Ok(i) if i < self.classes.count => {}
                _ => {
                    return Err(bad(format!(
                        "classes.final key {k:?} is not a class index below {}",
                        self.classes.count
                    )))
                }
            }
        }
        Ok(())
    }

    /// Per-channel (scale, offset) so that value = byte * scale + offset.
    pub fn affine(&self) -> ([f32; 3], [f32; 3]) {
        if let (Some(mean), Some(std)) = (self.input.mean, self.input.std) {
            let scale = std::array::from_fn(|c| 1.0 / (255.0 * std[c]));
            let offset = std::array::from_fn(|c| -mean[c] / std[c]);
            return (scale, offset);
        }
        let scale = self.input.scale.map(PerChannel::get).unwrap_or([1.0; 3]);
        let offset = self.input.offset.map(PerChannel::get).unwrap_or([0.0; 3]);
        (scale, offset)
    }

    /// Names and final labels of the classes; `dir` is where `names_file` lives.
    pub fn resolve_classes(
        &self,
        dir: &Path,
        table: &LabelTable,
        path: &Path,
    ) -> Result<ResolvedClasses, SegmentError> {
        let bad = |reason: String| SegmentError::Description {
            path: path.to_path_buf(),
            reason,
        };
        let n = self.classes.count;
        let mut names: Vec<String> = (0..n).map(|i| format!("class {i}")).collect();
        let mut to_final = vec![UNLABELED; n];
        let listed: Option<Vec<String>> = match (&self.classes.names, &self.classes.names_file) {
            (Some(v), _) => Some(v.clone()),
            (None, Some(f)) => {
                let p = dir.join(f);
                let text = std::fs::read_to_string(&p).map_err(|e| {
                    bad(format!(
                        "cannot read classes.names_file {}: {e}",
                        p.display()
                    ))
                })?;
                let v: Vec<String> = text
                    .lines()
                    .map(|l| l.trim().to_string())
                    .filter(|l| !l.is_empty())
                    .collect();
                if v.len() != n {
                    return Err(bad(format!(
                        "{} lists {} classes but classes.count is {n}",
                        p.display(),
                        v.len()
                    )));
                }
                Some(v)
            }
            (None, None) => None,
        };
        if let Some(offset) = self.classes.ade20k_index_offset {
            for (i, (name, fin)) in names.iter_mut().zip(to_final.iter_mut()).enumerate() {
                let ade = i as i64 + offset;
                if ade >= 1 {
                    if let Some(c) = table.ade_class(ade as u32) {
                        *name = c.name().to_string();
                        *fin = table.ade_to_final(c.index);
                    }
                } else if ade == 0 {
                    *name = "other".into();
                }
            }
        }
        if let Some(listed) = listed {
            for (i, l) in listed.into_iter().enumerate() {
                if self.classes.ade20k_index_offset.is_none() {
                    to_final[i] = if let Some(f) = table.label_by_name(&l) {
                        f.id
                    } else {
                        table
                            .ade_class_by_name(&l)
                            .map(|c| table.ade_to_final(c.index))
                            .unwrap_or(UNLABELED)
                    };
                }
                names[i] = l;
            }
        }
        for (k, v) in &self.classes.final_labels {
            let i: usize = k
                .parse()
                .map_err(|_| bad(format!("classes.final key {k:?} is not a class index")))?;
            let id = table.label_by_name(v).map(|l| l.id).ok_or_else(|| {
                bad(format!(
                    "classes.final maps class {k} to unknown final label {v:?}"
                ))
            })?;
            to_final[i] = id;
        }
        if let Some(b) = self.classes.background {
            to_final[b] = UNLABELED;
        }
        Ok(ResolvedClasses { names, to_final })
    }
}

/// Load the description for `path`: a .toml description, or an .onnx file whose description is
/// the .toml of the same stem beside it, else a built-in preset recognised by the file's sha256.
pub fn load_description(
    path: &Path,
    table: &LabelTable,
) -> Result<LoadedDescription, SegmentError> {
    load_or_recognise(path, table, None)
}

/// Reads a model's tensor signature (ONNX Runtime, in the caller) for recognition.
pub type SignatureReader<'a> = &'a dyn Fn(&Path) -> Result<ModelSignature, SegmentError>;

/// [`load_description`], and for an .onnx file with neither a description nor a preset, a
/// description recognised from its signature (read by `signature`) and the JSON files beside
/// it (see [`super::recognise`]).
pub fn load_or_recognise(
    path: &Path,
    table: &LabelTable,
    signature: Option<SignatureReader<'_>>,
) -> Result<LoadedDescription, SegmentError> {
    if !path.exists() {
        return Err(SegmentError::Model {
            path: path.to_path_buf(),
            reason: "file does not exist (give a model description .toml or an .onnx file)".into(),
        });
    }
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        let text = std::fs::read_to_string(path).map_err(|source| SegmentError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let description = ModelDescription::parse(&text, path)?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let file = description
            .model
            .file
            .clone()
            .ok_or_else(|| SegmentError::Description {
                path: path.to_path_buf(),
                reason:
                    "[model] file is missing: name the .onnx file (relative to this description)"
                        .into(),
            })?;
        let model_path = dir.join(&file);
        if !model_path.exists() {
            return Err(SegmentError::Description {
                path: path.to_path_buf(),
                reason: format!(
                    "model file {} named by [model] file = {file:?} does not exist",
                    model_path.display()
                ),
            });
        }
        let classes = description.resolve_classes(&dir, table, path)?;
        return Ok(LoadedDescription {
            description,
            model_path,
            origin: path.display().to_string(),
            text,
            classes,
        });
    }
    let beside = path.with_extension("toml");
    if beside.exists() {
        let mut loaded = load_description(&beside, table)?;
        loaded.model_path = path.to_path_buf();
        return Ok(loaded);
    }
    let hash = super::sha256_file(path)?;
    if let Some((_, text)) = PRESETS.iter().find(|(h, _)| *h == hash) {
        let origin = format!("built-in preset for sha256 {hash}");
        let description = ModelDescription::parse(text, Path::new(&origin))?;
        let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let classes = description.resolve_classes(&dir, table, Path::new(&origin))?;
        return Ok(LoadedDescription {
            description,
            model_path: path.to_path_buf(),
            origin,
            text: (*text).to_string(),
            classes,
        });
    }
    if let Some(read_signature) = signature {
        let sig = read_signature(path)?;
        let name = super::recognise::default_name(path);
        if let Some(r) = super::recognise::recognise(path, &sig, &name)? {
            let origin = format!(
                "recognised as a {} (classes: {})",
                r.convention.name(),
                r.classes_from
            );
            let description = ModelDescription::parse(&r.text, Path::new(&origin))?;
            let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
            let classes = description.resolve_classes(&dir, table, Path::new(&origin))?;
            return Ok(LoadedDescription {
                description,
                model_path: path.to_path_buf(),
                origin,
                text: r.text,
                classes,
            });
        }
    }
    Err(SegmentError::Model {
        path: path.to_path_buf(),
        reason: format!(
            "no model description: write {} (see assets/models/ade20k-deeplabv3-mnv2.toml for the format); \
             its sha256 {hash} matches no built-in preset{}",
            beside.display(),
            if signature.is_some() {
                ", and its inputs and outputs follow none of the recognised exports \
                 (Hugging Face optimum, mmdeploy, TensorFlow DeepLab)"
            } else {
                ""
            }
        ),
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn shipped_description_maps_ade20k_by_index() {
        let t = LabelTable::builtin();
        let d = ModelDescription::parse(ADE20K_MNV2_TOML, Path::new("ade.toml")).unwrap();
        assert_eq!(d.input.name, "sub_7");
        let (s, o) = d.affine();
        assert!((255.0 * s[0] + o[0] - 1.0).abs() < 1e-6 && o[1] == -1.0);
        let r = d
            .resolve_classes(Path::new("."), &t, Path::new("ade.toml"))
            .unwrap();
        assert_eq!(r.names.len(), 151);
        assert_eq!(r.names[0], "other");
        assert_eq!(r.names[8], "bed");
        assert_eq!(r.to_final[8], 1);
        assert_eq!(r.to_final[45], 5);
        assert_eq!(r.to_final[1], 0);
        assert_eq!(r.to_final.iter().filter(|&&f| f != 0).count(), 40);
    }

    #[test]
    fn bad_descriptions_say_what_is_wrong() {
        let p = Path::new("my.toml");
        let base = ADE20K_MNV2_TOML.to_string();
        let e = ModelDescription::parse(
            &base.replace("layout = \"NHWC\"\nwidth", "layout = \"NWHC\"\nwidth"),
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("my.toml") && e.contains("NWHC"), "{e}");
        let e = ModelDescription::parse(&base.replace("background = 0 ", "background = 151 "), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("background 151"), "{e}");
        let e = ModelDescription::parse(&format!("{base}\nmean = [0.5, 0.5, 0.5]\n"), p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.toml"), "{e}");
    }
}
