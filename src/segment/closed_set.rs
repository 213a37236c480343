//! The closed-set segmenter (the paper's "CSAIL" role): any ONNX semantic segmentation model run
//! through ONNX Runtime as its description says (input tensor, normalisation, logits or class map,
//! class -> final label). Model conventions live in the description, never in code.

use std::path::Path;

use ort::session::Session;
use ort::value::{TensorElementType, TensorRef, ValueType};

use super::description::{load_or_recognise, InputDtype, LoadedDescription, OutputKind};
use super::preprocess::{fit_frame, to_f32_tensor, to_u8_tensor, Layout};
use super::probmap::{mirror_tensor, probability_planes, ProbabilityMap, DEFAULT_MAX_SIDE};
use super::recognise::{ModelSignature, TensorElement, TensorSignature};
use super::upsample::{upsample_argmax, upsample_nearest, Confidence, InputToFrame, ScoreGrid};
use super::{Frame, SegmentError, Segmentation, Segmenter, Vocabulary};
use crate::labels::{LabelTable, UNLABELED};
use crate::scene::LabelImage;

/// Shape and element type of a session input or output, for messages.
pub(crate) fn describe(dtype: &ValueType) -> String {
    match dtype {
        ValueType::Tensor { ty, shape, .. } => {
            format!("{ty:?} {:?}", shape.iter().collect::<Vec<_>>())
        }
        other => format!("{other:?}"),
    }
}

pub(crate) fn tensor_info(dtype: &ValueType) -> Option<(TensorElementType, Vec<i64>)> {
    match dtype {
        ValueType::Tensor { ty, shape, .. } => Some((*ty, shape.iter().copied().collect())),
        _ => None,
    }
}

/// Open an ONNX model file in a session with `threads` intra-op threads (0 = all cores).
pub fn open_session(path: &Path, threads: usize) -> Result<Session, SegmentError> {
    let env = super::runtime::environment()?;
    let bytes = std::fs::read(path).map_err(|source| SegmentError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let model_err = |reason: String| SegmentError::Model {
        path: path.to_path_buf(),
        reason,
    };
    let threads = if threads == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        threads
    };
    let builder = Session::builder(&env).map_err(|e| model_err(e.to_string()))?;
    let mut builder = builder
        .with_intra_threads(threads)
        .map_err(|e| model_err(e.to_string()))?;
    builder.commit_from_memory(&bytes).map_err(|e| {
        model_err(format!(
            "ONNX Runtime cannot load it (not a valid ONNX model?): {e}"
        ))
    })
}

/// Available names of a session's inputs or outputs with their types, for messages.
pub(crate) fn list_outlets(outlets: &[ort::value::Outlet]) -> String {
    outlets
        .iter()
        .map(|o| format!("{} {}", o.name(), describe(o.dtype())))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The inputs and outputs of the ONNX model at `path`, for recognising its conventions.
pub fn read_signature(path: &Path) -> Result<ModelSignature, SegmentError> {
    let session = open_session(path, 1)?;
    let sig = |o: &ort::value::Outlet| {
        let (element, shape) = match tensor_info(o.dtype()) {
            Some((ty, shape)) => (
                match ty {
                    TensorElementType::Float32 => TensorElement::F32,
                    TensorElementType::Uint8 => TensorElement::U8,
                    TensorElementType::Int64
                    | TensorElementType::Int32
                    | TensorElementType::Int16
                    | TensorElementType::Int8
                    | TensorElementType::Uint16
                    | TensorElementType::Uint32
                    | TensorElementType::Uint64 => TensorElement::Integer,
                    _ => TensorElement::Other,
                },
                shape,
            ),
            None => (TensorElement::Other, Vec::new()),
        };
        TensorSignature {
            name: o.name().to_string(),
            element,
            shape,
        }
    };
    Ok(ModelSignature {
        inputs: session.inputs().iter().map(sig).collect(),
        outputs: session.outputs().iter().map(sig).collect(),
    })
}

/// A closed-set segmenter: ONNX session + description.
pub struct ClosedSetSegmenter {
    session: Session,
    loaded: LoadedDescription,
    settings_hash: String,
    keep_only_keyword_labels: bool,
    table: LabelTable,
    /// Flip test-time augmentation: average the logits of the frame and its mirror.
    flip: bool,
}

impl std::fmt::Debug for ClosedSetSegmenter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClosedSetSegmenter")
            .field("model", &self.loaded.model_path)
            .field("origin", &self.loaded.origin)
            .finish()
    }
}

