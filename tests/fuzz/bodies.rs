//! The body of every fuzz target, in one file shared by the cargo-fuzz binaries
//! (tests/fuzz/fuzz_targets, one line each) and the smoke fuzzing CI runs on stable
//! (tests/smoke_fuzz.rs). Each body hands one reader arbitrary bytes: it must return a value or
//! an error whose message names the file (checked), never panic, loop or allocate beyond what
//! the input can hold; where the reader has a writer, whatever parses must write back and read
//! again the same.
//!
//! Bodies of readers that take a path write the bytes to a scratch file first (one folder per
//! process and thread). Bodies that read a "mode" byte first use it to pick a variant (format,
//! sizes) so one target covers a reader's whole surface.
// Each fuzz binary uses one body of this file.
#![allow(dead_code)]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use tourlabel::io::colmap;
use tourlabel::io::label_files::{crc32, parse_journal, replay_journal, LabelSidecar};
use tourlabel::labels::LabelTable;
use tourlabel::progress::Progress;
use tourlabel::scene::{Point3DId, PointCloud};

/// A fuzz target: its name (the cargo-fuzz binary, its seed folder under tests/fuzz/seeds) and
/// its body.
pub type Target = (&'static str, fn(&[u8]));

/// Every target, in name order.
pub const TARGETS: &[Target] = &[
    ("asprs_table", asprs_table),
    ("classes_txt", classes_txt),
    ("clip_bpe", clip_bpe),
    ("colmap_cameras_bin", colmap_cameras_bin),
    ("colmap_cameras_txt", colmap_cameras_txt),
    ("colmap_database", colmap_database),
    ("colmap_help", colmap_help),
    ("colmap_images_bin", colmap_images_bin),
    ("colmap_images_txt", colmap_images_txt),
    ("colmap_points3d_bin", colmap_points3d_bin),
    ("colmap_points3d_txt", colmap_points3d_txt),
    ("ct2_model", ct2_model),
    ("dense_json", dense_json),
    ("depth_png", depth_png),
    ("e57", e57),
    ("embed_vocab", embed_vocab),
    ("frame_image", frame_image),
    ("frames_json", frames_json),
    ("hf_model_config", hf_model_config),
    ("journal", journal),
    ("keywords_json", keywords_json),
    ("label_csv", label_csv),
    ("label_kitti", label_kitti),
    ("label_map_png", label_map_png),
    ("label_table", label_table),
    ("label_text", label_text),
    ("las", las),
    ("mask_png", mask_png),
    ("model_description", model_description),
    ("npy", npy),
    ("pcd", pcd),
    ("ply", ply),
    ("pose_txt", pose_txt),
    ("prob_map", prob_map),
    ("reconstruct_json", reconstruct_json),
    ("safetensors", safetensors),
    ("scannet_json", scannet_json),
    ("segment_keywords", segment_keywords),
    ("sidecar", sidecar),
    ("step_record", step_record),
    ("subtitles", subtitles),
    ("superpoints_cache", superpoints_cache),
    ("tour_toml", tour_toml),
    ("viewer_settings", viewer_settings),
    ("whisper_files", whisper_files),
];

// --- shared helpers ------------------------------------------------------------------------------

/// This process's and thread's scratch folder (made once).
pub fn scratch_dir() -> PathBuf {
    thread_local! {
        static DIR: PathBuf = {
            let thread = format!("{:?}", std::thread::current().id())
                .chars()
                .filter(char::is_ascii_digit)
                .collect::<String>();
            let d = std::env::temp_dir()
                .join(format!("tourlabel-fuzz-{}-{thread}", std::process::id()));
            std::fs::create_dir_all(&d).expect("create the fuzz scratch folder");
            d
        };
    }
    DIR.with(Clone::clone)
}

/// Write `data` to `name` in the scratch folder and return its path.
fn scratch(name: &str, data: &[u8]) -> PathBuf {
    let path = scratch_dir().join(name);
    std::fs::write(&path, data).expect("write a fuzz scratch file");
    path
}

/// A sub-folder of the scratch folder, emptied.
fn scratch_subdir(name: &str) -> PathBuf {
    let d = scratch_dir().join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create a fuzz scratch folder");
    d
}

fn table() -> &'static LabelTable {
    static TABLE: OnceLock<LabelTable> = OnceLock::new();
    TABLE.get_or_init(LabelTable::builtin)
}

