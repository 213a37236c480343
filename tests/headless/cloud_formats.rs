//! LAS/LAZ and PCD: files written by laspy (+lazrs) and by a numpy PCD writer in all three
//! encodings read point by point against their writers' own reading, labels written back and
//! read by laspy / numpy with every other field kept, PCD files from pcd-rs's writer,
//! millimetres kept at survey coordinates through open, paint, export, and truncated or
//! corrupted files that give an error naming the file, never a panic. The checker is
//! tests/cloud_formats_check.py in the test venv.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;

use pcd_rs::{DataKind, DynRecord, DynWriter, Field, FieldDef, Schema, ValueKind, WriterInit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tourlabel::io::cloud::{read_cloud_path, write_cloud_path, write_labels_into, WriteOptions};
use tourlabel::io::label_meaning::{LabelMapper, LabelMapping};
use tourlabel::io::las::read_las_path;
use tourlabel::io::pcd::{read_pcd_path, PcdEncoding};
use tourlabel::labels::LabelTable;
use tourlabel::progress::Progress;

/// (LAS version, point format, extension): 1.2-1.4, with and without colour and GPS time,
/// legacy and extended formats, LAS and LAZ.
const LAS_CASES: [(&str, u8, &str); 6] = [
    ("1.2", 0, "las"),
    ("1.2", 3, "laz"),
    ("1.3", 1, "las"),
    ("1.4", 6, "laz"),
    ("1.4", 7, "las"),
    ("1.4", 8, "laz"),
];

const PCD_ENCODINGS: [(&str, PcdEncoding); 3] = [
    ("ascii", PcdEncoding::Ascii),
    ("binary", PcdEncoding::Binary),
    ("binary_compressed", PcdEncoding::BinaryCompressed),
];

fn checker(args: &[&dyn AsRef<std::ffi::OsStr>]) -> String {
    let out = Command::new(common::python())
        .arg(common::root().join("tests/cloud_formats_check.py"))
        .args(args.iter().map(|a| a.as_ref()))
        .output()
        .expect("run the Python checker");
    assert!(
        out.status.success(),
        "checker {:?} failed: {}{}",
        args.iter().map(|a| a.as_ref()).collect::<Vec<_>>(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A reference dump of the checker: positions in f64, 16-bit colour, labels.
struct Ref {
    xyz: Vec<[f64; 3]>,
    rgb: Vec<[u16; 3]>,
    labels: Vec<u32>,
}

fn read_ref(path: &Path) -> Ref {
    let b = std::fs::read(path).unwrap();
    let n = u64::from_le_bytes(b[..8].try_into().unwrap()) as usize;
    let mut at = 8;
    let mut col = |size: usize| {
        let s = &b[at..at + n * size];
        at += n * size;
        s.chunks_exact(size).map(<[u8]>::to_vec).collect::<Vec<_>>()
    };
    let f = |v: Vec<Vec<u8>>| -> Vec<f64> {
        v.iter()
            .map(|c| f64::from_le_bytes(c[..].try_into().unwrap()))
            .collect()
    };
    let u = |v: Vec<Vec<u8>>| -> Vec<u16> {
        v.iter()
            .map(|c| u16::from_le_bytes(c[..].try_into().unwrap()))
            .collect()
    };
    let (x, y, z) = (f(col(8)), f(col(8)), f(col(8)));
    let (r, g, bl) = (u(col(2)), u(col(2)), u(col(2)));
    let labels = col(4)
        .iter()
        .map(|c| u32::from_le_bytes(c[..].try_into().unwrap()))
        .collect();
    Ref {
        xyz: (0..n).map(|i| [x[i], y[i], z[i]]).collect(),
        rgb: (0..n).map(|i| [r[i], g[i], bl[i]]).collect(),
        labels,
    }
}

fn write_u32s(path: &Path, v: &[u32]) {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    std::fs::write(path, bytes).unwrap();
}

/// Largest distance between the cloud's absolute positions and the reference's.
fn max_error(cloud: &tourlabel::scene::PointCloud, origin: [f64; 3], r: &Ref) -> f64 {
    assert_eq!(cloud.len(), r.xyz.len());
    cloud
        .positions
        .iter()
        .zip(&r.xyz)
        .flat_map(|(p, q)| (0..3).map(move |k| (origin[k] + f64::from(p[k]) - q[k]).abs()))
        .fold(0.0, f64::max)
}

fn laspy_file(dir: &Path, (version, format, ext): (&str, u8, &str), n: usize) -> (PathBuf, Ref) {
    let path = dir.join(format!("v{version}-f{format}.{ext}"));
    let reference = path.with_extension(format!("{ext}.ref"));
    checker(&[
        &"las-write",
        &path,
        &version,
        &format.to_string(),
        &n.to_string(),
        &u32::from(format).to_string(),
        &reference,
    ]);
    (path, read_ref(&reference))
}

#[test]
fn laspy_las_and_laz_read_point_by_point() {
    let dir = tempfile::tempdir().unwrap();
    for case in LAS_CASES {
        let (path, r) = laspy_file(dir.path(), case, 3000);
        let l = read_las_path(&path, &Progress::new()).unwrap();
        let err = max_error(&l.cloud, l.origin, &r);
        // the file is on a 1 mm grid; f32 offsets from the re-centred origin keep far less
        assert!(err < 1e-4, "{case:?}: positions off by {err} m");
        assert!(
            l.origin[0] > 400_000.0 && l.origin[1] > 3_900_000.0,
            "{:?}",
            l.origin
        );
        assert_eq!(l.cloud.labels.as_ref().unwrap(), &r.labels, "{case:?}");
        if l.summary.has_color {
            let want: Vec<[u8; 3]> = r.rgb.iter().map(|c| c.map(|v| (v >> 8) as u8)).collect();
            assert_eq!(l.cloud.colors, want, "{case:?}");
        }
        assert_eq!(
            l.summary.extra_bytes, 4,
            "{case:?}: the temperature extra bytes"
        );
    }
}

#[test]
fn labels_written_into_las_and_laz_read_back_by_laspy_with_every_field_kept() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (i, case) in LAS_CASES.into_iter().enumerate() {
        let (path, r) = laspy_file(dir.path(), case, 2000);
        let max = if case.1 >= 6 { 255 } else { 31 };
        let classes: Vec<u32> = (0..r.labels.len())
            .map(|_| rng.random_range(0..=max))
            .collect();
        // the same container, and once each way across LAS <-> LAZ
        let ext = match (i, case.2) {
            (1, _) => "las",
            (4, _) => "laz",
            (_, e) => e,
        };
        let out = dir.path().join(format!("painted-{i}.{ext}"));
        let n = write_labels_into(&path, &out, &classes, &Progress::new()).unwrap();
        assert_eq!(n, classes.len());
        let want = dir.path().join(format!("classes-{i}.bin"));
        write_u32s(&want, &classes);
        let said = checker(&[&"las-compare", &path, &out, &want]);
        assert!(said.starts_with("ok"), "{said}");
    }
    // in place: the file is replaced atomically with its labels
    let (path, r) = laspy_file(dir.path(), LAS_CASES[4], 500);
    let classes = vec![5u32; r.labels.len()];
    let copy = dir.path().join("orig-copy.las");
    std::fs::copy(&path, &copy).unwrap();
    write_labels_into(&path, &path, &classes, &Progress::new()).unwrap();
    let want = dir.path().join("classes-inplace.bin");
    write_u32s(&want, &classes);
    checker(&[&"las-compare", &copy, &path, &want]);
}

#[test]
fn refused_exports_leave_the_file_alone() {
    let dir = tempfile::tempdir().unwrap();
    let (path, r) = laspy_file(dir.path(), LAS_CASES[1], 300);
    let before = std::fs::read(&path).unwrap();
    // LAS 1.2 format 3 holds classes 0-31; the ASPRS table's object classes are 64+
    let e = write_labels_into(&path, &path, &vec![64; r.labels.len()], &Progress::new())
        .unwrap_err()
        .to_string();
    assert!(e.contains("v1.2-f3.laz") && e.contains("0-31"), "{e}");
    let e = write_labels_into(&path, &path, &[1, 2, 3], &Progress::new())
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 labels for 300 points"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), before);
}

#[test]
fn survey_coordinates_keep_millimetres_through_open_paint_export() {
    let dir = tempfile::tempdir().unwrap();
    let (path, r) = laspy_file(dir.path(), LAS_CASES[4], 4000);
    let opened = read_cloud_path(&path, &Progress::new()).unwrap();
    // paint: every point gets a final label, then the labels go out through the ASPRS table
    let mut cloud = opened.cloud.clone();
    let painted: Vec<u32> = (0..cloud.len() as u32).map(|i| i % 13).collect();
    cloud.labels = Some(painted.clone());
    let mapper = LabelMapper::new(LabelMapping::Asprs, LabelTable::builtin(), None).unwrap();
    let codes = mapper.from_final(&painted, &path).unwrap();
    for ext in ["las", "laz", "pcd"] {
        let out = dir.path().join(format!("survey-out.{ext}"));
        write_cloud_path(
            &out,
            &cloud,
            opened.origin,
            Some(&codes),
            WriteOptions::default(),
        )
        .unwrap();
        let back = read_cloud_path(&out, &Progress::new()).unwrap();
        let err = max_error(&back.cloud, back.origin, &r);
        assert!(err <= 5e-4, "{ext}: positions off by {err} m");
        let finals = mapper
            .to_final(back.cloud.labels.as_ref().unwrap(), &out)
            .unwrap();
        assert_eq!(finals, painted, "{ext}");
        if ext != "pcd" {
            // and laspy agrees, to the millimetre
            let dump = dir.path().join(format!("survey-{ext}.ref"));
            checker(&[&"las-dump", &out, &dump]);
            let theirs = read_ref(&dump);
            let worst = theirs
                .xyz
                .iter()
                .zip(&r.xyz)
                .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
                .fold(0.0, f64::max);
            assert!(
                worst <= 5e-4,
                "{ext}: laspy reads positions off by {worst} m"
            );
            assert_eq!(theirs.labels, codes, "{ext}");
        }
    }
    // PLY holds f32 positions: a clear refusal, unless the origin may be dropped
    let ply = dir.path().join("survey.ply");
    let e = write_cloud_path(&ply, &cloud, opened.origin, None, WriteOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("survey.ply") && e.contains("f32"), "{e}");
}

#[test]
fn numpy_pcd_in_three_encodings_opens_and_takes_labels_back() {
    let dir = tempfile::tempdir().unwrap();
    for (name, encoding) in PCD_ENCODINGS {
        let path = dir.path().join(format!("sse-{name}.pcd"));
        let reference = dir.path().join(format!("sse-{name}.ref"));
        checker(&[&"pcd-write", &path, &name, &"1500", &"11", &reference]);
        let r = read_ref(&reference);
        let p = read_pcd_path(&path, &Progress::new()).unwrap();
        assert_eq!(p.encoding, encoding);
        assert_eq!(p.origin, [0.0; 3]);
        assert_eq!(
            max_error(&p.cloud, p.origin, &r),
            0.0,
            "{name}: f32 positions exact"
        );
        let want: Vec<[u8; 3]> = r.rgb.iter().map(|c| c.map(|v| v as u8)).collect();
        assert_eq!(p.cloud.colors, want, "{name}");
        assert_eq!(p.cloud.labels.as_ref().unwrap(), &r.labels, "{name}");
        // tourlabel's labels go back into the file: x y z rgb object byte-identical
        let labels: Vec<u32> = (0..r.labels.len() as u32).map(|i| (i * 7) % 13).collect();
        let out = dir.path().join(format!("sse-{name}-back.pcd"));
        write_labels_into(&path, &out, &labels, &Progress::new()).unwrap();
        let want = dir.path().join(format!("labels-{name}.bin"));
        write_u32s(&want, &labels);
        let said = checker(&[&"pcd-compare", &path, &out, &want]);
        assert!(said.starts_with("ok"), "{said}");
    }
}

#[test]
fn pcd_rs_written_files_read_in_three_encodings() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let n = 2000;
    let pts: Vec<([f32; 3], u32, u16)> = (0..n)
        .map(|i| {
            // repeated colours and labels give the LZF encoder back references
            let c = if i % 3 == 0 {
                0x00ff_8000
            } else {
                rng.random_range(0..1 << 24)
            };
            (
                [rng.random(), rng.random(), i as f32 * 0.01],
                c,
                (i / 50) as u16,
            )
        })
        .collect();
    let schema = Schema {
        fields: ["x", "y", "z", "rgb", "intensity", "label"]
            .iter()
            .zip([
                ValueKind::F32,
                ValueKind::F32,
                ValueKind::F32,
                ValueKind::U32,
                ValueKind::F32,
                ValueKind::U16,
            ])
            .map(|(name, kind)| FieldDef {
                name: (*name).into(),
                kind,
                count: 1,
            })
            .collect(),
    };
    for (name, encoding) in PCD_ENCODINGS {
        let path = dir.path().join(format!("pcdrs-{name}.pcd"));
        let kind = match encoding {
            PcdEncoding::Ascii => DataKind::Ascii,
            PcdEncoding::Binary => DataKind::Binary,
            PcdEncoding::BinaryCompressed => DataKind::BinaryCompressed,
        };
        let init = WriterInit {
            width: n as u64,
            height: 1,
            viewpoint: Default::default(),
            data_kind: kind,
            schema: Some(schema.clone()),
            version: None,
        };
        let mut w: DynWriter<_> = init.create(&path).unwrap();
        for (p, c, l) in &pts {
            w.push(&DynRecord(vec![
                Field::F32(vec![p[0]]),
                Field::F32(vec![p[1]]),
                Field::F32(vec![p[2]]),
                Field::U32(vec![*c]),
                Field::F32(vec![0.5]),
                Field::U16(vec![*l]),
            ]))
            .unwrap();
        }
        w.finish().unwrap();
        let got = read_pcd_path(&path, &Progress::new()).unwrap();
        assert_eq!(got.encoding, encoding);
        let want: Vec<[f32; 3]> = pts.iter().map(|p| p.0).collect();
        assert_eq!(got.cloud.positions, want, "{name}");
        let colours: Vec<[u8; 3]> = pts
            .iter()
            .map(|p| [(p.1 >> 16) as u8, (p.1 >> 8) as u8, p.1 as u8])
            .collect();
        assert_eq!(got.cloud.colors, colours, "{name}");
        let labels: Vec<u32> = pts.iter().map(|p| u32::from(p.2)).collect();
        assert_eq!(got.cloud.labels.unwrap(), labels, "{name}");
    }
}

#[test]
fn new_clouds_round_trip_through_every_writer() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 700;
    let cloud = tourlabel::scene::PointCloud {
        positions: (0..n)
            .map(|_| [0, 1, 2].map(|_| (rng.random_range(-3000..3000) as f32) * 0.001))
            .collect(),
        colors: (0..n)
            .map(|_| [rng.random(), rng.random(), rng.random()])
            .collect(),
        labels: Some((0..n as u32).map(|i| i % 13).collect()),
        point_ids: None,
    };
    let labels = cloud.labels.clone().unwrap();
    for (file, pcd) in [
        ("a.las", PcdEncoding::Binary),
        ("a.laz", PcdEncoding::Binary),
        ("a.ply", PcdEncoding::Binary),
        ("ascii.pcd", PcdEncoding::Ascii),
        ("binary.pcd", PcdEncoding::Binary),
        ("compressed.pcd", PcdEncoding::BinaryCompressed),
    ] {
        let out = dir.path().join(file);
        let options = WriteOptions {
            pcd,
            ..WriteOptions::default()
        };
        write_cloud_path(&out, &cloud, [0.0; 3], Some(&labels), options).unwrap();
        let back = read_cloud_path(&out, &Progress::new()).unwrap();
        assert_eq!(back.origin, [0.0; 3], "{file}");
        assert_eq!(back.cloud.colors, cloud.colors, "{file}");
        assert_eq!(back.cloud.labels.as_ref(), Some(&labels), "{file}");
        let worst = back
            .cloud
            .positions
            .iter()
            .zip(&cloud.positions)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] - b[k]).abs()))
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-6, "{file}: {worst}");
    }
}

