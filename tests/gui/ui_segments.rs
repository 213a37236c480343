//! The segment tool and the planes list through egui_kittest on the demo room: choosing the tool
//! computes the superpoints in the background, hovering highlights the segment under the mouse,
//! a click paints that segment whole as one undo step, the level slider coarsens them, and a
//! detected plane is labelled with one click.
#![cfg(feature = "gui")]

use crate::common;

use std::time::Duration;

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use tourlabel::ui::paint::Tool;
use tourlabel::ui::TourlabelApp;

fn step_until(
    harness: &mut Harness<'static, TourlabelApp>,
    what: &str,
    done: impl Fn(&TourlabelApp) -> bool,
) {
    common::ui::step_until(harness, what, Duration::from_secs(120), done);
}

fn demo() -> Harness<'static, TourlabelApp> {
    let mut harness = common::ui::app_harness(Vec::new(), egui::vec2(1000.0, 900.0));
    step_until(&mut harness, "the demo loads", |app| !app.is_loading());
    harness
}

fn view_centre() -> egui::Pos2 {
    egui::pos2(500.0, 420.0)
}

#[test]
fn hover_highlights_a_superpoint_and_a_click_paints_it_whole_as_one_undo_step() {
    let mut harness = demo();
    harness.state_mut().set_tool(Tool::Segment);
    harness.state_mut().tools.label = 9;
    step_until(&mut harness, "the superpoints are computed", |app| {
        app.session.layers[0].view.segments.superpoints.is_some()
    });
    assert!(
        harness
            .query_all_by_label_contains("segments at this level")
            .count()
            >= 1,
        "the panel shows the level and its segment count"
    );
    harness.hover_at(view_centre());
    harness.run_steps(2);
    if let Ok(img) = harness.render() {
        let _ = img.save(std::env::temp_dir().join("tourlabel-ui-segment-hover.png"));
    }
    let hovered = harness
        .state()
        .tools
        .hover_point
        .expect("a point under the mouse");
    let segment = {
        let seg = &harness.state().session.layers[0].view.segments;
        seg.preview_points(Some(hovered))
            .expect("the hovered segment is previewed")
    };
    assert!(
        segment.len() > 1,
        "a segment, not a point: {}",
        segment.len()
    );
    let layers = &harness.state().session.layers[0].labels.layers;
    let already = segment
        .iter()
        .filter(|&&i| layers.ground_truth()[i as usize] == 9)
        .count() as u64;
    let before = layers.count(9);
    let entries_before = harness.state().session.layers[0]
        .labels
        .history
        .entries()
        .len();
    harness.drag_at(view_centre());
    harness.step();
    harness.drop_at(view_centre());
    harness.run_steps(2);
    let after = harness.state().session.layers[0].labels.layers.count(9);
    assert_eq!(
        after,
        before + segment.len() as u64 - already,
        "the whole segment is painted"
    );
    for &i in &segment {
        assert_eq!(
            harness.state().session.layers[0]
                .labels
                .layers
                .ground_truth()[i as usize],
            9
        );
    }
    let entries = harness.state().session.layers[0].labels.history.entries();
    assert_eq!(entries.len(), entries_before + 1, "one undo step");
    assert_eq!(entries.last().map(|e| e.name.as_str()), Some("segment"));
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    let history: Vec<(String, usize, bool)> = harness.state().session.layers[0]
        .labels
        .history
        .entries()
        .iter()
        .map(|e| (e.name.clone(), e.point_count, e.applied))
        .collect();
    assert_eq!(
        harness.state().session.layers[0].labels.layers.count(9),
        before,
        "Ctrl+Z restores; history {history:?}"
    );

    // a coarser level has fewer, larger segments
    let sp = harness.state().session.layers[0]
        .view
        .segments
        .superpoints
        .clone()
        .expect("computed");
    assert!(sp.segment_count(2) < sp.segment_count(0));
    harness.state_mut().session.layers[0]
        .view
        .segments
        .set_level(2);
    harness.run_steps(1);
    let coarse = harness.state().session.layers[0]
        .view
        .segments
        .preview_points(Some(hovered))
        .expect("segment");
    assert!(coarse.len() >= segment.len());
}