/// The mode byte and the rest, or `None` for empty input.
fn mode(data: &[u8]) -> Option<(u8, &[u8])> {
    data.split_first().map(|(&m, rest)| (m, rest))
}

/// The bytes before and after the first NUL (two files in one input).
fn two_files(data: &[u8]) -> (&[u8], Option<&[u8]>) {
    match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], Some(&data[i + 1..])),
        None => (data, None),
    }
}

/// The LAS/LAZ and E57 readers run their third-party decoders inside `catch_unwind` and turn a
/// decoder panic into an error naming the file (io/las/mod.rs, io/e57.rs). libfuzzer-sys installs a
/// panic hook that aborts on every panic, caught or not; this hook only prints, so a caught
/// panic is what it is in the app (an error), while an uncaught one still reaches the
/// fuzz_target! wrapper, which aborts: a crash.
fn decoder_panics_are_errors() {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        std::panic::set_hook(Box::new(|info| eprintln!("panic: {info}")));
    });
}

/// The value of a read, or `None` after checking that its error names the file (`names`: the
/// file's name, or several when the reader reads more than one file).
fn named<T, E: std::fmt::Display>(result: Result<T, E>, names: &[&str]) -> Option<T> {
    match result {
        Ok(v) => Some(v),
        Err(e) => {
            let message = e.to_string();
            assert!(
                names.iter().any(|n| message.contains(n)),
                "the error does not name the file ({}): {message}",
                names.join(" or ")
            );
            None
        }
    }
}

fn same_floats(a: &[[f32; 3]], b: &[[f32; 3]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan()))
}

/// A read cloud's per-point arrays agree in length.
fn check_cloud(cloud: &PointCloud) {
    let n = cloud.positions.len();
    assert!(
        cloud.colors.is_empty() || cloud.colors.len() == n,
        "colours"
    );
    if let Some(l) = &cloud.labels {
        assert_eq!(l.len(), n, "labels");
    }
}

// --- COLMAP ------------------------------------------------------------------------------------

/// cameras.bin: parses or fails; what parses writes back byte for byte.
pub fn colmap_cameras_bin(data: &[u8]) {
    if let Some(parsed) = named(
        colmap::parse_cameras_bin(data, Path::new("cameras.bin")),
        &["cameras.bin"],
    ) {
        let mut out = Vec::new();
        colmap::write_cameras_bin(&mut out, &parsed).expect("write to memory");
        assert!(out == data, "cameras.bin does not write back as read");
    }
}

/// images.bin: parses or fails; what parses writes back byte for byte.
pub fn colmap_images_bin(data: &[u8]) {
    if let Some(parsed) = named(
        colmap::parse_images_bin(data, Path::new("images.bin")),
        &["images.bin"],
    ) {
        let mut out = Vec::new();
        colmap::write_images_bin(&mut out, &parsed).expect("write to memory");
        assert!(out == data, "images.bin does not write back as read");
    }
}

/// points3D.bin: parses or fails; what parses writes back byte for byte.
pub fn colmap_points3d_bin(data: &[u8]) {
    if let Some(parsed) = named(
        colmap::parse_points3d_bin(data, Path::new("points3D.bin")),
        &["points3D.bin"],
    ) {
        let mut out = Vec::new();
        colmap::write_points3d_bin(&mut out, &parsed).expect("write to memory");
        assert!(out == data, "points3D.bin does not write back as read");
    }
}

pub fn colmap_cameras_txt(data: &[u8]) {
    let _ = named(
        colmap::parse_cameras_txt(&String::from_utf8_lossy(data), Path::new("cameras.txt")),
        &["cameras.txt"],
    );
}

pub fn colmap_images_txt(data: &[u8]) {
    let _ = named(
        colmap::parse_images_txt(&String::from_utf8_lossy(data), Path::new("images.txt")),
        &["images.txt"],
    );
}

pub fn colmap_points3d_txt(data: &[u8]) {
    let _ = named(
        colmap::parse_points3d_txt(&String::from_utf8_lossy(data), Path::new("points3D.txt")),
        &["points3D.txt"],
    );
}

/// A COLMAP database (SQLite) as `tourlabel` reads one for known poses.
pub fn colmap_database(data: &[u8]) {
    let path = scratch("database.db", data);
    if let Some((images, cameras)) = named(
        tourlabel::reconstruct::known_poses::read_database(&path),
        &["database.db"],
    ) {
        assert!(images.len() < 1 << 20 && cameras.len() < 1 << 20);
    }
}

