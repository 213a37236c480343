//! ASCII PLY bodies: one vertex per line, tokens parsed by the property's type.

use std::io::BufRead;
use std::path::Path;

use super::binary::{push_vertex, reserve_for};
use super::{Header, PlyError, PropertyKind, Scalar, VertexPlan};
use crate::scene::PointCloud;

pub(super) fn read_ascii_body(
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
