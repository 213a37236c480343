//! PCD point clouds (PCL, the semantic-segmentation-editor) through `pcd-rs`: ascii, binary and
//! binary_compressed, `x y z` (f32 or f64, re-centred like LAS), `rgb`/`rgba` packed colours and
//! a `label` field; labels written back into a file's own records with every other field kept.

use std::fs::File;
use std::io::{BufReader, Cursor, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use pcd_rs::{DataKind, DynReader, DynRecord, DynWriter, Field, FieldDef, Schema, ValueKind};

use crate::io::atomic::{write_bytes_atomic, AtomicWriteError};
use crate::io::cloud_common::display_origin;
use crate::progress::Progress;
use crate::scene::PointCloud;

/// Records between progress updates and cancel checks.
const STEP: usize = 1 << 16;

/// Errors reading or writing PCD, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum PcdError {
    #[error("cannot open {path}: {source}")]
    Open {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a readable PCD file: {source}")]
    Header {
        path: PathBuf,
        source: pcd_rs::Error,
    },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("{path}: point {index}: {source}")]
    Point {
        path: PathBuf,
        index: usize,
        source: pcd_rs::Error,
    },
    #[error("{path}: truncated: the header says {expected} points but the file holds {found}")]
    Truncated {
        path: PathBuf,
        expected: u64,
        found: u64,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: pcd_rs::Error,
    },
    #[error(transparent)]
    Atomic(#[from] AtomicWriteError),
    #[error("{path}: {labels} labels for {points} points")]
    Count {
        path: PathBuf,
        labels: usize,
        points: usize,
    },
    #[error("{path}: label {label} does not fit the file's label field ({kind:?})")]
    LabelTooLarge {
        path: PathBuf,
        label: u32,
        kind: ValueKind,
    },
    #[error("reading {path} was cancelled")]
    Cancelled { path: PathBuf },
}

/// How a PCD's data section is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdEncoding {
    Ascii,
    Binary,
    BinaryCompressed,
}

impl PcdEncoding {
    fn kind(self) -> DataKind {
        match self {
            PcdEncoding::Ascii => DataKind::Ascii,
            PcdEncoding::Binary => DataKind::Binary,
            PcdEncoding::BinaryCompressed => DataKind::BinaryCompressed,
        }
    }

    fn of(kind: DataKind) -> Self {
        match kind {
            DataKind::Ascii => PcdEncoding::Ascii,
            DataKind::Binary => PcdEncoding::Binary,
            DataKind::BinaryCompressed => PcdEncoding::BinaryCompressed,
        }
    }
}

/// A PCD file read: the cloud (positions relative to `origin`; `label` as labels when present).
#[derive(Debug, Clone, PartialEq)]
pub struct PcdCloud {
    pub cloud: PointCloud,
    pub origin: [f64; 3],
    pub encoding: PcdEncoding,
    /// The field names, in file order.
    pub fields: Vec<String>,
}

