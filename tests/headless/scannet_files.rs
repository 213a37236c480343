//! ScanNet's own scene files, laid out as ScanNet ships them and made here from the real
//! scene0000_00 cloud in ../shared (ScanNet's mesh files themselves are not redistributable):
//! `*_vh_clean_2.ply` (mesh: vertices + faces), `*_vh_clean_2.labels.ply` (NYU40 `label` per
//! vertex), `*_vh_clean_2.0.010000.segs.json` and `*.aggregation.json`. The labels file is read
//! as NYU40 without a word, the segments and instances become the superpoints, and files that
//! do not fit the mesh are errors naming them.
#![allow(clippy::unwrap_used)]

use crate::common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use common::ply::{build, ElementSpec, Val};
use tourlabel::annotate::superpoints::cache::{load_or_compute, CacheUse};
use tourlabel::annotate::superpoints::SuperpointSettings;
use tourlabel::io::scannet::{read_scannet_labels, read_scannet_segments, scannet_files};
use tourlabel::progress::Progress;

const SCENE: &str = "scene0000_00";

/// NYU40 names of the ids the scene uses (for the aggregation's labels).
fn nyu40_name(id: u32) -> &'static str {
    match id {
        1 => "wall",
        2 => "floor",
        3 => "cabinet",
        4 => "bed",
        5 => "chair",
        6 => "sofa",
        7 => "table",
        8 => "door",
        _ => "object",
    }
}

struct Fixture {
    dir: tempfile::TempDir,
    labels: Vec<u32>,
    /// ScanNet-style raw segment id of every vertex.
    raw_segments: Vec<u64>,
}

/// Write the four files from the real cloud: segments are 0.3 m cells split by label (raw ids
/// large and sparse like ScanNet's), each annotated label (not 0) one instance.
fn fixture() -> Fixture {
    let src = common::shared("data/scannet-scene0000_00/scene0000_00_nyu40.ply");
    let cloud = tourlabel::io::ply::read_ply_path(&src).unwrap();
    let labels = cloud.labels.clone().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let vertex_rows = |with_label: bool| -> Vec<Vec<Val>> {
        (0..cloud.len())
            .map(|i| {
                let [x, y, z] = cloud.positions[i];
                let [r, g, b] = cloud.colors[i];
                let mut row = vec![
                    Val::F(f64::from(x)),
                    Val::F(f64::from(y)),
                    Val::F(f64::from(z)),
                    Val::I(i64::from(r)),
                    Val::I(i64::from(g)),
                    Val::I(i64::from(b)),
                    Val::I(255),
                ];
                if with_label {
                    row.push(Val::I(i64::from(labels[i])));
                }
                row
            })
            .collect()
    };
    let faces = || {
        let rows = (0..200usize)
            .map(|f| Val::List(vec![(3 * f) as f64, (3 * f + 1) as f64, (3 * f + 2) as f64]))
            .map(|v| vec![v])
            .collect();
        ElementSpec::new("face", &["list uchar int vertex_indices"], rows)
    };
    let props = [
        "float x",
        "float y",
        "float z",
        "uchar red",
        "uchar green",
        "uchar blue",
        "uchar alpha",
    ];
    let mesh = build(
        "binary_little_endian",
        &[
            ElementSpec::new("vertex", &props, vertex_rows(false)),
            faces(),
        ],
        &["comment VCGLIB generated"],
        "\n",
    );
    std::fs::write(dir.path().join(format!("{SCENE}_vh_clean_2.ply")), mesh).unwrap();
    let mut with_label: Vec<&str> = props.to_vec();
    with_label.push("ushort label");
    let labelled = build(
        "binary_little_endian",
        &[
            ElementSpec::new("vertex", &with_label, vertex_rows(true)),
            faces(),
        ],
        &[],
        "\n",
    );
    std::fs::write(
        dir.path().join(format!("{SCENE}_vh_clean_2.labels.ply")),
        labelled,
    )
    .unwrap();
    let raw_segments: Vec<u64> = (0..cloud.len())
        .map(|i| {
            let cell = cloud.positions[i].map(|c| ((c / 0.3).floor() as i64 + 1000) as u64);
            ((cell[0] * 4096 + cell[1]) * 4096 + cell[2]) * 64 + u64::from(labels[i])
        })
        .collect();
    let segs = serde_json::json!({
        "params": {"kThresh": "0.0001", "segMinVerts": "20"},
        "sceneId": SCENE,
        "segIndices": raw_segments,
    });
    std::fs::write(
        dir.path()
            .join(format!("{SCENE}_vh_clean_2.0.010000.segs.json")),
        segs.to_string(),
    )
    .unwrap();
    let mut by_label: BTreeMap<u32, BTreeSet<u64>> = BTreeMap::new();
    for (i, &l) in labels.iter().enumerate() {
        if l != 0 {
            by_label.entry(l).or_default().insert(raw_segments[i]);
        }
    }
    let groups: Vec<serde_json::Value> = by_label
        .iter()
        .enumerate()
        .map(|(k, (l, segs))| {
            serde_json::json!({"id": k, "objectId": k, "label": nyu40_name(*l),
                "segments": segs.iter().collect::<Vec<_>>()})
        })
        .collect();
    let agg = serde_json::json!({"sceneId": format!("scannet.{SCENE}"), "appId": "Aggregator.v2",
        "segGroups": groups, "segmentsFile": format!("scannet.{SCENE}_vh_clean_2.0.010000.segs.json")});
    std::fs::write(
        dir.path().join(format!("{SCENE}.aggregation.json")),
        agg.to_string(),
    )
    .unwrap();
    Fixture {
        dir,
        labels,
        raw_segments,
    }
}