impl ClosedSetSegmenter {
    /// Load from a description .toml or an .onnx file (a description beside it, a built-in
    /// preset, or a recognised export: see [`load_or_recognise`]); `threads` 0 = the
    /// description's setting, whose 0 = all cores.
    pub fn load(path: &Path, table: &LabelTable, threads: usize) -> Result<Self, SegmentError> {
        let loaded = load_or_recognise(path, table, Some(&read_signature))?;
        let d = &loaded.description;
        let threads = if threads == 0 {
            d.settings.threads
        } else {
            threads
        };
        let session = open_session(&loaded.model_path, threads)?;
        let origin = loaded.origin.clone();
        let desc_err = |reason: String| SegmentError::Description {
            path: origin.clone().into(),
            reason,
        };
        // Input: name, element type and shape.
        let input = session
            .inputs()
            .iter()
            .find(|o| o.name() == d.input.name)
            .ok_or_else(|| {
                desc_err(format!(
                    "model {} has no input named {:?}; its inputs are: {}",
                    loaded.model_path.display(),
                    d.input.name,
                    list_outlets(session.inputs())
                ))
            })?;
        let (ty, shape) = tensor_info(input.dtype()).ok_or_else(|| {
            desc_err(format!(
                "input {:?} is not a tensor: {}",
                d.input.name,
                describe(input.dtype())
            ))
        })?;
        let want_ty = match d.input.dtype {
            InputDtype::F32 => TensorElementType::Float32,
            InputDtype::U8 => TensorElementType::Uint8,
        };
        if ty != want_ty {
            return Err(desc_err(format!(
                "input {:?} is {ty:?} in the model but the description says {:?}",
                d.input.name, d.input.dtype
            )));
        }
        let want_shape: [i64; 4] = match d.input.layout {
            Layout::NHWC => [1, d.input.height as i64, d.input.width as i64, 3],
            Layout::NCHW => [1, 3, d.input.height as i64, d.input.width as i64],
        };
        let fits = shape.len() == 4 && shape.iter().zip(want_shape).all(|(&m, w)| m < 0 || m == w);
        if !fits {
            return Err(desc_err(format!(
                "input {:?} has shape {shape:?} in the model but the description ({:?}, {}x{}) gives {want_shape:?}",
                d.input.name, d.input.layout, d.input.width, d.input.height
            )));
        }
        // Output: name, kind and class count.
        let output = session
            .outputs()
            .iter()
            .find(|o| o.name() == d.output.name)
            .ok_or_else(|| {
                desc_err(format!(
                    "model {} has no output named {:?}; its outputs are: {}",
                    loaded.model_path.display(),
                    d.output.name,
                    list_outlets(session.outputs())
                ))
            })?;
        let (oty, oshape) = tensor_info(output.dtype())
            .ok_or_else(|| desc_err(format!("output {:?} is not a tensor", d.output.name)))?;
        match d.output.kind {
            OutputKind::Logits => {
                if oty != TensorElementType::Float32 {
                    return Err(desc_err(format!(
                        "logits output {:?} is {oty:?}, expected Float32",
                        d.output.name
                    )));
                }
                if oshape.len() != 4 {
                    return Err(desc_err(format!(
                        "logits output {:?} has shape {oshape:?}, expected 4 dimensions",
                        d.output.name
                    )));
                }
                let channels = match d.output.layout {
                    Layout::NHWC => oshape[3],
                    Layout::NCHW => oshape[1],
                };
                if channels >= 0 && channels as usize != d.classes.count {
                    return Err(desc_err(format!(
                        "output {:?} has {channels} class channels ({:?} shape {oshape:?}) but classes.count is {}",
                        d.output.name, d.output.layout, d.classes.count
                    )));
                }
            }
            OutputKind::ClassMap => {
                if !matches!(
                    oty,
                    TensorElementType::Int64
                        | TensorElementType::Int32
                        | TensorElementType::Uint8
                        | TensorElementType::Uint16
                        | TensorElementType::Int16
                        | TensorElementType::Int8
                ) {
                    return Err(desc_err(format!(
                        "class map output {:?} is {oty:?}, expected an integer type",
                        d.output.name
                    )));
                }
            }
        }
        let model_hash = super::sha256_file(&loaded.model_path)?;
        let settings_hash = super::sha256_hex(format!("{model_hash}\n{}", loaded.text).as_bytes());
        let keep = d.settings.keep_only_keyword_labels;
        Ok(Self {
            session,
            loaded,
            settings_hash,
            keep_only_keyword_labels: keep,
            table: table.clone(),
            flip: false,
        })
    }

    /// Keep only the final labels the frame's keywords name.
    pub fn set_keep_only_keyword_labels(&mut self, keep: bool) {
        self.keep_only_keyword_labels = keep;
    }