/// Every cut of `bytes` at `cuts` points and `flips` seeded corruptions: errors name the file,
/// nothing panics (a panic fails the test with the cut that caused it). An ascii PCD cut
/// inside its last line may still hold every point (a shorter last number), so may read.
fn hostile(dir: &Path, name: &str, bytes: &[u8], cuts: usize, flips: usize, header: usize) {
    let ascii = name.contains("ascii");
    let last_line = bytes[..bytes.len() - 1]
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |i| i + 1);
    let path = dir.join(name);
    let step = (bytes.len() / cuts).max(1);
    let mut cut_points: Vec<usize> = (0..bytes.len()).step_by(step).collect();
    cut_points.extend((0..header.min(bytes.len())).step_by(7));
    cut_points.push(bytes.len() - 1);
    for cut in cut_points {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        match read_cloud_path(&path, &Progress::new()) {
            Ok(c) if ascii && cut > last_line && c.cloud.len() == 300 => {}
            Ok(c) => panic!(
                "{name} cut at {cut} of {} read as {} points",
                bytes.len(),
                c.cloud.len()
            ),
            Err(e) => assert!(
                e.to_string().contains(name),
                "{name} cut at {cut}: error does not name the file: {e}"
            ),
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(name.len() as u64);
    for _ in 0..flips {
        let mut b = bytes.to_vec();
        for _ in 0..rng.random_range(1..6) {
            // mostly the header, where a flip changes what the rest means
            let at = if rng.random_bool(0.7) {
                rng.random_range(0..header.min(b.len()))
            } else {
                rng.random_range(0..b.len())
            };
            b[at] = rng.random();
        }
        std::fs::write(&path, &b).unwrap();
        if let Err(e) = read_cloud_path(&path, &Progress::new()) {
            assert!(e.to_string().contains(name), "corrupted {name}: {e}");
        }
    }
}

#[test]
fn truncated_and_corrupted_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    for case in [LAS_CASES[0], LAS_CASES[3], LAS_CASES[4]] {
        let (path, _) = laspy_file(dir.path(), case, 400);
        let bytes = std::fs::read(&path).unwrap();
        let name = format!("bad-{}", path.file_name().unwrap().to_string_lossy());
        hostile(dir.path(), &name, &bytes, 40, 60, 400);
    }
    for (name, _) in PCD_ENCODINGS {
        let path = dir.path().join(format!("src-{name}.pcd"));
        let reference = dir.path().join(format!("src-{name}.ref"));
        checker(&[&"pcd-write", &path, &name, &"300", &"2", &reference]);
        let bytes = std::fs::read(&path).unwrap();
        let header = bytes.windows(5).position(|w| w == b"DATA ").unwrap() + 20;
        hostile(
            dir.path(),
            &format!("bad-{name}.pcd"),
            &bytes,
            40,
            60,
            header,
        );
    }
}

