//! Recognising common ADE20K segmenters exported to ONNX without a hand-written description:
//! Hugging Face SegFormer (optimum export, `config.json` id2label and `preprocessor_config.json`
//! beside it), mmsegmentation through mmdeploy, and TensorFlow DeepLab (tf2onnx). From the
//! model's tensor signature (read by the caller) this writes the description TOML. No ONNX here.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::SegmentError;

/// Element type of a model input or output, as far as recognition needs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TensorElement {
    F32,
    U8,
    /// Any integer type other than u8 (class maps).
    Integer,
    Other,
}

/// One input or output of a model: name, element type and shape (-1 for a dynamic dimension).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TensorSignature {
    pub name: String,
    pub element: TensorElement,
    pub shape: Vec<i64>,
}

/// A model's inputs and outputs.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ModelSignature {
    pub inputs: Vec<TensorSignature>,
    pub outputs: Vec<TensorSignature>,
}

/// The conventions recognised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Convention {
    /// `pixel_values` f32 NCHW in, `logits` f32 [N, C, H/4, W/4] out (SegFormer, BEiT, DPT,
    /// UperNet exported by optimum), classes from config.json's id2label.
    HuggingFace,
    /// `input` f32 NCHW in (mean/std on 0-255 bytes), `output` integer [N, 1, H, W] class map
    /// (mmdeploy's default `with_argmax`) or f32 logits [N, C, H, W]; ADE20K's 150 classes in
    /// order unless a config.json gives id2label.
    MmSegmentation,
    /// u8 or f32 NHWC in, integer [N, H, W] class map (`SemanticPredictions`) or f32 NHWC
    /// logits out; ADE20K's 151 classes with 0 = "other" (TF DeepLab model zoo, tf2onnx).
    TensorFlowDeepLab,
}

impl Convention {
    /// A line for messages and the description's origin.
    pub fn name(self) -> &'static str {
        match self {
            Convention::HuggingFace => "Hugging Face (optimum) semantic segmentation export",
            Convention::MmSegmentation => "mmsegmentation (mmdeploy) export",
            Convention::TensorFlowDeepLab => "TensorFlow DeepLab (tf2onnx) export",
        }
    }
}

/// What recognition made: the description text and how it was recognised.
#[derive(Debug, Clone, PartialEq)]
pub struct Recognised {
    pub convention: Convention,
    /// A complete description TOML (the same format as a hand-written one).
    pub text: String,
    /// Where the class names came from (a config.json path, or the ADE20K order assumed).
    pub classes_from: String,
}

#[derive(Debug, Deserialize)]
struct HfConfig {
    #[serde(default)]
    id2label: std::collections::BTreeMap<String, String>,
}