use common::run_tourlabel as tourlabel;

#[test]
fn a_scannet_scene_opens_with_its_labels_segments_and_instances() {
    let f = fixture();
    let mesh = f.dir.path().join(format!("{SCENE}_vh_clean_2.ply"));
    let files = scannet_files(&mesh).expect("a ScanNet mesh");
    assert_eq!(files.scene, SCENE);
    let (labels, segs, agg) = (
        files.labels.clone().unwrap(),
        files.segs.clone().unwrap(),
        files.aggregation.clone().unwrap(),
    );
    let n = f.labels.len();
    assert_eq!(read_scannet_labels(&labels, n).unwrap(), f.labels);
    let s = read_scannet_segments(&segs, Some(&agg), n).unwrap();
    let distinct: BTreeSet<u64> = f.raw_segments.iter().copied().collect();
    assert_eq!(s.segments(), distinct.len());
    // two vertices share a segment exactly when their raw ids are equal
    for i in (0..n).step_by(97) {
        for j in (0..n).step_by(1013) {
            assert_eq!(
                s.segment_of_vertex[i] == s.segment_of_vertex[j],
                f.raw_segments[i] == f.raw_segments[j]
            );
        }
    }
    // the superpoints of the mesh are ScanNet's: level 0 segments, level 1 instances (one per
    // annotated label here, plus the unannotated segments on their own)
    let cloud = tourlabel::io::ply::read_ply_path(&mesh).unwrap();
    let (sp, used) = load_or_compute(
        &mesh,
        &cloud.positions,
        &cloud.colors,
        &SuperpointSettings::default(),
        &Progress::new(),
    )
    .unwrap();
    assert_eq!(used, CacheUse::ScanNet);
    assert_eq!(sp.levels(), 2);
    assert_eq!(sp.segment_count(0), distinct.len());
    let annotated: BTreeSet<u32> = f.labels.iter().copied().filter(|&l| l != 0).collect();
    let unannotated: BTreeSet<u64> = (0..n)
        .filter(|&i| f.labels[i] == 0)
        .map(|i| f.raw_segments[i])
        .collect();
    assert_eq!(sp.segment_count(1), annotated.len() + unannotated.len());
    for i in (0..n).step_by(31) {
        for j in (0..n).step_by(2011) {
            if f.labels[i] != 0 && f.labels[j] != 0 {
                assert_eq!(
                    sp.segment_of(1, i) == sp.segment_of(1, j),
                    f.labels[i] == f.labels[j]
                );
            }
        }
    }
    // the command line: info names the companions, eval reads the labels file as NYU40
    let (ok, text) = tourlabel(&[&"superpoints", &mesh]);
    assert!(ok && text.contains("ScanNet"), "{text}");
    let (ok, text) = tourlabel(&[&"info", &mesh]);
    assert!(
        ok && text.contains("ScanNet scene") && text.contains("segs.json"),
        "{text}"
    );
    let (ok, text) = tourlabel(&[&"eval", &labels, &labels]);
    assert!(ok && text.contains("100.0"), "{text}");
}

#[test]
fn scannet_files_that_do_not_fit_the_mesh_are_errors_naming_them() {
    let f = fixture();
    let dir = f.dir.path();
    let n = f.labels.len();
    let labels = dir.join(format!("{SCENE}_vh_clean_2.labels.ply"));
    let e = read_scannet_labels(&labels, n + 1).unwrap_err().to_string();
    assert!(
        e.contains("labels.ply") && e.contains(&format!("{}", n + 1)),
        "{e}"
    );
    let segs = dir.join(format!("{SCENE}_vh_clean_2.0.010000.segs.json"));
    let e = read_scannet_segments(&segs, None, n - 1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("segs.json") && e.contains("segment indices"),
        "{e}"
    );
    let broken = dir.join("broken.segs.json");
    std::fs::write(&broken, "{\"segIndices\": [1, 2, ").unwrap();
    let e = read_scannet_segments(&broken, None, 2)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("broken.segs.json") && e.contains("not ScanNet"),
        "{e}"
    );
    let agg = dir.join("bad.aggregation.json");
    std::fs::write(&agg, "{\"segGroups\": [{\"label\": \"bed\"}]}").unwrap();
    let e = read_scannet_segments(&segs, Some(&agg), n)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("bad.aggregation.json") && e.contains("segments"),
        "{e}"
    );
    assert!(scannet_files(Path::new("room.ply")).is_none());
}
