//! LAS 1.2-1.4 and LAZ point clouds through the `las` crate (with `laz`): positions scaled in
//! f64 and re-centred on an f64 origin so f32 keeps millimetres at survey coordinates, RGB,
//! `classification` as labels; labels written into a file's own point records (every other byte
//! kept), and new LAS 1.4 files from any cloud. Reads in chunks with progress and cancel.

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::{Path, PathBuf};

use las::point::Format;
use las::{Builder, PointData, PointDataBuilder, Reader, Transform, Vector, Writer};

use crate::io::atomic::{write_atomic, AtomicWriteError};
use crate::io::cloud_common::display_origin;
use crate::progress::Progress;
use crate::scene::PointCloud;

mod bounds;
use bounds::{check_header_sizes, check_laz_layers};

/// Points per read or write call: progress and cancel are checked between chunks.
const CHUNK: u64 = 1 << 18;

/// Millimetre grid of the files tourlabel writes.
const WRITE_SCALE: f64 = 0.001;

/// Errors reading or writing LAS/LAZ, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum LasError {
    #[error("cannot open {path}: {source}")]
    Open {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a readable LAS/LAZ file: {source}")]
    Header { path: PathBuf, source: las::Error },
    #[error("{path}: cannot read points {first}..: {source}")]
    Points {
        path: PathBuf,
        first: u64,
        source: las::Error,
    },
    #[error("{path}: the LAZ chunk table claims {chunks} chunks, more than the {bytes}-byte file can hold")]
    ChunkTable {
        path: PathBuf,
        chunks: u64,
        bytes: u64,
    },
    #[error("{path}: extended VLR {index} claims {claimed} bytes at byte {at}, past the end of the {bytes}-byte file")]
    Evlr {
        path: PathBuf,
        index: u32,
        at: u64,
        claimed: u64,
        bytes: u64,
    },
    #[error(
        "{path}: LAZ chunk {chunk} claims {claimed} bytes of layers, the file holds {bytes} more"
    )]
    LayerSizes {
        path: PathBuf,
        chunk: usize,
        claimed: u64,
        bytes: u64,
    },
    #[error("{path}: corrupted point data: the decoder failed in points {first}..")]
    Corrupt { path: PathBuf, first: u64 },
    #[error("{path}: truncated: the header says {expected} points but the file holds {found}")]
    Truncated {
        path: PathBuf,
        expected: u64,
        found: u64,
    },
    #[error("cannot write {path}: {source}")]
    Write { path: PathBuf, source: las::Error },
    #[error(transparent)]
    Atomic(#[from] AtomicWriteError),
    #[error("{path}: {labels} labels for {points} points")]
    Count {
        path: PathBuf,
        labels: usize,
        points: u64,
    },
    #[error("{path}: class {class} does not fit point format {format} (classes 0-{max}){hint}")]
    ClassTooLarge {
        path: PathBuf,
        format: u8,
        class: u32,
        max: u32,
        hint: &'static str,
    },
    #[error("{path}: coordinate {value:.3} does not fit the LAS integer grid (scale {scale}, offset {offset})")]
    OutOfRange {
        path: PathBuf,
        value: f64,
        scale: f64,
        offset: f64,
    },
    #[error("reading {path} was cancelled")]
    Cancelled { path: PathBuf },
}

/// What a LAS/LAZ file is, for `tourlabel info`.
#[derive(Debug, Clone, PartialEq)]
pub struct LasSummary {
    pub version: (u8, u8),
    pub point_format: u8,
    pub compressed: bool,
    pub points: u64,
    pub extra_bytes: u16,
    pub has_color: bool,
    pub scale: [f64; 3],
    pub offset: [f64; 3],
}

/// A LAS/LAZ file read: the cloud (positions relative to `origin`), the f64 origin, and the
/// classification codes as the cloud's labels.
#[derive(Debug, Clone, PartialEq)]
pub struct LasCloud {
    pub cloud: PointCloud,
    pub origin: [f64; 3],
    pub summary: LasSummary,
}

