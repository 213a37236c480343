//! The committed seed corpus of every fuzz target, made by tourlabel's own writers (and the
//! project's test data and fixtures), never from ../shared: small valid files, each the exact
//! input its target's body reads (mode byte first where the body reads one).

use std::path::Path;

use tourlabel::io::label_files::{JournalWriter, LabelSidecar};
use tourlabel::labels::LabelTable;
use tourlabel::progress::Progress;
use tourlabel::scene::PointCloud;

use crate::bodies::SUPERPOINTS_KEY;

type Files = Vec<(String, Vec<u8>)>;

fn file(name: &str, bytes: impl Into<Vec<u8>>) -> (String, Vec<u8>) {
    (name.to_string(), bytes.into())
}

fn with_mode(m: u8, bytes: &[u8]) -> Vec<u8> {
    let mut v = vec![m];
    v.extend_from_slice(bytes);
    v
}

/// A small room corner: 96 points on two walls and a floor, coloured, labelled 0-4.
fn cloud() -> PointCloud {
    let mut c = PointCloud::with_capacity(96);
    for i in 0..96u32 {
        let (a, b) = ((i % 8) as f32 * 0.1, (i / 8 % 4) as f32 * 0.1);
        let p = match i / 32 {
            0 => [a, b, 0.0],
            1 => [a, 0.0, b],
            _ => [0.0, a, b],
        };
        c.positions.push(p);
        c.colors.push([(i * 2) as u8, 200 - i as u8, 90]);
    }
    c.labels = Some((0..96).map(|i| i % 5).collect());
    c
}

/// Write with `write` to a temp file named `name` and return the bytes.
fn written(name: &str, write: impl FnOnce(&Path)) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(name);
    write(&path);
    std::fs::read(&path).unwrap()
}

fn png(img: image::DynamicImage, format: image::ImageFormat) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, format).unwrap();
    out.into_inner()
}

