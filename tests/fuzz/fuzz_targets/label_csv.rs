//! Fuzz target: a CSV label file (`point_id,label`) must read or fail with an error, never
//! panic. The first input byte picks the cloud size (0..63) and whether COLMAP point ids are
//! given (high bit); the rest is the file.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::label_files::parse_csv_labels;
use tourlabel::scene::Point3DId;

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let expected = usize::from(mode & 0x3f);
    let ids: Vec<Point3DId> = (0..expected as u64).map(|i| Point3DId(i * 7 + 1)).collect();
    let with_ids = mode & 0x80 != 0;
    let got = parse_csv_labels(
        rest,
        Path::new("fuzz.csv"),
        expected,
        with_ids.then_some(ids.as_slice()),
    );
    if let Ok(labels) = got {
        assert_eq!(labels.len(), expected);
    }
});