#[derive(Debug, Deserialize)]
struct HfPreprocessor {
    image_mean: Option<[f32; 3]>,
    image_std: Option<[f32; 3]>,
    do_normalize: Option<bool>,
    size: Option<HfSize>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum HfSize {
    One(usize),
    HeightWidth { height: usize, width: usize },
    Shortest { shortest_edge: usize },
}

/// The largest input side a recognised description may ask for.
const MAX_INPUT_SIDE: usize = 4096;

/// ImageNet mean and std on byte / 255: SegFormer's and mmsegmentation's default.
const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Option<T>, SegmentError> {
    if !path.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(path).map_err(|source| SegmentError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| SegmentError::Description {
            path: path.to_path_buf(),
            reason: format!("cannot parse: {e}"),
        })
}

/// The class names of a config.json's id2label (ids 0..n, every id present).
pub fn read_id2label(path: &Path) -> Result<Option<Vec<String>>, SegmentError> {
    let Some(config) = read_json::<HfConfig>(path)? else {
        return Ok(None);
    };
    if config.id2label.is_empty() {
        return Ok(None);
    }
    let bad = |reason: String| SegmentError::Description {
        path: path.to_path_buf(),
        reason,
    };
    let n = config.id2label.len();
    let mut names = vec![None; n];
    for (k, v) in &config.id2label {
        let i: usize = k
            .trim()
            .parse()
            .map_err(|_| bad(format!("id2label key {k:?} is not a class index")))?;
        let slot = names.get_mut(i).ok_or_else(|| {
            bad(format!(
                "id2label has {n} entries but an id {i}: ids must be 0..{n}"
            ))
        })?;
        *slot = Some(v.trim().to_string());
    }
    Ok(Some(
        names.into_iter().map(Option::unwrap_or_default).collect(),
    ))
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

fn dim(shape: &[i64], k: usize) -> Option<usize> {
    shape.get(k).and_then(|&d| usize::try_from(d).ok())
}

/// Recognise the model at `model` from its `signature` and the JSON files beside it; `None`
/// when it follows none of the conventions (the caller then asks for a description).
pub fn recognise(
    model: &Path,
    signature: &ModelSignature,
    name: &str,
) -> Result<Option<Recognised>, SegmentError> {
    let dir = model.parent().unwrap_or(Path::new(".")).to_path_buf();
    let config = dir.join("config.json");
    let id2label = read_id2label(&config)?;
    if signature
        .outputs
        .iter()
        .any(|o| o.name == "class_queries_logits" || o.name == "masks_queries_logits")
    {
        return Err(SegmentError::Model {
            path: model.to_path_buf(),
            reason: "a Mask2Former / MaskFormer export (class and mask queries) is not \
                     supported yet: export a SegFormer (docs/user-guide.md, \"Getting a \
                     segmentation model\") or write a description for a model with per-pixel \
                     logits or a class map"
                .into(),
        });
    }
    let [input] = signature.inputs.as_slice() else {
        return Ok(None);
    };
    let float_out = |o: &&TensorSignature| o.element == TensorElement::F32 && o.shape.len() == 4;
    let int_out = |o: &&TensorSignature| o.element == TensorElement::Integer;
    let nchw = input.shape.len() == 4 && input.shape[1] == 3;
    let nhwc = input.shape.len() == 4 && input.shape[3] == 3;
    let file = model
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();

    // Hugging Face: pixel_values -> logits.
    if input.name == "pixel_values" && input.element == TensorElement::F32 && nchw {
        let Some(logits) = signature
            .outputs
            .iter()
            .find(|o| o.name == "logits")
            .filter(float_out)
        else {
            return Ok(None);
        };
        let Some(names) = id2label else {
            return Err(SegmentError::Model {
                path: model.to_path_buf(),
                reason: format!(
                    "looks like a {} but {} with its id2label is missing: copy the model's \
                     config.json from its Hugging Face folder beside it",
                    Convention::HuggingFace.name(),
                    config.display()
                ),
            });
        };
        let pre_path = dir.join("preprocessor_config.json");
        let pre = read_json::<HfPreprocessor>(&pre_path)?;
        let (mut mean, mut std) = (IMAGENET_MEAN, IMAGENET_STD);
        let mut size = (512, 512);
        if let Some(p) = &pre {
            if p.do_normalize != Some(false) {
                mean = p.image_mean.unwrap_or(mean);
                std = p.image_std.unwrap_or(std);
            } else {
                (mean, std) = ([0.0; 3], [1.0; 3]);
            }
            size = match p.size {
                Some(HfSize::One(s)) | Some(HfSize::Shortest { shortest_edge: s }) => (s, s),
                Some(HfSize::HeightWidth { height, width }) => (width, height),
                None => size,
            };
        }
        let size = (
            dim(&input.shape, 3).unwrap_or(size.0),
            dim(&input.shape, 2).unwrap_or(size.1),
        );
        let sane = (1..=MAX_INPUT_SIDE).contains(&size.0)
            && (1..=MAX_INPUT_SIDE).contains(&size.1)
            && mean.iter().all(|m| m.is_finite())
            && std.iter().all(|s| s.is_finite() && *s != 0.0);
        if !sane {
            return Err(SegmentError::Description {
                path: pre_path,
                reason: format!(
                    "size {}x{} (1..={MAX_INPUT_SIDE}), image_mean {mean:?} and image_std {std:?} \
                     (finite, std not 0) are not a model input",
                    size.0, size.1
                ),
            });
        }
        if let Some(c) = dim(&logits.shape, 1) {
            if c != names.len() {
                return Err(SegmentError::Model {
                    path: model.to_path_buf(),
                    reason: format!(
                        "logits have {c} class channels but {} lists {} classes",
                        config.display(),
                        names.len()
                    ),
                });
            }
        }
        let text = description(&Desc {
            file: &file,
            name,
            input: &input.name,
            layout: "NCHW",
            size,
            normalisation: format!("mean = {mean:?}\nstd = {std:?}"),
            dtype: "f32",
            output: &logits.name,
            kind: "logits",
            out_layout: "NCHW",
            classes: ClassesToml::Names(&names),
        });
        return Ok(Some(Recognised {
            convention: Convention::HuggingFace,
            text,
            classes_from: format!("id2label of {}", config.display()),
        }));
    }

    // mmsegmentation through mmdeploy: input -> output (class map) or logits.
    if input.name == "input" && input.element == TensorElement::F32 && nchw {
        let class_map = signature.outputs.iter().find(|o| {
            int_out(o) && o.shape.len() == 4 && o.shape[1] == 1 || int_out(o) && o.shape.len() == 3
        });
        let logits = signature.outputs.iter().find(float_out);
        let (output, kind, count) = match (class_map, logits) {
            (Some(o), _) => (o, "class_map", None),
            (None, Some(o)) => (o, "logits", dim(&o.shape, 1)),
            _ => return Ok(None),
        };
        let size = (
            dim(&input.shape, 3).unwrap_or(512),
            dim(&input.shape, 2).unwrap_or(512),
        );
        let (classes, from) = ade_or_names(id2label.as_deref(), count, 150, &config);
        let text = description(&Desc {
            file: &file,
            name,
            input: &input.name,
            layout: "NCHW",
            size,
            normalisation: format!("mean = {IMAGENET_MEAN:?}\nstd = {IMAGENET_STD:?}"),
            dtype: "f32",
            output: &output.name,
            kind,
            out_layout: "NCHW",
            classes,
        });
        return Ok(Some(Recognised {
            convention: Convention::MmSegmentation,
            text,
            classes_from: from,
        }));
    }

    // TensorFlow DeepLab: NHWC u8 `ImageTensor` in and `SemanticPredictions` class map out (the
    // model zoo's frozen graph; names are the evidence, since a class map has no class count),
    // or NHWC in and NHWC logits of ADE20K's 150 / 151 classes (or id2label's count) out.
    if nhwc && matches!(input.element, TensorElement::U8 | TensorElement::F32) {
        let class_map = signature.outputs.iter().find(|o| {
            int_out(o)
                && o.shape.len() == 3
                && input.name.starts_with("ImageTensor")
                && o.name.starts_with("SemanticPredictions")
        });
        let classes_expected = |c: i64| match &id2label {
            Some(names) => c == names.len() as i64,
            None => c == 150 || c == 151,
        };
        let logits = signature
            .outputs
            .iter()
            .find(|o| float_out(o) && classes_expected(o.shape[3]));
        let (output, kind, count) = match (class_map, logits) {
            (Some(o), _) => (o, "class_map", None),
            (None, Some(o)) => (o, "logits", dim(&o.shape, 3)),
            _ => return Ok(None),
        };
        let size = (
            dim(&input.shape, 2).unwrap_or(513),
            dim(&input.shape, 1).unwrap_or(513),
        );
        let (dtype, normalisation) = match input.element {
            TensorElement::U8 => ("u8", String::new()),
            _ => (
                "f32",
                "scale = 0.00784313725490196\noffset = -1.0".to_string(),
            ),
        };
        let (classes, from) = ade_or_names(id2label.as_deref(), count, 151, &config);
        let text = description(&Desc {
            file: &file,
            name,
            input: &input.name,
            layout: "NHWC",
            size,
            normalisation,
            dtype,
            output: &output.name,
            kind,
            out_layout: "NHWC",
            classes,
        });
        return Ok(Some(Recognised {
            convention: Convention::TensorFlowDeepLab,
            text,
            classes_from: from,
        }));
    }
    Ok(None)
}

/// Classes from id2label when given, else ADE20K's order: 150 classes (index i = ADE20K i + 1)
/// or 151 (0 = "other").
fn ade_or_names<'a>(
    id2label: Option<&'a [String]>,
    count: Option<usize>,
    default: usize,
    config: &Path,
) -> (ClassesToml<'a>, String) {
    match id2label {
        Some(names) => (
            ClassesToml::Names(names),
            format!("id2label of {}", config.display()),
        ),
        None => {
            let n = count.unwrap_or(default);
            (
                ClassesToml::Ade(n),
                format!(
                    "ADE20K's class order assumed ({n} classes{}; put a config.json with \
                     id2label beside the model to name them)",
                    if n == 151 { ", 0 = other" } else { "" }
                ),
            )
        }
    }
}

enum ClassesToml<'a> {
    Names(&'a [String]),
    Ade(usize),
}

struct Desc<'a> {
    file: &'a str,
    name: &'a str,
    input: &'a str,
    layout: &'a str,
    size: (usize, usize),
    normalisation: String,
    dtype: &'a str,
    output: &'a str,
    kind: &'a str,
    out_layout: &'a str,
    classes: ClassesToml<'a>,
}

