//! Fuzz target: COLMAP images.txt must parse or fail with an error, never panic or
//! allocate beyond what the input can hold.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::colmap;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("images.txt");
    let text = String::from_utf8_lossy(data);
    let _ = colmap::parse_images_txt(&text, path);
});