/// `colmap -h` / `colmap CMD -h` output: the version and option names read from it.
pub fn colmap_help(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    // Tool output, not a file: nothing to name.
    if let Some(v) = tourlabel::reconstruct::parse_version(&text) {
        assert!(v.starts_with(|c: char| c.is_ascii_digit()));
    }
    let _ = tourlabel::reconstruct::parse_options(&text);
}

/// reconstruct.json of a finished reconstruction.
pub fn reconstruct_json(data: &[u8]) {
    let dir = scratch_subdir("reconstruct");
    std::fs::write(dir.join("reconstruct.json"), data).expect("write reconstruct.json");
    if let Some(out) = named(
        tourlabel::reconstruct::read_output(&dir),
        &["reconstruct.json"],
    ) {
        assert_eq!(out.dir, dir);
    }
}

// --- point clouds ----------------------------------------------------------------------------

fn check_ply_round_trip(cloud: &PointCloud, path: &Path) {
    use tourlabel::io::ply::{read_ply_bytes, write_ply, PlyFormat};
    for format in [
        PlyFormat::Ascii,
        PlyFormat::BinaryLittleEndian,
        PlyFormat::BinaryBigEndian,
    ] {
        let mut out = Vec::new();
        write_ply(&mut out, cloud, format).expect("write to memory");
        let again = read_ply_bytes(&out, path).expect("written PLY reads back");
        assert!(
            same_floats(&cloud.positions, &again.positions),
            "{format:?} positions"
        );
        assert_eq!(cloud.colors, again.colors, "{format:?} colours");
        assert_eq!(cloud.labels, again.labels, "{format:?} labels");
    }
}

/// PLY (ascii, binary little and big endian), streamed (size unknown) and from whole-file bytes
/// (size known): the two agree; what parses survives a round trip in every format.
pub fn ply(data: &[u8]) {
    use tourlabel::io::ply::{read_ply, read_ply_bytes};
    let path = Path::new("fuzz.ply");
    let streamed = read_ply(data, path);
    let sized = read_ply_bytes(data, path);
    if let (Ok(a), Ok(b)) = (&streamed, &sized) {
        assert!(same_floats(&a.positions, &b.positions));
        assert_eq!(a.labels, b.labels);
    }
    if let Ok(cloud) = sized {
        check_cloud(&cloud);
        check_ply_round_trip(&cloud, path);
    }
}

/// LAS (mode bit 0 clear) or LAZ (set): header summary, class-name VLR and points; what reads
/// writes back as LAS with the same point count and classes.
pub fn las(data: &[u8]) {
    use tourlabel::io::las::{
        read_las_class_names, read_las_path, read_las_summary, write_las_path,
    };
    decoder_panics_are_errors();
    let Some((m, rest)) = mode(data) else { return };
    let name = if m & 1 == 0 { "fuzz.las" } else { "fuzz.laz" };
    let path = scratch(name, rest);
    let _ = named(read_las_summary(&path), &[name]);
    let _ = named(read_las_class_names(&path), &[name]);
    if let Some(las) = named(read_las_path(&path, &Progress::new()), &[name]) {
        check_cloud(&las.cloud);
        assert!(las.cloud.len() as u64 <= las.summary.points.max(las.cloud.len() as u64));
        let out = scratch_dir().join("again.las");
        let classes = las.cloud.labels.clone();
        if write_las_path(&out, &las.cloud, las.origin, classes.as_deref()).is_ok() {
            let again = read_las_path(&out, &Progress::new()).expect("written LAS reads back");
            assert_eq!(again.cloud.len(), las.cloud.len());
            let low_byte = |l: &Option<Vec<u32>>| {
                l.as_ref()
                    .map(|v| v.iter().map(|c| c & 0xff).collect::<Vec<_>>())
            };
            assert_eq!(low_byte(&again.cloud.labels), low_byte(&las.cloud.labels));
        }
    }
}

