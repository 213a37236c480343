//! Fuzz target: importing a mask PNG (grey class ids with and without classes.txt, or label
//! colours) must give a segmentation of the frame size or fail with an error, never panic or
//! allocate beyond a fixed multiple of the input size. The first input byte picks the frame
//! size and whether classes.txt is present.
#![no_main]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use tourlabel::labels::LabelTable;
use tourlabel::segment::import::MaskImporter;

/// Two importers over empty folders, the second with a classes.txt.
fn importers() -> &'static [MaskImporter; 2] {
    static IMPORTERS: OnceLock<[MaskImporter; 2]> = OnceLock::new();
    IMPORTERS.get_or_init(|| {
        let base =
            std::env::temp_dir().join(format!("tourlabel-fuzz-masks-{}", std::process::id()));
        let plain: PathBuf = base.join("plain");
        let classes: PathBuf = base.join("classes");
        std::fs::create_dir_all(&plain).expect("create mask folder");
        std::fs::create_dir_all(&classes).expect("create mask folder");
        std::fs::write(
            classes.join("classes.txt"),
            "wall\nfloor\n\nchair\ntable\nbed\n",
        )
        .expect("write classes.txt");
        let table = LabelTable::builtin();
        [
            MaskImporter::open(&plain, &table).expect("open plain importer"),
            MaskImporter::open(&classes, &table).expect("open classes importer"),
        ]
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let importer = &importers()[usize::from(mode & 1)];
    let (w, h) = (u32::from(mode >> 4) + 1, u32::from((mode >> 1) & 7) + 1);
    if let Ok(seg) = importer.read_mask_bytes(rest, Path::new("0001.png"), w, h) {
        assert_eq!((seg.width, seg.height), (w, h));
        assert_eq!(seg.final_labels.labels.len(), (w * h) as usize);
        assert_eq!(seg.source_class.len(), (w * h) as usize);
    }
});
