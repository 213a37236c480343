//! The PLY header: elements and properties parsed and checked, and the plan of which vertex
//! properties give positions, colours and the label.

use std::io::{BufRead, Read};
use std::path::Path;

use super::{
    Element, Header, PlyError, PlyFormat, Property, PropertyKind, Scalar, VertexPlan,
    MAX_HEADER_BYTES,
};

pub(super) fn parse_header(reader: &mut impl BufRead, name: &Path) -> Result<Header, PlyError> {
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

pub(super) fn plan_vertex(vertex: &Element, name: &Path) -> Result<VertexPlan, PlyError> {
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
