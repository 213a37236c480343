//! Fuzz target: frames.json must parse or fail with an error, never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::tour::parse_frames_json;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(index) = parse_frames_json(&text, Path::new("frames.json")) {
        let _ = index.timestamps();
    }
});
