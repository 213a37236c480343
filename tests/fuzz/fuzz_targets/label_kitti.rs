//! Fuzz target: a SemanticKITTI `.label` file must read or fail with an error, never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::label_files::parse_kitti_words;

fuzz_target!(|data: &[u8]| {
    if let Ok(words) = parse_kitti_words(data, Path::new("fuzz.label")) {
        assert_eq!(words.len() * 4, data.len());
    }
});
