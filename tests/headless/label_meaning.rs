//! What a file's label ids mean, on the command line: `auto` reads final ids when nothing leaves
//! doubt, the names of a classes.txt beside the file, and otherwise refuses with the reason and
//! the flag to pass (the real ScanNet NYU40 cloud among them); ids outside a chosen table are an
//! error naming them, never re-meant.
#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::Path;

use tourlabel::io::ply::write_ply_path;
use tourlabel::labels::LabelTable;
use tourlabel::scene::PointCloud;

use common::run_tourlabel as tourlabel;

fn cloud_with(path: &Path, labels: &[u32]) {
    let mut cloud = PointCloud::with_capacity(labels.len());
    for (i, _) in labels.iter().enumerate() {
        cloud.positions.push([i as f32, 0.0, 0.0]);
        cloud.colors.push([100, 100, 100]);
    }
    cloud.labels = Some(labels.to_vec());
    write_ply_path(path, &cloud).expect("write ply");
}

#[test]
fn the_scannet_cloud_is_not_read_as_final_ids_without_a_word() {
    let gt = common::shared("data/scannet-scene0000_00/scene0000_00_nyu40.ply");
    let (ok, text) = tourlabel(&[&"eval", &gt, &gt]);
    assert!(
        !ok && text.contains("cannot tell") && text.contains("--gt-mapping nyu40"),
        "{text}"
    );
    let (ok, text) = tourlabel(&[
        &"eval",
        &gt,
        &gt,
        &"--gt-mapping",
        &"nyu40",
        &"--pred-mapping",
        &"nyu40",
    ]);
    assert!(ok && text.contains("100.0"), "{text}");
    // NYU40 ids read as final ids are refused, naming ids past the table
    let (ok, text) = tourlabel(&[
        &"eval",
        &gt,
        &gt,
        &"--gt-mapping",
        &"final",
        &"--pred-mapping",
        &"nyu40",
    ]);
    assert!(
        !ok && text.contains("are not tourlabel label ids")
            && text.contains("nothing was re-meant"),
        "{text}"
    );
}

#[test]
fn a_classes_txt_beside_the_file_names_its_ids() {
    let dir = tempfile::tempdir().unwrap();
    let pred = dir.path().join("sse.ply");
    // 0 unlabeled, 1 bed, 2 wall (background), 7 sofa (-> chair)
    cloud_with(&pred, &[0, 1, 1, 2, 7, 7]);
    std::fs::write(
        dir.path().join("classes.txt"),
        "0 unlabeled\n1 bed\n2 wall\n7 sofa\n",
    )
    .unwrap();
    let t = LabelTable::builtin();
    let id = |n: &str| t.label_by_name(n).unwrap().id;
    // (in another folder: a classes.txt names the ids of every file in its own folder)
    let other = tempfile::tempdir().unwrap();
    let gt = other.path().join("gt.labels.txt");
    let want = [0, id("bed"), id("bed"), 12, id("chair"), id("chair")];
    let text: String = want.iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&gt, text).unwrap();
    let (ok, text) = tourlabel(&[&"eval", &pred, &gt, &"--format", &"json"]);
    assert!(ok, "{text}");
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["accuracy"].as_f64(), Some(1.0), "{text}");
    // an id the names do not list is refused
    cloud_with(&pred, &[0, 1, 9]);
    let (ok, text) = tourlabel(&[&"eval", &pred, &pred]);
    assert!(
        !ok && text.contains("lists no class") && text.contains('9'),
        "{text}"
    );
}

#[test]
fn convert_keeps_ids_as_they_are_unless_asked_and_checks_what_it_is_told() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path().join("nyu.ply");
    cloud_with(&src, &[0, 4, 35, 1]);
    let out = dir.path().join("out.pcd");
    // ids copied as they are: no meaning needed
    let (ok, text) = tourlabel(&[&"convert", &src, &out]);
    assert!(ok, "{text}");
    // told they are final ids: 35 is refused
    let (ok, text) = tourlabel(&[&"convert", &src, &out, &"--in-mapping", &"final"]);
    assert!(!ok && text.contains("35"), "{text}");
    // NYU40 to final ids: mapped through the label table
    let (ok, text) = tourlabel(&[
        &"convert",
        &src,
        &out,
        &"--in-mapping",
        &"nyu40",
        &"--out-mapping",
        &"final",
    ]);
    assert!(ok, "{text}");
    let back = tourlabel::io::cloud::read_cloud_path(&out, &tourlabel::progress::Progress::new())
        .unwrap()
        .cloud;
    let t = LabelTable::builtin();
    let want: Vec<u32> = [0, 4, 35, 1].iter().map(|&i| t.nyu40_to_final(i)).collect();
    assert_eq!(back.labels.as_deref(), Some(&want[..]));
}

/// A LAS 1.4 file (format 6) with a Classification Lookup VLR naming its classes, written with
/// the `las` crate.
fn las_with_lookup(path: &Path, classes: &[u8], names: &[(u8, &str)]) {
    let mut data = Vec::new();
    for (id, name) in names {
        let mut entry = [0u8; 16];
        entry[0] = *id;
        entry[1..1 + name.len()].copy_from_slice(name.as_bytes());
        data.extend_from_slice(&entry);
    }
    let mut b = las::Builder::from((1, 4));
    b.point_format = las::point::Format::new(6).unwrap();
    b.vlrs.push(las::Vlr {
        user_id: "LASF_Spec".into(),
        record_id: 0,
        description: "Classification".into(),
        data,
    });
    let mut w = las::Writer::from_path(path, b.into_header().unwrap()).unwrap();
    for (i, &c) in classes.iter().enumerate() {
        w.write_point(las::Point {
            x: i as f64,
            y: 0.0,
            z: 0.0,
            classification: las::point::Classification::new(c).unwrap(),
            gps_time: Some(0.0),
            ..Default::default()
        })
        .unwrap();
    }
    w.close().unwrap();
}

#[test]
fn a_las_classification_lookup_names_its_classes() {
    let dir = tempfile::tempdir().unwrap();
    let las = dir.path().join("named.las");
    las_with_lookup(
        &las,
        &[0, 2, 64, 65, 65],
        &[
            (0, "Not classified"),
            (2, "Ground"),
            (64, "Sofa"),
            (65, "Bed"),
        ],
    );
    let t = LabelTable::builtin();
    let id = |n: &str| t.label_by_name(n).unwrap().id;
    let other = tempfile::tempdir().unwrap();
    let gt = other.path().join("gt.labels.txt");
    let want = [0, 12, id("chair"), id("bed"), id("bed")];
    let text: String = want.iter().map(|l| format!("{l}\n")).collect();
    std::fs::write(&gt, text).unwrap();
    // auto: the lookup names the ids (no question), mapped by name
    let (ok, text) = tourlabel(&[&"eval", &las, &gt, &"--format", &"json"]);
    assert!(ok, "{text}");
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(json["accuracy"].as_f64(), Some(1.0), "{text}");
}