fn open(path: &Path) -> Result<Reader, LasError> {
    let file = File::open(path).map_err(|source| LasError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let header_err = |source| LasError::Header {
        path: path.to_path_buf(),
        source,
    };
    check_header_sizes(path, &file)?;
    let reader = match std::panic::catch_unwind(|| Reader::new(BufReader::new(file))) {
        Ok(r) => r.map_err(header_err)?,
        Err(_) => {
            return Err(LasError::Corrupt {
                path: path.to_path_buf(),
                first: 0,
            })
        }
    };
    check_laz_layers(path, &reader)?;
    Ok(reader)
}

fn summary(reader: &Reader) -> LasSummary {
    let h = reader.header();
    let f = h.point_format();
    let t = h.transforms();
    let v = h.version();
    LasSummary {
        version: (v.major, v.minor),
        point_format: f.to_u8().unwrap_or(u8::MAX),
        compressed: f.is_compressed,
        points: h.number_of_points(),
        extra_bytes: f.extra_bytes,
        has_color: f.has_color,
        scale: [t.x.scale, t.y.scale, t.z.scale],
        offset: [t.x.offset, t.y.offset, t.z.offset],
    }
}

/// Read chunks of point records, calling `each` on every one; checks the point count.
fn for_each_chunk(
    path: &Path,
    reader: &mut Reader,
    progress: &Progress,
    mut each: impl FnMut(&PointData) -> Result<(), LasError>,
) -> Result<(), LasError> {
    let expected = reader.header().number_of_points();
    let record_len = u64::from(reader.header().point_format().len()).max(1);
    let mut done = 0u64;
    while done < expected {
        if progress.check().is_err() {
            return Err(LasError::Cancelled {
                path: path.to_path_buf(),
            });
        }
        // A chunk's buffer is `want` records of the header's record length (up to 64 KiB):
        // bounded to 64 MiB so a lying record length cannot ask for gigabytes.
        let want = CHUNK
            .min(expected - done)
            .min((64 << 20) / record_len)
            .max(1);
        // The LAZ decoder can panic on corrupted data (arithmetic overflow, short buffers):
        // that is a bad file, reported like any other.
        let read =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| reader.read_points(want)));
        let pd = match read {
            Ok(r) => r.map_err(|source| LasError::Points {
                path: path.to_path_buf(),
                first: done,
                source,
            })?,
            Err(_) => {
                return Err(LasError::Corrupt {
                    path: path.to_path_buf(),
                    first: done,
                })
            }
        };
        if pd.is_empty() {
            return Err(LasError::Truncated {
                path: path.to_path_buf(),
                expected,
                found: done,
            });
        }
        done += pd.len() as u64;
        each(&pd)?;
        progress.set_done(done as usize, expected as usize);
    }
    Ok(())
}

/// A capacity hint that a lying header cannot turn into a huge allocation.
fn capacity(path: &Path, points: u64) -> usize {
    let bytes = std::fs::metadata(path).map_or(0, |m| m.len());
    points.min(bytes) as usize
}

/// Open a LAS or LAZ file: scaled positions re-centred on [`display_origin`] of the header's
/// bounds, RGB (16- or 8-bit; grey from intensity when the format has no colour) and the
/// classification codes as labels.
pub fn read_las_path(path: &Path, progress: &Progress) -> Result<LasCloud, LasError> {
    let mut reader = open(path)?;
    let summary = summary(&reader);
    let b = reader.header().bounds();
    let origin = display_origin([b.min.x, b.min.y, b.min.z], [b.max.x, b.max.y, b.max.z]);
    let n = capacity(path, summary.points);
    let mut positions = Vec::with_capacity(n);
    let mut rgb16: Vec<[u16; 3]> = Vec::with_capacity(if summary.has_color { n } else { 0 });
    let mut intensity: Vec<u16> = Vec::with_capacity(if summary.has_color { 0 } else { n });
    let mut labels = Vec::with_capacity(n);
    for_each_chunk(path, &mut reader, progress, |pd| {
        for ((x, y), z) in pd.x().zip(pd.y()).zip(pd.z()) {
            positions.push([
                (x - origin[0]) as f32,
                (y - origin[1]) as f32,
                (z - origin[2]) as f32,
            ]);
        }
        labels.extend(pd.classification().map(u32::from));
        match pd.rgb() {
            Some(rgb) => rgb16.extend(rgb.map(|(r, g, b)| [r, g, b])),
            None => intensity.extend(pd.intensity()),
        }
        Ok(())
    })?;
    let colors = if summary.has_color {
        // 16-bit colour is the standard; some writers store 0-255.
        let wide = rgb16.iter().any(|c| c.iter().any(|&v| v > 255));
        let shift = if wide { 8 } else { 0 };
        rgb16
            .iter()
            .map(|c| c.map(|v| (v >> shift) as u8))
            .collect()
    } else {
        let max = intensity.iter().copied().max().unwrap_or(0).max(1) as u32;
        intensity
            .iter()
            .map(|&i| {
                let g = (40 + u32::from(i) * 215 / max) as u8;
                [g, g, g]
            })
            .collect()
    };
    Ok(LasCloud {
        cloud: PointCloud {
            positions,
            colors,
            labels: Some(labels),
            point_ids: None,
        },
        origin,
        summary,
    })
}