#[test]
fn cancelled_reads_stop_with_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let (path, _) = laspy_file(dir.path(), LAS_CASES[2], 100);
    let p = Progress::new();
    p.cancel();
    let e = read_cloud_path(&path, &p).unwrap_err().to_string();
    assert!(e.contains("cancelled"), "{e}");
}

use common::run_tourlabel as tourlabel;

#[test]
fn cli_info_convert_export_labels_and_eval_take_las_and_pcd() {
    let dir = tempfile::tempdir().unwrap();
    let (las, r) = laspy_file(dir.path(), LAS_CASES[3], 600);
    let (ok, text) = tourlabel(&[&"info", &las]);
    assert!(
        ok && text.contains("LAS 1.4, point format 6 (LAZ)"),
        "{text}"
    );
    assert!(text.contains("origin:"), "{text}");
    // to PCD (f64 positions keep the origin), to PLY only with --drop-origin
    let pcd = dir.path().join("out.pcd");
    let (ok, text) = tourlabel(&[&"convert", &las, &pcd, &"--to", &"pcd-compressed"]);
    assert!(ok, "{text}");
    let back = read_cloud_path(&pcd, &Progress::new()).unwrap();
    assert!(max_error(&back.cloud, back.origin, &r) <= 5e-4);
    let ply = dir.path().join("out.ply");
    let (ok, text) = tourlabel(&[&"convert", &las, &ply]);
    assert!(
        !ok && text.contains("f32") && text.contains("--drop-origin"),
        "{text}"
    );
    let (ok, text) = tourlabel(&[&"convert", &las, &ply, &"--drop-origin"]);
    assert!(ok, "{text}");
    let (ok, text) = tourlabel(&[&"convert", &las, &dir.path().join("model")]);
    assert!(!ok && text.contains("COLMAP model"), "{text}");
    // ASPRS classes 13-20 are not in the ASPRS table: an error naming them, not re-meant
    let (ok, text) = tourlabel(&[&"convert", &las, &pcd, &"--in-mapping", &"asprs"]);
    assert!(!ok && text.contains("not in the ASPRS table"), "{text}");
    // painted labels (a text label file here) go into the LAZ's classification
    let labels_txt = dir.path().join("painted.txt");
    let painted: Vec<u32> = (0..r.labels.len() as u32).map(|i| i % 12).collect();
    let text_labels: String = painted.iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&labels_txt, text_labels).unwrap();
    let out = dir.path().join("painted.laz");
    let (ok, text) = tourlabel(&[&"export-labels", &las, &out, &"--labels", &labels_txt]);
    assert!(ok, "{text}");
    let want = dir.path().join("painted.bin");
    write_u32s(&want, &painted);
    checker(&[&"las-compare", &las, &out, &want]);
    let (ok, text) = tourlabel(&[&"export-labels", &las, &pcd, &"--labels", &labels_txt]);
    assert!(!ok && text.contains("own format"), "{text}");
    // eval reads LAS on both sides; a LAS classification may be ASPRS classes or final ids, so
    // with classes past 1 it asks (an error naming the flag) instead of guessing
    let (ok, text) = tourlabel(&[&"eval", &out, &out]);
    assert!(
        !ok && text.contains("cannot tell") && text.contains("--gt-mapping asprs"),
        "{text}"
    );
    let (ok, text) = tourlabel(&[
        &"eval",
        &out,
        &out,
        &"--gt-mapping",
        &"final",
        &"--pred-mapping",
        &"final",
    ]);
    assert!(ok && text.contains("100.0"), "{text}");
}
