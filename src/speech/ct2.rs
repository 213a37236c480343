//! Reader for CTranslate2's `model.bin`: a little-endian binary with a format version, the spec
//! name and revision, then every variable (name, shape, dtype, raw bytes) and finally aliases
//! (one name standing for another, e.g. Whisper's tied output projection).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Errors reading a CTranslate2 model file; each names the file and, where known, the variable.
#[derive(Debug, thiserror::Error)]
pub enum Ct2Error {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: truncated while reading {what} at byte {offset} (file has {len} bytes)")]
    Truncated {
        path: PathBuf,
        what: String,
        offset: usize,
        len: usize,
    },
    #[error("{path}: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("{path}: variable {name}: {reason}")]
    Variable {
        path: PathBuf,
        name: String,
        reason: String,
    },
    #[error("{path}: no variable {name}")]
    Missing { path: PathBuf, name: String },
}

/// Element type codes of CTranslate2's `DataType` enum as stored in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DType {
    F32,
    I8,
    I16,
    I32,
    F16,
    BF16,
}

impl DType {
    fn from_code(code: u8) -> Option<DType> {
        Some(match code {
            0 => DType::F32,
            1 => DType::I8,
            2 => DType::I16,
            3 => DType::I32,
            4 => DType::F16,
            5 => DType::BF16,
            _ => return None,
        })
    }

    /// The code written in the file (inverse of `from_code`).
    pub fn code(self) -> u8 {
        match self {
            DType::F32 => 0,
            DType::I8 => 1,
            DType::I16 => 2,
            DType::I32 => 3,
            DType::F16 => 4,
            DType::BF16 => 5,
        }
    }

    pub fn size(self) -> usize {
        match self {
            DType::I8 => 1,
            DType::I16 | DType::F16 | DType::BF16 => 2,
            DType::F32 | DType::I32 => 4,
        }
    }
}

/// One stored variable: its shape, type and raw little-endian bytes.
#[derive(Debug, Clone)]
pub struct Variable {
    pub shape: Vec<usize>,
    pub dtype: DType,
    pub bytes: Vec<u8>,
}

impl Variable {
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The values as f32 (integers converted exactly, halves widened).
    pub fn to_f32(&self) -> Vec<f32> {
        let b = &self.bytes;
        match self.dtype {
            DType::F32 => b
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
            DType::F16 => b
                .chunks_exact(2)
                .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
            DType::BF16 => b
                .chunks_exact(2)
                .map(|c| half::bf16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect(),
            DType::I8 => b.iter().map(|&v| f32::from(v as i8)).collect(),
            DType::I16 => b
                .chunks_exact(2)
                .map(|c| f32::from(i16::from_le_bytes([c[0], c[1]])))
                .collect(),
            DType::I32 => b
                .chunks_exact(4)
                .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f32)
                .collect(),
        }
    }
}

/// A whole model file.
#[derive(Debug, Clone)]
pub struct Ct2Model {
    pub path: PathBuf,
    pub binary_version: u32,
    pub spec: String,
    pub revision: u32,
    pub variables: HashMap<String, Variable>,
    /// alias -> variable name
    pub aliases: HashMap<String, String>,
}

/// Oldest and newest file layouts this reader understands (version 5 added aliases).
const MIN_BINARY_VERSION: u32 = 5;
const MAX_BINARY_VERSION: u32 = 6;

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    path: &'a Path,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize, what: &dyn Fn() -> String) -> Result<&'a [u8], Ct2Error> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len());
        match end {
            Some(end) => {
                let s = &self.data[self.pos..end];
                self.pos = end;
                Ok(s)
            }
            None => Err(Ct2Error::Truncated {
                path: self.path.to_path_buf(),
                what: what(),
                offset: self.pos,
                len: self.data.len(),
            }),
        }
    }
    fn u8(&mut self, what: &dyn Fn() -> String) -> Result<u8, Ct2Error> {
        Ok(self.take(1, what)?[0])
    }
    fn u16(&mut self, what: &dyn Fn() -> String) -> Result<u16, Ct2Error> {
        let b = self.take(2, what)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self, what: &dyn Fn() -> String) -> Result<u32, Ct2Error> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// A u16 length (including the terminating NUL) followed by UTF-8 bytes and a NUL.
    fn string(&mut self, what: &dyn Fn() -> String) -> Result<String, Ct2Error> {
        let n = self.u16(what)? as usize;
        let b = self.take(n, what)?;
        let text = b.strip_suffix(&[0]).unwrap_or(b);
        String::from_utf8(text.to_vec()).map_err(|_| Ct2Error::Format {
            path: self.path.to_path_buf(),
            reason: format!("{} is not UTF-8", what()),
        })
    }
}

impl Ct2Model {
    /// Read and parse `path`.
    pub fn open(path: &Path) -> Result<Ct2Model, Ct2Error> {
        let data = std::fs::read(path).map_err(|source| Ct2Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&data, path)
    }