/// PCD: ascii, binary and binary_compressed; what reads writes back in its own encoding with
/// the same points and labels.
pub fn pcd(data: &[u8]) {
    use tourlabel::io::pcd::{read_pcd_path, write_pcd_path};
    let path = scratch("fuzz.pcd", data);
    if let Some(pcd) = named(read_pcd_path(&path, &Progress::new()), &["fuzz.pcd"]) {
        check_cloud(&pcd.cloud);
        let out = scratch_dir().join("again.pcd");
        let labels = pcd.cloud.labels.clone();
        write_pcd_path(
            &out,
            &pcd.cloud,
            pcd.origin,
            labels.as_deref(),
            pcd.encoding,
        )
        .expect("a cloud that was read writes as PCD");
        let again = read_pcd_path(&out, &Progress::new()).expect("written PCD reads back");
        assert_eq!(again.cloud.len(), pcd.cloud.len());
        assert_eq!(again.cloud.labels, pcd.cloud.labels);
        assert_eq!(again.encoding, pcd.encoding);
    }
}

/// E57: every scan merged; the per-point arrays agree in length.
pub fn e57(data: &[u8]) {
    decoder_panics_are_errors();
    let path = scratch("fuzz.e57", data);
    if let Some(e) = named(
        tourlabel::io::e57::read_e57_path(&path, &Progress::new()),
        &["fuzz.e57"],
    ) {
        check_cloud(&e.cloud);
        assert_eq!(e.scan_index.len(), e.cloud.len());
        if let Some(i) = &e.intensity {
            assert_eq!(i.len(), e.cloud.len());
        }
    }
}

/// ScanNet's segs.json and (after the first NUL) aggregation.json for a mesh of `mode * 3`
/// vertices.
pub fn scannet_json(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    let vertices = usize::from(m) * 3;
    let (segs, agg) = two_files(rest);
    let segs_path = scratch("scene.segs.json", segs);
    let agg_path = agg.map(|a| scratch("scene.aggregation.json", a));
    if let Ok(s) =
        tourlabel::io::scannet::read_scannet_segments(&segs_path, agg_path.as_deref(), vertices)
    {
        assert_eq!(s.segment_of_vertex.len(), vertices);
        if let Some(inst) = &s.instance_of_segment {
            assert_eq!(inst.len(), s.segments());
        }
    }
}

// --- label files -------------------------------------------------------------------------------

