//! PLY reading and writing: the real ScanNet cloud (checked against an independent numpy
//! parse), round trips in all three encodings, the type and layout variants other tools write,
//! and bad input (truncations at many cut points, random corruption) that must give errors
//! naming the file, never a panic.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use common::ply::{build, ElementSpec, Val, FORMATS};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tourlabel::io::ply::{
    read_ply, read_ply_format, read_ply_path, write_ply, write_ply_path, write_ply_path_as,
    PlyError, PlyFormat,
};
use tourlabel::scene::PointCloud;

const SCANNET: &str = "data/scannet-scene0000_00/scene0000_00_nyu40.ply";
const ALL_FORMATS: [PlyFormat; 3] = [
    PlyFormat::Ascii,
    PlyFormat::BinaryLittleEndian,
    PlyFormat::BinaryBigEndian,
];

fn scannet() -> PointCloud {
    read_ply_path(&common::shared(SCANNET)).expect("ScanNet cloud loads")
}

/// Byte offset just past `end_header\n`.
fn header_len(bytes: &[u8]) -> usize {
    let tag = b"end_header\n";
    bytes
        .windows(tag.len())
        .position(|w| w == tag)
        .expect("end_header")
        + tag.len()
}

#[test]
fn scannet_cloud_has_its_known_size_and_label_counts() {
    let cloud = scannet();
    assert_eq!(cloud.len(), 81_369);
    assert_eq!(cloud.colors.len(), 81_369);
    let hist = cloud.label_histogram();
    assert_eq!(hist.get(&0), Some(&4_357));
    assert_eq!(hist.get(&1), Some(&13_899));
    assert_eq!(hist.get(&2), Some(&10_234));
    assert_eq!(hist.get(&4), Some(&2_954));
    assert_eq!(hist.get(&40), Some(&7_330));
    assert_eq!(hist.values().sum::<usize>(), 81_369);
    assert!(hist.keys().all(|&l| l <= 40), "NYU40 ids only: {hist:?}");
    assert_eq!(
        read_ply_format(&common::shared(SCANNET)).unwrap(),
        PlyFormat::BinaryLittleEndian
    );
}

/// numpy parses the same file from its header on its own; histogram and sample points agree.
#[test]
fn scannet_cloud_matches_an_independent_numpy_parse() {
    let script = r#"
import sys, json, numpy as np
path = sys.argv[1]
data = open(path, 'rb').read()
end = data.index(b'end_header\n') + len(b'end_header\n')
types = {'float': '<f4', 'uchar': 'u1', 'uint': '<u4', 'int': '<i4', 'double': '<f8'}
fields = []
for line in data[:end].decode().splitlines():
    w = line.split()
    if w and w[0] == 'property':
        fields.append((w[2], types[w[1]]))
arr = np.frombuffer(data, dtype=np.dtype(fields), offset=end)
vals, counts = np.unique(arr['label'], return_counts=True)
idx = [0, 1, 1000, 40000, len(arr) - 1]
print(json.dumps({
  'n': int(len(arr)),
  'hist': {str(int(v)): int(c) for v, c in zip(vals, counts)},
  'xyz': [[int(np.float32(arr[c][i]).view(np.uint32)) for c in 'xyz'] for i in idx],
  'rgb': [[int(arr[c][i]) for c in ('red', 'green', 'blue')] for i in idx],
  'idx': idx,
}))
"#;
    let path = common::shared(SCANNET);
    let out = Command::new(common::python())
        .arg("-c")
        .arg(script)
        .arg(&path)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let cloud = scannet();
    assert_eq!(v["n"].as_u64().unwrap() as usize, cloud.len());
    let numpy_hist: BTreeMap<u32, usize> = v["hist"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, c)| (k.parse().unwrap(), c.as_u64().unwrap() as usize))
        .collect();
    assert_eq!(cloud.label_histogram(), numpy_hist);
    for (j, i) in v["idx"].as_array().unwrap().iter().enumerate() {
        let i = i.as_u64().unwrap() as usize;
        for k in 0..3 {
            let bits = v["xyz"][j][k].as_u64().unwrap();
            assert_eq!(cloud.positions[i][k].to_bits() as u64, bits, "xyz {i}");
            assert_eq!(
                cloud.colors[i][k] as u64,
                v["rgb"][j][k].as_u64().unwrap(),
                "rgb {i}"
            );
        }
    }
}

