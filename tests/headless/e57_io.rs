//! E57: a file of two scans (posed, survey-scale) written by the `e57` crate's writer read back
//! merged with the scan index per point, labels exported beside it as LAS (scan index as
//! point_source_id, checked with laspy too), refused targets, and truncated files.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::Path;
use std::process::Command;

use e57::{
    E57Writer, Quaternion, Record, RecordDataType, RecordName, RecordValue, Transform, Translation,
};
use tourlabel::io::cloud::{read_cloud_path, write_cloud_path, write_labels_into, WriteOptions};
use tourlabel::io::e57::read_e57_path;
use tourlabel::progress::Progress;

const H: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// (translation, quaternion w x y z) of the two scans: the second turned 90 degrees about z.
const POSES: [([f64; 3], [f64; 4]); 2] = [
    ([500_000.0, 4_000_000.0, 100.0], [1.0, 0.0, 0.0, 0.0]),
    ([500_010.0, 4_000_005.0, 100.5], [H, 0.0, 0.0, H]),
];

/// Scan-local points, colours and intensity of scan `s`.
fn scan_points(s: usize, n: usize) -> Vec<([f64; 3], [u8; 3], f32)> {
    (0..n)
        .map(|i| {
            let t = i as f64;
            (
                [
                    t * 0.013 % 7.0,
                    (t * 0.031) % 5.0,
                    (t * 0.007) % 3.0 + s as f64,
                ],
                [
                    (i * 7 % 256) as u8,
                    (i * 13 % 256) as u8,
                    (s * 100 + i % 100) as u8,
                ],
                (i % 11) as f32 / 10.0,
            )
        })
        .collect()
}

/// World position of a scan-local point: rotation (unit quaternion) then translation.
fn world(s: usize, p: [f64; 3]) -> [f64; 3] {
    let (t, [w, x, y, z]) = POSES[s];
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    [0, 1, 2].map(|k| r[k][0] * p[0] + r[k][1] * p[1] + r[k][2] * p[2] + t[k])
}

fn write_two_scans(path: &Path, n: [usize; 2]) {
    let mut w = E57Writer::from_file(path, "tourlabel-test-file").unwrap();
    let rec = |name, data_type| Record { name, data_type };
    let double = RecordDataType::Double {
        min: None,
        max: None,
    };
    let byte = RecordDataType::Integer { min: 0, max: 255 };
    for s in 0..2 {
        let prototype = vec![
            rec(RecordName::CartesianX, double.clone()),
            rec(RecordName::CartesianY, double.clone()),
            rec(RecordName::CartesianZ, double.clone()),
            rec(RecordName::ColorRed, byte.clone()),
            rec(RecordName::ColorGreen, byte.clone()),
            rec(RecordName::ColorBlue, byte.clone()),
            rec(
                RecordName::Intensity,
                RecordDataType::Single {
                    min: Some(0.0),
                    max: Some(1.0),
                },
            ),
        ];
        let mut pc = w.add_pointcloud(&format!("scan-{s}"), prototype).unwrap();
        let (t, q) = POSES[s];
        pc.set_transform(Some(Transform {
            rotation: Quaternion {
                w: q[0],
                x: q[1],
                y: q[2],
                z: q[3],
            },
            translation: Translation {
                x: t[0],
                y: t[1],
                z: t[2],
            },
        }));
        for (p, c, i) in scan_points(s, n[s]) {
            pc.add_point(vec![
                RecordValue::Double(p[0]),
                RecordValue::Double(p[1]),
                RecordValue::Double(p[2]),
                RecordValue::Integer(i64::from(c[0])),
                RecordValue::Integer(i64::from(c[1])),
                RecordValue::Integer(i64::from(c[2])),
                RecordValue::Single(i),
            ])
            .unwrap();
        }
        pc.finalize().unwrap();
    }
    w.finalize().unwrap();
}