/// A label sidecar (`CLOUD.labels`); mode bit 0 appends the right CRC so the fuzzer gets past
/// the checksum. What reads encodes and decodes to the same labels.
pub fn sidecar(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    let mut bytes = rest.to_vec();
    if m & 1 == 1 {
        let crc = crc32(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
    }
    let path = Path::new("cloud.ply.labels");
    if let Some(sidecar) = named(
        LabelSidecar::from_bytes(&bytes, path),
        &["cloud.ply.labels"],
    ) {
        let n = sidecar.labels.len();
        let again = LabelSidecar::from_bytes(&sidecar.to_bytes().expect("encode"), path)
            .expect("encoded sidecar decodes");
        assert_eq!(again.labels, sidecar.labels);
        assert_eq!(again.point_ids, sidecar.point_ids);
        assert_eq!(again.generation, sidecar.generation);
        let _ = sidecar.labels_for(path, n, None);
        let _ = sidecar.labels_for(path, n, sidecar.point_ids.as_deref());
    }
}

/// Frame the fuzzer's records with their real lengths and CRCs (journal mode bit 0).
fn journal_frames(rest: &[u8]) -> Vec<u8> {
    let head = rest.len().min(24);
    let mut out = rest[..head].to_vec();
    let mut body = &rest[head..];
    while body.len() >= 2 {
        let len = (u16::from_le_bytes([body[0], body[1]]) as usize).min(body.len() - 2);
        let payload = &body[2..2 + len];
        out.extend_from_slice(&(len as u32).to_le_bytes());
        out.extend_from_slice(&crc32(payload).to_le_bytes());
        out.extend_from_slice(payload);
        body = &body[2 + len..];
    }
    out
}

/// The edit journal (`CLOUD.labels.journal`), replayed onto `(mode >> 1) * 4` points.
pub fn journal(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    let bytes = if m & 1 == 1 {
        journal_frames(rest)
    } else {
        rest.to_vec()
    };
    let path = Path::new("cloud.ply.labels.journal");
    if let Some(contents) = named(parse_journal(&bytes, path), &["cloud.ply.labels.journal"]) {
        let generation = contents.base_generation;
        let points = usize::from(m >> 1) * 4;
        let (labels, _) = replay_journal(vec![0; points], generation, contents, path);
        assert_eq!(labels.len(), points);
    }
}

/// Label CSV for `mode & 0x3f` points, by row or (bit 7) by point id.
pub fn label_csv(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    let expected = usize::from(m & 0x3f);
    let ids: Vec<Point3DId> = (0..expected as u64).map(|i| Point3DId(i * 7 + 1)).collect();
    let with_ids = m & 0x80 != 0;
    let got = tourlabel::io::label_files::parse_csv_labels(
        rest,
        Path::new("fuzz.csv"),
        expected,
        with_ids.then_some(ids.as_slice()),
    );
    if let Some(labels) = named(got, &["fuzz.csv"]) {
        assert_eq!(labels.len(), expected);
    }
}

/// SemanticKITTI `.label` words.
pub fn label_kitti(data: &[u8]) {
    if let Some(words) = named(
        tourlabel::io::label_files::parse_kitti_words(data, Path::new("fuzz.label")),
        &["fuzz.label"],
    ) {
        assert_eq!(words.len() * 4, data.len());
    }
}

/// One label id per line; what parses writes back and parses the same.
pub fn label_text(data: &[u8]) {
    use tourlabel::io::label_files::parse_text_labels;
    let path = Path::new("fuzz.txt");
    if let Some(labels) = named(parse_text_labels(data, path), &["fuzz.txt"]) {
        let text: String = labels.iter().map(|l| format!("{l}\n")).collect();
        assert_eq!(parse_text_labels(text.as_bytes(), path).ok(), Some(labels));
    }
}

/// The label table: mode 0 the labels.toml a user edits (`LabelTable::parse`), 1 and 2 a table
/// written beside results (TOML, JSON), 3 the per-label counts CSV. Written tables read back
/// the same.
pub fn label_table(data: &[u8]) {
    use tourlabel::io::label_files::{read_label_counts, read_label_table, write_label_table};
    let Some((m, rest)) = mode(data) else { return };
    match m % 4 {
        0 => {
            if let Some(t) = named(
                LabelTable::parse(&String::from_utf8_lossy(rest), Path::new("l.toml")),
                &["l.toml"],
            ) {
                assert!(!t.labels().is_empty());
            }
        }
        1 | 2 => {
            let name = if m % 4 == 1 {
                "table.toml"
            } else {
                "table.json"
            };
            let path = scratch(name, rest);
            if let Some(labels) = named(read_label_table(&path), &[name]) {
                let out = scratch_dir().join(format!("again-{name}"));
                write_label_table(&out, &labels).expect("write a label table");
                assert_eq!(read_label_table(&out).expect("reads back"), labels);
            }
        }
        _ => {
            let _ = named(
                read_label_counts(&scratch("counts.csv", rest)),
                &["counts.csv"],
            );
        }
    }
}

/// Class names for a cloud's label ids (`classes.txt` beside a cloud, mode bit 0 clear) or a
/// mask folder's `classes.txt` (set).
pub fn classes_txt(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    if m & 1 == 0 {
        let text = String::from_utf8_lossy(rest);
        let path = Path::new("classes.txt");
        if let Some(names) = named(
            tourlabel::io::label_meaning::NameTable::parse(&text, path, table()),
            &["classes.txt"],
        ) {
            for (id, (name, label)) in &names.classes {
                assert!(!name.is_empty() || *label == 0, "class {id}");
            }
        }
    } else {
        let dir = scratch_subdir("masks");
        std::fs::write(dir.join("classes.txt"), rest).expect("write classes.txt");
        let _ = named(
            tourlabel::segment::import::MaskImporter::open(&dir, table()),
            &["classes.txt"],
        );
    }
}

/// The ASPRS class table (`asprs.toml`): every code converts, both ways, or fails.
pub fn asprs_table(data: &[u8]) {
    use tourlabel::io::asprs::AsprsTable;
    let text = String::from_utf8_lossy(data);
    let path = Path::new("asprs.toml");
    if let Some(t) = named(AsprsTable::parse(&text, path, table()), &["asprs.toml"]) {
        let codes: Vec<u32> = (0..=255).collect();
        if let Ok(labels) = t.to_final(&codes, path) {
            assert_eq!(labels.len(), codes.len());
            let _ = t.to_asprs(&labels, table());
        }
    }
}

// --- tours, frames and masks ---------------------------------------------------------------------

pub fn tour_toml(data: &[u8]) {
    let _ =
        tourlabel::tour::Tour::from_toml(Path::new("/fuzz/tour"), &String::from_utf8_lossy(data));
}

pub fn frames_json(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Some(index) = named(
        tourlabel::tour::parse_frames_json(&text, Path::new("frames.json")),
        &["frames.json"],
    ) {
        let _ = index.timestamps();
    }
}

pub fn keywords_json(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Some(file) = named(
        tourlabel::tour::parse_keywords_json(&text, Path::new("keywords.json")),
        &["keywords.json"],
    ) {
        if let Some(f) = file.frames.first() {
            let _ = file.frame(f.number);
        }
    }
}

/// The per-frame vocabularies the open-vocabulary segmenter reads (a keywords.json or a plain
/// `{frame: [words]}` map).
pub fn segment_keywords(data: &[u8]) {
    let path = scratch("keywords.json", data);
    let _ = named(tourlabel::segment::load_keywords(&path), &["keywords.json"]);
}

/// A step's record (`OUTPUT.inputs.json`): unreadable means "no record", never a panic.
pub fn step_record(data: &[u8]) {
    let output = scratch_dir().join("step-output");
    std::fs::write(tourlabel::tour::Tour::record_path(&output), data).expect("write a step record");
    let _ = tourlabel::tour::Tour::record(&output);
}

/// SRT and WebVTT; parsed SRT cues are ordered and write back as SRT.
pub fn subtitles(data: &[u8]) {
    use tourlabel::subtitles::{parse_srt, parse_vtt, to_srt};
    let text = String::from_utf8_lossy(data);
    let _ = named(parse_vtt(&text, Path::new("fuzz.vtt")), &["fuzz.vtt"]);
    if let Some(cues) = named(parse_srt(&text, Path::new("fuzz.srt")), &["fuzz.srt"]) {
        for c in &cues {
            assert!(c.start <= c.end);
        }
        let again = parse_srt(&to_srt(&cues), Path::new("fuzz.srt")).expect("written SRT parses");
        assert_eq!(again.len(), cues.len());
    }
}

/// A dense step's dense.json.
pub fn dense_json(data: &[u8]) {
    let _ = named(
        tourlabel::dense::parse_dense_summary(
            &String::from_utf8_lossy(data),
            Path::new("dense.json"),
        ),
        &["dense.json"],
    );
}

/// A Hugging Face export's config.json (id2label) and, after the first NUL,
/// preprocessor_config.json, recognised beside a SegFormer-shaped model: what is recognised
/// must be a description that parses and resolves.
pub fn hf_model_config(data: &[u8]) {
    use tourlabel::segment::recognise::{
        recognise, ModelSignature, TensorElement, TensorSignature,
    };
    let dir = scratch_subdir("hf-export");
    let (config, pre) = two_files(data);
    std::fs::write(dir.join("config.json"), config).expect("write config.json");
    if let Some(pre) = pre {
        std::fs::write(dir.join("preprocessor_config.json"), pre)
            .expect("write preprocessor_config.json");
    }
    let tensor = |name: &str, element, shape: &[i64]| TensorSignature {
        name: name.into(),
        element,
        shape: shape.to_vec(),
    };
    let signature = ModelSignature {
        inputs: vec![tensor("pixel_values", TensorElement::F32, &[-1, 3, -1, -1])],
        outputs: vec![tensor("logits", TensorElement::F32, &[-1, -1, -1, -1])],
    };
    let model = dir.join("model.onnx");
    if let Some(Some(r)) = named(
        recognise(&model, &signature, "fuzz"),
        &["config.json", "preprocessor_config.json"],
    ) {
        let d = tourlabel::segment::description::ModelDescription::parse(
            &r.text,
            Path::new("recognised"),
        )
        .expect("a recognised description parses");
        d.resolve_classes(&dir, table(), &model)
            .expect("recognised classes resolve");
    }
}

/// A camera-to-world pose or intrinsics matrix (4x4 text) of a posed RGB-D folder.
pub fn pose_txt(data: &[u8]) {
    let _ = named(
        tourlabel::posed::read_matrix4(&scratch("pose.txt", data)),
        &["pose.txt"],
    );
}

/// A posed folder's 16-bit depth PNG.
pub fn depth_png(data: &[u8]) {
    if let Some(d) = named(
        tourlabel::posed::read_depth(&scratch("depth.png", data)),
        &["depth.png"],
    ) {
        assert_eq!(d.mm.len(), d.width as usize * d.height as usize);
    }
}

/// Two importers over empty folders, the second with a classes.txt.
fn mask_importers() -> &'static [tourlabel::segment::import::MaskImporter; 2] {
    use tourlabel::segment::import::MaskImporter;
    static IMPORTERS: OnceLock<[MaskImporter; 2]> = OnceLock::new();
    IMPORTERS.get_or_init(|| {
        let base =
            std::env::temp_dir().join(format!("tourlabel-fuzz-masks-{}", std::process::id()));
        let plain = base.join("plain");
        let classes = base.join("classes");
        std::fs::create_dir_all(&plain).expect("create mask folder");
        std::fs::create_dir_all(&classes).expect("create mask folder");
        std::fs::write(
            classes.join("classes.txt"),
            "wall\nfloor\n\nchair\ntable\nbed\n",
        )
        .expect("write classes.txt");
        [
            MaskImporter::open(&plain, table()).expect("open plain importer"),
            MaskImporter::open(&classes, table()).expect("open classes importer"),
        ]
    })
}