/// The class names of a LAS/LAZ file's Classification Lookup VLR (user `LASF_Spec`, record 0:
/// 16-byte entries of a class number and a 15-byte NUL-padded description), if it has one.
pub fn read_las_class_names(
    path: &Path,
) -> Result<Option<std::collections::BTreeMap<u32, String>>, LasError> {
    let reader = open(path)?;
    let Some(vlr) = reader
        .header()
        .all_vlrs()
        .find(|v| v.user_id == "LASF_Spec" && v.record_id == 0)
    else {
        return Ok(None);
    };
    let names = vlr
        .data
        .chunks_exact(16)
        .filter_map(|e| {
            let text = String::from_utf8_lossy(&e[1..]);
            let name = text.trim_end_matches('\0').trim();
            (!name.is_empty()).then(|| (u32::from(e[0]), name.to_string()))
        })
        .collect::<std::collections::BTreeMap<_, _>>();
    Ok((!names.is_empty()).then_some(names))
}

/// The header of a LAS/LAZ file, without reading its points.
pub fn read_las_summary(path: &Path) -> Result<LasSummary, LasError> {
    Ok(summary(&open(path)?))
}

fn is_laz(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("laz"))
}

/// Largest class a point format holds: 5 bits before LAS 1.4's formats 6-10.
fn max_class(format: &Format) -> u32 {
    if format.is_extended {
        255
    } else {
        31
    }
}

fn check_classes(path: &Path, format: &Format, classes: &[u32]) -> Result<(), LasError> {
    let max = max_class(format);
    if let Some(&class) = classes.iter().find(|&&c| c > max) {
        return Err(LasError::ClassTooLarge {
            path: path.to_path_buf(),
            format: format.to_u8().unwrap_or(u8::MAX),
            class,
            max,
            hint: if max == 31 {
                "; use --label-mapping final, or convert to a new LAS 1.4 file first"
            } else {
                ""
            },
        });
    }
    Ok(())
}