    pub fn description(&self) -> &LoadedDescription {
        &self.loaded
    }

    /// Average the logits of the frame and of its mirror image (flip test-time augmentation).
    pub fn set_flip(&mut self, flip: bool) {
        self.flip = flip;
    }

    /// Run the model on a prepared input tensor; the output's shape and a copy of its data.
    fn infer<T: ort::value::PrimitiveTensorElementType + std::fmt::Debug + Copy + 'static>(
        &mut self,
        shape: [usize; 4],
        input: &[T],
    ) -> Result<ModelOutput, SegmentError> {
        let d = &self.loaded.description;
        let model_err = |reason: String| SegmentError::Model {
            path: self.loaded.model_path.clone(),
            reason,
        };
        let input_value: ort::session::SessionInputValue<'_> =
            TensorRef::from_array_view((shape, input))
                .map_err(|e| model_err(e.to_string()))?
                .into();
        let input_name = d.input.name.clone();
        let output_name = d.output.name.clone();
        let kind = d.output.kind;
        let outputs = self
            .session
            .run(ort::inputs![input_name.as_str() => input_value])
            .map_err(|e| model_err(format!("inference failed: {e}")))?;
        let value = outputs
            .get(&output_name)
            .ok_or_else(|| model_err(format!("no output {output_name:?} after inference")))?;
        match kind {
            OutputKind::Logits => {
                let (oshape, data) = value
                    .try_extract_tensor::<f32>()
                    .map_err(|e| model_err(e.to_string()))?;
                Ok(ModelOutput::Logits(
                    oshape.iter().map(|&d| d.max(0) as usize).collect(),
                    data.to_vec(),
                ))
            }
            OutputKind::ClassMap => {
                let (oshape, classes) = extract_classes(value).map_err(model_err)?;
                Ok(ModelOutput::Classes(oshape, classes))
            }
        }
    }

    /// Run the model on one frame (twice with the flip augmentation, logits models only):
    /// class and confidence per frame pixel, and the final-label probabilities (logits models).
    fn run_model(&mut self, frame: &Frame) -> Result<ModelAnswer, SegmentError> {
        let d = self.loaded.description.clone();
        let model_path = self.loaded.model_path.clone();
        let model_err = |reason: String| SegmentError::Model {
            path: model_path.clone(),
            reason,
        };
        let (w, h) = (d.input.width, d.input.height);
        let fitted = fit_frame(&frame.image, w, h, d.input.resize, d.input.pad);
        let shape: [usize; 4] = match d.input.layout {
            Layout::NHWC => [1, h, w, 3],
            Layout::NCHW => [1, 3, h, w],
        };
        let (fw, fh) = (frame.image.width() as usize, frame.image.height() as usize);
        let run = |this: &mut Self, mirrored: bool| -> Result<ModelOutput, SegmentError> {
            match d.input.dtype {
                InputDtype::F32 => {
                    let (scale, offset) = d.affine();
                    let mut t = to_f32_tensor(&fitted, d.input.layout, scale, offset);
                    if mirrored {
                        mirror_tensor(&mut t, d.input.layout, w, h);
                    }
                    this.infer(shape, &t)
                }
                InputDtype::U8 => {
                    let mut t = to_u8_tensor(&fitted, d.input.layout);
                    if mirrored {
                        mirror_tensor(&mut t, d.input.layout, w, h);
                    }
                    this.infer(shape, &t)
                }
            }
        };
        let first = run(self, false)?;
        let count = d.classes.count;
        let layout = d.output.layout;
        let placement = fitted.placement;
        match first {
            ModelOutput::Logits(dims, mut data) => {
                if dims.len() != 4 {
                    return Err(model_err(format!(
                        "logits output has shape {dims:?}, expected 4 dimensions"
                    )));
                }
                let (gh, gw, ch) = match layout {
                    Layout::NHWC => (dims[1], dims[2], dims[3]),
                    Layout::NCHW => (dims[2], dims[3], dims[1]),
                };
                if ch != count {
                    return Err(model_err(format!(
                        "output has {ch} channels, classes.count is {count}"
                    )));
                }
                if self.flip {
                    let ModelOutput::Logits(dims2, mut mirrored) = run(self, true)? else {
                        return Err(model_err("the mirrored run gave no logits".into()));
                    };
                    if dims2 != dims || mirrored.len() != data.len() {
                        return Err(model_err(format!(
                            "the mirrored run gave shape {dims2:?}, the first {dims:?}"
                        )));
                    }
                    match layout {
                        Layout::NHWC => mirror_tensor(&mut mirrored, Layout::NHWC, gw, gh),
                        Layout::NCHW => mirror_tensor(&mut mirrored, Layout::NCHW, gw, gh),
                    }
                    for (a, b) in data.iter_mut().zip(&mirrored) {
                        *a = 0.5 * (*a + b);
                    }
                }
                let grid = ScoreGrid {
                    data: &data,
                    width: gw,
                    height: gh,
                    channels: ch,
                    layout,
                };
                let probabilities = ProbabilityMap::from_logits(
                    &grid,
                    w,
                    h,
                    placement,
                    &self.loaded.classes.to_final,
                    probability_planes(&self.table),
                    DEFAULT_MAX_SIDE,
                );
                let up = upsample_argmax(
                    grid,
                    InputToFrame {
                        input_w: w,
                        input_h: h,
                        placement,
                        frame_w: fw,
                        frame_h: fh,
                    },
                    Confidence::Softmax,
                    None,
                );
                Ok(ModelAnswer {
                    class: up.class,
                    confidence: up.confidence,
                    probabilities: Some(probabilities),
                })
            }
            ModelOutput::Classes(oshape, classes) => {
                let dims: Vec<usize> = oshape
                    .iter()
                    .map(|&d| d.max(0) as usize)
                    .filter(|&d| d != 1)
                    .collect();
                let (gh, gw) = match dims.as_slice() {
                    [a, b] => (*a, *b),
                    _ => {
                        return Err(model_err(format!(
                            "class map output has shape {oshape:?}, expected [1, H, W] or similar"
                        )))
                    }
                };
                if let Some(&bad) = classes.iter().find(|&&c| c as usize >= count) {
                    return Err(model_err(format!(
                        "class map holds class {bad}, but classes.count is {count}"
                    )));
                }
                let up = upsample_nearest(
                    &classes,
                    gw,
                    gh,
                    InputToFrame {
                        input_w: w,
                        input_h: h,
                        placement,
                        frame_w: fw,
                        frame_h: fh,
                    },
                );
                let n = up.len();
                Ok(ModelAnswer {
                    class: up,
                    confidence: vec![1.0; n],
                    probabilities: None,
                })
            }
        }
    }
}

