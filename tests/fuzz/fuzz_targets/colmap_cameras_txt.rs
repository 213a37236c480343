//! Fuzz target: COLMAP cameras.txt must parse or fail with an error, never panic or
//! allocate beyond what the input can hold.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::colmap;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("cameras.txt");
    let text = String::from_utf8_lossy(data);
    let _ = colmap::parse_cameras_txt(&text, path);
});
