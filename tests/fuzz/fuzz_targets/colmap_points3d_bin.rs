//! Fuzz target: COLMAP points3D.bin must parse or fail with an error, never panic or
//! allocate beyond what the input can hold; what parses is written back byte for byte.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::colmap;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("points3D.bin");
    if let Ok(parsed) = colmap::parse_points3d_bin(data, path) {
        let mut out = Vec::new();
        colmap::write_points3d_bin(&mut out, &parsed).expect("write to memory");
        assert!(out == data, "points3d.bin does not write back as read");
    }
});
