//! Fuzz target: a text label file (one label id per line) must read or fail with an error,
//! never panic; what reads is written and read back the same.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::label_files::parse_text_labels;

fuzz_target!(|data: &[u8]| {
    let path = Path::new("fuzz.txt");
    if let Ok(labels) = parse_text_labels(data, path) {
        let text: String = labels.iter().map(|l| format!("{l}\n")).collect();
        assert_eq!(parse_text_labels(text.as_bytes(), path).ok(), Some(labels));
    }
});