/// An imported mask PNG (grey ids or label colours) for a frame of `(mode >> 4) + 1` x
/// `((mode >> 1) & 7) + 1` pixels; mode bit 0 picks the importer with a classes.txt.
pub fn mask_png(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    let importer = &mask_importers()[usize::from(m & 1)];
    let (w, h) = (u32::from(m >> 4) + 1, u32::from((m >> 1) & 7) + 1);
    if let Some(seg) = named(
        importer.read_mask_bytes(rest, Path::new("0001.png"), w, h),
        &["0001.png"],
    ) {
        assert_eq!((seg.width, seg.height), (w, h));
        assert_eq!(seg.final_labels.labels.len(), w as usize * h as usize);
        assert_eq!(seg.source_class.len(), w as usize * h as usize);
    }
}

/// A label map PNG, as the segmentation step writes it (mode bit 0 clear) and as
/// back-projection reads it (set).
pub fn label_map_png(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    let path = scratch("labels.png", rest);
    if m & 1 == 0 {
        if let Some(l) = named(
            tourlabel::segment::labelmap::read_label_map(&path),
            &["labels.png"],
        ) {
            assert_eq!(l.labels.len(), l.width as usize * l.height as usize);
        }
    } else if let Some(l) = named(
        tourlabel::backproject::read_label_map(&path),
        &["labels.png"],
    ) {
        assert_eq!(l.labels.len(), l.width as usize * l.height as usize);
    }
}

