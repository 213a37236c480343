//! Fuzz target: tour.toml must load (settings checked) or fail with an error, never panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::tour::Tour;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let _ = Tour::from_toml(Path::new("/fuzz/tour"), &text);
});