fn description(d: &Desc<'_>) -> String {
    let classes = match d.classes {
        ClassesToml::Names(names) => format!(
            "count = {}\nnames = [{}]",
            names.len(),
            names
                .iter()
                .map(|n| toml_string(n))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        ClassesToml::Ade(151) => "count = 151\nbackground = 0\nade20k_index_offset = 0".into(),
        ClassesToml::Ade(n) => format!("count = {n}\nade20k_index_offset = 1"),
    };
    let layout = if d.kind == "logits" {
        format!("\nlayout = {}", toml_string(d.out_layout))
    } else {
        String::new()
    };
    format!(
        "# Recognised by tourlabel (no description beside the model).\n\
         [model]\nfile = {}\nname = {}\n\n\
         [input]\nname = {}\nlayout = {}\nwidth = {}\nheight = {}\nresize = \"stretch\"\n\
         dtype = {}\n{}\n\n\
         [output]\nname = {}\nkind = {}{layout}\n\n\
         [classes]\n{classes}\n",
        toml_string(d.file),
        toml_string(d.name),
        toml_string(d.input),
        toml_string(d.layout),
        d.size.0,
        d.size.1,
        toml_string(d.dtype),
        d.normalisation,
        toml_string(d.output),
        toml_string(d.kind),
    )
}

/// The segmenter name for a recognised model: its folder's name (Hugging Face and mmdeploy
/// exports are folders of a fixed file name such as model.onnx or end2end.onnx), else its stem.
pub fn default_name(model: &Path) -> String {
    let stem = model
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    if matches!(
        stem.as_str(),
        "model" | "end2end" | "frozen_inference_graph"
    ) {
        if let Some(dir) = model
            .canonicalize()
            .ok()
            .as_deref()
            .and_then(Path::parent)
            .and_then(Path::file_name)
        {
            return dir.to_string_lossy().into_owned();
        }
    }
    stem
}

/// The paths recognition reads beside a model (for messages).
pub fn sidecar_files(model: &Path) -> [PathBuf; 2] {
    let dir = model.parent().unwrap_or(Path::new("."));
    [
        dir.join("config.json"),
        dir.join("preprocessor_config.json"),
    ]
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::super::description::{ModelDescription, OutputKind};
    use super::super::preprocess::Layout;
    use super::*;
    use crate::labels::LabelTable;

    fn tensor(name: &str, element: TensorElement, shape: &[i64]) -> TensorSignature {
        TensorSignature {
            name: name.into(),
            element,
            shape: shape.to_vec(),
        }
    }

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tl-recognise-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_segformer_export_is_read_from_its_config_and_preprocessor() {
        let d = temp("hf");
        let model = d.join("model.onnx");
        std::fs::write(
            d.join("config.json"),
            r#"{"id2label": {"0": "wall", "1": "bed ", "2": "chair", "3": "windowpane"}}"#,
        )
        .unwrap();
        std::fs::write(
            d.join("preprocessor_config.json"),
            r#"{"do_normalize": true, "image_mean": [0.5, 0.5, 0.5], "image_std": [0.25, 0.25, 0.25], "size": {"height": 64, "width": 96}}"#,
        )
        .unwrap();
        let sig = ModelSignature {
            inputs: vec![tensor("pixel_values", TensorElement::F32, &[-1, 3, -1, -1])],
            outputs: vec![tensor("logits", TensorElement::F32, &[-1, 4, -1, -1])],
        };
        let r = recognise(&model, &sig, "segformer").unwrap().unwrap();
        assert_eq!(r.convention, Convention::HuggingFace);
        let desc = ModelDescription::parse(&r.text, Path::new("recognised")).unwrap();
        assert_eq!((desc.input.width, desc.input.height), (96, 64));
        assert_eq!(desc.input.layout, Layout::NCHW);
        assert_eq!(desc.input.mean, Some([0.5; 3]));
        assert_eq!(desc.output.kind, OutputKind::Logits);
        let table = LabelTable::builtin();
        let classes = desc.resolve_classes(&d, &table, &model).unwrap();
        assert_eq!(classes.names[1], "bed", "names are trimmed");
        assert_eq!(table.name(classes.to_final[1]), "bed");
        assert_eq!(table.name(classes.to_final[2]), "chair");
        assert_eq!(classes.to_final[0], 0, "wall maps to no final label");

        // a preprocessor that is no model input is refused, naming its file
        std::fs::write(
            d.join("preprocessor_config.json"),
            r#"{"image_std": [0, 1, 1], "size": 0}"#,
        )
        .unwrap();
        let e = recognise(&model, &sig, "segformer")
            .unwrap_err()
            .to_string();
        assert!(e.contains("preprocessor_config.json"), "{e}");
        std::fs::remove_file(d.join("preprocessor_config.json")).unwrap();

        // without config.json: a clear error naming the file to copy
        std::fs::remove_file(d.join("config.json")).unwrap();
        let e = recognise(&model, &sig, "segformer")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("config.json") && e.contains("Hugging Face"),
            "{e}"
        );
        // a channel count that disagrees with id2label is refused
        std::fs::write(d.join("config.json"), r#"{"id2label": {"0": "wall"}}"#).unwrap();
        let e = recognise(&model, &sig, "segformer")
            .unwrap_err()
            .to_string();
        assert!(e.contains("4 class channels"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn mmseg_and_deeplab_exports_assume_ade20k_order_and_say_so() {
        let d = temp("mm");
        let model = d.join("end2end.onnx");
        let sig = ModelSignature {
            inputs: vec![tensor("input", TensorElement::F32, &[1, 3, 512, 512])],
            outputs: vec![tensor("output", TensorElement::Integer, &[1, 1, 512, 512])],
        };
        let r = recognise(&model, &sig, "mm").unwrap().unwrap();
        assert_eq!(r.convention, Convention::MmSegmentation);
        assert!(r.classes_from.contains("ADE20K"), "{}", r.classes_from);
        let desc = ModelDescription::parse(&r.text, Path::new("recognised")).unwrap();
        assert_eq!(desc.output.kind, OutputKind::ClassMap);
        assert_eq!(desc.classes.ade20k_index_offset, Some(1));
        let table = LabelTable::builtin();
        let classes = desc.resolve_classes(&d, &table, &model).unwrap();
        assert_eq!(
            classes.names[6],
            table.ade_class(7).unwrap().name(),
            "class i is ADE20K i + 1"
        );

        // a u8 NHWC model with a class map but other names is not taken for DeepLab: its class
        // count cannot be known
        let sig = ModelSignature {
            inputs: vec![tensor("image", TensorElement::U8, &[1, 16, 16, 3])],
            outputs: vec![tensor("classes", TensorElement::Integer, &[1, 16, 16])],
        };
        assert!(recognise(&model, &sig, "u8").unwrap().is_none());
        let sig = ModelSignature {
            inputs: vec![tensor("ImageTensor:0", TensorElement::U8, &[1, -1, -1, 3])],
            outputs: vec![tensor(
                "SemanticPredictions:0",
                TensorElement::Integer,
                &[1, -1, -1],
            )],
        };
        let r = recognise(&d.join("frozen.onnx"), &sig, "deeplab")
            .unwrap()
            .unwrap();
        assert_eq!(r.convention, Convention::TensorFlowDeepLab);
        let desc = ModelDescription::parse(&r.text, Path::new("recognised")).unwrap();
        assert_eq!((desc.input.width, desc.input.height), (513, 513));
        assert_eq!(desc.classes.count, 151);
        assert_eq!(desc.classes.background, Some(0));

        // Mask2Former's query outputs are named as unsupported
        let sig = ModelSignature {
            inputs: vec![tensor(
                "pixel_values",
                TensorElement::F32,
                &[1, 3, 384, 384],
            )],
            outputs: vec![
                tensor("class_queries_logits", TensorElement::F32, &[1, 100, 151]),
                tensor(
                    "masks_queries_logits",
                    TensorElement::F32,
                    &[1, 100, 96, 96],
                ),
            ],
        };
        let e = recognise(&model, &sig, "m2f").unwrap_err().to_string();
        assert!(e.contains("Mask2Former"), "{e}");

        // something else is not recognised
        let sig = ModelSignature {
            inputs: vec![tensor("x", TensorElement::F32, &[1, 10])],
            outputs: vec![tensor("y", TensorElement::F32, &[1, 2])],
        };
        assert!(recognise(&model, &sig, "x").unwrap().is_none());
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn id2label_errors_name_the_file() {
        let d = temp("bad");
        let p = d.join("config.json");
        std::fs::write(&p, r#"{"id2label": {"0": "a", "5": "b"}}"#).unwrap();
        let e = read_id2label(&p).unwrap_err().to_string();
        assert!(e.contains("config.json") && e.contains("0..2"), "{e}");
        std::fs::write(&p, r#"{"id2label": {"x": "a"}}"#).unwrap();
        assert!(read_id2label(&p).is_err());
        std::fs::write(&p, "{not json").unwrap();
        assert!(read_id2label(&p)
            .unwrap_err()
            .to_string()
            .contains("config.json"));
        std::fs::write(&p, r#"{"model_type": "segformer"}"#).unwrap();
        assert_eq!(read_id2label(&p).unwrap(), None);
        std::fs::remove_dir_all(&d).ok();
    }
}