#[test]
fn scannet_round_trips_exactly_through_every_format() {
    let cloud = scannet();
    let dir = tempfile::tempdir().unwrap();
    for format in ALL_FORMATS {
        let p = dir.path().join(format!("{format:?}.ply"));
        write_ply_path_as(&p, &cloud, format).unwrap();
        assert_eq!(read_ply_format(&p).unwrap(), format);
        let back = read_ply_path(&p).unwrap();
        assert_eq!(back, cloud, "{format:?}");
    }
    // The default writer is binary little-endian and byte-identical to the original layout.
    let p = dir.path().join("default.ply");
    write_ply_path(&p, &cloud).unwrap();
    let ours = std::fs::read(&p).unwrap();
    let theirs = std::fs::read(common::shared(SCANNET)).unwrap();
    assert_eq!(ours[header_len(&ours)..], theirs[header_len(&theirs)..]);
}

#[test]
fn awkward_floats_round_trip_exactly() {
    let mut cloud = PointCloud::with_capacity(6);
    cloud.positions = vec![
        [0.1, -0.0, 1e-45],
        [f32::MAX, f32::MIN, f32::EPSILON],
        [f32::INFINITY, f32::NEG_INFINITY, 123456.79],
        [1.0 / 3.0, 2.0f32.sqrt(), -7.5e-20],
        [3.402_823_5e38, f32::MIN_POSITIVE, 16_777_215.0],
        [0.0, 0.0, 0.0],
    ];
    cloud.colors = vec![
        [0, 0, 0],
        [255, 255, 255],
        [1, 2, 3],
        [9, 99, 199],
        [7, 7, 7],
        [0, 1, 0],
    ];
    for labels in [None, Some(vec![0, 1, 2, 3, 4_000_000_000, u32::MAX])] {
        cloud.labels = labels;
        for format in ALL_FORMATS {
            let mut bytes = Vec::new();
            write_ply(&mut bytes, &cloud, format).unwrap();
            let back = read_ply(bytes.as_slice(), Path::new("mem.ply")).unwrap();
            let bits = |c: &PointCloud| -> Vec<u32> {
                c.positions.iter().flatten().map(|f| f.to_bits()).collect()
            };
            assert_eq!(bits(&back), bits(&cloud), "{format:?}");
            assert_eq!(back.colors, cloud.colors);
            assert_eq!(back.labels, cloud.labels);
        }
    }
}

#[test]
fn double_positions_and_float_colours_are_converted() {
    let rows = vec![
        vec![
            Val::F(1.25),
            Val::F(-2.5e-3),
            Val::F(1e10),
            Val::F(0.0),
            Val::F(0.5),
            Val::F(1.0),
        ],
        vec![
            Val::F(0.1),
            Val::F(0.2),
            Val::F(0.3),
            Val::F(-0.5),
            Val::F(2.0),
            Val::F(0.999),
        ],
    ];
    for format in FORMATS {
        let el = ElementSpec::new(
            "vertex",
            &[
                "double x",
                "float64 y",
                "double z",
                "float red",
                "float32 green",
                "double blue",
            ],
            rows.clone(),
        );
        let bytes = build(format, &[el], &[], "\n");
        let cloud = read_ply(bytes.as_slice(), Path::new("d.ply")).unwrap();
        let want = [[1.25, -2.5e-3, 1e10], [0.1, 0.2, 0.3]].map(|p: [f64; 3]| p.map(|v| v as f32));
        assert_eq!(cloud.positions, want.to_vec());
        // 0..1 scaled to 0..255, rounded, clamped.
        assert_eq!(cloud.colors, vec![[0, 128, 255], [0, 255, 255]], "{format}");
        assert!(cloud.labels.is_none());
    }
}

