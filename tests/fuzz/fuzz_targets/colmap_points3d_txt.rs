//! Fuzz target: COLMAP points3D.txt must parse or fail with an error, never panic or
//! allocate beyond what the input can hold.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::colmap;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("points3D.txt");
    let text = String::from_utf8_lossy(data);
    let _ = colmap::parse_points3d_txt(&text, path);
});