#[test]
fn find_planes_lists_the_floor_and_labels_it_in_one_click() {
    let mut harness = demo();
    harness
        .state_mut()
        .viewports
        .camera
        .set_up(tourlabel::render::UpAxis::PosZ);
    harness.get_by_label("Find planes").click();
    harness.run_steps(1);
    step_until(&mut harness, "planes are found", |app| {
        app.session.layers[0].view.segments.planes.is_some()
    });
    let planes = harness.state().session.layers[0]
        .view
        .segments
        .planes
        .clone()
        .expect("planes");
    assert!(!planes.is_empty());
    let k = planes
        .iter()
        .position(|p| p.orientation == tourlabel::annotate::planes::Orientation::Horizontal)
        .expect("a horizontal plane (the floor)");
    assert!(
        harness.query_all_by_label_contains("horizontal").count() >= 1,
        "the list says which planes are horizontal"
    );
    harness.state_mut().tools.label = tourlabel::labels::BACKGROUND;
    harness.run_steps(2);
    // hovering a row previews that plane in the view
    let row = format!("{} horizontal", k + 1);
    let row_node = harness.get_by_label_contains(&row);
    row_node.hover();
    harness.run_steps(2);
    let preview = harness.state().session.layers[0]
        .view
        .segments
        .preview_points(None)
        .expect("the hovered plane is previewed");
    assert_eq!(
        preview, planes[k].points,
        "the preview is the hovered plane's points"
    );
    let before = harness.state().session.layers[0]
        .labels
        .layers
        .ground_truth()
        .to_vec();
    if let Ok(img) = harness.render() {
        let _ = img.save(std::env::temp_dir().join("tourlabel-ui-planes.png"));
    }
    let label_buttons: Vec<_> = harness
        .query_all_by_label_contains("label background")
        .collect();
    assert_eq!(label_buttons.len(), planes.len(), "one button per plane");
    label_buttons[k].click();
    harness.run_steps(2);
    let gt = harness.state().session.layers[0]
        .labels
        .layers
        .ground_truth()
        .to_vec();
    assert!(
        planes[k]
            .points
            .iter()
            .all(|&i| gt[i as usize] == tourlabel::labels::BACKGROUND),
        "every floor point is background now"
    );
    let entries = harness.state().session.layers[0].labels.history.entries();
    assert!(entries.last().is_some_and(|e| e.name.starts_with("plane")));
    // one click is one undo step
    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    assert_eq!(
        harness.state().session.layers[0]
            .labels
            .layers
            .ground_truth(),
        &before[..]
    );
}

#[test]
fn accept_prediction_for_the_active_label_from_the_labels_menu() {
    let mut harness = demo();
    let chair = 4;
    harness.state_mut().tools.label = chair;
    harness.run_steps(1);
    let prediction = harness.state().session.layers[0]
        .labels
        .layers
        .prediction()
        .expect("the demo has a prediction")
        .to_vec();
    let before = harness.state().session.layers[0]
        .labels
        .layers
        .ground_truth()
        .to_vec();
    open_labels_menu(&mut harness);
    harness.get_by_label("Accept prediction").hover();
    harness.run_steps(2);
    harness.get_by_label("for the active label").click();
    harness.run_steps(2);
    let after = harness.state().session.layers[0]
        .labels
        .layers
        .ground_truth()
        .to_vec();
    for i in 0..after.len() {
        if prediction[i] == chair {
            assert_eq!(after[i], chair, "point {i} predicted chair is chair now");
        } else {
            assert_eq!(
                after[i], before[i],
                "point {i} not predicted chair is untouched"
            );
        }
    }
    assert_ne!(after, before, "something changed");
    let entries = harness.state().session.layers[0].labels.history.entries();
    assert_eq!(
        entries.last().map(|e| e.name.as_str()),
        Some("accept prediction (class)")
    );
}

/// Open the Labels menu (the menu, not the right panel's heading of the same name).
fn open_labels_menu(harness: &mut Harness<'static, TourlabelApp>) {
    let candidates = harness.query_all_by_label("Labels").count();
    for k in 0..candidates {
        if let Some(node) = harness.query_all_by_label("Labels").nth(k) {
            node.click();
        }
        harness.run_steps(2);
        if harness.query_by_label("Accept prediction").is_some() {
            return;
        }
    }
}

