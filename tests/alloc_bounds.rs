//! Every binary reader bounds its allocations by the input size: a tiny file whose header claims
//! 2^40 records (or a huge image) is an error, not an out-of-memory abort. A counting global
//! allocator measures the peak heap of each read and refuses any allocation past a hard limit
//! (the process then aborts, failing the test loudly), so an unbounded reader cannot pass.
// A GlobalAlloc impl is unsafe by definition; this test binary is the only place it is needed.
#![allow(unsafe_code)]
#![allow(clippy::unwrap_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use tourlabel::io::colmap;
use tourlabel::io::label_files::{crc32, parse_journal, parse_kitti_words, LabelSidecar};
use tourlabel::io::ply::{read_ply, read_ply_bytes};
use tourlabel::labels::LabelTable;
use tourlabel::segment::import::MaskImporter;
use tourlabel::speech::ct2::Ct2Model;

/// No read of a whole file (its size known) may hold more than this on the heap at once.
const SIZED_LIMIT: usize = 1 << 20;
/// A streamed PLY read (size unknown) reserves a fixed 2^16 vertices at most, growing beyond
/// only as vertices arrive.
const PEAK_LIMIT: usize = 4 << 20;
/// Allocations that would take the heap past this fail (abort): the memory limit.
const HARD_LIMIT: usize = 256 << 20;

struct Counting;

static CURRENT: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = CURRENT.fetch_add(layout.size(), Ordering::SeqCst) + layout.size();
        if now > HARD_LIMIT {
            CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
            return std::ptr::null_mut();
        }
        PEAK.fetch_max(now, Ordering::SeqCst);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        CURRENT.fetch_sub(layout.size(), Ordering::SeqCst);
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Runs `read`, returning whether it failed and the heap it added at its peak.
fn peak_of<T, E: std::fmt::Display>(
    read: impl FnOnce() -> Result<T, E>,
) -> (Option<String>, usize) {
    let base = CURRENT.load(Ordering::SeqCst);
    PEAK.store(base, Ordering::SeqCst);
    let result = read();
    let peak = PEAK.load(Ordering::SeqCst).saturating_sub(base);
    (result.err().map(|e| e.to_string()), peak)
}

const HUGE: u64 = 1 << 40;

fn le(parts: &[&[u8]]) -> Vec<u8> {
    parts.concat()
}

/// (name, input, reader) for every case; each must fail within PEAK_LIMIT.
type Case = (&'static str, Vec<u8>, fn(&[u8]) -> Option<String>);

fn err<T, E: std::fmt::Display>(r: Result<T, E>) -> Option<String> {
    r.err().map(|e| e.to_string())
}

fn png_claiming(width: u32, height: u32) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
        out.extend_from_slice(&(data.len() as u32).to_be_bytes());
        let mut body = kind.to_vec();
        body.extend_from_slice(data);
        out.extend_from_slice(&body);
        out.extend_from_slice(&crc32(&body).to_be_bytes());
    }
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut ihdr = Vec::new();
    ihdr.extend_from_slice(&width.to_be_bytes());
    ihdr.extend_from_slice(&height.to_be_bytes());
    ihdr.extend_from_slice(&[8, 0, 0, 0, 0]); // 8-bit grey
    chunk(&mut png, b"IHDR", &ihdr);
    // A zlib stream of a few zero bytes, far short of the image.
    chunk(
        &mut png,
        b"IDAT",
        &[0x78, 0x9c, 0x63, 0x00, 0x00, 0x00, 0x01, 0x00, 0x01],
    );
    chunk(&mut png, b"IEND", &[]);
    png
}

