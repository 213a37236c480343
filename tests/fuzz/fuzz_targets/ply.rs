//! Fuzz target: PLY (ascii, binary little and big endian) must parse or fail with an error,
//! both streamed (size unknown) and from whole-file bytes (size known); never panic or allocate
//! beyond what the input can hold. Whatever parses survives a write/read round trip in every
//! format with the same points, colours and labels.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::ply::{read_ply, read_ply_bytes, write_ply, PlyFormat};
use tourlabel::scene::PointCloud;

fn same_floats(a: &[[f32; 3]], b: &[[f32; 3]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

fn check_round_trip(cloud: &PointCloud, path: &Path) {
    for format in [
        PlyFormat::Ascii,
        PlyFormat::BinaryLittleEndian,
        PlyFormat::BinaryBigEndian,
    ] {
        let mut out = Vec::new();
        write_ply(&mut out, cloud, format).expect("write to memory");
        let again = read_ply_bytes(&out, path).expect("written PLY reads back");
        assert!(
            same_floats(&cloud.positions, &again.positions),
            "{format:?} positions"
        );
        assert_eq!(cloud.colors, again.colors, "{format:?} colours");
        assert_eq!(cloud.labels, again.labels, "{format:?} labels");
    }
}

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.ply");
    let streamed = read_ply(data, path);
    let sized = read_ply_bytes(data, path);
    if let (Ok(a), Ok(b)) = (&streamed, &sized) {
        assert!(same_floats(&a.positions, &b.positions));
        assert_eq!(a.labels, b.labels);
    }
    if let Ok(cloud) = sized {
        check_round_trip(&cloud, path);
    }
});