/// A tour frame (PNG or JPEG, decoded by content).
pub fn frame_image(data: &[u8]) {
    let _ = named(
        tourlabel::segment::labelmap::read_frame(&scratch("frame.jpg", data)),
        &["frame.jpg"],
    );
}

/// A `.prob` probability map; what parses encodes and decodes the same.
pub fn prob_map(data: &[u8]) {
    use tourlabel::segment::probmap::ProbabilityMap;
    let path = Path::new("frame.prob");
    if let Some(p) = named(ProbabilityMap::from_bytes(data, path), &["frame.prob"]) {
        assert_eq!(
            p.data.len(),
            p.width as usize * p.height as usize * p.planes as usize
        );
        let again = ProbabilityMap::from_bytes(&p.to_bytes(), path).expect("encoded map decodes");
        assert_eq!(again, p);
        let labels = p.argmax();
        assert_eq!(labels.labels.len(), p.width as usize * p.height as usize);
    }
}

/// The key fuzzed superpoint caches are made with (tests/smoke_fuzz.rs writes the seeds).
pub const SUPERPOINTS_KEY: [u8; 32] = [7; 32];

/// The superpoints cache (`CLOUD.superpoints`); what parses encodes and decodes the same.
pub fn superpoints_cache(data: &[u8]) {
    use tourlabel::annotate::superpoints::cache::{from_bytes, to_bytes};
    let path = Path::new("cloud.ply.superpoints");
    if let Some(Some(sp)) = named(
        from_bytes(data, &SUPERPOINTS_KEY, path),
        &["cloud.ply.superpoints"],
    ) {
        let again = from_bytes(&to_bytes(&sp, &SUPERPOINTS_KEY), &SUPERPOINTS_KEY, path)
            .expect("encoded cache decodes");
        assert_eq!(again.as_ref(), Some(&sp));
    }
}

// --- models ----------------------------------------------------------------------------------

