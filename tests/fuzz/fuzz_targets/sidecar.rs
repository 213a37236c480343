//! Fuzz target: the label sidecar must decode or fail with an error, never panic or allocate
//! beyond what the input can hold. Inputs starting with an odd byte get a correct CRC appended
//! (so the fuzzer reaches the fields behind the checksum); what decodes encodes back the same.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::label_files::{crc32, LabelSidecar};

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut bytes = rest.to_vec();
    if mode & 1 == 1 {
        let crc = crc32(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
    }
    let path = Path::new("cloud.ply.labels");
    if let Ok(sidecar) = LabelSidecar::from_bytes(&bytes, path) {
        let n = sidecar.labels.len();
        let again = LabelSidecar::from_bytes(&sidecar.to_bytes().expect("encode"), path)
            .expect("encoded sidecar decodes");
        assert_eq!(again.labels, sidecar.labels);
        assert_eq!(again.point_ids, sidecar.point_ids);
        assert_eq!(again.generation, sidecar.generation);
        let _ = sidecar.labels_for(path, n, None);
        let _ = sidecar.labels_for(path, n, sidecar.point_ids.as_deref());
    }
});
