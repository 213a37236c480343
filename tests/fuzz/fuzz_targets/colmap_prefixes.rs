//! Not fuzzed: scripts/fuzz runs this on each real fox model file (the input is one selector
//! byte, 0..=5 for cameras/images/points3D .bin then .txt, and the whole file) to cut it at
//! every byte. The whole file must parse; every strict prefix of a .bin file must be an error
//! naming the file and saying "truncated"; every prefix of a .txt file must be an error naming
//! the file, except a cut inside the comment header, which reads as an empty file.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tourlabel::io::colmap;

const NAMES: [&str; 6] = [
    "cameras.bin",
    "images.bin",
    "points3D.bin",
    "cameras.txt",
    "images.txt",
    "points3D.txt",
];

/// Records parsed from `data` as file `which`.
fn parse(which: u8, data: &[u8], path: &Path) -> Result<usize, colmap::ColmapError> {
    let text = || std::str::from_utf8(data).expect("fox model text is ASCII");
    Ok(match which {
        0 => colmap::parse_cameras_bin(data, path)?.len(),
        1 => colmap::parse_images_bin(data, path)?.len(),
        2 => colmap::parse_points3d_bin(data, path)?.len(),
        3 => colmap::parse_cameras_txt(text(), path)?.len(),
        4 => colmap::parse_images_txt(text(), path)?.len(),
        _ => colmap::parse_points3d_txt(text(), path)?.len(),
    })
}

fuzz_target!(|input: &[u8]| {
    let Some((&which, data)) = input.split_first() else {
        return;
    };
    let which = which.min(5);
    let name = NAMES[usize::from(which)];
    let path = Path::new(name);
    let full = parse(which, data, path).unwrap_or_else(|e| panic!("whole {name}: {e}"));
    let header_end = if which >= 3 {
        let text = std::str::from_utf8(data).expect("ASCII");
        let at = text.find("# Number of").expect("count comment");
        at + text[at..].find('\n').expect("line end") + 1
    } else {
        0
    };
    for cut in 0..data.len() {
        match parse(which, &data[..cut], path) {
            Ok(0) if cut < header_end => {}
            Ok(n) => panic!(
                "{name} cut at {cut} of {} parsed as {n} of {full} records",
                data.len()
            ),
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(name),
                    "{name} cut at {cut}: error does not name the file: {msg}"
                );
                if which < 3 {
                    assert!(
                        msg.contains("truncated"),
                        "{name} cut at {cut}: not `truncated`: {msg}"
                    );
                }
            }
        }
    }
    eprintln!(
        "PREFIXES {name} {} bytes: {} prefixes cut, all errors, 0 panics",
        data.len(),
        data.len()
    );
});