fn read(root: &Path, rel: &str) -> Vec<u8> {
    std::fs::read(root.join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The seeds of every target, by target name.
pub fn all(root: &Path) -> Vec<(&'static str, Files)> {
    let table = LabelTable::builtin();
    let cloud = cloud();
    let labels = cloud.labels.clone().unwrap();
    let colmap = |sub: &str, stem: &str| {
        vec![file(
            &format!("colmap-4.2.1-{stem}.{sub}"),
            read(root, &format!("tests/data/colmap-4.2.1/{sub}/{stem}.{sub}")),
        )]
    };
    let grey = image::DynamicImage::ImageLuma8(image::GrayImage::from_fn(8, 6, |x, y| {
        image::Luma([((x + y) % 5) as u8])
    }));
    let rgb = image::DynamicImage::ImageRgb8(image::RgbImage::from_fn(8, 6, |x, y| {
        image::Rgb([x as u8 * 30, y as u8 * 40, 128])
    }));
    let depth = image::DynamicImage::ImageLuma16(image::ImageBuffer::from_fn(8, 6, |x, y| {
        image::Luma([1000 + (x * 37 + y * 11) as u16])
    }));

    let mut out: Vec<(&'static str, Files)> = vec![
        (
            "asprs_table",
            vec![file("asprs.toml", read(root, "assets/asprs.toml"))],
        ),
        (
            "classes_txt",
            vec![
                file(
                    "cloud-names.txt",
                    with_mode(0, b"wall\nfloor\ncabinet\nbed\nchair\nsofa\n"),
                ),
                file(
                    "mask-names.txt",
                    with_mode(1, b"wall\nfloor\n\nchair\ntable\nbed\n"),
                ),
            ],
        ),
        ("clip_bpe", {
            let mut b = read(root, "tests/fixtures/models/clip/vocab.json");
            b.push(0);
            b.extend(read(root, "tests/fixtures/models/clip/merges.txt"));
            vec![file("fixture-vocab-merges", b)]
        }),
        ("colmap_cameras_bin", colmap("bin", "cameras")),
        ("colmap_cameras_txt", colmap("txt", "cameras")),
        ("colmap_database", vec![file("two-images.db", database())]),
        (
            "colmap_help",
            vec![file(
                "colmap-help.txt",
                "COLMAP 3.8 -- Structure-from-Motion and Multi-View Stereo\n\
                 (Commit Unknown on Unknown without CUDA)\n\n\
                 Options can either be specified via command-line or by defining\n\
                   -h [ --help ]\n  --project_path arg\n\
                   --SiftExtraction.max_image_size arg (=3200)\n\
                   --SiftMatching.guided_matching arg (=0)\n\
                   --Mapper.ba_global_max_num_iterations arg (=50)\n",
            )],
        ),
        ("colmap_images_bin", colmap("bin", "images")),
        ("colmap_images_txt", colmap("txt", "images")),
        ("colmap_points3d_bin", colmap("bin", "points3D")),
        ("colmap_points3d_txt", colmap("txt", "points3D")),
        (
            "ct2_model",
            vec![
                file("tiny-v6.bin", ct2_tiny()),
                file(
                    "shape-overflow.bin",
                    read(root, "tests/data/fuzz/ct2_model-shape-overflow.bin"),
                ),
            ],
        ),
        (
            "depth_png",
            vec![file("depth-8x6.png", png(depth, image::ImageFormat::Png))],
        ),
        (
            "e57",
            vec![file("one-scan.e57", written("s.e57", e57_scan))],
        ),
        (
            "embed_vocab",
            vec![file(
                "vocab.txt",
                "[PAD]\n[UNK]\n[CLS]\n[SEP]\n[MASK]\nsomething\nto\nsit\non\nsofa\n##s\nchair\n",
            )],
        ),
        (
            "frame_image",
            vec![
                file("frame.png", png(rgb.clone(), image::ImageFormat::Png)),
                file("frame.jpg", png(rgb, image::ImageFormat::Jpeg)),
            ],
        ),
        (
            "journal",
            vec![file("two-records.journal", with_mode(100, &journal()))],
        ),
        (
            "label_csv",
            vec![
                file(
                    "by-row.csv",
                    with_mode(6, b"point_id,label\n0,1\n1,2\n2,2\n3,0\n4,5\n5,1\n"),
                ),
                file(
                    "by-id.csv",
                    with_mode(0x80 | 3, b"point_id,label\n1,4\n8,4\n15,2\n"),
                ),
            ],
        ),
        (
            "label_kitti",
            vec![file(
                "six.label",
                labels[..6]
                    .iter()
                    .enumerate()
                    .flat_map(|(i, l)| (l | (i as u32) << 16).to_le_bytes())
                    .collect::<Vec<u8>>(),
            )],
        ),
        ("label_map_png", {
            let p = png(grey, image::ImageFormat::Png);
            vec![
                file("segment.png", with_mode(0, &p)),
                file("backproject.png", with_mode(1, &p)),
            ]
        }),
        (
            "label_table",
            vec![
                file(
                    "labels.toml",
                    with_mode(0, &read(root, "assets/labels.toml")),
                ),
                file(
                    "table.toml",
                    with_mode(
                        1,
                        &written("t.toml", |p| {
                            tourlabel::io::label_files::write_label_table(p, table.labels())
                                .unwrap()
                        }),
                    ),
                ),
                file(
                    "table.json",
                    with_mode(
                        2,
                        &written("t.json", |p| {
                            tourlabel::io::label_files::write_label_table(p, table.labels())
                                .unwrap()
                        }),
                    ),
                ),
                file(
                    "counts.csv",
                    with_mode(
                        3,
                        &written("c.csv", |p| {
                            tourlabel::io::label_files::write_label_counts(
                                p,
                                &labels,
                                table.labels(),
                            )
                            .unwrap()
                        }),
                    ),
                ),
            ],
        ),
        ("label_text", vec![file("six.txt", "1\n2\n2\n0\n5\n1\n")]),
        (
            "las",
            vec![
                file(
                    "room.las",
                    with_mode(0, &written("r.las", |p| write_las(p, &cloud))),
                ),
                file(
                    "room.laz",
                    with_mode(1, &written("r.laz", |p| write_las(p, &cloud))),
                ),
            ],
        ),
        (
            "model_description",
            vec![
                file(
                    "tiny-u8-argmax.toml",
                    with_mode(0, &read(root, "tests/fixtures/models/tiny-u8-argmax.toml")),
                ),
                file(
                    "clip.toml",
                    with_mode(1, &read(root, "tests/fixtures/models/clip/clip.toml")),
                ),
            ],
        ),
        ("npy", vec![file("f32-2x3.npy", npy_f32(&[2, 3]))]),
        (
            "pcd",
            [
                ("ascii", tourlabel::io::pcd::PcdEncoding::Ascii),
                ("binary", tourlabel::io::pcd::PcdEncoding::Binary),
                (
                    "binary_compressed",
                    tourlabel::io::pcd::PcdEncoding::BinaryCompressed,
                ),
            ]
            .into_iter()
            .map(|(name, encoding)| {
                let bytes = written("r.pcd", |p| {
                    tourlabel::io::pcd::write_pcd_path(p, &cloud, [0.0; 3], Some(&labels), encoding)
                        .unwrap()
                });
                file(&format!("room-{name}.pcd"), bytes)
            })
            .collect(),
        ),
        (
            "ply",
            [
                ("ascii", tourlabel::io::ply::PlyFormat::Ascii),
                ("ble", tourlabel::io::ply::PlyFormat::BinaryLittleEndian),
                ("bbe", tourlabel::io::ply::PlyFormat::BinaryBigEndian),
            ]
            .into_iter()
            .map(|(name, format)| {
                let mut small = cloud.clone();
                small.positions.truncate(24);
                small.colors.truncate(24);
                small.labels.as_mut().unwrap().truncate(24);
                let mut b = Vec::new();
                tourlabel::io::ply::write_ply(&mut b, &small, format).unwrap();
                file(&format!("room-{name}.ply"), b)
            })
            .collect(),
        ),
        (
            "pose_txt",
            vec![file(
                "pose.txt",
                "0.98 -0.17 0.0 1.5\n0.17 0.98 0.0 -0.25\n0.0 0.0 1.0 1.2\n0 0 0 1\n",
            )],
        ),
        ("prob_map", vec![file("frame.prob", prob_map())]),
        (
            "reconstruct_json",
            vec![file("reconstruct.json", reconstruct_json())],
        ),
        ("safetensors", vec![file("tiny.safetensors", safetensors())]),
        (
            "scannet_json",
            vec![file("scene.segs+aggregation.json", {
                let segs = r#"{"params":{"kThresh":"0.0001","segMinVerts":"20"},"sceneId":"scene","segIndices":[5,5,5,9,9,9,9,5,12,12,12,12]}"#;
                let agg = r#"{"sceneId":"scene","appId":"Aggregator.v2","segGroups":[{"id":0,"objectId":0,"segments":[5],"label":"chair"},{"id":1,"objectId":1,"segments":[9,12],"label":"table"}],"segmentsFile":"scene.segs.json"}"#;
                let mut b = with_mode(4, segs.as_bytes());
                b.push(0);
                b.extend_from_slice(agg.as_bytes());
                b
            })],
        ),
        (
            "segment_keywords",
            vec![file(
                "by-frame.json",
                r#"{"frame_0001": ["chair", "table"], "frame_0002": ["bed", "lamp", "rug"]}"#,
            )],
        ),
        ("sidecar", {
            let sidecar = LabelSidecar {
                generation: 3,
                labels: labels[..40].to_vec(),
                point_ids: None,
                table: table.labels().to_vec(),
            };
            let bytes = sidecar.to_bytes().unwrap();
            vec![
                file("forty.labels", with_mode(0, &bytes)),
                // Mode 1: the body appends the CRC itself.
                file(
                    "forty-nocrc.labels",
                    with_mode(1, &bytes[..bytes.len() - 4]),
                ),
            ]
        }),
        (
            "hf_model_config",
            vec![
                file(
                    "segformer.json",
                    [
                        std::fs::read(
                            crate::root().join("tests/fixtures/models/segformer/config.json"),
                        )
                        .unwrap(),
                        vec![0],
                        std::fs::read(
                            crate::root()
                                .join("tests/fixtures/models/segformer/preprocessor_config.json"),
                        )
                        .unwrap(),
                    ]
                    .concat(),
                ),
                file(
                    "small.json",
                    br#"{"id2label": {"0": "wall", "1": "bed "}}"#.to_vec(),
                ),
            ],
        ),
        (
            "step_record",
            vec![file(
                "frames.inputs.json",
                serde_json::to_vec_pretty(&tourlabel::tour::StepRecord {
                    step: "frames".into(),
                    inputs_sha256: "ab".repeat(32),
                    inputs: [("video".to_string(), "tour.mp4 (1.2 MB)".to_string())].into(),
                    tourlabel_version: "0.1.0".into(),
                })
                .unwrap(),
            )],
        ),
        (
            "superpoints_cache",
            vec![file("room.superpoints", superpoints(&cloud))],
        ),
        (
            "viewer_settings",
            vec![file("default.ron", viewer_settings())],
        ),
        (
            "whisper_files",
            vec![
                file("vocabulary.txt", with_mode(0, &whisper_vocabulary())),
                file(
                    "config.json",
                    with_mode(
                        1,
                        br#"{"suppress_ids": [1, 2, 7, 8], "suppress_ids_begin": [5, 9]}"#,
                    ),
                ),
            ],
        ),
    ];
    // The tool-made seeds written before this file (tests/fuzz/seeds), kept as they are.
    for kept in [
        "dense_json",
        "frames_json",
        "keywords_json",
        "mask_png",
        "subtitles",
        "tour_toml",
    ] {
        let files = crate::committed_seeds(kept)
            .into_iter()
            .map(|(path, bytes)| {
                let name = Path::new(&path)
                    .file_name()
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                (name, bytes)
            })
            .collect();
        out.push((kept, files));
    }
    out
}

fn write_las(path: &Path, cloud: &PointCloud) {
    tourlabel::io::las::write_las_path(
        path,
        cloud,
        [512_000.5, 4_200_000.25, 31.0],
        cloud.labels.as_deref(),
    )
    .unwrap();
    // The writer's file reads back (the seed is a valid file).
    tourlabel::io::las::read_las_path(path, &Progress::new()).unwrap();
}

fn e57_scan(path: &Path) {
    use e57::{E57Writer, Record, RecordDataType, RecordName, RecordValue};
    let mut w = E57Writer::from_file(path, "tourlabel-fuzz-seed").unwrap();
    let double = RecordDataType::Double {
        min: None,
        max: None,
    };
    let byte = RecordDataType::Integer { min: 0, max: 255 };
    let rec = |name, data_type| Record { name, data_type };
    let prototype = vec![
        rec(RecordName::CartesianX, double.clone()),
        rec(RecordName::CartesianY, double.clone()),
        rec(RecordName::CartesianZ, double),
        rec(RecordName::ColorRed, byte.clone()),
        rec(RecordName::ColorGreen, byte.clone()),
        rec(RecordName::ColorBlue, byte),
    ];
    let mut pc = w.add_pointcloud("scan-0", prototype).unwrap();
    for i in 0..12 {
        let f = f64::from(i);
        pc.add_point(vec![
            RecordValue::Double(f * 0.1),
            RecordValue::Double(1.0 - f * 0.05),
            RecordValue::Double(0.5),
            RecordValue::Integer(i64::from(i) * 20),
            RecordValue::Integer(100),
            RecordValue::Integer(200),
        ])
        .unwrap();
    }
    pc.finalize().unwrap();
    w.finalize().unwrap();
}

/// A COLMAP database with the two tables tourlabel reads.
fn database() -> Vec<u8> {
    written("database.db", |p| {
        let db = rusqlite::Connection::open(p).unwrap();
        db.execute_batch(
            "CREATE TABLE cameras (camera_id INTEGER PRIMARY KEY, model INTEGER, width INTEGER,
                 height INTEGER, params BLOB, prior_focal_length INTEGER);
             CREATE TABLE images (image_id INTEGER PRIMARY KEY, name TEXT UNIQUE,
                 camera_id INTEGER);
             INSERT INTO cameras VALUES (1, 1, 640, 480, x'00', 0);
             INSERT INTO images VALUES (1, 'frame_0001.jpg', 1), (2, 'frame_0002.jpg', 1);",
        )
        .unwrap();
    })
}

/// A small CTranslate2 model.bin (version 6) with one variable of every dtype.
fn ct2_tiny() -> Vec<u8> {
    fn string(s: &str) -> Vec<u8> {
        let mut b = ((s.len() + 1) as u16).to_le_bytes().to_vec();
        b.extend_from_slice(s.as_bytes());
        b.push(0);
        b
    }
    let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let vars: Vec<(&str, Vec<u32>, u8, Vec<u8>)> = vec![
        (
            "encoder/conv1/bias",
            vec![4],
            0,
            f32s(&[0.5, -1.0, 2.0, 0.0]),
        ),
        (
            "decoder/embeddings/weight",
            vec![2, 3],
            1,
            vec![1, 2, 3, 250, 251, 252],
        ),
        (
            "decoder/embeddings/weight_scale",
            vec![2],
            0,
            f32s(&[0.1, 0.2]),
        ),
        ("decoder/scale_embeddings", vec![], 0, f32s(&[1.0])),
        (
            "h16",
            vec![2],
            4,
            [0x3C00u16, 0xC000]
                .iter()
                .flat_map(|x| x.to_le_bytes())
                .collect(),
        ),
        ("bf16", vec![1, 1], 5, 0x3F80u16.to_le_bytes().to_vec()),
        (
            "i16",
            vec![2],
            2,
            [-3i16, 7].iter().flat_map(|x| x.to_le_bytes()).collect(),
        ),
        ("i32", vec![1], 3, 42i32.to_le_bytes().to_vec()),
    ];
    let mut b = 6u32.to_le_bytes().to_vec();
    b.extend(string("WhisperSpec"));
    b.extend(1u32.to_le_bytes());
    b.extend((vars.len() as u32).to_le_bytes());
    for (name, shape, dtype, data) in vars {
        b.extend(string(name));
        b.push(shape.len() as u8);
        b.extend(shape.iter().flat_map(|d| d.to_le_bytes()));
        b.push(dtype);
        b.extend((data.len() as u32).to_le_bytes());
        b.extend(data);
    }
    b.extend(1u32.to_le_bytes());
    b.extend(string("decoder/projection/weight"));
    b.extend(string("decoder/embeddings/weight"));
    b
}

/// A journal of two records (a uniform and a per-point change) on top of generation 3.
fn journal() -> Vec<u8> {
    use tourlabel::annotate::NewLabels;
    written("cloud.ply.labels.journal", |p| {
        let mut j = JournalWriter::create(p, 3).unwrap();
        j.append_labels("chair", &[1, 5, 9, 150], NewLabels::Uniform(4))
            .unwrap();
        j.append_labels("table", &[3, 4, 5], NewLabels::PerPoint(vec![6, 6, 2]))
            .unwrap();
        j.flush().unwrap();
    })
}

fn npy_f32(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(ToString::to_string).collect();
    let mut header = format!(
        "{{'descr': '<f4', 'fortran_order': False, 'shape': ({},), }}",
        dims.join(", ")
    );
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut b = b"\x93NUMPY\x01\x00".to_vec();
    b.extend((header.len() as u16).to_le_bytes());
    b.extend(header.as_bytes());
    let n: usize = shape.iter().product();
    b.extend((0..n).flat_map(|i| (i as f32 * 0.5).to_le_bytes()));
    b
}

fn prob_map() -> Vec<u8> {
    let (width, height, planes) = (4u32, 3u32, 5u32);
    let data = (0..width * height * planes)
        .map(|i| (i * 17 % 256) as u8)
        .collect();
    tourlabel::segment::probmap::ProbabilityMap {
        width,
        height,
        planes,
        data,
    }
    .to_bytes()
}

fn reconstruct_json() -> Vec<u8> {
    use tourlabel::reconstruct::{ColmapSettings, MapperChoice, MatcherChoice, ReconstructOutput};
    let out = ReconstructOutput {
        dir: "/tour/colmap/original".into(),
        model_dir: "/tour/colmap/original/sparse/0".into(),
        input_images: 3,
        registered_images: 3,
        points: 120,
        models: 1,
        matcher: MatcherChoice::Sequential,
        attempts: Vec::new(),
        backend: "colmap 3.8 (/usr/bin/colmap)".into(),
        mapper: MapperChoice::Incremental,
        known_poses: None,
        strategy: "sequential matching + incremental mapper".into(),
        kept_attempt: Some(0),
        checks: None,
        timings: Vec::new(),
        settings: ColmapSettings::default(),
    };
    serde_json::to_vec_pretty(&out).unwrap()
}

fn safetensors() -> Vec<u8> {
    let header = r#"{"w":{"dtype":"F32","shape":[2,2],"data_offsets":[0,16]},"b":{"dtype":"F32","shape":[2],"data_offsets":[16,24]},"__metadata__":{"format":"pt"}}"#;
    let mut b = (header.len() as u64).to_le_bytes().to_vec();
    b.extend(header.as_bytes());
    b.extend(
        [1.0f32, 2.0, 3.0, 4.0, 0.5, -0.5]
            .iter()
            .flat_map(|x| x.to_le_bytes()),
    );
    b
}

fn superpoints(cloud: &PointCloud) -> Vec<u8> {
    use tourlabel::annotate::superpoints::{cache, compute, SuperpointSettings};
    let sp = compute(
        &cloud.positions,
        &cloud.colors,
        &SuperpointSettings::default(),
        &Progress::new(),
    )
    .unwrap();
    cache::to_bytes(&sp, &SUPERPOINTS_KEY)
}

fn viewer_settings() -> Vec<u8> {
    #[derive(Default)]
    struct Captured(Option<String>);
    impl eframe::Storage for Captured {
        fn get_string(&self, _key: &str) -> Option<String> {
            self.0.clone()
        }
        fn set_string(&mut self, _key: &str, value: String) {
            self.0 = Some(value);
        }
        fn remove_string(&mut self, _key: &str) {
            self.0 = None;
        }
        fn flush(&mut self) {}
    }
    let mut storage = Captured::default();
    let mut settings = tourlabel::ui::ViewerSettings::default();
    settings
        .recent
        .push("/home/me/tours/kitchen/tour.toml".into());
    eframe::set_value(&mut storage, "tourlabel-viewer", &settings);
    storage.0.unwrap().into_bytes()
}

/// A tiny Whisper-like vocabulary.txt: byte-level text tokens, then the special tokens in
/// Whisper's order (end of text, start of transcript, languages, tasks, timestamps).
fn whisper_vocabulary() -> Vec<u8> {
    let mut tokens: Vec<String> = ["a", "b", "c", "Ġ", "Ġthe", "Ġchair", "Ġsofa", "."]
        .iter()
        .map(ToString::to_string)
        .collect();
    for t in [
        "<|endoftext|>",
        "<|startoftranscript|>",
        "<|en|>",
        "<|de|>",
        "<|translate|>",
        "<|transcribe|>",
        "<|startoflm|>",
        "<|startofprev|>",
        "<|nocaptions|>",
        "<|notimestamps|>",
        "<|0.00|>",
        "<|0.02|>",
        "<|0.04|>",
    ] {
        tokens.push(t.to_string());
    }
    let text = tokens.join("\n") + "\n";
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("vocabulary.txt");
    std::fs::write(&path, &text).unwrap();
    // The seed is a vocabulary the reader accepts.
    tourlabel::speech::decode::Vocabulary::open(&path).unwrap();
    text.into_bytes()
}