fn cases() -> Vec<Case> {
    let huge = HUGE.to_le_bytes();
    let ply = |format: &str| {
        format!(
            "ply\nformat {format} 1.0\nelement vertex {HUGE}\nproperty float x\nproperty float y\n\
             property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n\
             property uint label\nend_header\n0 0 0 1 2 3 4\n"
        )
        .into_bytes()
    };
    let sidecar = {
        let mut b = b"TLLABELS".to_vec();
        b.extend_from_slice(&1u32.to_le_bytes()); // version
        b.extend_from_slice(&1u32.to_le_bytes()); // flags: point ids
        b.extend_from_slice(&7u64.to_le_bytes()); // generation
        b.extend_from_slice(&huge); // point count
        b.extend_from_slice(&2u32.to_le_bytes());
        b.extend_from_slice(b"[]");
        b.extend_from_slice(&[0; 16]);
        let crc = crc32(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    };
    let journal = |payload: &[u8], claimed_len: Option<u32>| {
        let mut b = b"TLJOURNL".to_vec();
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes());
        b.extend_from_slice(&7u64.to_le_bytes());
        b.extend_from_slice(&claimed_len.unwrap_or(payload.len() as u32).to_le_bytes());
        b.extend_from_slice(&crc32(payload).to_le_bytes());
        b.extend_from_slice(payload);
        b
    };
    // generation, seq, time, kind 0 (one label), name "", count u32::MAX, label, no indices.
    let record = le(&[
        &7u64.to_le_bytes(),
        &1u64.to_le_bytes(),
        &0u64.to_le_bytes(),
        &[0],
        &0u16.to_le_bytes(),
        &u32::MAX.to_le_bytes(),
        &3u32.to_le_bytes(),
    ]);
    let ct2 = |count: u32, rank: u8, dims: &[u32], bytes: u32| {
        let mut b = 6u32.to_le_bytes().to_vec();
        b.extend_from_slice(&2u16.to_le_bytes());
        b.extend_from_slice(b"S\0");
        b.extend_from_slice(&1u32.to_le_bytes());
        b.extend_from_slice(&count.to_le_bytes());
        b.extend_from_slice(&2u16.to_le_bytes());
        b.extend_from_slice(b"v\0");
        b.push(rank);
        for d in dims {
            b.extend_from_slice(&d.to_le_bytes());
        }
        b.push(0); // f32
        b.extend_from_slice(&bytes.to_le_bytes());
        b
    };
    let image_with_keypoints = le(&[
        &1u64.to_le_bytes(),
        &1u32.to_le_bytes(),
        &[0; 56],
        &1u32.to_le_bytes(),
        b"a.jpg\0",
        &huge,
        &[0; 8],
    ]);
    let point_with_track = le(&[&1u64.to_le_bytes(), &[0; 8 + 24 + 3 + 8], &huge, &[0; 8]]);
    vec![
        ("cameras.bin count", le(&[&huge, &[0; 32]]), |d| {
            err(colmap::parse_cameras_bin(d, Path::new("cameras.bin")))
        }),
        ("images.bin count", le(&[&huge, &[0; 32]]), |d| {
            err(colmap::parse_images_bin(d, Path::new("images.bin")))
        }),
        ("images.bin keypoints", image_with_keypoints, |d| {
            err(colmap::parse_images_bin(d, Path::new("images.bin")))
        }),
        ("points3D.bin count", le(&[&huge, &[0; 32]]), |d| {
            err(colmap::parse_points3d_bin(d, Path::new("points3D.bin")))
        }),
        ("points3D.bin track", point_with_track, |d| {
            err(colmap::parse_points3d_bin(d, Path::new("points3D.bin")))
        }),
        (
            "PLY little endian, sized",
            ply("binary_little_endian"),
            |d| err(read_ply_bytes(d, Path::new("huge.ply"))),
        ),
        ("PLY big endian, sized", ply("binary_big_endian"), |d| {
            err(read_ply_bytes(d, Path::new("huge.ply")))
        }),
        ("PLY ascii, sized", ply("ascii"), |d| {
            err(read_ply_bytes(d, Path::new("huge.ply")))
        }),
        (
            "PLY little endian, streamed",
            ply("binary_little_endian"),
            |d| err(read_ply(d, Path::new("huge.ply"))),
        ),
        ("PLY big endian, streamed", ply("binary_big_endian"), |d| {
            err(read_ply(d, Path::new("huge.ply")))
        }),
        ("PLY ascii, streamed", ply("ascii"), |d| {
            err(read_ply(d, Path::new("huge.ply")))
        }),
        ("label sidecar", sidecar, |d| {
            err(LabelSidecar::from_bytes(d, Path::new("c.ply.labels")))
        }),
        ("journal record count", journal(&record, None), |d| {
            // A bad record ends the journal with a warning; the read itself succeeds.
            match parse_journal(d, Path::new("c.journal")) {
                Ok(c) if c.records.is_empty() && c.tail_warning.is_some() => {
                    Some(c.tail_warning.unwrap_or_default())
                }
                Ok(c) => panic!("journal with an impossible record read as {c:?}"),
                Err(e) => Some(e.to_string()),
            }
        }),
        (
            "journal record length",
            journal(&record, Some(i32::MAX as u32)),
            |d| {
                parse_journal(d, Path::new("c.journal"))
                    .ok()
                    .and_then(|c| c.tail_warning)
            },
        ),
        ("SemanticKITTI", vec![0; 42], |d| {
            err(parse_kitti_words(d, Path::new("x.label")))
        }),
        (
            "CTranslate2 variable count",
            ct2(u32::MAX, 0, &[], 4),
            |d| err(Ct2Model::parse(d, Path::new("model.bin"))),
        ),
        (
            "CTranslate2 variable size",
            ct2(1, 2, &[1 << 30, 4], u32::MAX),
            |d| err(Ct2Model::parse(d, Path::new("model.bin"))),
        ),
        ("CTranslate2 rank", ct2(1, 255, &[u32::MAX; 255], 0), |d| {
            err(Ct2Model::parse(d, Path::new("model.bin")))
        }),
        ("mask PNG 16384 x 16384", png_claiming(16384, 16384), |d| {
            err(mask_importer().read_mask_bytes(d, Path::new("0001.png"), 8, 8))
        }),
        (
            "mask PNG 2^20 x 2^20",
            png_claiming(1 << 20, 1 << 20),
            |d| err(mask_importer().read_mask_bytes(d, Path::new("0001.png"), 8, 8)),
        ),
    ]
}

fn mask_importer() -> &'static MaskImporter {
    static IMPORTER: std::sync::OnceLock<(tempfile::TempDir, MaskImporter)> =
        std::sync::OnceLock::new();
    let (_, importer) = IMPORTER.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let importer = MaskImporter::open(dir.path(), &LabelTable::builtin()).unwrap();
        (dir, importer)
    });
    importer
}

/// One test for all cases, run in turn, so no other test's allocations share the counters.
#[test]
fn headers_claiming_huge_counts_are_errors_within_the_memory_limit() {
    let _ = mask_importer();
    let mut report = Vec::new();
    for (name, input, read) in cases() {
        assert!(
            input.len() <= 1200,
            "{name}: input of {} bytes",
            input.len()
        );
        let (error, peak) = peak_of(|| match read(&input) {
            Some(e) => Err(e),
            None => Ok(()),
        });
        let error = error
            .unwrap_or_else(|| panic!("{name}: a {}-byte input read without error", input.len()));
        let limit = if name.contains("streamed") {
            PEAK_LIMIT
        } else {
            SIZED_LIMIT
        };
        assert!(
            peak <= limit,
            "{name}: peak heap {peak} bytes for a {}-byte input ({error})",
            input.len()
        );
        report.push(format!(
            "{name:32} {:5} bytes in, peak {peak:>9} B: {error}",
            input.len()
        ));
    }
    println!("{}", report.join("\n"));
}
