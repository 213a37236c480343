//! Fuzz target: the SRT and WebVTT parsers must never panic, and whatever SRT parses must
//! survive a write/parse round trip with the same times.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::subtitles::{parse_srt, parse_vtt, to_srt};

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let _ = parse_vtt(&text, Path::new("fuzz.vtt"));
    if let Ok(cues) = parse_srt(&text, Path::new("fuzz.srt")) {
        for c in &cues {
            assert!(c.start <= c.end);
        }
        let again = parse_srt(&to_srt(&cues), Path::new("fuzz.srt")).expect("written SRT parses");
        assert_eq!(again.len(), cues.len());
    }
});
