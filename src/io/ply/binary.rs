//! Binary PLY bodies (little and big endian): fixed-size vertex records decoded in parallel
//! chunks, variable-size ones (list properties) record by record.

use std::io::{self, BufRead, Read};
use std::path::Path;

use rayon::prelude::*;

use super::{
    Element, Header, PlyError, PropertyKind, Scalar, VertexPlan, CHUNK_BYTES, DEFAULT_COLOR,
    UNSIZED_RESERVE,
};
use crate::scene::PointCloud;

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

pub(super) fn read_binary_body<const BE: bool>(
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
pub(super) fn reserve_for(count: u64, remaining: Option<u64>, min_record: usize) -> usize {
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
pub(super) fn push_vertex(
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