#[test]
fn accept_by_superpoint_leaves_the_wall_and_floor_noise_alone() {
    // The demo's prediction is its truth with 15% of the labels changed at random, walls and
    // floor (unlabelled in the truth) included. Starting from an empty ground truth, accepting
    // "where it agrees with its superpoint" must take the objects and leave that noise.
    let mut harness = demo();
    let table = harness.state().session.table.clone();
    let truth = harness.state().session.layers[0]
        .labels
        .layers
        .ground_truth()
        .to_vec();
    let prediction = harness.state().session.layers[0]
        .labels
        .layers
        .prediction()
        .expect("the demo has a prediction")
        .to_vec();
    let empty = vec![0; truth.len()];
    harness.state_mut().session.layers[0]
        .labels
        .replace_ground_truth(&empty, "clear", &table)
        .expect("clear the ground truth");
    harness.state_mut().set_tool(Tool::Segment);
    step_until(&mut harness, "the superpoints are computed", |app| {
        app.session.layers[0].view.segments.superpoints.is_some()
    });
    open_labels_menu(&mut harness);
    harness.get_by_label("Accept prediction").hover();
    harness.run_steps(2);
    harness
        .get_by_label("where it agrees with its superpoint")
        .click();
    harness.run_steps(3);
    if let Some(dir) = std::env::var_os("UI_TEST_KEEP") {
        if let Ok(img) = harness.render() {
            let _ = img.save(std::path::Path::new(&dir).join("accept-by-superpoint.png"));
        }
    }
    let after = harness.state().session.layers[0]
        .labels
        .layers
        .ground_truth()
        .to_vec();
    let noise_on_surfaces = (0..truth.len())
        .filter(|&i| truth[i] == 0 && prediction[i] != 0)
        .count();
    let accepted_on_surfaces = (0..truth.len())
        .filter(|&i| truth[i] == 0 && after[i] != 0)
        .count();
    assert!(
        noise_on_surfaces > 500,
        "the demo has wall and floor noise to leave: {noise_on_surfaces}"
    );
    assert!(
        accepted_on_surfaces * 50 <= noise_on_surfaces,
        "{accepted_on_surfaces} of {noise_on_surfaces} noisy wall/floor points were accepted"
    );
    let objects = truth.iter().filter(|&&l| l != 0).count();
    let accepted = after.iter().filter(|&&l| l != 0).count();
    let right = (0..truth.len())
        .filter(|&i| after[i] != 0 && after[i] == truth[i])
        .count();
    assert!(
        accepted * 2 > objects,
        "most object points are accepted: {accepted} of {objects}"
    );
    assert!(
        right * 100 >= accepted * 97,
        "what is accepted is right: {right} of {accepted}"
    );
    let entries = harness.state().session.layers[0].labels.history.entries();
    assert_eq!(
        entries.last().map(|e| e.name.as_str()),
        Some("accept prediction (agrees with segment)")
    );
}

#[test]
fn opening_a_tour_opens_its_reconstruction_and_results_as_layers() {
    use tourlabel::ui::loader::LoadSource;
    let dir = tempfile::tempdir().expect("tempdir");
    let frames = dir.path().join("frames in");
    std::fs::create_dir_all(&frames).expect("frames dir");
    for k in 0..2 {
        image::RgbImage::from_pixel(32, 24, image::Rgb([100, 120, 140]))
            .save(frames.join(format!("{k:05}.png")))
            .expect("frame");
    }
    let tour_dir = dir.path().join("tour");
    tourlabel::tour::Tour::create(&frames, &tour_dir).expect("a tour from frames");
    // what the pipeline leaves: the original model in colmap/original/sparse/0 and a result
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig::default());
    let sparse = tour_dir.join("colmap/original/sparse/0");
    std::fs::create_dir_all(&sparse).expect("sparse dir");
    tourlabel::io::colmap::write_model_bin(&sparse, &scene.reconstruction).expect("model");
    let result = tour_dir.join("results/csail-bp");
    std::fs::create_dir_all(&result).expect("results dir");
    let mut cloud = scene.reconstruction.to_point_cloud();
    cloud.labels = Some(scene.point_labels.clone());
    tourlabel::io::ply::write_ply_path(&result.join("csail-bp.ply"), &cloud).expect("result ply");

    let mut harness = common::ui::app_harness(
        vec![LoadSource::Path(tour_dir.clone())],
        egui::vec2(1000.0, 900.0),
    );
    step_until(&mut harness, "the tour's clouds load", |app| {
        !app.is_loading() && app.session.layers.len() >= 2
    });
    let names: Vec<String> = harness
        .state()
        .session
        .layers
        .iter()
        .map(|l| l.name.clone())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    let sources: Vec<LoadSource> = harness
        .state()
        .session
        .layers
        .iter()
        .map(|l| l.view.source.clone())
        .collect();
    assert!(
        sources.contains(&LoadSource::Path(tour_dir.join("colmap/original"))),
        "{sources:?}"
    );
    assert!(
        sources.contains(&LoadSource::Path(result.join("csail-bp.ply"))),
        "{sources:?}"
    );
    let original = harness
        .state()
        .session
        .layers
        .iter()
        .find(|l| l.view.source == LoadSource::Path(tour_dir.join("colmap/original")))
        .expect("the original model");
    assert_eq!(original.cloud.len(), scene.reconstruction.points3d.len());

    // the same through the pipeline window's own Tour > Open tour folder... (on the demo)
    let mut harness = demo();
    harness.state_mut().panels.pipeline.open_tour(&tour_dir);
    step_until(
        &mut harness,
        "the tour's clouds load beside the demo",
        |app| !app.is_loading() && app.session.layers.len() >= 3,
    );
    assert_eq!(harness.state().session.layers.len(), 3);
}