fn invalid(path: &Path, reason: impl Into<String>) -> PcdError {
    PcdError::Invalid {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

fn record_size(schema: &Schema) -> u64 {
    schema
        .iter()
        .map(|f| f.kind.byte_size() as u64 * f.count)
        .sum()
}

/// Open `path` and check that its data section is as long as its header says, before
/// `pcd-rs` reads it (a short binary_compressed block would make it index out of bounds).
fn open_checked(path: &Path) -> Result<DynReader<BufReader<File>>, PcdError> {
    let open_err = |source| PcdError::Open {
        path: path.to_path_buf(),
        source,
    };
    let mut file = BufReader::new(File::open(path).map_err(open_err)?);
    let meta = pcd_rs::PcdMeta::from_reader(&mut file).map_err(|source| PcdError::Header {
        path: path.to_path_buf(),
        source,
    })?;
    let start = file.stream_position().map_err(open_err)?;
    let len = file.get_ref().metadata().map_err(open_err)?.len();
    let left = len.saturating_sub(start);
    let need = meta
        .num_points
        .checked_mul(record_size(&meta.field_defs))
        .ok_or_else(|| invalid(path, "the header's point count overflows"))?;
    let truncated = |found: u64| PcdError::Truncated {
        path: path.to_path_buf(),
        expected: meta.num_points,
        found,
    };
    match meta.data {
        DataKind::Binary if left < need => {
            return Err(truncated(left / record_size(&meta.field_defs).max(1)))
        }
        DataKind::BinaryCompressed => {
            let mut sizes = [0u8; 8];
            if meta.num_points > 0 || left > 0 {
                file.read_exact(&mut sizes).map_err(|_| truncated(0))?;
            }
            let compressed =
                u64::from(u32::from_le_bytes([sizes[0], sizes[1], sizes[2], sizes[3]]));
            let raw = u64::from(u32::from_le_bytes([sizes[4], sizes[5], sizes[6], sizes[7]]));
            if raw != need {
                return Err(invalid(
                    path,
                    format!(
                        "binary_compressed block holds {raw} bytes but {} points need {need}",
                        meta.num_points
                    ),
                ));
            }
            if compressed > left.saturating_sub(8) {
                return Err(invalid(
                    path,
                    format!(
                        "truncated: binary_compressed block of {compressed} bytes but {} left",
                        left.saturating_sub(8)
                    ),
                ));
            }
        }
        _ => {}
    }
    file.seek(SeekFrom::Start(0)).map_err(open_err)?;
    DynReader::from_reader(file).map_err(|source| PcdError::Header {
        path: path.to_path_buf(),
        source,
    })
}

/// One numeric value of a field (first element), as f64.
fn scalar(f: &Field) -> Option<f64> {
    Some(match f {
        Field::I8(v) => f64::from(*v.first()?),
        Field::I16(v) => f64::from(*v.first()?),
        Field::I32(v) => f64::from(*v.first()?),
        Field::I64(v) => *v.first()? as f64,
        Field::U8(v) => f64::from(*v.first()?),
        Field::U16(v) => f64::from(*v.first()?),
        Field::U32(v) => f64::from(*v.first()?),
        Field::U64(v) => *v.first()? as f64,
        Field::F32(v) => f64::from(*v.first()?),
        Field::F64(v) => *v.first()?,
    })
}

/// A packed colour: f32 bits (PCL), or an integer written as such (some tools), 0x00RRGGBB
/// (`rgba`: always the bits, its alpha byte makes any float).
fn packed_rgb(f: &Field, rgba: bool) -> Option<[u8; 3]> {
    let v = match f {
        Field::F32(v) if rgba => v.first()?.to_bits(),
        Field::F32(v) => {
            let x = *v.first()?;
            let bits = x.to_bits();
            // PCL's packed floats are tiny (exponent from red's top bit); a value >= 1 is an
            // integer someone wrote as a float.
            if bits >> 24 != 0 && x >= 1.0 && x.fract() == 0.0 && x < 16_777_216.0 {
                x as u32
            } else {
                bits
            }
        }
        Field::U32(v) => *v.first()?,
        Field::I32(v) => *v.first()? as u32,
        _ => return None,
    };
    Some([(v >> 16) as u8, (v >> 8) as u8, v as u8])
}

/// Open a PCD file (ascii, binary or binary_compressed).
pub fn read_pcd_path(path: &Path, progress: &Progress) -> Result<PcdCloud, PcdError> {
    let reader = open_checked(path)?;
    let meta = reader.meta().clone();
    let fields: Vec<String> = meta.field_defs.iter().map(|f| f.name.clone()).collect();
    let find = |name: &str| fields.iter().position(|f| f == name);
    let (Some(ix), Some(iy), Some(iz)) = (find("x"), find("y"), find("z")) else {
        return Err(invalid(
            path,
            format!("no x y z fields (fields: {})", fields.join(" ")),
        ));
    };
    let irgb = find("rgb").or_else(|| find("rgba"));
    let rgba = find("rgb").is_none();
    let ilabel = find("label");
    let expected = meta.num_points as usize;
    let bytes = std::fs::metadata(path).map_or(0, |m| m.len() as usize);
    let cap = expected.min(bytes);
    let mut xyz: Vec<[f64; 3]> = Vec::with_capacity(cap);
    let mut colors = Vec::with_capacity(if irgb.is_some() { cap } else { 0 });
    let mut labels = Vec::with_capacity(if ilabel.is_some() { cap } else { 0 });
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for (index, record) in reader.enumerate() {
        if index % STEP == 0 {
            if progress.check().is_err() {
                return Err(PcdError::Cancelled {
                    path: path.to_path_buf(),
                });
            }
            progress.set_done(index, expected);
        }
        let record = record.map_err(|source| match &source {
            pcd_rs::Error::IoError(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                PcdError::Truncated {
                    path: path.to_path_buf(),
                    expected: meta.num_points,
                    found: index as u64,
                }
            }
            _ => PcdError::Point {
                path: path.to_path_buf(),
                index,
                source,
            },
        })?;
        let r = &record.0;
        let p = [ix, iy, iz].map(|i| r.get(i).and_then(scalar).unwrap_or(f64::NAN));
        for k in 0..3 {
            if p[k].is_finite() {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        xyz.push(p);
        if let Some(i) = irgb {
            colors.push(
                r.get(i)
                    .and_then(|f| packed_rgb(f, rgba))
                    .unwrap_or([200; 3]),
            );
        }
        if let Some(i) = ilabel {
            let v = r.get(i).and_then(scalar).unwrap_or(0.0);
            if !(v >= 0.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0) {
                return Err(invalid(
                    path,
                    format!("point {index}: label {v} is not a label id (0 or more, whole)"),
                ));
            }
            labels.push(v as u32);
        }
    }
    if xyz.len() < expected {
        return Err(PcdError::Truncated {
            path: path.to_path_buf(),
            expected: meta.num_points,
            found: xyz.len() as u64,
        });
    }
    let origin = if lo[0].is_finite() {
        display_origin(lo, hi)
    } else {
        [0.0; 3]
    };
    let positions = xyz
        .iter()
        .map(|p| [0, 1, 2].map(|k| (p[k] - origin[k]) as f32))
        .collect();
    if irgb.is_none() {
        colors = vec![[200; 3]; xyz.len()];
    }
    Ok(PcdCloud {
        cloud: PointCloud {
            positions,
            colors,
            labels: ilabel.map(|_| labels),
            point_ids: None,
        },
        origin,
        encoding: PcdEncoding::of(meta.data),
        fields,
    })
}

fn pack_rgb(c: [u8; 3]) -> f32 {
    f32::from_bits((u32::from(c[0]) << 16) | (u32::from(c[1]) << 8) | u32::from(c[2]))
}

fn field_def(name: &str, kind: ValueKind) -> FieldDef {
    FieldDef {
        name: name.into(),
        kind,
        count: 1,
    }
}

/// Serialise records with `pcd-rs` into memory: its writer panics when dropped unfinished
/// (an I/O error midway), which a `Vec` never gives; the bytes then go out atomically.
fn encode(
    path: &Path,
    init: pcd_rs::WriterInit,
    records: impl Iterator<Item = DynRecord>,
) -> Result<Vec<u8>, PcdError> {
    let werr = |source| PcdError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut buf = Cursor::new(Vec::new());
    let mut writer: DynWriter<_> = init.build_from_writer(&mut buf).map_err(werr)?;
    for r in records {
        if let Err(e) = writer.push(&r) {
            // finish before returning, so the writer does not panic on drop
            let _ = writer.finish();
            return Err(werr(e));
        }
    }
    writer.finish().map_err(werr)?;
    Ok(buf.into_inner())
}

/// Write `cloud` as a new PCD: `x y z` (f32, or f64 with `origin` added back when it is not
/// zero), `rgb` packed f32 and `label` (u32) when `labels` is given.
pub fn write_pcd_path(
    path: &Path,
    cloud: &PointCloud,
    origin: [f64; 3],
    labels: Option<&[u32]>,
    encoding: PcdEncoding,
) -> Result<(), PcdError> {
    if let Some(l) = labels {
        if l.len() != cloud.len() {
            return Err(PcdError::Count {
                path: path.to_path_buf(),
                labels: l.len(),
                points: cloud.len(),
            });
        }
    }
    let wide = origin != [0.0; 3];
    let pos_kind = if wide { ValueKind::F64 } else { ValueKind::F32 };
    let mut fields = vec![
        field_def("x", pos_kind),
        field_def("y", pos_kind),
        field_def("z", pos_kind),
        field_def("rgb", ValueKind::F32),
    ];
    if labels.is_some() {
        fields.push(field_def("label", ValueKind::U32));
    }
    let init = pcd_rs::WriterInit {
        width: cloud.len() as u64,
        height: 1,
        viewpoint: Default::default(),
        data_kind: encoding.kind(),
        schema: Some(Schema { fields }),
        version: None,
    };
    let records = (0..cloud.len()).map(|i| {
        let p = cloud.positions[i];
        let mut r = if wide {
            (0..3)
                .map(|k| Field::F64(vec![origin[k] + f64::from(p[k])]))
                .collect::<Vec<_>>()
        } else {
            p.iter().map(|&v| Field::F32(vec![v])).collect()
        };
        r.push(Field::F32(vec![pack_rgb(
            cloud.colors.get(i).copied().unwrap_or([0; 3]),
        )]));
        if let Some(l) = labels {
            r.push(Field::U32(vec![l[i]]));
        }
        DynRecord(r)
    });
    let bytes = encode(path, init, records)?;
    write_bytes_atomic(path, &bytes)?;
    Ok(())
}

/// A label in the type of the file's `label` field, if it fits.
fn label_field(kind: ValueKind, label: u32) -> Option<Field> {
    Some(match kind {
        ValueKind::U8 => Field::U8(vec![u8::try_from(label).ok()?]),
        ValueKind::U16 => Field::U16(vec![u16::try_from(label).ok()?]),
        ValueKind::U32 => Field::U32(vec![label]),
        ValueKind::U64 => Field::U64(vec![u64::from(label)]),
        ValueKind::I8 => Field::I8(vec![i8::try_from(label).ok()?]),
        ValueKind::I16 => Field::I16(vec![i16::try_from(label).ok()?]),
        ValueKind::I32 => Field::I32(vec![i32::try_from(label).ok()?]),
        ValueKind::I64 => Field::I64(vec![i64::from(label)]),
        ValueKind::F32 if label < (1 << 24) => Field::F32(vec![label as f32]),
        ValueKind::F32 => return None,
        ValueKind::F64 => Field::F64(vec![f64::from(label)]),
    })
}

/// Write `labels` into the `label` field of `src`'s records (added as u32 when the file has
/// none) and save as `out` (may be `src`), in the same encoding, with every other field, the
/// width/height and viewpoint kept. Returns the number of points.
pub fn write_labels_into(
    src: &Path,
    out: &Path,
    labels: &[u32],
    progress: &Progress,
) -> Result<usize, PcdError> {
    let reader = open_checked(src)?;
    let meta = reader.meta().clone();
    if labels.len() as u64 != meta.num_points {
        return Err(PcdError::Count {
            path: src.to_path_buf(),
            labels: labels.len(),
            points: meta.num_points as usize,
        });
    }
    let mut schema = meta.field_defs.clone();
    let at = match schema.iter().position(|f| f.name == "label") {
        Some(i) if schema.fields[i].count == 1 => i,
        Some(_) => {
            return Err(invalid(
                src,
                "its label field has more than one value per point",
            ))
        }
        None => {
            schema.fields.push(field_def("label", ValueKind::U32));
            schema.fields.len() - 1
        }
    };
    let kind = schema.fields[at].kind;
    let mut records = Vec::with_capacity(labels.len());
    for (index, record) in reader.enumerate() {
        if index % STEP == 0 {
            if progress.check().is_err() {
                return Err(PcdError::Cancelled {
                    path: src.to_path_buf(),
                });
            }
            progress.set_done(index, labels.len());
        }
        let mut record = record.map_err(|source| PcdError::Point {
            path: src.to_path_buf(),
            index,
            source,
        })?;
        let field = label_field(kind, labels[index]).ok_or(PcdError::LabelTooLarge {
            path: out.to_path_buf(),
            label: labels[index],
            kind,
        })?;
        if at < record.0.len() {
            record.0[at] = field;
        } else {
            record.0.push(field);
        }
        records.push(record);
    }
    if records.len() != labels.len() {
        return Err(PcdError::Truncated {
            path: src.to_path_buf(),
            expected: meta.num_points,
            found: records.len() as u64,
        });
    }
    let init = pcd_rs::WriterInit {
        width: meta.width,
        height: meta.height,
        viewpoint: meta.viewpoint.clone(),
        data_kind: meta.data,
        schema: Some(schema),
        version: Some(meta.version.clone()),
    };
    let bytes = encode(out, init, records.into_iter())?;
    write_bytes_atomic(out, &bytes)?;
    Ok(labels.len())
}
