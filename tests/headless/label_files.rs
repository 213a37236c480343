//! Label file round trips (sidecar with and without COLMAP ids, SemanticKITTI, CSV, label
//! table, counts) and refusal of corrupt or wrong-length files, naming the file and the
//! expected / actual point counts, with the labels in memory untouched.
#![allow(clippy::unwrap_used)]

use std::path::Path;

use tourlabel::annotate::{History, LabelLayers};
use tourlabel::io::label_files::*;
use tourlabel::labels::LabelTable;
use tourlabel::scene::Point3DId;
use tourlabel::synthetic::{generate, SyntheticConfig};

fn scene_labels() -> (Vec<u32>, Vec<Point3DId>) {
    let scene = generate(&SyntheticConfig {
        num_images: 8,
        ..Default::default()
    });
    let ids = scene.reconstruction.points3d.keys().copied().collect();
    (scene.point_labels, ids)
}

fn table() -> Vec<tourlabel::labels::FinalLabel> {
    LabelTable::builtin().labels().to_vec()
}

#[test]
fn sidecar_round_trip_in_point_order_and_by_colmap_id() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, ids) = scene_labels();
    let path = sidecar_path(&dir.path().join("cloud.ply"));
    assert!(path.ends_with("cloud.ply.labels"));
    assert_eq!(
        sidecar_path(dir.path()),
        dir.path().join("labels.tourlabel")
    );
    let g = save_labels(&path, &labels, Some(&ids), &table(), 0, None).unwrap();
    let s = read_sidecar(&path).unwrap();
    assert_eq!(s.generation, g);
    assert_eq!(s.labels, labels);
    assert_eq!(s.point_ids.as_deref(), Some(&ids[..]));
    assert_eq!(s.table, table());

    // The model re-exported with points in another order and one point dropped: labels follow
    // the ids.
    let mut order: Vec<usize> = (0..ids.len()).rev().collect();
    order.pop();
    let reordered_ids: Vec<Point3DId> = order.iter().map(|&k| ids[k]).collect();
    let (got, report) = s
        .labels_for(&path, reordered_ids.len(), Some(&reordered_ids))
        .unwrap();
    assert!(report.by_id);
    assert_eq!(report.missing_in_file, 0);
    assert_eq!(report.unknown_in_file, 1);
    assert_eq!(got, order.iter().map(|&k| labels[k]).collect::<Vec<_>>());

    // Without ids the point order is used, so the count must match.
    save_labels(&path, &labels, None, &table(), g, None).unwrap();
    let s = read_sidecar(&path).unwrap();
    assert!(s.point_ids.is_none());
    assert_eq!(s.labels_for(&path, labels.len(), None).unwrap().0, labels);
    let err = s
        .labels_for(&path, labels.len() + 1, None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("cloud.ply.labels")
            && err.contains(&labels.len().to_string())
            && err.contains(&(labels.len() + 1).to_string()),
        "{err}"
    );
}

#[test]
fn labelled_ply_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let scene = generate(&SyntheticConfig {
        num_images: 8,
        ..Default::default()
    });
    let cloud = scene.reconstruction.to_point_cloud();
    let path = dir.path().join("labelled.ply");
    write_labelled_ply(&path, &cloud, &scene.point_labels).unwrap();
    assert_eq!(
        import_labels(&path, cloud.len(), None).unwrap(),
        scene.point_labels
    );
    let back = tourlabel::io::ply::read_ply_path(&path).unwrap();
    assert_eq!(back.positions, cloud.positions);
    // A PLY without labels is refused with its name.
    let plain = dir.path().join("plain.ply");
    tourlabel::io::ply::write_ply_path(&plain, &cloud).unwrap();
    let err = read_ply_labels(&plain, cloud.len())
        .unwrap_err()
        .to_string();
    assert!(err.contains("plain.ply") && err.contains("label"), "{err}");
    let err = read_ply_labels(&path, cloud.len() + 2)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(&format!("{} points", cloud.len() + 2)),
        "{err}"
    );
}

#[test]
fn kitti_round_trip_keeps_class_and_instance() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, _) = scene_labels();
    let instances: Vec<u32> = (0..labels.len() as u32).map(|i| i % 700).collect();
    let path = dir.path().join("000000.label");
    write_kitti_labels(&path, &labels, Some(&instances)).unwrap();
    assert_eq!(
        std::fs::metadata(&path).unwrap().len(),
        labels.len() as u64 * 4
    );
    let raw = std::fs::read(&path).unwrap();
    let first = u32::from_le_bytes(raw[4..8].try_into().unwrap());
    assert_eq!((first & 0xFFFF, first >> 16), (labels[1], instances[1]));
    let (back, inst) = read_kitti_labels_with_instances(&path, labels.len()).unwrap();
    assert_eq!(back, labels);
    assert_eq!(inst, instances);
    assert_eq!(import_labels(&path, labels.len(), None).unwrap(), labels);
}