/// Write a LAS through `write_atomic`: the `las` writer needs an owned `'static` stream, so it
/// gets a clone of the temporary file's handle (same file, same position).
fn write_las_atomic(
    path: &Path,
    header: las::Header,
    body: impl FnOnce(&mut Writer<BufWriter<File>>) -> Result<(), LasError>,
) -> Result<(), LasError> {
    let werr = |source: las::Error| LasError::Write {
        path: path.to_path_buf(),
        source,
    };
    write_atomic(path, |w| {
        let file = w
            .get_ref()
            .try_clone()
            .map_err(|source| AtomicWriteError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        let mut writer = Writer::new(BufWriter::new(file), header).map_err(werr)?;
        body(&mut writer)?;
        writer.close().map_err(werr)?;
        let inner = writer.into_inner().map_err(werr)?;
        inner.into_inner().map_err(|e| AtomicWriteError::Io {
            path: path.to_path_buf(),
            source: e.into_error(),
        })?;
        Ok(())
    })
}

/// The records of `pd` with their classification set from `classes` (one per record): the
/// whole byte in formats 6-10, the low 5 bits (flags kept) before.
fn patch_classes(pd: &PointData, classes: &[u32]) -> Vec<u8> {
    let extended = pd.format().is_extended;
    let at = if extended { 16 } else { 15 };
    let mut bytes = pd.raw_bytes().to_vec();
    for (rec, &c) in bytes.chunks_exact_mut(pd.record_len()).zip(classes) {
        let c = c as u8;
        rec[at] = if extended {
            c
        } else {
            (rec[at] & 0b1110_0000) | (c & 0b0001_1111)
        };
    }
    bytes
}

/// Write `classes` into the classification field of `src`'s points and save the result as
/// `out` (which may be `src`; the write is atomic). Every other byte of every record (flags,
/// GPS time, colour, extra bytes) and the header's VLRs/EVLRs are kept; LAZ <-> LAS follows
/// `out`'s extension. Returns the number of points written.
pub fn write_classes_into(
    src: &Path,
    out: &Path,
    classes: &[u32],
    progress: &Progress,
) -> Result<u64, LasError> {
    let mut reader = open(src)?;
    let header = reader.header().clone();
    let points = header.number_of_points();
    if classes.len() as u64 != points {
        return Err(LasError::Count {
            path: src.to_path_buf(),
            labels: classes.len(),
            points,
        });
    }
    let format = *header.point_format();
    check_classes(out, &format, classes)?;
    let mut builder = Builder::from(header.clone());
    builder.point_format.is_compressed = is_laz(out);
    // the writer adds its own laszip VLR when it compresses
    builder.vlrs.retain(|v| !las::laz::is_laszip_vlr(v));
    let out_header = builder.into_header().map_err(|source| LasError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    progress.stage(format!("writing labels into {}", out.display()));
    write_las_atomic(out, out_header, |writer| {
        let mut next = 0usize;
        for_each_chunk(src, &mut reader, progress, |pd| {
            let bytes = patch_classes(pd, &classes[next..]);
            next += pd.len();
            PointDataBuilder::new()
                .for_header(&header)
                .build_from_bytes(bytes)
                .and_then(|pd| writer.write_points(&pd))
                .map_err(|source| LasError::Write {
                    path: out.to_path_buf(),
                    source,
                })
        })
    })?;
    Ok(points)
}

/// Write `cloud` as a new LAS 1.4 file (LAZ when `path` ends in .laz), point format 7 (RGB),
/// positions `origin + p` on a millimetre grid offset at `origin`, `classes` (one per point)
/// as classification, 0 where absent.
pub fn write_las_path(
    path: &Path,
    cloud: &PointCloud,
    origin: [f64; 3],
    classes: Option<&[u32]>,
) -> Result<(), LasError> {
    write_las_path_with_sources(path, cloud, origin, classes, None)
}

/// [`write_las_path`] with a `point_source_id` per point (e.g. an E57 file's scan index).
pub fn write_las_path_with_sources(
    path: &Path,
    cloud: &PointCloud,
    origin: [f64; 3],
    classes: Option<&[u32]>,
    sources: Option<&[u16]>,
) -> Result<(), LasError> {
    if let Some(c) = classes {
        if c.len() != cloud.len() {
            return Err(LasError::Count {
                path: path.to_path_buf(),
                labels: c.len(),
                points: cloud.len() as u64,
            });
        }
    }
    let mut builder = Builder::from((1, 4));
    let mut format = Format::new(7).map_err(|source| LasError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    format.is_compressed = is_laz(path);
    if let Some(c) = classes {
        check_classes(path, &format, c)?;
    }
    builder.point_format = format;
    builder.generating_software = format!("tourlabel {}", env!("CARGO_PKG_VERSION"));
    let t = |offset| Transform {
        scale: WRITE_SCALE,
        offset,
    };
    builder.transforms = Vector {
        x: t(origin[0]),
        y: t(origin[1]),
        z: t(origin[2]),
    };
    let header = builder.into_header().map_err(|source| LasError::Write {
        path: path.to_path_buf(),
        source,
    })?;
    let transforms = *header.transforms();
    let point = |i: usize| -> Result<las::Point, LasError> {
        let p = cloud.positions[i];
        let xyz = [0, 1, 2].map(|k| origin[k] + f64::from(p[k]));
        for (v, t) in xyz.iter().zip([transforms.x, transforms.y, transforms.z]) {
            if t.inverse(*v).is_err() {
                return Err(LasError::OutOfRange {
                    path: path.to_path_buf(),
                    value: *v,
                    scale: t.scale,
                    offset: t.offset,
                });
            }
        }
        let c = cloud.colors.get(i).copied().unwrap_or([0; 3]);
        let wide = |v: u8| u16::from(v) * 257;
        Ok(las::Point {
            x: xyz[0],
            y: xyz[1],
            z: xyz[2],
            color: Some(las::Color::new(wide(c[0]), wide(c[1]), wide(c[2]))),
            gps_time: Some(0.0),
            point_source_id: sources.and_then(|s| s.get(i).copied()).unwrap_or(0),
            ..Default::default()
        })
    };
    write_las_atomic(path, header.clone(), |writer| {
        let chunk = CHUNK as usize;
        for start in (0..cloud.len()).step_by(chunk) {
            let end = (start + chunk).min(cloud.len());
            let pts = (start..end).map(point).collect::<Result<Vec<_>, _>>()?;
            let builder = PointDataBuilder::new().for_header(&header);
            builder
                .clone()
                .build_from_points(pts)
                .and_then(|pd| match classes {
                    // `las::Point` refuses class 12 (overlap in LAS 1.2); the byte takes any.
                    Some(c) => builder.build_from_bytes(patch_classes(&pd, &c[start..end])),
                    None => Ok(pd),
                })
                .and_then(|pd| writer.write_points(&pd))
                .map_err(|source| LasError::Write {
                    path: path.to_path_buf(),
                    source,
                })?;
        }
        Ok(())
    })
}