/// What one inference gave back.
enum ModelOutput {
    /// Output dimensions and logits.
    Logits(Vec<usize>, Vec<f32>),
    /// Output shape and classes.
    Classes(Vec<i64>, Vec<u16>),
}

/// A model's answer for one frame at frame resolution, plus its label probabilities.
struct ModelAnswer {
    class: Vec<u16>,
    confidence: Vec<f32>,
    probabilities: Option<ProbabilityMap>,
}

fn extract_classes(value: &ort::value::DynValue) -> Result<(Vec<i64>, Vec<u16>), String> {
    macro_rules! try_type {
        ($t:ty) => {
            if let Ok((s, d)) = value.try_extract_tensor::<$t>() {
                return Ok((
                    s.iter().copied().collect(),
                    d.iter()
                        .map(|&c| (c as i64).clamp(0, u16::MAX as i64) as u16)
                        .collect(),
                ));
            }
        };
    }
    try_type!(i64);
    try_type!(i32);
    try_type!(u8);
    try_type!(u16);
    try_type!(i16);
    try_type!(i8);
    Err("class map output has an unsupported element type".into())
}

impl Segmenter for ClosedSetSegmenter {
    fn name(&self) -> &str {
        &self.loaded.description.model.name
    }

    fn settings_hash(&self) -> String {
        super::sha256_hex(
            format!(
                "{}\nkeep={}\nflip={}\nprobabilities=v1",
                self.settings_hash, self.keep_only_keyword_labels, self.flip
            )
            .as_bytes(),
        )
    }

    fn segment(
        &mut self,
        frame: &Frame,
        vocabulary: &Vocabulary,
    ) -> Result<Segmentation, SegmentError> {
        let ModelAnswer {
            class,
            confidence,
            probabilities,
        } = self.run_model(frame)?;
        let (w, h) = frame.image.dimensions();
        let keep = self
            .keep_only_keyword_labels
            .then(|| vocabulary.named_labels(&self.table));
        let to_final = &self.loaded.classes.to_final;
        let labels: Vec<u8> = class
            .iter()
            .map(|&c| {
                let f = to_final.get(c as usize).copied().unwrap_or(UNLABELED);
                match &keep {
                    Some(k) if !k.contains(&f) => UNLABELED as u8,
                    _ => f as u8,
                }
            })
            .collect();
        Ok(Segmentation {
            width: w,
            height: h,
            final_labels: LabelImage {
                width: w,
                height: h,
                labels,
            },
            source_class: class,
            confidence,
            source_names: self.loaded.classes.names.clone(),
            probabilities,
        })
    }
}
