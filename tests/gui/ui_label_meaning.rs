//! Opening a cloud whose label ids could mean several things: the app asks (NYU40 preselected for
//! a file named *_nyu40.ply with ids past the final table), a choice that cannot read every id
//! says why and keeps asking, the answer maps the ids onto the chosen layer, and it is
//! remembered for the file: opening it again asks nothing.
#![cfg(feature = "gui")]
#![allow(clippy::unwrap_used)]

use crate::common;

use std::time::Duration;

use egui_kittest::kittest::Queryable;
use tourlabel::io::label_meaning::LabelMapping;
use tourlabel::io::ply::write_ply_path;
use tourlabel::labels::LabelTable;
use tourlabel::scene::PointCloud;
use tourlabel::ui::loader::{FileLabelsAs, LoadSource};
use tourlabel::ui::ViewerSettings;

/// A small cloud with NYU40 ids: walls (1), beds (4), lamps (35), not annotated (0).
fn nyu40_cloud(path: &std::path::Path) -> Vec<u32> {
    let ids: Vec<u32> = (0..400u32)
        .map(|i| [1, 4, 35, 0][(i % 4) as usize])
        .collect();
    let mut cloud = PointCloud::with_capacity(ids.len());
    for (i, _) in ids.iter().enumerate() {
        let f = i as f32;
        cloud.positions.push([
            f % 20.0 * 0.1,
            (f / 20.0).floor() * 0.1,
            (i % 4) as f32 * 0.3,
        ]);
        cloud.colors.push([120, 110, 100]);
    }
    cloud.labels = Some(ids.clone());
    write_ply_path(path, &cloud).unwrap();
    ids
}

#[test]
fn a_file_that_leaves_doubt_asks_and_the_answer_is_remembered() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("room_nyu40.ply");
    let ids = nyu40_cloud(&path);
    let source = LoadSource::Path(path.clone());
    let size = egui::vec2(1000.0, 800.0);
    let mut h = common::ui::app_harness_with(ViewerSettings::default(), vec![source.clone()], size);
    common::ui::step_until(&mut h, "the question", Duration::from_secs(60), |app| {
        !app.panels.label_question.pending.is_empty()
    });
    assert!(
        h.state().session.layers.is_empty(),
        "nothing opens before the answer"
    );
    assert_eq!(
        h.state().panels.label_question.pending[0].mapping,
        LabelMapping::Nyu40
    );
    h.get_by_label_contains("file name says").hover();
    if let Ok(img) = h.render() {
        let _ = img.save(std::env::temp_dir().join("tourlabel-ui-label-meaning.png"));
    }
    // final ids cannot read 35: the window says so and keeps asking
    h.get_by_label_contains("tourlabel label ids").click();
    h.run_steps(2);
    h.get_by_label("Open").click();
    h.run_steps(2);
    assert_eq!(h.state().panels.label_question.pending.len(), 1);
    h.get_by_label_contains("are not tourlabel label ids");
    // NYU40 as the ground truth
    h.get_by_label("NYU40 class ids (ScanNet, 0-40)  (likeliest)")
        .click();
    h.run_steps(2);
    h.get_by_label("Ground truth").click();
    h.run_steps(2);
    let p = &h.state().panels.label_question.pending[0];
    assert_eq!(
        (p.mapping, p.layer),
        (LabelMapping::Nyu40, FileLabelsAs::GroundTruth)
    );
    assert!(p.problem.is_none(), "a new choice clears the old problem");
    h.get_by_label("Open").click();
    common::ui::step_until(&mut h, "the layer", Duration::from_secs(60), |app| {
        !app.is_loading() && app.session.layers.len() == 1
    });
    let table = LabelTable::builtin();
    let want: Vec<u32> = ids.iter().map(|&i| table.nyu40_to_final(i)).collect();
    let layer = &h.state().session.layers[0];
    assert_eq!(layer.labels.layers.ground_truth(), &want[..]);
    assert!(layer.labels.layers.prediction().is_none());
    let settings = h.state().settings.clone();
    let remembered: Vec<_> = settings.label_meanings.values().copied().collect();
    assert_eq!(remembered.len(), 1);
    assert_eq!(remembered[0].mapping, LabelMapping::Nyu40);
    assert_eq!(remembered[0].layer, FileLabelsAs::GroundTruth);
    // the next session remembers: no question, same labels
    let mut again = common::ui::app_harness_with(settings, vec![source], size);
    common::ui::step_until(
        &mut again,
        "the layer again",
        Duration::from_secs(60),
        |app| !app.is_loading() && app.session.layers.len() == 1,
    );
    assert!(again.state().panels.label_question.pending.is_empty());
    assert_eq!(
        again.state().session.layers[0].labels.layers.ground_truth(),
        &want[..]
    );
}

