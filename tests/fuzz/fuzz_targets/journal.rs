//! Fuzz target: the autosave journal must read (perhaps with a tail warning) or fail with an
//! error, never panic or allocate beyond what the input can hold, and replay onto any cloud
//! without panicking. Inputs starting with an odd byte are framed here (24 header bytes, then
//! records of a u16 length and a payload, given correct lengths and CRCs) so the fuzzer
//! reaches the record decoder behind the checksums.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::label_files::{crc32, parse_journal, replay_journal};

fn frame(rest: &[u8]) -> Vec<u8> {
    let head = rest.len().min(24);
    let mut out = rest[..head].to_vec();
    let mut body = &rest[head..];
    while body.len() >= 2 {
        let len = (u16::from_le_bytes([body[0], body[1]]) as usize).min(body.len() - 2);
        let payload = &body[2..2 + len];
        out.extend_from_slice(&(len as u32).to_le_bytes());
        out.extend_from_slice(&crc32(payload).to_le_bytes());
        out.extend_from_slice(payload);
        body = &body[2 + len..];
    }
    out
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let bytes = if mode & 1 == 1 {
        frame(rest)
    } else {
        rest.to_vec()
    };
    let path = Path::new("cloud.ply.labels.journal");
    if let Ok(contents) = parse_journal(&bytes, path) {
        let generation = contents.base_generation;
        let points = usize::from(mode >> 1) * 4;
        let (labels, _) = replay_journal(vec![0; points], generation, contents, path);
        assert_eq!(labels.len(), points);
    }
});
