//! Fuzz target: a dense step's dense.json must parse or fail with an error, never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::dense::parse_dense_summary;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let _ = parse_dense_summary(&text, Path::new("dense.json"));
});
