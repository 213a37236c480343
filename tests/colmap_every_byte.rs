//! The real fox COLMAP model (cameras.bin, images.bin, points3D.bin as COLMAP's mapper wrote
//! them) cut at every byte: every strict prefix is an error naming the file and saying
//! "truncated", never a panic or a partial model. Too slow for CI (every prefix is parsed, so
//! the work grows with the square of the file size: minutes), so it is ignored there and
//! scripts/fuzz runs it with `TOURLABEL_FOX_MODEL=DIR` (DIR/bin and DIR/txt, made by
//! scripts/fuzz-fox-model). COLMAP's text export is cut at every byte where that is feasible
//! (cameras.txt; the first 32 KiB, both sides of every line break and the last 1 KiB of the
//! others, whose every-byte cut would take hours).
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;
use tourlabel::io::colmap::{
    parse_cameras_bin, parse_cameras_txt, parse_images_bin, parse_images_txt, parse_points3d_bin,
    parse_points3d_txt, ColmapError,
};

const FILES: [&str; 3] = ["cameras", "images", "points3D"];

fn model_dir() -> PathBuf {
    let dir = std::env::var_os("TOURLABEL_FOX_MODEL").expect(
        "set TOURLABEL_FOX_MODEL to a folder made by scripts/fuzz-fox-model (scripts/fuzz does)",
    );
    PathBuf::from(dir)
}

fn parse(stem: &str, ext: &str, data: &[u8], path: &Path) -> Result<usize, ColmapError> {
    if ext == "bin" {
        return match stem {
            "cameras" => parse_cameras_bin(data, path).map(|m| m.len()),
            "images" => parse_images_bin(data, path).map(|m| m.len()),
            _ => parse_points3d_bin(data, path).map(|m| m.len()),
        };
    }
    let text = std::str::from_utf8(data).expect("the fox text export is ASCII");
    match stem {
        "cameras" => parse_cameras_txt(text, path).map(|m| m.len()),
        "images" => parse_images_txt(text, path).map(|m| m.len()),
        _ => parse_points3d_txt(text, path).map(|m| m.len()),
    }
}

/// Cuts every prefix of `data` in `cuts`; returns how many were checked.
fn check_cuts(stem: &str, ext: &str, data: &[u8], path: &Path, cuts: &[usize]) -> usize {
    let full = parse(stem, ext, data, path).unwrap_or_else(|e| panic!("whole file: {e}"));
    assert!(full > 0, "{}: no records", path.display());
    // A cut inside the leading comments of a .txt file leaves a valid empty file.
    let header_end = if ext == "txt" {
        let text = std::str::from_utf8(data).unwrap();
        let at = text.find("# Number of").unwrap();
        at + text[at..].find('\n').unwrap() + 1
    } else {
        0
    };
    let name = format!("{stem}.{ext}");
    let done = AtomicUsize::new(0);
    cuts.par_iter().for_each(|&cut| {
        match parse(stem, ext, &data[..cut], path) {
            Ok(0) if cut < header_end => {}
            Ok(n) => panic!(
                "{name} cut at {cut} of {} parsed as {n} of {full} records",
                data.len()
            ),
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(&name),
                    "{name} cut at {cut}: error does not name the file: {msg}"
                );
                if ext == "bin" {
                    assert!(
                        msg.contains("truncated"),
                        "{name} cut at {cut}: not `truncated`: {msg}"
                    );
                }
            }
        }
        done.fetch_add(1, Ordering::Relaxed);
    });
    done.into_inner()
}

#[test]
#[ignore = "minutes of work; scripts/fuzz runs it with TOURLABEL_FOX_MODEL"]
fn fox_model_cut_at_every_byte() {
    let dir = model_dir();
    let mut total = 0;
    for stem in FILES {
        let path = dir.join("bin").join(format!("{stem}.bin"));
        let data = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let cuts: Vec<usize> = (0..data.len()).collect();
        let n = check_cuts(stem, "bin", &data, &path, &cuts);
        assert_eq!(n, data.len());
        println!("EVERY-BYTE {stem}.bin: {} bytes, every one of the {n} prefixes an error naming the file, 0 panics", data.len());
        total += n;
    }
    for stem in FILES {
        let path = dir.join("txt").join(format!("{stem}.txt"));
        let data = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let len = data.len();
        let cuts: Vec<usize> = if len <= 64 << 10 {
            (0..len).collect()
        } else {
            let mut cuts: Vec<usize> = (0..32 << 10).chain(len - 1024..len).collect();
            for (i, &b) in data.iter().enumerate() {
                if b == b'\n' {
                    cuts.extend([i, i + 1, i + 2].into_iter().filter(|&c| c < len));
                }
            }
            cuts.sort_unstable();
            cuts.dedup();
            cuts
        };
        let n = check_cuts(stem, "txt", &data, &path, &cuts);
        let how = if n == len { "every byte" } else { "sampled" };
        println!("EVERY-BYTE {stem}.txt: {len} bytes, {n} prefixes ({how}), errors naming the file or empty header cuts, 0 panics");
        total += n;
    }
    println!("EVERY-BYTE total: {total} prefixes");
}
