//! PLY point clouds: read `ascii`, `binary_little_endian` and `binary_big_endian` vertex data
//! (positions, colours, an optional integer label) into a [`PointCloud`], and write them back.
//! Faces and other elements are skipped; this is not a mesh library.
//!
//! Reading rules (documented for users in the README):
//! - `x y z`: any numeric type (`float`/`double` are usual), stored as `f32`.
//! - colours: `red green blue`, `r g b` or `diffuse_red diffuse_green diffuse_blue`; `uchar` is
//!   taken as is, float types are 0..1 and scaled to 0..255 (rounded, clamped), `ushort` is
//!   0..65535 and scaled, other integer types are clamped to 0..255. A file without colours gets
//!   mid grey (128, 128, 128); a missing single channel reads as 0.
//! - label: the first integer-typed property named `label`, `class`, `semantic` or
//!   `semantic_label` (in that order of preference), of any integer type. A float-typed `label`
//!   is an error; float-typed aliases are ignored. Negative labels are an error (no silent remap).
//! - every other vertex property (list properties too) is skipped; elements before `vertex` are
//!   skipped record by record, elements after it are not read at all.

use std::fs::File;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::io::atomic::{write_atomic, AtomicWriteError};
use crate::scene::PointCloud;

/// Colour given to every point of a file without colour properties.
pub const DEFAULT_COLOR: [u8; 3] = [128, 128, 128];

/// Longest header accepted (bytes). Real headers are a few hundred bytes.
const MAX_HEADER_BYTES: usize = 1 << 20;

/// Bytes of vertex records read and decoded per step in the binary fast path: small enough to
/// stay in cache between the read copy and the decode (1 MiB measured ~10% less CPU than 8 MiB).
const CHUNK_BYTES: usize = 1 << 20;

/// Vertices reserved up front when the input size is unknown (the vectors grow beyond it).
const UNSIZED_RESERVE: usize = 1 << 16;

/// The three PLY body encodings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyFormat {
    Ascii,
    BinaryLittleEndian,
    BinaryBigEndian,
}

impl PlyFormat {
    /// The name used on the header's `format` line.
    pub fn header_name(self) -> &'static str {
        match self {
            PlyFormat::Ascii => "ascii",
            PlyFormat::BinaryLittleEndian => "binary_little_endian",
            PlyFormat::BinaryBigEndian => "binary_big_endian",
        }
    }

    /// Parse a user-facing name: the header names, or `binary`/`le`/`binary_le` (little-endian),
    /// `be`/`binary_be` (big-endian).
    pub fn from_user_name(name: &str) -> Option<Self> {
        match name.to_ascii_lowercase().as_str() {
            "binary" | "le" | "binary_le" => Some(PlyFormat::BinaryLittleEndian),
            "be" | "binary_be" => Some(PlyFormat::BinaryBigEndian),
            other => Self::from_header_name(other),
        }
    }

    fn from_header_name(name: &str) -> Option<Self> {
        match name {
            "ascii" => Some(PlyFormat::Ascii),
            "binary_little_endian" => Some(PlyFormat::BinaryLittleEndian),
            "binary_big_endian" => Some(PlyFormat::BinaryBigEndian),
            _ => None,
        }
    }
}

/// Why a PLY file could not be read or written. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum PlyError {
    #[error("cannot read {}: {source}", .path.display())]
    Io { path: PathBuf, source: io::Error },
    #[error("{}: not a PLY file (first line is {found:?}, expected \"ply\")", .path.display())]
    BadMagic { path: PathBuf, found: String },
    #[error("{}: header line {line}: {reason}", .path.display())]
    Header {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{}: header ends without `end_header` (file ends at byte {at})", .path.display())]
    UnterminatedHeader { path: PathBuf, at: usize },
    #[error("{}: the header has no `vertex` element", .path.display())]
    NoVertexElement { path: PathBuf },
    #[error("{}: the vertex element has no `{property}` property", .path.display())]
    MissingProperty {
        path: PathBuf,
        property: &'static str,
    },
    #[error(
        "{}: the header declares {count} vertices, more than the {file_bytes}-byte file can hold",
        .path.display()
    )]
    TooManyVertices {
        path: PathBuf,
        count: u64,
        file_bytes: u64,
    },
    #[error("{}: truncated: expected {expected} vertices, file ends at vertex {at}", .path.display())]
    Truncated {
        path: PathBuf,
        expected: u64,
        at: u64,
    },
    #[error(
        "{}: truncated in element `{element}` before the vertices: expected {expected} records, \
         file ends at record {at}",
        .path.display()
    )]
    TruncatedElement {
        path: PathBuf,
        element: String,
        expected: u64,
        at: u64,
    },
    #[error("{}: line {line} (vertex {vertex}): {reason}", .path.display())]
    AsciiValue {
        path: PathBuf,
        line: usize,
        vertex: u64,
        reason: String,
    },
    #[error("{}: vertex element: {reason}", .path.display())]
    BadProperty { path: PathBuf, reason: String },
    #[error("{}: vertex {vertex}: {reason}", .path.display())]
    BadValue {
        path: PathBuf,
        vertex: u64,
        reason: String,
    },
    #[error("cannot write {}: {source}", .path.display())]
    Write { path: PathBuf, source: io::Error },
    #[error(transparent)]
    Atomic(#[from] AtomicWriteError),
}

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PropertyKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug, Clone)]
struct Property {
    name: String,
    kind: PropertyKind,
}

#[derive(Debug, Clone)]
struct Element {
    name: String,
    count: u64,
    properties: Vec<Property>,
}

