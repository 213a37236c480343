//! Helpers for the evaluation tests: a reader for the fixed binary layout of the ScanNet cloud in
//! ../shared (so these tests do not depend on the general PLY reader), and label arrays as files.

use std::path::Path;

/// Positions, colours and NYU40 labels of a binary little-endian PLY whose vertex layout is
/// exactly `x y z` float, `red green blue` uchar, `label` uint (the ScanNet file in ../shared).
pub struct FixedPly {
    pub positions: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    pub labels: Vec<u32>,
}

pub fn read_fixed_ply(path: &Path) -> FixedPly {
    let bytes = std::fs::read(path).expect("read ply");
    let end = b"end_header\n";
    let header_len = bytes
        .windows(end.len())
        .position(|w| w == end)
        .expect("ply header end")
        + end.len();
    let header = std::str::from_utf8(&bytes[..header_len]).expect("ascii header");
    let props: Vec<&str> = header
        .lines()
        .filter(|l| l.starts_with("property"))
        .collect();
    assert_eq!(
        props,
        [
            "property float x",
            "property float y",
            "property float z",
            "property uchar red",
            "property uchar green",
            "property uchar blue",
            "property uint label"
        ],
        "unexpected layout in {}",
        path.display()
    );
    assert!(header.contains("format binary_little_endian 1.0"));
    let n: usize = header
        .lines()
        .find_map(|l| l.strip_prefix("element vertex "))
        .expect("vertex count")
        .trim()
        .parse()
        .expect("vertex count");
    let body = &bytes[header_len..];
    const STRIDE: usize = 19;
    assert_eq!(body.len(), n * STRIDE, "body size of {}", path.display());
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let mut out = FixedPly {
        positions: Vec::with_capacity(n),
        colors: Vec::with_capacity(n),
        labels: Vec::with_capacity(n),
    };
    for r in body.chunks_exact(STRIDE) {
        out.positions.push([f(&r[0..4]), f(&r[4..8]), f(&r[8..12])]);
        out.colors.push([r[12], r[13], r[14]]);
        out.labels
            .push(u32::from_le_bytes([r[15], r[16], r[17], r[18]]));
    }
    out
}

/// Write labels as raw little-endian uint32 (numpy: `np.fromfile(path, dtype="<u4")`).
pub fn write_u32_le(path: &Path, labels: &[u32]) {
    let bytes: Vec<u8> = labels.iter().flat_map(|l| l.to_le_bytes()).collect();
    std::fs::write(path, bytes).expect("write labels");
}