#[test]
fn csv_round_trip_by_index_and_by_point_id() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, ids) = scene_labels();
    let by_index = dir.path().join("by_index.csv");
    write_csv_labels(&by_index, &labels, None).unwrap();
    let text = std::fs::read_to_string(&by_index).unwrap();
    assert!(text.starts_with("point_id,label\n0,"));
    assert_eq!(
        read_csv_labels(&by_index, labels.len(), None).unwrap(),
        labels
    );

    let by_id = dir.path().join("by_id.csv");
    write_csv_labels(&by_id, &labels, Some(&ids)).unwrap();
    let second_line = std::fs::read_to_string(&by_id)
        .unwrap()
        .lines()
        .nth(1)
        .unwrap()
        .to_string();
    assert_eq!(second_line, format!("{},{}", ids[0].0, labels[0]));
    assert_eq!(
        import_labels(&by_id, labels.len(), Some(&ids)).unwrap(),
        labels
    );
    // Rows may come in any order when matched by id.
    let mut lines: Vec<String> = std::fs::read_to_string(&by_id)
        .unwrap()
        .lines()
        .map(String::from)
        .collect();
    lines[1..].reverse();
    std::fs::write(&by_id, lines.join("\n")).unwrap();
    assert_eq!(
        read_csv_labels(&by_id, labels.len(), Some(&ids)).unwrap(),
        labels
    );
}

#[test]
fn label_table_and_counts_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["table.toml", "table.json"] {
        let p = dir.path().join(name);
        write_label_table(&p, &table()).unwrap();
        assert_eq!(read_label_table(&p).unwrap(), table());
    }
    let (labels, _) = scene_labels();
    let p = dir.path().join("counts.csv");
    write_label_counts(&p, &labels, &table()).unwrap();
    let rows = read_label_counts(&p).unwrap();
    assert_eq!(rows.len(), table().len());
    let layers = LabelLayers::from_ground_truth(labels.clone()).unwrap();
    for (id, name, count) in rows {
        assert_eq!(name, LabelTable::builtin().name(id));
        assert_eq!(count, layers.count(id), "label {id}");
    }
    assert_eq!(
        layers.counts().iter().map(|c| c.1).sum::<u64>(),
        labels.len() as u64
    );
}

/// Import `path` for a cloud of `expected` points into `layers` the way the app does: a new
/// vector, applied as one operation only on success.
fn import_into(
    layers: &mut LabelLayers,
    history: &mut History,
    path: &Path,
    expected: usize,
) -> Result<(), String> {
    let labels = import_labels(path, expected, None).map_err(|e| e.to_string())?;
    history
        .replace_all(layers, &labels, "import")
        .map_err(|e| e.to_string())?;
    Ok(())
}

#[test]
fn wrong_length_and_corrupt_files_are_refused_and_memory_is_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let (labels, ids) = scene_labels();
    let n = labels.len();
    let mut layers =
        LabelLayers::from_ground_truth(labels.iter().map(|&l| (l + 1) % 12).collect()).unwrap();
    let before = layers.ground_truth().to_vec();
    let mut history = History::new();

    let short = &labels[..n - 7];
    let kitti = dir.path().join("short.label");
    write_kitti_labels(&kitti, short, None).unwrap();
    let csv = dir.path().join("short.csv");
    write_csv_labels(&csv, short, None).unwrap();
    let side = dir.path().join("short.labels");
    save_labels(&side, short, None, &table(), 0, None).unwrap();
    for p in [&kitti, &csv, &side] {
        let err = import_into(&mut layers, &mut history, p, n).unwrap_err();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(err.contains(&name), "{err}");
        assert!(
            err.contains(&format!("{} labels", n - 7)) && err.contains(&format!("{n} points")),
            "{err}"
        );
        assert_eq!(layers.ground_truth(), &before[..]);
    }

    // A KITTI file cut mid-value, a damaged sidecar, a sidecar cut short, CSV garbage.
    let odd = dir.path().join("odd.label");
    std::fs::write(&odd, &std::fs::read(&kitti).unwrap()[..10]).unwrap();
    let damaged = dir.path().join("damaged.labels");
    save_labels(&damaged, &labels, Some(&ids), &table(), 0, None).unwrap();
    let mut bytes = std::fs::read(&damaged).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 1;
    std::fs::write(&damaged, &bytes).unwrap();
    let cut = dir.path().join("cut.tourlabel");
    save_labels(&cut, &labels, None, &table(), 0, None).unwrap();
    let bytes = std::fs::read(&cut).unwrap();
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let garbage = dir.path().join("garbage.csv");
    std::fs::write(&garbage, "point_id,label\n0,3\n1,x\n").unwrap();
    let dup = dir.path().join("dup.csv");
    std::fs::write(&dup, "point_id,label\n0,3\n0,4\n").unwrap();
    let unknown = dir.path().join("labels.txt");
    std::fs::write(&unknown, "1\n").unwrap();
    for p in [&odd, &damaged, &cut, &garbage, &dup, &unknown] {
        let err = import_into(&mut layers, &mut history, p, n).unwrap_err();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(err.contains(&name), "{err}");
        assert_eq!(layers.ground_truth(), &before[..]);
    }
    assert!(!history.can_undo());

    // A good file is applied as one undoable operation.
    let good = dir.path().join("good.label");
    write_kitti_labels(&good, &labels, None).unwrap();
    import_into(&mut layers, &mut history, &good, n).unwrap();
    assert_eq!(layers.ground_truth(), &labels[..]);
    history.undo(&mut layers);
    assert_eq!(layers.ground_truth(), &before[..]);
}