#[test]
fn colour_aliases_and_missing_colours() {
    for (names, expect) in [
        (["uchar r", "uchar g", "uchar b"], [10u8, 20, 30]),
        (
            [
                "uchar diffuse_red",
                "uchar diffuse_green",
                "uchar diffuse_blue",
            ],
            [10, 20, 30],
        ),
        (["ushort red", "ushort green", "ushort blue"], [0, 0, 0]),
    ] {
        let decl = [
            "float x", "float y", "float z", names[0], names[1], names[2],
        ];
        let el = ElementSpec::new(
            "vertex",
            &decl,
            vec![vec![
                Val::F(1.0),
                Val::F(2.0),
                Val::F(3.0),
                Val::I(10),
                Val::I(20),
                Val::I(30),
            ]],
        );
        let cloud = read_ply(
            build("binary_big_endian", &[el], &[], "\n").as_slice(),
            Path::new("c.ply"),
        )
        .unwrap();
        assert_eq!(cloud.colors, vec![expect], "{names:?}");
    }
    // 16-bit colours are scaled, not clamped.
    let el = ElementSpec::new(
        "vertex",
        &[
            "float x",
            "float y",
            "float z",
            "ushort red",
            "ushort green",
            "ushort blue",
        ],
        vec![vec![
            Val::F(1.0),
            Val::F(2.0),
            Val::F(3.0),
            Val::I(65535),
            Val::I(257 * 100),
            Val::I(0),
        ]],
    );
    let cloud = read_ply(
        build("ascii", &[el], &[], "\n").as_slice(),
        Path::new("c.ply"),
    )
    .unwrap();
    assert_eq!(cloud.colors, vec![[255, 100, 0]]);
    // No colour at all: the documented default grey.
    let el = ElementSpec::new(
        "vertex",
        &["float x", "float y", "float z"],
        vec![vec![Val::F(1.0), Val::F(2.0), Val::F(3.0)]],
    );
    let cloud = read_ply(
        build("ascii", &[el], &[], "\n").as_slice(),
        Path::new("c.ply"),
    )
    .unwrap();
    assert_eq!(cloud.colors, vec![tourlabel::io::ply::DEFAULT_COLOR]);
}