impl Element {
    /// Bytes per record when no property is a list.
    fn fixed_record_size(&self) -> Option<usize> {
        self.properties
            .iter()
            .try_fold(0usize, |acc, p| match p.kind {
                PropertyKind::Scalar(s) => Some(acc + s.size()),
                PropertyKind::List { .. } => None,
            })
    }
}

#[derive(Debug)]
struct Header {
    format: PlyFormat,
    elements: Vec<Element>,
    /// Header length in bytes, `end_header` line included.
    bytes: usize,
    /// Number of header lines (the body's first ascii line is `lines + 1`).
    lines: usize,
}

/// Which vertex property (by index) feeds each field of the cloud.
#[derive(Debug, Clone, Copy)]
struct VertexPlan {
    xyz: [usize; 3],
    rgb: [Option<usize>; 3],
    label: Option<usize>,
}

/// Read a PLY point cloud from any reader; `name` is the file name used in error messages.
pub fn read_ply(reader: impl Read, name: &Path) -> Result<PointCloud, PlyError> {
    read_ply_sized(reader, name, None)
}

/// Read a PLY point cloud from the bytes of a whole file (its size bounds what the header may
/// claim, as for [`read_ply_path`]); `name` is the file name used in error messages.
pub fn read_ply_bytes(data: &[u8], name: &Path) -> Result<PointCloud, PlyError> {
    read_ply_sized(data, name, Some(data.len() as u64))
}

/// Read a PLY point cloud from a file.
pub fn read_ply_path(path: &Path) -> Result<PointCloud, PlyError> {
    let io_err = |source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(io_err)?;
    let size = file.metadata().map_err(io_err)?.len();
    read_ply_sized(file, path, Some(size))
}

