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
use std::io::{self, BufReader, Read, Write};
use std::path::{Path, PathBuf};

use crate::io::atomic::{write_atomic, AtomicWriteError};
use crate::scene::PointCloud;

mod ascii;
mod binary;
mod header;

use ascii::read_ascii_body;
use binary::read_binary_body;
use header::{parse_header, plan_vertex};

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
///
/// # Examples
///
/// ```
/// use std::path::Path;
/// use tourlabel::io::ply::{read_ply, write_ply, PlyFormat};
///
/// let text = "ply\nformat ascii 1.0\nelement vertex 2\n\
///             property float x\nproperty float y\nproperty float z\nend_header\n\
///             0 0 0\n1 2 3\n";
/// let cloud = read_ply(text.as_bytes(), Path::new("two.ply"))?;
/// assert_eq!(cloud.len(), 2);
/// assert_eq!(cloud.positions[1], [1.0, 2.0, 3.0]);
///
/// // Written as binary and read back from the bytes, the cloud is the same.
/// let mut bytes = Vec::new();
/// write_ply(&mut bytes, &cloud, PlyFormat::BinaryLittleEndian)?;
/// assert_eq!(read_ply(&bytes[..], Path::new("two.ply"))?, cloud);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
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