#[test]
fn labels_of_every_integer_type_are_read() {
    let types = [
        ("char", 127i64),
        ("int8", 100),
        ("uchar", 255),
        ("uint8", 200),
        ("short", 32767),
        ("int16", 1234),
        ("ushort", 65535),
        ("uint16", 40000),
        ("int", 2_147_483_647),
        ("int32", 7),
        ("uint", 4_294_967_295),
        ("uint32", 4_000_000_000),
    ];
    for format in FORMATS {
        for (ty, max) in types {
            let decl = ["float x", "float y", "float z", &format!("{ty} label")];
            let rows = [0, 1, max]
                .iter()
                .map(|&l| vec![Val::F(0.5), Val::F(1.5), Val::F(2.5), Val::I(l)])
                .collect();
            let bytes = build(
                format,
                &[ElementSpec::new("vertex", &decl, rows)],
                &[],
                "\n",
            );
            let cloud = read_ply(bytes.as_slice(), Path::new("l.ply"))
                .unwrap_or_else(|e| panic!("{format} {ty}: {e}"));
            assert_eq!(cloud.labels, Some(vec![0, 1, max as u32]), "{format} {ty}");
        }
        // Aliases: `class` when no `label` exists.
        let decl = [
            "float x",
            "float y",
            "float z",
            "float class_score",
            "ushort class",
        ];
        let rows = vec![vec![
            Val::F(0.0),
            Val::F(0.0),
            Val::F(0.0),
            Val::F(0.9),
            Val::I(9),
        ]];
        let bytes = build(
            format,
            &[ElementSpec::new("vertex", &decl, rows)],
            &[],
            "\n",
        );
        assert_eq!(
            read_ply(bytes.as_slice(), Path::new("l.ply"))
                .unwrap()
                .labels,
            Some(vec![9])
        );
        // Negative labels are an error naming the vertex.
        let decl = ["float x", "float y", "float z", "short label"];
        let rows = [3, -1]
            .iter()
            .map(|&l| vec![Val::F(0.0), Val::F(0.0), Val::F(0.0), Val::I(l)])
            .collect();
        let bytes = build(
            format,
            &[ElementSpec::new("vertex", &decl, rows)],
            &[],
            "\n",
        );
        let err = read_ply(bytes.as_slice(), Path::new("neg.ply"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("neg.ply") && err.contains("vertex 1") && err.contains("-1"),
            "{format}: {err}"
        );
        // A float-typed `label` is refused rather than guessed.
        let decl = ["float x", "float y", "float z", "float label"];
        let rows = vec![vec![Val::F(0.0), Val::F(0.0), Val::F(0.0), Val::F(1.0)]];
        let bytes = build(
            format,
            &[ElementSpec::new("vertex", &decl, rows)],
            &[],
            "\n",
        );
        let err = read_ply(bytes.as_slice(), Path::new("fl.ply"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("fl.ply") && err.contains("label"), "{err}");
    }
}

/// Extra vertex properties (scalars and lists), an element before the vertices with list
/// properties, and a face element after them.
fn mesh_like_file(format: &str, line_end: &str) -> Vec<u8> {
    let camera = ElementSpec::new(
        "camera",
        &["float view_px", "list uchar float calib", "int id"],
        vec![
            vec![Val::F(1.0), Val::List(vec![1.0, 2.0, 3.0]), Val::I(5)],
            vec![Val::F(2.0), Val::List(vec![]), Val::I(6)],
        ],
    );
    let vertex = ElementSpec::new(
        "vertex",
        &[
            "double nx",
            "float x",
            "float y",
            "float z",
            "list uint8 int32 neighbours",
            "uchar alpha",
            "uchar red",
            "uchar green",
            "uchar blue",
            "float quality",
            "uint label",
            "short ny",
        ],
        (0..4)
            .map(|i| {
                let f = i as f64;
                vec![
                    Val::F(-f),
                    Val::F(f + 0.5),
                    Val::F(f * 2.0),
                    Val::F(-f * 0.25),
                    Val::List((0..i).map(|k| k as f64).collect()),
                    Val::I(255),
                    Val::I(10 * i),
                    Val::I(10 * i + 1),
                    Val::I(10 * i + 2),
                    Val::F(0.75),
                    Val::I(i + 100),
                    Val::I(-3),
                ]
            })
            .collect(),
    );
    let face = ElementSpec::new(
        "face",
        &["list uchar int vertex_indices", "uchar red"],
        vec![
            vec![Val::List(vec![0.0, 1.0, 2.0]), Val::I(9)],
            vec![Val::List(vec![1.0, 2.0, 3.0]), Val::I(8)],
        ],
    );
    build(
        format,
        &[camera, vertex, face],
        &["comment made by a test", "obj_info nothing"],
        line_end,
    )
}

#[test]
fn extra_properties_and_other_elements_are_skipped() {
    for format in FORMATS {
        for line_end in ["\n", "\r\n"] {
            let bytes = mesh_like_file(format, line_end);
            let cloud = read_ply(bytes.as_slice(), Path::new("mesh.ply"))
                .unwrap_or_else(|e| panic!("{format} {line_end:?}: {e}"));
            let want_pos: Vec<[f32; 3]> = (0..4)
                .map(|i| [i as f32 + 0.5, i as f32 * 2.0, -(i as f32) * 0.25])
                .collect();
            assert_eq!(cloud.positions, want_pos, "{format}");
            let want_rgb: Vec<[u8; 3]> =
                (0..4u8).map(|i| [10 * i, 10 * i + 1, 10 * i + 2]).collect();
            assert_eq!(cloud.colors, want_rgb);
            assert_eq!(cloud.labels, Some(vec![100, 101, 102, 103]));
        }
    }
}

#[test]
fn header_problems_are_named_with_their_line() {
    let cases: [(&[u8], &str); 6] = [
        (b"PLY\nformat ascii 1.0\nend_header\n", "not a PLY file"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n", "`z`"),
        (b"ply\nformat ascii 1.0\nelement vertex 1\nproperty half x\nend_header\n", "line 4"),
        (b"ply\nformat utf8 1.0\nend_header\n", "line 2"),
        (b"ply\nformat ascii 1.0\nelement vertex lots\nend_header\n", "line 3"),
        (b"ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no `vertex` element"),
    ];
    for (bytes, needle) in cases {
        let err = read_ply(bytes, Path::new("hdr.ply"))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("hdr.ply") && err.contains(needle),
            "{err:?} should contain {needle:?}"
        );
    }
}

#[test]
fn bad_ascii_tokens_name_line_and_vertex() {
    let text =
        b"ply\nformat ascii 1.0\ncomment c\nelement vertex 3\nproperty float x\nproperty float y\n\
property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n\
0 0 0 1 2 3\n1 1 1 4 5 6\n2 two 2 7 8 9\n";
    let err = read_ply(&text[..], Path::new("a.ply")).unwrap_err();
    match &err {
        PlyError::AsciiValue { line, vertex, .. } => assert_eq!((*line, *vertex), (14, 2), "{err}"),
        other => panic!("wrong error {other}"),
    }
    assert!(err.to_string().contains("\"two\""), "{err}");
    let text = b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n\
property float z\nproperty uchar red\nend_header\n0 0 0 256\n";
    let err = read_ply(&text[..], Path::new("a.ply"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 9") && err.contains("256"), "{err}");
}

#[test]
fn absurd_vertex_counts_fail_fast_without_allocating() {
    let text = b"ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\n\
property float x\nproperty float y\nproperty float z\nend_header\n0123456789ab";
    let err = read_ply(&text[..], Path::new("huge.ply")).unwrap_err();
    assert!(matches!(err, PlyError::Truncated { at: 1, .. }), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.ply");
    std::fs::write(&p, text).unwrap();
    let err = read_ply_path(&p).unwrap_err();
    assert!(matches!(err, PlyError::TooManyVertices { .. }), "{err}");
    assert!(err.to_string().contains("huge.ply"));
    // A count that fits the file's size but not its content is a truncation.
    let text = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\n\
property float x\nproperty float y\nproperty float z\nend_header\n0123456789ab01234";
    std::fs::write(&p, text).unwrap();
    let err = read_ply_path(&p).unwrap_err();
    assert!(
        matches!(
            err,
            PlyError::Truncated {
                expected: 3,
                at: 1,
                ..
            }
        ),
        "{err}"
    );
}

/// Assert `result` is an error naming `name`.
fn assert_err_names(result: Result<PointCloud, PlyError>, name: &str, what: &str) -> PlyError {
    match result {
        Ok(c) => panic!("{what}: read {} points from a damaged file", c.len()),
        Err(e) => {
            assert!(
                e.to_string().contains(name),
                "{what}: error does not name the file: {e}"
            );
            e
        }
    }
}

#[test]
fn truncated_scannet_copies_fail_with_the_vertex_where_they_end() {
    let bytes = std::fs::read(common::shared(SCANNET)).unwrap();
    let head = header_len(&bytes);
    let name = "scene0000_00_nyu40.ply";
    // Every byte of the header.
    for cut in 0..=head {
        assert_err_names(
            read_ply(&bytes[..cut], Path::new(name)),
            name,
            &format!("cut {cut}"),
        );
    }
    // A stride through the body, from a reader and from a file (whose size is known).
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join(name);
    for (i, cut) in (head + 1..bytes.len())
        .step_by(4_999)
        .chain([bytes.len() - 1])
        .enumerate()
    {
        let at = ((cut - head) / 19) as u64;
        let err = assert_err_names(
            read_ply(&bytes[..cut], Path::new(name)),
            name,
            &format!("cut {cut}"),
        );
        assert!(
            matches!(err, PlyError::Truncated { expected: 81_369, at: a, .. } if a == at),
            "{err}"
        );
        if i % 8 == 0 {
            std::fs::write(&file, &bytes[..cut]).unwrap();
            let err = assert_err_names(read_ply_path(&file), name, &format!("file cut {cut}"));
            assert!(
                matches!(err, PlyError::Truncated { at: a, .. } if a == at),
                "{err}"
            );
        }
    }
}

#[test]
fn truncated_small_files_fail_at_every_cut_point() {
    for format in FORMATS {
        for line_end in ["\n", "\r\n"] {
            let bytes = mesh_like_file(format, line_end);
            // Everything from here on belongs to the face element, which is never read.
            let vertex_end = if format == "ascii" {
                let face_rows = 2;
                let mut pos = bytes.len();
                for _ in 0..face_rows {
                    pos = bytes[..pos - 1].iter().rposition(|&b| b == b'\n').unwrap() + 1;
                }
                pos
            } else {
                bytes.len() - 2 * (1 + 3 * 4 + 1)
            };
            for cut in 0..vertex_end {
                let prefix = &bytes[..cut];
                // An ascii cut inside the final token of the last vertex still reads as a
                // (shorter) number when it ends the file: nothing can tell it from a real file.
                if format == "ascii" {
                    let last_line_start = bytes[..vertex_end - 1]
                        .iter()
                        .rposition(|&b| b == b'\n')
                        .unwrap()
                        + 1;
                    let last_token = bytes[..vertex_end]
                        .trim_ascii_end()
                        .iter()
                        .rposition(|&b| b == b' ')
                        .unwrap()
                        + 1;
                    if cut > last_token.max(last_line_start) {
                        let _ = read_ply(prefix, Path::new("small.ply"));
                        continue;
                    }
                }
                assert_err_names(
                    read_ply(prefix, Path::new("small.ply")),
                    "small.ply",
                    &format!("{format} cut {cut}"),
                );
            }
            for cut in vertex_end..=bytes.len() {
                assert!(
                    read_ply(&bytes[..cut], Path::new("small.ply")).is_ok(),
                    "{format} cut {cut}"
                );
            }
        }
    }
}

#[test]
fn random_corruption_never_panics() {
    let mut rng = ChaCha8Rng::seed_from_u64(20_261_214);
    let scannet_bytes = std::fs::read(common::shared(SCANNET)).unwrap();
    let scannet_head = &scannet_bytes[..header_len(&scannet_bytes) + 19 * 64];
    let mut seeds: Vec<Vec<u8>> = FORMATS.iter().map(|f| mesh_like_file(f, "\n")).collect();
    seeds.push(scannet_head.to_vec());
    let mut outcomes = [0usize; 2];
    for round in 0..3_000 {
        let mut bytes = seeds[round % seeds.len()].clone();
        let edits = rng.random_range(1..6);
        for _ in 0..edits {
            let pos = rng.random_range(0..bytes.len());
            match rng.random_range(0..4) {
                0 => bytes[pos] = rng.random(),
                1 => bytes[pos] = b"0123456789 \n-.e"[rng.random_range(0..15)],
                2 => {
                    bytes.remove(pos);
                }
                _ => bytes.insert(pos, rng.random()),
            }
        }
        match read_ply(bytes.as_slice(), Path::new("fuzz.ply")) {
            Ok(cloud) => {
                outcomes[0] += 1;
                assert_eq!(cloud.positions.len(), cloud.colors.len());
            }
            Err(e) => {
                outcomes[1] += 1;
                assert!(e.to_string().contains("fuzz.ply"), "{e}");
            }
        }
    }
    // Both outcomes happen: the loop really exercises the error paths and the decoders.
    assert!(outcomes[0] > 0 && outcomes[1] > 0, "{outcomes:?}");
}

proptest::proptest! {
    #[test]
    fn arbitrary_bodies_never_panic(
        format in 0usize..3,
        count in 0u64..2_000_000,
        body in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..400),
    ) {
        let mut bytes = format!(
            "ply\nformat {} 1.0\nelement vertex {count}\nproperty float x\nproperty double y\n\
             property float z\nproperty list uchar int idx\nproperty short label\nend_header\n",
            FORMATS[format]
        )
        .into_bytes();
        bytes.extend_from_slice(&body);
        if let Err(e) = read_ply(bytes.as_slice(), Path::new("prop.ply")) {
            proptest::prop_assert!(e.to_string().contains("prop.ply"));
        }
    }
}

#[test]
fn fixed_size_elements_before_the_vertices_are_skipped() {
    for format in FORMATS {
        let pre = ElementSpec::new(
            "material",
            &["uchar ambient_red", "double shininess", "int id"],
            (0..3)
                .map(|i| vec![Val::I(i), Val::F(0.5), Val::I(-i)])
                .collect(),
        );
        let vertex = ElementSpec::new(
            "vertex",
            &[
                "float x",
                "float nx",
                "float y",
                "float z",
                "uchar red",
                "uchar green",
                "uchar blue",
                "uchar alpha",
                "int8 label",
            ],
            (0..5)
                .map(|i| {
                    let f = i as f64;
                    vec![
                        Val::F(f),
                        Val::F(9.0),
                        Val::F(-f),
                        Val::F(f * 0.5),
                        Val::I(i),
                        Val::I(2 * i),
                        Val::I(3 * i),
                        Val::I(1),
                        Val::I(i + 1),
                    ]
                })
                .collect(),
        );
        let bytes = build(format, &[pre, vertex], &[], "\n");
        let cloud = read_ply(bytes.as_slice(), Path::new("pre.ply")).unwrap();
        let want: Vec<[f32; 3]> = (0..5)
            .map(|i| [i as f32, -(i as f32), i as f32 * 0.5])
            .collect();
        assert_eq!(cloud.positions, want, "{format}");
        assert_eq!(
            cloud.colors,
            (0..5u8).map(|i| [i, 2 * i, 3 * i]).collect::<Vec<_>>()
        );
        assert_eq!(cloud.labels, Some(vec![1, 2, 3, 4, 5]));
        // Cut inside the material element: the error names it.
        let head = header_len(&bytes);
        if format != "ascii" {
            let err = read_ply(&bytes[..head + 20], Path::new("pre.ply")).unwrap_err();
            assert!(
                matches!(&err, PlyError::TruncatedElement { element, at: 1, .. } if element == "material"),
                "{err}"
            );
        }
    }
}

#[test]
fn convert_switches_encoding_and_keeps_the_points() {
    let dir = tempfile::tempdir().unwrap();
    let ascii = dir.path().join("scene.ascii.ply");
    let n =
        tourlabel::io::ply::convert_ply_path(&common::shared(SCANNET), &ascii, PlyFormat::Ascii)
            .unwrap();
    assert_eq!(n, 81_369);
    assert_eq!(read_ply_format(&ascii).unwrap(), PlyFormat::Ascii);
    let back = dir.path().join("scene.bin.ply");
    tourlabel::io::ply::convert_ply_path(&ascii, &back, PlyFormat::BinaryLittleEndian).unwrap();
    // Same vertex bytes as the original binary file (only the header comment differs).
    let ours = std::fs::read(&back).unwrap();
    let theirs = std::fs::read(common::shared(SCANNET)).unwrap();
    assert_eq!(ours[header_len(&ours)..], theirs[header_len(&theirs)..]);
    assert_eq!(read_ply_path(&back).unwrap(), scannet());
    // A missing input names the file.
    let missing = dir.path().join("nope.ply");
    let err = tourlabel::io::ply::convert_ply_path(&missing, &back, PlyFormat::Ascii).unwrap_err();
    assert!(err.to_string().contains("nope.ply"), "{err}");
}