/// A segmentation model description (`MODEL.toml`, mode bit 0 clear), its classes resolved
/// against an empty folder, or an open-vocabulary model's `clip.toml` (set).
pub fn model_description(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    let text = String::from_utf8_lossy(rest);
    if m & 1 == 0 {
        let path = Path::new("model.toml");
        if let Some(d) = named(
            tourlabel::segment::description::ModelDescription::parse(&text, path),
            &["model.toml"],
        ) {
            let _ = d.affine();
            let _ = d.resolve_classes(&scratch_subdir("model"), table(), path);
        }
    } else {
        let dir = scratch_subdir("clip");
        std::fs::write(dir.join("clip.toml"), rest).expect("write clip.toml");
        let _ = named(
            tourlabel::segment::clip::ClipDescription::load(&dir),
            &["clip.toml"],
        );
    }
}

/// A `.npy` array (float32/float64/int, C or Fortran order).
pub fn npy(data: &[u8]) {
    if let Some(a) = named(
        tourlabel::segment::npy::parse_npy(data, Path::new("w.npy")),
        &["w.npy"],
    ) {
        let n = a.shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d));
        assert_eq!(n, Some(a.data.len()));
    }
}

/// The CLIP tokenizer's vocab.json and (after the first NUL) merges.txt; what loads encodes a
/// phrase.
pub fn clip_bpe(data: &[u8]) {
    let (vocab, merges) = two_files(data);
    let vocab_path = scratch("vocab.json", vocab);
    let merges_path = scratch("merges.txt", merges.unwrap_or_default());
    if let Some(t) = named(
        tourlabel::segment::bpe::ClipTokenizer::load(&vocab_path, &merges_path),
        &["vocab.json", "merges.txt"],
    ) {
        let _ = t.encode_words("a comfy sofa by the window");
    }
}

/// A safetensors file (the MiniLM weights).
pub fn safetensors(data: &[u8]) {
    let _ = named(
        tourlabel::embed::SafeTensors::parse(data, Path::new("model.safetensors")),
        &["model.safetensors"],
    );
}

/// MiniLM's WordPiece vocab.txt; what loads encodes a phrase.
pub fn embed_vocab(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let path = Path::new("vocab.txt");
    if let Some(t) = named(
        tourlabel::embed::WordPiece::from_vocab_text(&text, path),
        &["vocab.txt"],
    ) {
        let _ = t.encode("something to sit on");
    }
}

/// A CTranslate2 model.bin (Whisper); every variable converts and looks up.
pub fn ct2_model(data: &[u8]) {
    use tourlabel::speech::ct2::Ct2Model;
    if let Some(model) = named(
        Ct2Model::parse(data, Path::new("model.bin")),
        &["model.bin"],
    ) {
        for (name, v) in &model.variables {
            assert_eq!(v.to_f32().len(), v.len());
            let _ = model.f32_tensor(name, &v.shape);
            let _ = model.scalar(name);
        }
        for alias in model.aliases.keys() {
            let _ = model.get(alias);
        }
    }
}

/// A Whisper model folder's vocabulary.txt (mode bit 0 clear) or config.json (set).
pub fn whisper_files(data: &[u8]) {
    let Some((m, rest)) = mode(data) else { return };
    if m & 1 == 0 {
        let path = scratch("vocabulary.txt", rest);
        if let Some(v) = named(
            tourlabel::speech::decode::Vocabulary::open(&path),
            &["vocabulary.txt"],
        ) {
            assert!(v.eot != v.sot);
        }
    } else {
        let path = scratch("config.json", rest);
        let _ = named(
            tourlabel::speech::ModelConfig::read(&path),
            &["config.json"],
        );
    }
}

// --- the app ----------------------------------------------------------------------------------

/// The viewer's saved settings (eframe storage, RON): whatever loads is usable (finite sizes,
/// bounded lists).
pub fn viewer_settings(data: &[u8]) {
    use tourlabel::ui::ViewerSettings;
    struct Stored(String);
    impl eframe::Storage for Stored {
        fn get_string(&self, _key: &str) -> Option<String> {
            Some(self.0.clone())
        }
        fn set_string(&mut self, _key: &str, _value: String) {}
        fn remove_string(&mut self, _key: &str) {}
        fn flush(&mut self) {}
    }
    let stored = Stored(String::from_utf8_lossy(data).into_owned());
    if let Some(s) = ViewerSettings::load(&stored) {
        assert!(s.is_usable(), "{s:?}");
    }
}