/// Read only the header's format (for `convert` and `info`), without decoding vertices.
pub fn read_ply_format(path: &Path) -> Result<PlyFormat, PlyError> {
    let file = File::open(path).map_err(|source| PlyError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = BufReader::new(file);
    Ok(parse_header(&mut reader, path)?.format)
}

fn read_ply_sized(
    reader: impl Read,
    name: &Path,
    file_size: Option<u64>,
) -> Result<PointCloud, PlyError> {
    let mut reader = BufReader::with_capacity(1 << 16, reader);
    let header = parse_header(&mut reader, name)?;
    let vertex_index = header
        .elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| PlyError::NoVertexElement {
            path: name.to_path_buf(),
        })?;
    let vertex = &header.elements[vertex_index];
    let plan = plan_vertex(vertex, name)?;
    let body_bytes = file_size.map(|s| s.saturating_sub(header.bytes as u64));

    match header.format {
        PlyFormat::Ascii => {
            read_ascii_body(&mut reader, name, &header, vertex_index, plan, body_bytes)
        }
        PlyFormat::BinaryLittleEndian => {
            read_binary_body::<false>(&mut reader, name, &header, vertex_index, plan, body_bytes)
        }
        PlyFormat::BinaryBigEndian => {
            read_binary_body::<true>(&mut reader, name, &header, vertex_index, plan, body_bytes)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Header

fn parse_header(reader: &mut impl BufRead, name: &Path) -> Result<Header, PlyError> {
    let path = || name.to_path_buf();
    let header_err = |line: usize, reason: String| PlyError::Header {
        path: path(),
        line,
        reason,
    };
    let mut bytes = 0usize;
    let mut line_no = 0usize;
    let mut buf = Vec::new();
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();

    loop {
        buf.clear();
        let n = reader
            .take((MAX_HEADER_BYTES - bytes.min(MAX_HEADER_BYTES)) as u64 + 1)
            .read_until(b'\n', &mut buf)
            .map_err(|source| PlyError::Io {
                path: path(),
                source,
            })?;
        bytes += n;
        line_no += 1;
        if n == 0 || buf.last() != Some(&b'\n') {
            if line_no == 1 && !buf.starts_with(b"ply") {
                return Err(PlyError::BadMagic {
                    path: path(),
                    found: lossy_prefix(&buf),
                });
            }
            if bytes > MAX_HEADER_BYTES {
                return Err(header_err(
                    line_no,
                    format!("header longer than {MAX_HEADER_BYTES} bytes"),
                ));
            }
            return Err(PlyError::UnterminatedHeader {
                path: path(),
                at: bytes,
            });
        }
        let text = String::from_utf8_lossy(&buf);
        let line = text.trim_end_matches(['\n', '\r']);
        if line_no == 1 {
            if line.trim_end() != "ply" {
                return Err(PlyError::BadMagic {
                    path: path(),
                    found: lossy_prefix(line.as_bytes()),
                });
            }
            continue;
        }
        let mut words = line.split_ascii_whitespace();
        let Some(keyword) = words.next() else {
            continue;
        };
        match keyword {
            "comment" | "obj_info" => {}
            "format" => {
                if format.is_some() {
                    return Err(header_err(line_no, "second `format` line".into()));
                }
                let fmt_name = words.next().unwrap_or("");
                let fmt = PlyFormat::from_header_name(fmt_name).ok_or_else(|| {
                    header_err(line_no, format!("unknown format {fmt_name:?} (expected ascii, binary_little_endian or binary_big_endian)"))
                })?;
                format = Some(fmt);
            }
            "element" => {
                let (Some(el_name), Some(count)) = (words.next(), words.next()) else {
                    return Err(header_err(
                        line_no,
                        format!("malformed element line {line:?}"),
                    ));
                };
                let count: u64 = count.parse().map_err(|_| {
                    header_err(
                        line_no,
                        format!(
                            "element `{el_name}` count {count:?} is not a non-negative integer"
                        ),
                    )
                })?;
                elements.push(Element {
                    name: el_name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(header_err(line_no, "property before any element".into()));
                };
                let parse_type = |t: Option<&str>| -> Result<Scalar, PlyError> {
                    let t = t.unwrap_or("");
                    Scalar::parse(t).ok_or_else(|| {
                        header_err(line_no, format!("unsupported property type {t:?}"))
                    })
                };
                let first = words.next();
                let (kind, prop_name) = if first == Some("list") {
                    let count = parse_type(words.next())?;
                    let item = parse_type(words.next())?;
                    if !count.is_integer() {
                        return Err(header_err(
                            line_no,
                            "list count type must be an integer type".into(),
                        ));
                    }
                    (PropertyKind::List { count, item }, words.next())
                } else {
                    (PropertyKind::Scalar(parse_type(first)?), words.next())
                };
                let Some(prop_name) = prop_name else {
                    return Err(header_err(
                        line_no,
                        format!("property without a name: {line:?}"),
                    ));
                };
                element.properties.push(Property {
                    name: prop_name.to_string(),
                    kind,
                });
            }
            "end_header" => {
                let format = format.ok_or_else(|| {
                    header_err(line_no, "`end_header` before any `format` line".into())
                })?;
                return Ok(Header {
                    format,
                    elements,
                    bytes,
                    lines: line_no,
                });
            }
            other => {
                return Err(header_err(
                    line_no,
                    format!("unknown header keyword {other:?}"),
                ));
            }
        }
    }
}

fn lossy_prefix(bytes: &[u8]) -> String {
    let cut = &bytes[..bytes.len().min(40)];
    String::from_utf8_lossy(cut)
        .trim_end_matches(['\n', '\r'])
        .to_string()
}

fn plan_vertex(vertex: &Element, name: &Path) -> Result<VertexPlan, PlyError> {
    let path = || name.to_path_buf();
    let find = |names: &[&str]| -> Option<usize> {
        names
            .iter()
            .find_map(|n| vertex.properties.iter().position(|p| p.name == *n))
    };
    let scalar_at = |index: usize, property: &str| -> Result<usize, PlyError> {
        match vertex.properties[index].kind {
            PropertyKind::Scalar(_) => Ok(index),
            PropertyKind::List { .. } => Err(PlyError::BadProperty {
                path: path(),
                reason: format!("property `{property}` is a list, expected a scalar"),
            }),
        }
    };
    let mut xyz = [0usize; 3];
    for (slot, axis) in xyz.iter_mut().zip(["x", "y", "z"]) {
        let index = find(&[axis]).ok_or(PlyError::MissingProperty {
            path: path(),
            property: axis,
        })?;
        *slot = scalar_at(index, axis)?;
    }
    let channel_names: [[&str; 3]; 3] = [
        ["red", "r", "diffuse_red"],
        ["green", "g", "diffuse_green"],
        ["blue", "b", "diffuse_blue"],
    ];
    let mut rgb = [None; 3];
    for (slot, names) in rgb.iter_mut().zip(channel_names) {
        if let Some(index) = find(&names) {
            *slot = Some(scalar_at(index, names[0])?);
        }
    }
    let label = if let Some(index) = find(&["label"]) {
        match vertex.properties[index].kind {
            PropertyKind::Scalar(s) if s.is_integer() => Some(index),
            _ => {
                return Err(PlyError::BadProperty {
                    path: path(),
                    reason: "property `label` must be a scalar integer type".into(),
                })
            }
        }
    } else {
        ["class", "semantic", "semantic_label"]
            .iter()
            .find_map(|n| {
                vertex.properties.iter().position(|p| {
                    p.name == *n && matches!(p.kind, PropertyKind::Scalar(s) if s.is_integer())
                })
            })
    };
    Ok(VertexPlan { xyz, rgb, label })
}

// ---------------------------------------------------------------------------------------------
// Binary bodies

/// Fixed byte offsets and types of the fields the cloud needs, within one vertex record.
#[derive(Debug, Clone, Copy)]
struct FixedLayout {
    stride: usize,
    xyz: [(usize, Scalar); 3],
    rgb: [Option<(usize, Scalar)>; 3],
    label: Option<(usize, Scalar)>,
}

impl FixedLayout {
    fn new(vertex: &Element, plan: VertexPlan) -> Option<Self> {
        let stride = vertex.fixed_record_size()?;
        let mut offsets = Vec::with_capacity(vertex.properties.len());
        let mut off = 0usize;
        for p in &vertex.properties {
            let PropertyKind::Scalar(s) = p.kind else {
                return None;
            };
            offsets.push((off, s));
            off += s.size();
        }
        Some(FixedLayout {
            stride,
            xyz: plan.xyz.map(|i| offsets[i]),
            rgb: plan.rgb.map(|c| c.map(|i| offsets[i])),
            label: plan.label.map(|i| offsets[i]),
        })
    }
}

#[inline(always)]
fn bytes_at<const N: usize>(record: &[u8], offset: usize) -> [u8; N] {
    let mut out = [0u8; N];
    if let Some(src) = record.get(offset..offset + N) {
        out.copy_from_slice(src);
    }
    out
}

#[inline(always)]
fn get_f32<const BE: bool>(record: &[u8], offset: usize) -> f32 {
    let b = bytes_at::<4>(record, offset);
    if BE {
        f32::from_be_bytes(b)
    } else {
        f32::from_le_bytes(b)
    }
}

/// A scalar as f64 (exact for every PLY type).
#[inline(always)]
fn get_f64<const BE: bool>(record: &[u8], offset: usize, ty: Scalar) -> f64 {
    macro_rules! num {
        ($t:ty, $n:literal) => {{
            let b = bytes_at::<$n>(record, offset);
            (if BE {
                <$t>::from_be_bytes(b)
            } else {
                <$t>::from_le_bytes(b)
            }) as f64
        }};
    }
    match ty {
        Scalar::I8 => num!(i8, 1),
        Scalar::U8 => num!(u8, 1),
        Scalar::I16 => num!(i16, 2),
        Scalar::U16 => num!(u16, 2),
        Scalar::I32 => num!(i32, 4),
        Scalar::U32 => num!(u32, 4),
        Scalar::F32 => num!(f32, 4),
        Scalar::F64 => num!(f64, 8),
    }
}

/// An integer scalar as i64 (floats truncate; only used for integer types).
#[inline(always)]
fn get_i64<const BE: bool>(record: &[u8], offset: usize, ty: Scalar) -> i64 {
    macro_rules! int {
        ($t:ty, $n:literal) => {{
            let b = bytes_at::<$n>(record, offset);
            (if BE {
                <$t>::from_be_bytes(b)
            } else {
                <$t>::from_le_bytes(b)
            }) as i64
        }};
    }
    match ty {
        Scalar::I8 => int!(i8, 1),
        Scalar::U8 => int!(u8, 1),
        Scalar::I16 => int!(i16, 2),
        Scalar::U16 => int!(u16, 2),
        Scalar::I32 => int!(i32, 4),
        Scalar::U32 => int!(u32, 4),
        Scalar::F32 | Scalar::F64 => get_f64::<BE>(record, offset, ty) as i64,
    }
}

/// A colour channel value of type `ty` mapped to 0..=255.
#[inline(always)]
fn color_from_f64(value: f64, ty: Scalar) -> u8 {
    let scaled = match ty {
        Scalar::F32 | Scalar::F64 => value * 255.0,
        Scalar::U16 => value / 257.0,
        _ => value,
    };
    if scaled.is_nan() {
        0
    } else {
        scaled.round().clamp(0.0, 255.0) as u8
    }
}

fn label_from_i64(value: i64) -> Result<u32, String> {
    u32::try_from(value)
        .map_err(|_| format!("label {value} is out of range (labels must be 0..=4294967295)"))
}

/// Decode `records` (a whole number of fixed-size vertex records) and append to the cloud.
/// `first` is the index of the first record (for error messages). Splits the work over rayon
/// threads for large chunks.
fn decode_fixed_chunk<const BE: bool>(
    records: &[u8],
    layout: &FixedLayout,
    first: u64,
    cloud: &mut PointCloud,
    name: &Path,
) -> Result<(), PlyError> {
    let n = records.len() / layout.stride;
    let start = cloud.positions.len();
    cloud.positions.resize(start + n, [0.0; 3]);
    cloud.colors.resize(start + n, DEFAULT_COLOR);
    if let Some(labels) = cloud.labels.as_mut() {
        labels.resize(start + n, 0);
    }
    // Work items of 16k records (~300 KB of a typical 19-byte layout) each.
    const PIECE: usize = 1 << 14;
    let stride = layout.stride;
    let positions = &mut cloud.positions[start..];
    let colors = &mut cloud.colors[start..];
    let mut empty: [u32; 0] = [];
    let labels: &mut [u32] = match cloud.labels.as_mut() {
        Some(l) => &mut l[start..],
        None => &mut empty,
    };
    let has_labels = layout.label.is_some();
    let pieces = records
        .par_chunks(PIECE * stride)
        .zip(positions.par_chunks_mut(PIECE))
        .zip(colors.par_chunks_mut(PIECE));
    let decode = |piece_index: usize,
                  bytes: &[u8],
                  pos: &mut [[f32; 3]],
                  col: &mut [[u8; 3]],
                  lab: &mut [u32]|
     -> Result<(), PlyError> {
        decode_positions::<BE>(bytes, layout, pos);
        decode_colors::<BE>(bytes, layout, col);
        if has_labels {
            decode_labels::<BE>(bytes, layout, lab).map_err(|(k, reason)| PlyError::BadValue {
                path: name.to_path_buf(),
                vertex: first + (piece_index * PIECE + k) as u64,
                reason,
            })?;
        }
        Ok(())
    };
    if has_labels {
        pieces
            .zip(labels.par_chunks_mut(PIECE))
            .enumerate()
            .try_for_each(|(i, (((b, p), c), l))| decode(i, b, p, c, l))
    } else {
        pieces
            .enumerate()
            .try_for_each(|(i, ((b, p), c))| decode(i, b, p, c, &mut []))
    }
}

fn decode_positions<const BE: bool>(bytes: &[u8], layout: &FixedLayout, out: &mut [[f32; 3]]) {
    let records = bytes.chunks_exact(layout.stride);
    let [(ox, tx), (oy, ty), (oz, tz)] = layout.xyz;
    if tx == Scalar::F32 && ty == Scalar::F32 && tz == Scalar::F32 {
        for (dst, r) in out.iter_mut().zip(records) {
            *dst = [
                get_f32::<BE>(r, ox),
                get_f32::<BE>(r, oy),
                get_f32::<BE>(r, oz),
            ];
        }
    } else {
        for (dst, r) in out.iter_mut().zip(records) {
            *dst = [
                get_f64::<BE>(r, ox, tx) as f32,
                get_f64::<BE>(r, oy, ty) as f32,
                get_f64::<BE>(r, oz, tz) as f32,
            ];
        }
    }
}

fn decode_colors<const BE: bool>(bytes: &[u8], layout: &FixedLayout, out: &mut [[u8; 3]]) {
    let records = bytes.chunks_exact(layout.stride);
    match layout.rgb {
        [None, None, None] => {}
        [Some((or, Scalar::U8)), Some((og, Scalar::U8)), Some((ob, Scalar::U8))] => {
            for (dst, r) in out.iter_mut().zip(records) {
                *dst = [
                    bytes_at::<1>(r, or)[0],
                    bytes_at::<1>(r, og)[0],
                    bytes_at::<1>(r, ob)[0],
                ];
            }
        }
        channels => {
            let channel = |r: &[u8], c: Option<(usize, Scalar)>| match c {
                Some((o, t)) => color_from_f64(get_f64::<BE>(r, o, t), t),
                None => 0,
            };
            for (dst, r) in out.iter_mut().zip(records) {
                *dst = [
                    channel(r, channels[0]),
                    channel(r, channels[1]),
                    channel(r, channels[2]),
                ];
            }
        }
    }
}

/// Returns the in-piece index and reason of the first invalid label.
fn decode_labels<const BE: bool>(
    bytes: &[u8],
    layout: &FixedLayout,
    out: &mut [u32],
) -> Result<(), (usize, String)> {
    let Some((offset, ty)) = layout.label else {
        return Ok(());
    };
    let records = bytes.chunks_exact(layout.stride);
    match ty {
        Scalar::U32 => {
            for (dst, r) in out.iter_mut().zip(records) {
                let b = bytes_at::<4>(r, offset);
                *dst = if BE {
                    u32::from_be_bytes(b)
                } else {
                    u32::from_le_bytes(b)
                };
            }
        }
        Scalar::U8 => {
            for (dst, r) in out.iter_mut().zip(records) {
                *dst = u32::from(bytes_at::<1>(r, offset)[0]);
            }
        }
        Scalar::U16 => {
            for (dst, r) in out.iter_mut().zip(records) {
                let b = bytes_at::<2>(r, offset);
                *dst = u32::from(if BE {
                    u16::from_be_bytes(b)
                } else {
                    u16::from_le_bytes(b)
                });
            }
        }
        _ => {
            for (k, (dst, r)) in out.iter_mut().zip(records).enumerate() {
                *dst = label_from_i64(get_i64::<BE>(r, offset, ty)).map_err(|e| (k, e))?;
            }
        }
    }
    Ok(())
}

/// Read exactly `buf.len()` bytes or as many as there are; returns the count read.
fn read_full(reader: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match reader.read(&mut buf[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

fn read_binary_body<const BE: bool>(
    reader: &mut impl BufRead,
    name: &Path,
    header: &Header,
    vertex_index: usize,
    plan: VertexPlan,
    body_bytes: Option<u64>,
) -> Result<PointCloud, PlyError> {
    let path = || name.to_path_buf();
    let io_err = |source| PlyError::Io {
        path: path(),
        source,
    };
    let mut skipped_bytes = 0u64;
    for element in &header.elements[..vertex_index] {
        skipped_bytes += skip_binary_element::<BE>(reader, name, element)?;
    }
    let vertex = &header.elements[vertex_index];
    let count = vertex.count;
    let remaining = body_bytes.map(|b| b.saturating_sub(skipped_bytes));

    let Some(layout) = FixedLayout::new(vertex, plan) else {
        let reserve = reserve_for(count, remaining, 1);
        return read_binary_variable::<BE>(reader, name, vertex, plan, reserve);
    };
    if layout.stride == 0 {
        // Unreachable in practice (x/y/z exist, so the record has bytes); guard anyway.
        return Err(PlyError::BadValue {
            path: path(),
            vertex: 0,
            reason: "empty vertex record".into(),
        });
    }
    let stride = layout.stride as u64;
    if let Some(avail) = remaining {
        let Some(need) = count.checked_mul(stride) else {
            return Err(PlyError::TooManyVertices {
                path: path(),
                count,
                file_bytes: avail + skipped_bytes + header.bytes as u64,
            });
        };
        if need > avail {
            return Err(PlyError::Truncated {
                path: path(),
                expected: count,
                at: avail / stride,
            });
        }
    }
    let reserve = reserve_for(count, remaining, layout.stride);
    let mut cloud = PointCloud::with_capacity(reserve);
    if layout.label.is_some() {
        cloud.labels = Some(Vec::with_capacity(reserve));
    }
    let chunk_records = (CHUNK_BYTES / layout.stride).max(1) as u64;
    let mut buf = vec![0u8; (chunk_records.min(count.max(1)) * stride) as usize];
    let mut done = 0u64;
    while done < count {
        let want = (count - done).min(chunk_records);
        let want_bytes = (want * stride) as usize;
        let got = read_full(reader, &mut buf[..want_bytes]).map_err(io_err)?;
        let whole = got / layout.stride;
        decode_fixed_chunk::<BE>(
            &buf[..whole * layout.stride],
            &layout,
            done,
            &mut cloud,
            name,
        )?;
        if got < want_bytes {
            return Err(PlyError::Truncated {
                path: path(),
                expected: count,
                at: done + whole as u64,
            });
        }
        done += want;
    }
    Ok(cloud)
}

/// Vertices to reserve: the declared count, bounded by what the remaining bytes can hold.
fn reserve_for(count: u64, remaining: Option<u64>, min_record: usize) -> usize {
    let bound = match remaining {
        Some(bytes) => bytes / min_record.max(1) as u64,
        None => UNSIZED_RESERVE as u64,
    };
    usize::try_from(count.min(bound)).unwrap_or(0)
}

/// Reads scalars one at a time (the slow path, for records with list properties).
struct ScalarReader<'a, R> {
    reader: &'a mut R,
}

impl<R: Read> ScalarReader<'_, R> {
    /// `Ok(None)` at end of input.
    fn read<const BE: bool>(&mut self, ty: Scalar) -> io::Result<Option<f64>> {
        let mut b = [0u8; 8];
        let n = ty.size();
        if read_full(self.reader, &mut b[..n])? < n {
            return Ok(None);
        }
        Ok(Some(get_f64::<BE>(&b, 0, ty)))
    }

    /// Skip `n` bytes; false if the input ended first.
    fn skip(&mut self, n: u64) -> io::Result<bool> {
        let copied = io::copy(&mut (&mut *self.reader).take(n), &mut io::sink())?;
        Ok(copied == n)
    }
}

/// Skip one whole element before the vertices; returns the bytes it took.
fn skip_binary_element<const BE: bool>(
    reader: &mut impl BufRead,
    name: &Path,
    element: &Element,
) -> Result<u64, PlyError> {
    let io_err = |source| PlyError::Io {
        path: name.to_path_buf(),
        source,
    };
    let truncated = |at: u64| PlyError::TruncatedElement {
        path: name.to_path_buf(),
        element: element.name.clone(),
        expected: element.count,
        at,
    };
    if let Some(size) = element.fixed_record_size() {
        let total = (size as u64)
            .checked_mul(element.count)
            .ok_or_else(|| truncated(0))?;
        let copied = io::copy(&mut reader.take(total), &mut io::sink()).map_err(io_err)?;
        if copied < total {
            return Err(truncated(copied / size.max(1) as u64));
        }
        return Ok(total);
    }
    let mut src = ScalarReader { reader };
    let mut total = 0u64;
    for record in 0..element.count {
        for p in &element.properties {
            match p.kind {
                PropertyKind::Scalar(s) => {
                    if !src.skip(s.size() as u64).map_err(io_err)? {
                        return Err(truncated(record));
                    }
                    total += s.size() as u64;
                }
                PropertyKind::List { count, item } => {
                    let n = src
                        .read::<BE>(count)
                        .map_err(io_err)?
                        .ok_or_else(|| truncated(record))?;
                    if n < 0.0 {
                        return Err(truncated(record));
                    }
                    let bytes = n as u64 * item.size() as u64;
                    if !src.skip(bytes).map_err(io_err)? {
                        return Err(truncated(record));
                    }
                    total += count.size() as u64 + bytes;
                }
            }
        }
    }
    Ok(total)
}

fn read_binary_variable<const BE: bool>(
    reader: &mut impl BufRead,
    name: &Path,
    vertex: &Element,
    plan: VertexPlan,
    reserve: usize,
) -> Result<PointCloud, PlyError> {
    let path = || name.to_path_buf();
    let io_err = |source| PlyError::Io {
        path: path(),
        source,
    };
    let truncated = |at: u64| PlyError::Truncated {
        path: path(),
        expected: vertex.count,
        at,
    };
    let mut cloud = PointCloud::with_capacity(reserve);
    let mut labels = plan.label.map(|_| Vec::with_capacity(reserve));
    let mut values = vec![0f64; vertex.properties.len()];
    let mut src = ScalarReader { reader };
    for v in 0..vertex.count {
        for (value, p) in values.iter_mut().zip(&vertex.properties) {
            match p.kind {
                PropertyKind::Scalar(s) => {
                    *value = src
                        .read::<BE>(s)
                        .map_err(io_err)?
                        .ok_or_else(|| truncated(v))?;
                }
                PropertyKind::List { count, item } => {
                    let n = src
                        .read::<BE>(count)
                        .map_err(io_err)?
                        .ok_or_else(|| truncated(v))?;
                    if n < 0.0 {
                        return Err(PlyError::BadValue {
                            path: path(),
                            vertex: v,
                            reason: format!("list `{}` has negative length {n}", p.name),
                        });
                    }
                    if !src.skip(n as u64 * item.size() as u64).map_err(io_err)? {
                        return Err(truncated(v));
                    }
                }
            }
        }
        push_vertex(&mut cloud, labels.as_mut(), &values, vertex, plan).map_err(|reason| {
            PlyError::BadValue {
                path: path(),
                vertex: v,
                reason,
            }
        })?;
    }
    cloud.labels = labels;
    Ok(cloud)
}

fn scalar_type(vertex: &Element, index: usize) -> Scalar {
    match vertex.properties[index].kind {
        PropertyKind::Scalar(s) => s,
        PropertyKind::List { item, .. } => item,
    }
}

/// Append one vertex from its property values (as f64, in header order).
fn push_vertex(
    cloud: &mut PointCloud,
    labels: Option<&mut Vec<u32>>,
    values: &[f64],
    vertex: &Element,
    plan: VertexPlan,
) -> Result<(), String> {
    cloud.positions.push(plan.xyz.map(|i| values[i] as f32));
    let any_color = plan.rgb.iter().any(Option::is_some);
    cloud.colors.push(if any_color {
        plan.rgb
            .map(|c| c.map_or(0, |i| color_from_f64(values[i], scalar_type(vertex, i))))
    } else {
        DEFAULT_COLOR
    });
    if let (Some(labels), Some(i)) = (labels, plan.label) {
        labels.push(label_from_i64(values[i] as i64)?);
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// ASCII bodies

fn read_ascii_body(
    reader: &mut impl BufRead,
    name: &Path,
    header: &Header,
    vertex_index: usize,
    plan: VertexPlan,
    body_bytes: Option<u64>,
) -> Result<PointCloud, PlyError> {
    let path = || name.to_path_buf();
    let io_err = |source| PlyError::Io {
        path: path(),
        source,
    };
    let mut line_no = header.lines;
    let mut buf = String::new();
    // Next non-blank line, or None at the end of the input.
    let mut next_line = |buf: &mut String, line_no: &mut usize| -> Result<bool, PlyError> {
        loop {
            buf.clear();
            let mut bytes = Vec::new();
            let n = reader.read_until(b'\n', &mut bytes).map_err(io_err)?;
            if n == 0 {
                return Ok(false);
            }
            *line_no += 1;
            buf.push_str(&String::from_utf8_lossy(&bytes));
            if !buf.trim().is_empty() {
                return Ok(true);
            }
        }
    };
    for element in &header.elements[..vertex_index] {
        for record in 0..element.count {
            if !next_line(&mut buf, &mut line_no)? {
                return Err(PlyError::TruncatedElement {
                    path: path(),
                    element: element.name.clone(),
                    expected: element.count,
                    at: record,
                });
            }
        }
    }
    let vertex = &header.elements[vertex_index];
    // A vertex line holds at least one digit and a separator per property.
    let reserve = reserve_for(vertex.count, body_bytes, 2 * vertex.properties.len());
    let mut cloud = PointCloud::with_capacity(reserve);
    let mut labels = plan.label.map(|_| Vec::with_capacity(reserve));
    let mut values = vec![0f64; vertex.properties.len()];
    for v in 0..vertex.count {
        if !next_line(&mut buf, &mut line_no)? {
            return Err(PlyError::Truncated {
                path: path(),
                expected: vertex.count,
                at: v,
            });
        }
        let bad = |reason: String| PlyError::AsciiValue {
            path: path(),
            line: line_no,
            vertex: v,
            reason,
        };
        let mut tokens = buf.split_ascii_whitespace();
        for (value, p) in values.iter_mut().zip(&vertex.properties) {
            match p.kind {
                PropertyKind::Scalar(s) => {
                    let tok = tokens
                        .next()
                        .ok_or_else(|| bad(format!("too few values: `{}` is missing", p.name)))?;
                    *value = parse_ascii(tok, s).map_err(|r| bad(format!("`{}`: {r}", p.name)))?;
                }
                PropertyKind::List { count, .. } => {
                    let tok = tokens.next().ok_or_else(|| {
                        bad(format!("too few values: list `{}` is missing", p.name))
                    })?;
                    let n = parse_ascii(tok, count)
                        .map_err(|r| bad(format!("`{}` length: {r}", p.name)))?;
                    if n < 0.0 {
                        return Err(bad(format!("list `{}` has negative length {n}", p.name)));
                    }
                    for _ in 0..n as u64 {
                        tokens.next().ok_or_else(|| {
                            bad(format!("list `{}` is shorter than its length {n}", p.name))
                        })?;
                    }
                }
            }
        }
        if let Some(extra) = tokens.next() {
            return Err(bad(format!(
                "more values than the {} declared properties (first extra: {extra:?})",
                vertex.properties.len()
            )));
        }
        push_vertex(&mut cloud, labels.as_mut(), &values, vertex, plan).map_err(bad)?;
    }
    cloud.labels = labels;
    Ok(cloud)
}

fn parse_ascii(token: &str, ty: Scalar) -> Result<f64, String> {
    if ty.is_integer() {
        let v: i64 = token
            .parse()
            .map_err(|_| format!("{token:?} is not an integer"))?;
        let (lo, hi): (i64, i64) = match ty {
            Scalar::I8 => (i8::MIN.into(), i8::MAX.into()),
            Scalar::U8 => (0, u8::MAX.into()),
            Scalar::I16 => (i16::MIN.into(), i16::MAX.into()),
            Scalar::U16 => (0, u16::MAX.into()),
            Scalar::I32 => (i32::MIN.into(), i32::MAX.into()),
            _ => (0, u32::MAX.into()),
        };
        if v < lo || v > hi {
            return Err(format!("{v} is out of range for its type"));
        }
        Ok(v as f64)
    } else {
        token
            .parse::<f64>()
            .map_err(|_| format!("{token:?} is not a number"))
    }
}

// ---------------------------------------------------------------------------------------------
// Writing

/// Write `cloud` as PLY: `x y z` float, `red green blue` uchar, and `label` uint when the cloud
/// has labels. Point ids are not written. Fails on clouds whose arrays differ in length.
pub fn write_ply(writer: impl Write, cloud: &PointCloud, format: PlyFormat) -> io::Result<()> {
    let mut w = writer;
    let n = cloud.positions.len();
    if cloud.colors.len() != n {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("cloud has {n} positions but {} colours", cloud.colors.len()),
        ));
    }
    if let Some(labels) = &cloud.labels {
        if labels.len() != n {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("cloud has {n} positions but {} labels", labels.len()),
            ));
        }
    }
    let mut header = format!(
        "ply\nformat {} 1.0\ncomment written by tourlabel\nelement vertex {n}\n\
         property float x\nproperty float y\nproperty float z\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n",
        format.header_name()
    );
    if cloud.labels.is_some() {
        header.push_str("property uint label\n");
    }
    header.push_str("end_header\n");
    w.write_all(header.as_bytes())?;

    const BATCH: usize = 1 << 16;
    let mut out = Vec::with_capacity(BATCH * 40);
    for start in (0..n).step_by(BATCH) {
        out.clear();
        let end = (start + BATCH).min(n);
        for i in start..end {
            let p = cloud.positions[i];
            let c = cloud.colors[i];
            let label = cloud.labels.as_ref().map(|l| l[i]);
            match format {
                PlyFormat::Ascii => {
                    use std::fmt::Write as _;
                    let mut line = String::with_capacity(48);
                    let _ = write!(
                        line,
                        "{} {} {} {} {} {}",
                        p[0], p[1], p[2], c[0], c[1], c[2]
                    );
                    if let Some(l) = label {
                        let _ = write!(line, " {l}");
                    }
                    line.push('\n');
                    out.extend_from_slice(line.as_bytes());
                }
                PlyFormat::BinaryLittleEndian => {
                    for v in p {
                        out.extend_from_slice(&v.to_le_bytes());
                    }
                    out.extend_from_slice(&c);
                    if let Some(l) = label {
                        out.extend_from_slice(&l.to_le_bytes());
                    }
                }
                PlyFormat::BinaryBigEndian => {
                    for v in p {
                        out.extend_from_slice(&v.to_be_bytes());
                    }
                    out.extend_from_slice(&c);
                    if let Some(l) = label {
                        out.extend_from_slice(&l.to_be_bytes());
                    }
                }
            }
        }
        w.write_all(&out)?;
    }
    w.flush()
}

impl std::str::FromStr for PlyFormat {
    type Err = String;

    /// See [`PlyFormat::from_user_name`]; for clap's `value_parser`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_user_name(s).ok_or_else(|| {
            format!("unknown PLY format {s:?} (expected ascii, binary_little_endian/binary/le or binary_big_endian/be)")
        })
    }
}