    /// Parse the bytes of a model file (`path` only names it in errors).
    pub fn parse(data: &[u8], path: &Path) -> Result<Ct2Model, Ct2Error> {
        let mut c = Cursor { data, pos: 0, path };
        let binary_version = c.u32(&|| "the binary version".into())?;
        if !(MIN_BINARY_VERSION..=MAX_BINARY_VERSION).contains(&binary_version) {
            return Err(Ct2Error::Format {
                path: path.to_path_buf(),
                reason: format!(
                    "binary version {binary_version} is not supported (only {MIN_BINARY_VERSION}..={MAX_BINARY_VERSION}); is this a CTranslate2 model.bin?"
                ),
            });
        }
        let spec = c.string(&|| "the spec name".into())?;
        let revision = c.u32(&|| "the spec revision".into())?;
        let count = c.u32(&|| "the variable count".into())?;
        let mut variables = HashMap::new();
        for i in 0..count {
            let name = c.string(&|| format!("the name of variable #{i}"))?;
            let what = |part: &str| {
                let name = name.clone();
                let part = part.to_string();
                move || format!("the {part} of variable {name}")
            };
            let rank = c.u8(&what("rank"))?;
            let mut shape = Vec::with_capacity(rank as usize);
            for _ in 0..rank {
                shape.push(c.u32(&what("shape"))? as usize);
            }
            let code = c.u8(&what("dtype"))?;
            let dtype = DType::from_code(code).ok_or_else(|| Ct2Error::Variable {
                path: path.to_path_buf(),
                name: name.clone(),
                reason: format!("unknown dtype code {code}"),
            })?;
            let num_bytes = c.u32(&what("byte count"))? as usize;
            // Checked: a corrupt shape's product overflows (a panic in debug builds, a wrapped
            // count that may match `num_bytes` in release).
            let elements = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
            if elements.and_then(|e| e.checked_mul(dtype.size())) != Some(num_bytes) {
                return Err(Ct2Error::Variable {
                    path: path.to_path_buf(),
                    name,
                    reason: format!("{num_bytes} bytes do not hold shape {shape:?} of {dtype:?}"),
                });
            }
            let bytes = c.take(num_bytes, &what("data"))?.to_vec();
            variables.insert(
                name,
                Variable {
                    shape,
                    dtype,
                    bytes,
                },
            );
        }
        let mut aliases = HashMap::new();
        let alias_count = c.u32(&|| "the alias count".into())?;
        for i in 0..alias_count {
            let alias = c.string(&|| format!("alias #{i}"))?;
            let target = c.string(&|| format!("the target of alias {alias}"))?;
            aliases.insert(alias, target);
        }
        Ok(Ct2Model {
            path: path.to_path_buf(),
            binary_version,
            spec,
            revision,
            variables,
            aliases,
        })
    }

    /// A variable by name, following aliases.
    pub fn get(&self, name: &str) -> Result<&Variable, Ct2Error> {
        let real = self.aliases.get(name).map(String::as_str).unwrap_or(name);
        self.variables.get(real).ok_or_else(|| Ct2Error::Missing {
            path: self.path.clone(),
            name: name.to_string(),
        })
    }

    /// A variable as f32 values, checked against the expected shape. Int8 weights with a
    /// `<name>_scale` sibling (CTranslate2's per-row quantisation) are dequantised.
    pub fn f32_tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, Ct2Error> {
        let v = self.get(name)?;
        if v.shape != shape {
            return Err(Ct2Error::Variable {
                path: self.path.clone(),
                name: name.to_string(),
                reason: format!("shape is {:?}, expected {shape:?}", v.shape),
            });
        }
        let mut values = v.to_f32();
        if v.dtype == DType::I8 && !shape.is_empty() {
            let scale = self.get(&format!("{name}_scale"))?.to_f32();
            let rows = shape[0];
            if scale.len() != rows || rows == 0 {
                return Err(Ct2Error::Variable {
                    path: self.path.clone(),
                    name: format!("{name}_scale"),
                    reason: format!("{} scales for {rows} rows", scale.len()),
                });
            }
            let cols = values.len() / rows;
            for (row, s) in values.chunks_mut(cols.max(1)).zip(scale) {
                row.iter_mut().for_each(|x| *x /= s);
            }
        }
        Ok(values)
    }

    /// A scalar (stored with an empty shape), e.g. `encoder/num_heads`.
    pub fn scalar(&self, name: &str) -> Result<f32, Ct2Error> {
        let v = self.get(name)?;
        match v.to_f32().as_slice() {
            [x] => Ok(*x),
            _ => Err(Ct2Error::Variable {
                path: self.path.clone(),
                name: name.to_string(),
                reason: format!("expected a scalar, shape is {:?}", v.shape),
            }),
        }
    }
}

/// Write a model file in the same layout (binary version 6): used by tests and tools that make
/// small synthetic models.
pub fn write_model(
    spec: &str,
    revision: u32,
    variables: &[(&str, &[usize], DType, &[u8])],
    aliases: &[(&str, &str)],
) -> Vec<u8> {
    fn string(out: &mut Vec<u8>, s: &str) {
        out.extend_from_slice(&((s.len() + 1) as u16).to_le_bytes());
        out.extend_from_slice(s.as_bytes());
        out.push(0);
    }
    let mut out = Vec::new();
    out.extend_from_slice(&MAX_BINARY_VERSION.to_le_bytes());
    string(&mut out, spec);
    out.extend_from_slice(&revision.to_le_bytes());
    out.extend_from_slice(&(variables.len() as u32).to_le_bytes());
    for (name, shape, dtype, bytes) in variables {
        string(&mut out, name);
        out.push(shape.len() as u8);
        for d in *shape {
            out.extend_from_slice(&(*d as u32).to_le_bytes());
        }
        out.push(dtype.code());
        out.extend_from_slice(&(bytes.len() as u32).to_le_bytes());
        out.extend_from_slice(bytes);
    }
    out.extend_from_slice(&(aliases.len() as u32).to_le_bytes());
    for (alias, target) in aliases {
        string(&mut out, alias);
        string(&mut out, target);
    }
    out
}
