//! Fuzz target: keywords.json must parse or fail with an error, never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::tour::parse_keywords_json;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(file) = parse_keywords_json(&text, Path::new("keywords.json")) {
        if let Some(f) = file.frames.first() {
            let _ = file.frame(f.number);
        }
    }
});