impl std::fmt::Display for PlyFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.header_name())
    }
}

/// Re-encode a PLY file as `format` (e.g. for `tourlabel convert`): the vertices' positions,
/// colours and labels are kept, in order; other properties and elements are dropped. Returns
/// the number of points written. The output is written atomically.
pub fn convert_ply_path(input: &Path, output: &Path, format: PlyFormat) -> Result<usize, PlyError> {
    let cloud = read_ply_path(input)?;
    write_ply_path_as(output, &cloud, format)?;
    Ok(cloud.len())
}

/// Write `cloud` atomically as binary little-endian PLY.
pub fn write_ply_path(path: &Path, cloud: &PointCloud) -> Result<(), PlyError> {
    write_ply_path_as(path, cloud, PlyFormat::BinaryLittleEndian)
}

/// Write `cloud` atomically in the given PLY format.
pub fn write_ply_path_as(
    path: &Path,
    cloud: &PointCloud,
    format: PlyFormat,
) -> Result<(), PlyError> {
    write_atomic(path, |w| {
        write_ply(w, cloud, format).map_err(|source| PlyError::Write {
            path: path.to_path_buf(),
            source,
        })
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn small_cloud(labels: bool) -> PointCloud {
        let mut cloud = PointCloud::with_capacity(3);
        cloud.positions = vec![
            [0.0, 1.5, -2.25],
            [1e-7, -3.4e38, 7.0],
            [f32::MIN_POSITIVE, 0.1, 0.2],
        ];
        cloud.colors = vec![[0, 128, 255], [1, 2, 3], [250, 251, 252]];
        if labels {
            cloud.labels = Some(vec![0, 40, u32::MAX]);
        }
        cloud
    }

    #[test]
    fn round_trip_each_format_in_memory() {
        for format in [
            PlyFormat::Ascii,
            PlyFormat::BinaryLittleEndian,
            PlyFormat::BinaryBigEndian,
        ] {
            for labels in [false, true] {
                let cloud = small_cloud(labels);
                let mut bytes = Vec::new();
                write_ply(&mut bytes, &cloud, format).unwrap();
                let back = read_ply(bytes.as_slice(), Path::new("mem.ply")).unwrap();
                assert_eq!(back, cloud, "{format:?} labels={labels}");
            }
        }
    }

    #[test]
    fn header_errors_name_the_line() {
        let text = b"ply\nformat ascii 1.0\ncomment hi\nelement vertex 1\nproperty float128 x\nend_header\n";
        let err = read_ply(&text[..], Path::new("t.ply"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("t.ply") && err.contains("line 5") && err.contains("float128"),
            "{err}"
        );
        let err = read_ply(&b"plx\n"[..], Path::new("t.ply")).unwrap_err();
        assert!(matches!(err, PlyError::BadMagic { .. }), "{err}");
        let text = b"ply\nformat binary_middle_endian 1.0\nend_header\n";
        let err = read_ply(&text[..], Path::new("t.ply"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("line 2") && err.contains("binary_middle_endian"),
            "{err}"
        );
    }

    #[test]
    fn format_names_parse() {
        for f in [
            PlyFormat::Ascii,
            PlyFormat::BinaryLittleEndian,
            PlyFormat::BinaryBigEndian,
        ] {
            assert_eq!(f.to_string().parse::<PlyFormat>(), Ok(f));
        }
        assert_eq!("BE".parse::<PlyFormat>(), Ok(PlyFormat::BinaryBigEndian));
        assert_eq!(
            "binary".parse::<PlyFormat>(),
            Ok(PlyFormat::BinaryLittleEndian)
        );
        assert!("utf8".parse::<PlyFormat>().is_err());
    }

    #[test]
    fn mismatched_cloud_is_refused_on_write() {
        let mut cloud = small_cloud(true);
        cloud.colors.pop();
        assert!(write_ply(Vec::new(), &cloud, PlyFormat::Ascii).is_err());
    }
}