#[test]
fn final_ids_open_without_a_question_and_without_labels_drops_them() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.ply");
    let mut cloud = PointCloud::with_capacity(3);
    for i in 0..3u8 {
        cloud.positions.push([f32::from(i), 0.0, 0.0]);
        cloud.colors.push([i, i, i]);
    }
    cloud.labels = Some(vec![0, 3, 12]);
    write_ply_path(&plain, &cloud).unwrap();
    let doubtful = dir.path().join("other.ply");
    cloud.labels = Some(vec![0, 30, 12]);
    write_ply_path(&doubtful, &cloud).unwrap();
    let sources = vec![LoadSource::Path(plain), LoadSource::Path(doubtful)];
    let mut h =
        common::ui::app_harness_with(ViewerSettings::default(), sources, egui::vec2(900.0, 700.0));
    common::ui::step_until(
        &mut h,
        "one layer and one question",
        Duration::from_secs(60),
        |app| {
            !app.is_loading()
                && app.session.layers.len() == 1
                && app.panels.label_question.pending.len() == 1
        },
    );
    assert_eq!(
        h.state().session.layers[0].cloud.labels.as_deref(),
        Some(&[0, 3, 12][..])
    );
    h.get_by_label_contains("ids go up to 30");
    h.get_by_label("Open without labels").click();
    common::ui::step_until(&mut h, "the second layer", Duration::from_secs(60), |app| {
        !app.is_loading() && app.session.layers.len() == 2
    });
    assert!(h.state().session.layers[1].cloud.labels.is_none());
    assert!(
        h.state().settings.label_meanings.is_empty(),
        "no answer to remember"
    );
}

#[test]
fn labels_go_back_into_a_las_file_in_the_ids_it_was_read_with() {
    use tourlabel::io::cloud::{read_cloud_path, write_cloud_path, WriteOptions};
    use tourlabel::io::label_meaning::LabelMapper;
    use tourlabel::progress::Progress;
    use tourlabel::ui::DialogPurpose;
    let dir = tempfile::tempdir().unwrap();
    let las = dir.path().join("tile.las");
    let mut cloud = PointCloud::with_capacity(300);
    for i in 0..300u32 {
        let f = i as f32;
        cloud.positions.push([f % 10.0, (f / 10.0).floor(), 0.0]);
        cloud.colors.push([90, 90, 90]);
    }
    // ASPRS: 2 ground, 6 building, 1 unclassified
    let classes: Vec<u32> = (0..300u32).map(|i| [2, 6, 1][(i % 3) as usize]).collect();
    write_cloud_path(
        &las,
        &cloud,
        [0.0; 3],
        Some(&classes),
        WriteOptions::default(),
    )
    .unwrap();
    let mut h = common::ui::app_harness_with(
        ViewerSettings::default(),
        vec![LoadSource::Path(las.clone())],
        egui::vec2(1000.0, 800.0),
    );
    common::ui::step_until(&mut h, "the question", Duration::from_secs(60), |app| {
        !app.panels.label_question.pending.is_empty()
    });
    assert_eq!(
        h.state().panels.label_question.pending[0].mapping,
        LabelMapping::Asprs
    );
    h.get_by_label("Ground truth").click();
    h.run_steps(2);
    h.get_by_label("Open").click();
    common::ui::step_until(&mut h, "the layer", Duration::from_secs(60), |app| {
        !app.is_loading() && app.session.layers.len() == 1
    });
    let table = LabelTable::builtin();
    let asprs = LabelMapper::new(LabelMapping::Asprs, table.clone(), None).unwrap();
    let gt = h.state().session.layers[0]
        .labels
        .layers
        .ground_truth()
        .to_vec();
    assert_eq!(gt, asprs.to_final(&classes, &las).unwrap());
    // Labels > Export ground truth > into the cloud file: ASPRS classes again, remembered
    let out = dir.path().join("tile.labelled.las");
    let ctx = h.ctx.clone();
    h.state_mut()
        .file_chosen(DialogPurpose::ExportIntoCloud, out.clone(), &ctx);
    let back = read_cloud_path(&out, &Progress::new()).unwrap().cloud;
    // ground and building both read as background, which the ASPRS table writes as class 75
    let want = asprs.from_final(&gt, &out).unwrap();
    assert_eq!(back.labels.as_deref(), Some(&want[..]));
    assert!(want.iter().all(|&c| c == 1 || c == 75), "{want:?}");
    let m = h.state().remembered_choice(&out).unwrap();
    assert_eq!(
        (m.mapping, m.layer),
        (LabelMapping::Asprs, FileLabelsAs::GroundTruth)
    );
    // Labels > Import prediction from that LAS: read as ASPRS (remembered), mapped to final ids
    h.state_mut()
        .file_chosen(DialogPurpose::ImportPrediction, out, &ctx);
    h.run_steps(2);
    let layer = &h.state().session.layers[0];
    assert_eq!(layer.labels.layers.prediction(), Some(&gt[..]));
}