#[test]
fn two_scans_merge_with_their_scan_index_and_poses() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.e57");
    write_two_scans(&path, [1200, 800]);
    let e = read_e57_path(&path, &Progress::new()).unwrap();
    assert_eq!((e.scans, e.cloud.len(), e.skipped), (2, 2000, 0));
    let mut i = 0;
    for s in 0..2 {
        for (p, c, inten) in scan_points(s, [1200, 800][s]) {
            let want = world(s, p);
            let got = e.cloud.positions[i];
            for k in 0..3 {
                let err = (e.origin[k] + f64::from(got[k]) - want[k]).abs();
                assert!(err < 1e-4, "point {i} axis {k}: off by {err} m");
            }
            assert_eq!(e.cloud.colors[i], c, "point {i}");
            assert_eq!(e.scan_index[i], s as u32);
            let ei = e.intensity.as_ref().unwrap()[i];
            assert!(
                (ei - inten).abs() < 1e-6,
                "point {i}: intensity {ei} vs {inten}"
            );
            i += 1;
        }
    }
    let opened = read_cloud_path(&path, &Progress::new()).unwrap();
    assert!(opened.detail.contains("2 scans"), "{}", opened.detail);
    assert_eq!(opened.scan_index.as_deref(), Some(&e.scan_index[..]));
}

#[test]
fn labels_export_beside_as_las_and_other_targets_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("scans.e57");
    write_two_scans(&path, [300, 200]);
    let labels: Vec<u32> = (0..500).map(|i| i % 13).collect();
    let out = dir.path().join("scans-labels.las");
    write_labels_into(&path, &out, &labels, &Progress::new()).unwrap();
    let mut reader = las::Reader::from_path(&out).unwrap();
    let pd = reader.read_all().unwrap();
    let classes: Vec<u32> = pd.classification().map(u32::from).collect();
    assert_eq!(classes, labels);
    let sources: Vec<u16> = pd.point_source_id().collect();
    assert!(sources[..300].iter().all(|&s| s == 0) && sources[300..].iter().all(|&s| s == 1));
    // laspy reads the same positions, to the millimetre
    let dump = dir.path().join("scans.ref");
    let status = Command::new(common::python())
        .arg(common::root().join("tests/cloud_formats_check.py"))
        .args([
            std::ffi::OsStr::new("las-dump"),
            out.as_os_str(),
            dump.as_os_str(),
        ])
        .status()
        .unwrap();
    assert!(status.success());
    let b = std::fs::read(&dump).unwrap();
    let f64_at = |i: usize| f64::from_le_bytes(b[8 + i * 8..16 + i * 8].try_into().unwrap());
    let mut i = 0;
    for s in 0..2 {
        for (p, _, _) in scan_points(s, [300, 200][s]) {
            let want = world(s, p);
            for (k, w) in want.iter().enumerate() {
                let got = f64_at(k * 500 + i);
                assert!((got - w).abs() <= 5e-4, "point {i}: {got} vs {w}");
            }
            i += 1;
        }
    }
    for bad in ["scans.pcd", "scans2.e57"] {
        let e = write_labels_into(&path, &dir.path().join(bad), &labels, &Progress::new())
            .unwrap_err()
            .to_string();
        assert!(e.contains("no standard label field"), "{bad}: {e}");
    }
    let cloud = read_cloud_path(&path, &Progress::new()).unwrap();
    let e = write_cloud_path(
        &dir.path().join("x.e57"),
        &cloud.cloud,
        cloud.origin,
        None,
        WriteOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("does not write it"), "{e}");
}

#[test]
fn truncated_e57_files_are_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("src.e57");
    write_two_scans(&src, [150, 100]);
    let bytes = std::fs::read(&src).unwrap();
    let path = dir.path().join("cut.e57");
    let step = (bytes.len() / 60).max(1);
    for cut in (0..bytes.len()).step_by(step).chain([bytes.len() - 1]) {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        match read_cloud_path(&path, &Progress::new()) {
            Ok(c) => panic!(
                "cut at {cut} of {} read as {} points",
                bytes.len(),
                c.cloud.len()
            ),
            Err(e) => assert!(e.to_string().contains("cut.e57"), "cut at {cut}: {e}"),
        }
    }
}
