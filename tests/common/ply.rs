//! A tiny independent PLY writer for tests: builds files with any property types, list
//! properties and extra elements, in any of the three encodings, so the reader is tested on
//! layouts tourlabel itself never writes.

/// One property value.
#[derive(Debug, Clone)]
pub enum Val {
    I(i64),
    F(f64),
    List(Vec<f64>),
}

/// One element: name, property declarations ("float x", "list uchar int vertex_indices"), rows.
pub struct ElementSpec {
    pub name: String,
    pub properties: Vec<String>,
    pub rows: Vec<Vec<Val>>,
}

impl ElementSpec {
    pub fn new(name: &str, properties: &[&str], rows: Vec<Vec<Val>>) -> Self {
        Self {
            name: name.to_string(),
            properties: properties.iter().map(|s| s.to_string()).collect(),
            rows,
        }
    }
}

/// "ascii", "binary_little_endian" or "binary_big_endian".
pub const FORMATS: [&str; 3] = ["ascii", "binary_little_endian", "binary_big_endian"];

fn encode_scalar(out: &mut Vec<u8>, ty: &str, v: f64, big: bool) {
    macro_rules! put {
        ($t:ty) => {{
            let x = v as $t;
            out.extend_from_slice(&if big {
                x.to_be_bytes()
            } else {
                x.to_le_bytes()
            });
        }};
    }
    match ty {
        "char" | "int8" => put!(i8),
        "uchar" | "uint8" => put!(u8),
        "short" | "int16" => put!(i16),
        "ushort" | "uint16" => put!(u16),
        "int" | "int32" => put!(i32),
        "uint" | "uint32" => put!(u32),
        "float" | "float32" => put!(f32),
        "double" | "float64" => put!(f64),
        other => panic!("test builder: unknown type {other}"),
    }
}

fn as_f64(v: &Val) -> f64 {
    match v {
        Val::I(i) => *i as f64,
        Val::F(f) => *f,
        Val::List(_) => panic!("test builder: list where a scalar is declared"),
    }
}

/// Build a PLY file. `line_end` is "\n" or "\r\n" (header lines and ascii rows).
pub fn build(format: &str, elements: &[ElementSpec], comments: &[&str], line_end: &str) -> Vec<u8> {
    let mut out = Vec::new();
    let mut head = format!("ply{line_end}format {format} 1.0{line_end}");
    for c in comments {
        head.push_str(c);
        head.push_str(line_end);
    }
    for e in elements {
        head.push_str(&format!("element {} {}{line_end}", e.name, e.rows.len()));
        for p in &e.properties {
            head.push_str(&format!("property {p}{line_end}"));
        }
    }
    head.push_str(&format!("end_header{line_end}"));
    out.extend_from_slice(head.as_bytes());
    let big = format == "binary_big_endian";
    for e in elements {
        for row in &e.rows {
            assert_eq!(row.len(), e.properties.len(), "test builder: row width");
            let mut words = Vec::new();
            for (decl, v) in e.properties.iter().zip(row) {
                let parts: Vec<&str> = decl.split_whitespace().collect();
                if parts[0] == "list" {
                    let Val::List(items) = v else {
                        panic!("test builder: scalar for a list")
                    };
                    if format == "ascii" {
                        words.push(items.len().to_string());
                        words.extend(items.iter().map(|x| x.to_string()));
                    } else {
                        encode_scalar(&mut out, parts[1], items.len() as f64, big);
                        for x in items {
                            encode_scalar(&mut out, parts[2], *x, big);
                        }
                    }
                } else if format == "ascii" {
                    words.push(match v {
                        Val::I(i) => i.to_string(),
                        Val::F(f) => f.to_string(),
                        Val::List(_) => panic!("test builder: list for a scalar"),
                    });
                } else {
                    encode_scalar(&mut out, parts[0], as_f64(v), big);
                }
            }
            if format == "ascii" {
                out.extend_from_slice(words.join(" ").as_bytes());
                out.extend_from_slice(line_end.as_bytes());
            }
        }
    }
    out
}
