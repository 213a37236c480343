//! UI tests with egui_kittest on a real wgpu adapter (lavapipe in CI): the app opens the demo
//! scene, the layers panel lists it, switching the colour mode changes the rendered view, the
//! mouse and keys move the camera, a simulated brush stroke paints ground truth (counts, live
//! IoU and the rendered image change) and Ctrl+Z restores it, side-by-side viewports render,
//! and autosaved edits of a PLY are offered for recovery in a new session.
#![cfg(feature = "gui")]

use crate::common;

use std::time::{Duration, Instant};

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use tourlabel::render::ColorMode;
use tourlabel::ui::TourlabelApp;

/// The app on `sources` (the demo when empty) in a 900 x 560 harness, once loading is done.
fn loaded_harness(
    sources: Vec<tourlabel::ui::loader::LoadSource>,
) -> Harness<'static, TourlabelApp> {
    let mut harness = common::ui::app_harness(sources, egui::vec2(900.0, 560.0));
    let start = Instant::now();
    while harness.state().is_loading() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the sources did not load within 60 s"
        );
        std::thread::sleep(Duration::from_millis(50));
        harness.step();
    }
    harness.run_steps(3);
    harness
}

fn demo_harness() -> Harness<'static, TourlabelApp> {
    loaded_harness(Vec::new())
}

/// Pixels of the central view (between the side panels).
fn view_pixels(img: &image::RgbaImage) -> Vec<[u8; 3]> {
    let (w, h) = img.dimensions();
    let mut out = Vec::new();
    for y in h / 4..3 * h / 4 {
        for x in (w * 2 / 5)..(w * 3 / 5) {
            let p = img.get_pixel(x, y);
            out.push([p[0], p[1], p[2]]);
        }
    }
    out
}

#[test]
fn demo_opens_lists_its_layer_and_colour_modes_change_the_view() {
    let mut harness = demo_harness();
    assert_eq!(
        harness.state().session.layers.len(),
        1,
        "the demo layer is loaded"
    );
    assert!(
        harness.query_all_by_label("demo room (synthetic)").count() >= 1,
        "the layers panel lists the demo"
    );
    let layer = &harness.state().session.layers[0];
    assert!(
        layer.iou().is_some(),
        "the demo has prediction and ground truth, so an IoU table"
    );
    assert!(
        harness.query_all_by_label_contains("mIoU").count() >= 1,
        "the IoU table shows an mIoU"
    );

    let table = tourlabel::labels::LabelTable::builtin();
    let label_colours: Vec<[u8; 3]> = table
        .labels()
        .iter()
        .filter(|l| l.id != 0)
        .map(|l| tourlabel::labels::ColourScheme::default().color(&table, l.id))
        .collect();
    let count = |pixels: &[[u8; 3]], colours: &[[u8; 3]]| {
        pixels.iter().filter(|p| colours.contains(p)).count()
    };

    let label_img = harness.render().expect("render");
    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        label_img
            .save(std::path::Path::new(&dir).join("ui_label.png"))
            .ok();
    }
    let label_px = view_pixels(&label_img);
    assert!(
        count(&label_px, &label_colours) > 500,
        "label colours are drawn in the view"
    );

    harness.state_mut().set_color_mode_all(ColorMode::Error);
    harness.run_steps(2);
    let error_img = harness.render().expect("render");
    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        error_img
            .save(std::path::Path::new(&dir).join("ui_error.png"))
            .ok();
    }
    let error_px = view_pixels(&error_img);
    use tourlabel::render::{ERROR_CORRECT, ERROR_WRONG};
    let correct = count(&error_px, &[ERROR_CORRECT]);
    let wrong = count(&error_px, &[ERROR_WRONG]);
    assert!(
        correct > 500 && wrong > 20,
        "error view shows correct ({correct}) and wrong ({wrong}) points"
    );
    assert!(
        correct > 2 * wrong,
        "about 15% of labels are corrupted: {correct} correct vs {wrong} wrong pixels"
    );
    assert_ne!(
        label_px, error_px,
        "switching colour mode changes the image"
    );
}

/// Centre of the central view in the 900 x 560 harness (left panel 250, right panel 280).
fn view_centre() -> egui::Pos2 {
    egui::pos2(440.0, 300.0)
}

fn drag(
    harness: &mut Harness<'static, TourlabelApp>,
    from: egui::Pos2,
    to: egui::Pos2,
    steps: usize,
) {
    harness.hover_at(from);
    harness.step();
    harness.drag_at(from);
    harness.step();
    for k in 1..=steps {
        let t = k as f32 / steps as f32;
        harness.hover_at(from + (to - from) * t);
        harness.step();
    }
    harness.drop_at(to);
    harness.step();
}

#[test]
fn mouse_drag_rotates_wheel_zooms_and_r_resets_the_camera() {
    let mut harness = demo_harness();
    let start = harness.state().viewports.camera;
    let c = view_centre();
    drag(&mut harness, c, c + egui::vec2(80.0, 0.0), 8);
    let rotated = harness.state().viewports.camera;
    assert!(
        (rotated.yaw - start.yaw).abs() > 0.05,
        "dragging rotates: yaw {} -> {}",
        start.yaw,
        rotated.yaw
    );
    assert_eq!(rotated.distance, start.distance, "rotating does not zoom");

    harness.hover_at(c);
    harness.event(egui::Event::MouseWheel {
        unit: egui::MouseWheelUnit::Point,
        delta: egui::vec2(0.0, 200.0),
        phase: egui::TouchPhase::Move,
        source: egui::MouseWheelSource::Wheel,
        modifiers: egui::Modifiers::NONE,
    });
    harness.run_steps(20);
    let zoomed = harness.state().viewports.camera;
    assert!(
        zoomed.distance < rotated.distance * 0.9,
        "the wheel zooms in: {} -> {}",
        rotated.distance,
        zoomed.distance
    );

    harness.key_press(egui::Key::R);
    harness.run_steps(2);
    let reset = harness.state().viewports.camera;
    assert!(
        (reset.yaw - start.yaw).abs() < 1e-5,
        "R goes back to the fitted view"
    );
    assert!((reset.distance - start.distance).abs() < 1e-4 * start.distance);
}

fn gt_count(harness: &Harness<'static, TourlabelApp>, label: u32) -> u64 {
    harness.state().session.layers[0].labels.layers.count(label)
}

#[test]
fn a_brush_stroke_paints_ground_truth_live_and_ctrl_z_restores_it() {
    use tourlabel::ui::paint::{Tool, ToolAction};
    let mut harness = demo_harness();
    let table = tourlabel::labels::LabelTable::builtin();
    // Paint with a label the demo's ground truth does not have much of under the view centre:
    // the one with the fewest ground-truth points.
    let label = table
        .labels()
        .iter()
        .filter(|l| l.id != 0)
        .min_by_key(|l| gt_count(&harness, l.id))
        .map(|l| l.id)
        .unwrap();
    let colour = harness.state().label_color(label);
    harness.state_mut().set_tool(Tool::Brush);
    {
        let app = harness.state_mut();
        app.tools.label = label;
        app.tools.settings.action = ToolAction::Paint;
        app.tools.settings.brush_radius = 25.0;
    }
    harness.run_steps(2);
    assert_eq!(
        harness.state().session.layers[0].view.color_mode,
        ColorMode::Overlay,
        "painting shows the ground truth over the RGB"
    );
    let before_counts: Vec<u64> = (0..=table.max_id())
        .map(|l| gt_count(&harness, l))
        .collect();
    let before_scores = harness.state().session.layers[0]
        .labels
        .scores
        .clone()
        .unwrap();
    let before_img = harness.render().expect("render");
    let before_px = count_colour(&view_pixels(&before_img), colour);

    let c = view_centre();
    drag(
        &mut harness,
        c - egui::vec2(60.0, 0.0),
        c + egui::vec2(60.0, 20.0),
        12,
    );
    harness.run_steps(2);

    let after = gt_count(&harness, label);
    assert!(
        after > before_counts[label as usize] + 50,
        "the stroke painted points: {} -> {after}",
        before_counts[label as usize]
    );
    let total: u64 = (0..=table.max_id()).map(|l| gt_count(&harness, l)).sum();
    assert_eq!(
        total,
        before_counts.iter().sum::<u64>(),
        "painting moves points between labels"
    );
    let layer = &harness.state().session.layers[0];
    assert_eq!(
        layer.labels.history.entries().len(),
        1,
        "one stroke is one undo step"
    );
    let live = layer.labels.scores.clone().unwrap();
    let full = tourlabel::eval::standard_iou(
        layer.labels.layers.ground_truth(),
        layer.labels.layers.prediction().unwrap(),
        &table,
    )
    .unwrap();
    assert_eq!(live, full, "the live IoU equals a full recomputation");
    assert_ne!(live, before_scores, "painting changed the IoU");
    let after_img = harness.render().expect("render");
    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        after_img
            .save(std::path::Path::new(&dir).join("ui_painted.png"))
            .ok();
    }
    let after_px = count_colour(&view_pixels(&after_img), colour);
    assert!(
        after_px > before_px + 200,
        "the painted label shows in the view: {before_px} -> {after_px} pixels"
    );

    harness.key_press_modifiers(egui::Modifiers::COMMAND, egui::Key::Z);
    harness.run_steps(2);
    let restored: Vec<u64> = (0..=table.max_id())
        .map(|l| gt_count(&harness, l))
        .collect();
    assert_eq!(restored, before_counts, "Ctrl+Z restores every count");
    assert_eq!(
        harness.state().session.layers[0]
            .labels
            .scores
            .clone()
            .unwrap(),
        before_scores,
        "and the IoU"
    );
    let undone_img = harness.render().expect("render");
    let undone_px = count_colour(&view_pixels(&undone_img), colour);
    assert!(
        undone_px < before_px + 50,
        "the view shows the restored labels: {undone_px} vs {before_px} pixels"
    );
    harness.key_press_modifiers(
        egui::Modifiers::COMMAND | egui::Modifiers::SHIFT,
        egui::Key::Z,
    );
    harness.run_steps(2);
    assert_eq!(
        gt_count(&harness, label),
        after,
        "Ctrl+Shift+Z redoes the stroke"
    );
}

fn count_colour(pixels: &[[u8; 3]], colour: [u8; 3]) -> usize {
    pixels.iter().filter(|p| **p == colour).count()
}

#[test]
fn side_by_side_viewports_show_ground_truth_and_prediction() {
    let mut harness = demo_harness();
    harness.state_mut().set_viewport_count(2);
    harness.run_steps(3);
    let img = harness.render().expect("render");
    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        img.save(std::path::Path::new(&dir).join("ui_split.png"))
            .ok();
    }
    let panes = &harness.state().viewports.panes;
    assert_eq!(panes[0].color_mode, Some(ColorMode::Overlay));
    assert_eq!(panes[1].color_mode, Some(ColorMode::Label));
    // Both halves of the central area show label colours.
    let table = tourlabel::labels::LabelTable::builtin();
    let colours: Vec<[u8; 3]> = table
        .labels()
        .iter()
        .filter(|l| l.id != 0)
        .map(|l| tourlabel::labels::ColourScheme::default().color(&table, l.id))
        .collect();
    let half = |x0: u32, x1: u32| {
        let mut n = 0;
        for y in 150..450 {
            for x in x0..x1 {
                let p = img.get_pixel(x, y);
                if colours.contains(&[p[0], p[1], p[2]]) {
                    n += 1;
                }
            }
        }
        n
    };
    let (left, right) = (half(260, 430), half(440, 610));
    assert!(
        left > 200 && right > 200,
        "both panes draw labels: {left}, {right}"
    );
    // Highlighting a class draws the error view's class colours.
    harness.state_mut().highlight_class(Some(1));
    harness.state_mut().set_viewport_count(1);
    harness.run_steps(3);
    let img = harness.render().expect("render");
    use tourlabel::render::{ERROR_CORRECT, ERROR_DIMMED};
    let px = view_pixels(&img);
    assert!(
        count_colour(&px, ERROR_DIMMED) > 500,
        "other classes are dimmed"
    );
    assert!(
        count_colour(&px, ERROR_CORRECT) > 20,
        "the class's true positives show"
    );
}

#[test]
fn autosaved_edits_of_a_ply_are_offered_for_recovery() {
    use tourlabel::ui::loader::LoadSource;
    let dir = std::env::temp_dir().join(format!("tl-ui-recovery-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ply = dir.join("room.ply");
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig {
        points_per_m2: 300.0,
        ..Default::default()
    });
    let cloud = scene.reconstruction.to_point_cloud();
    tourlabel::io::ply::write_ply_path(&ply, &cloud).unwrap();

    let open = |path: &std::path::Path| loaded_harness(vec![LoadSource::Path(path.to_path_buf())]);
    let mut first = open(&ply);
    let n = first.state().session.layers[0].cloud.len();
    let indices: Vec<u32> = (0..n as u32).step_by(7).collect();
    first.state_mut().tools.label = 3;
    first.state_mut().apply_paint_commands(
        vec![tourlabel::ui::paint::PaintCommand::Shape {
            indices: indices.clone(),
            name: "rectangle",
        }],
        false,
    );
    first.run_steps(2);
    assert_eq!(
        first.state().session.layers[0].labels.layers.count(3),
        indices.len() as u64
    );
    // The session "crashes": no save, the app is dropped after the journal flush interval.
    std::thread::sleep(Duration::from_millis(600));
    drop(first);

    let mut second = open(&ply);
    assert!(
        second.state().session.layers[0].labels.recovery.is_some(),
        "the journal's edits are offered"
    );
    assert!(second.query_all_by_label_contains("Recover").count() >= 1);
    second.get_by_label("Recover them").click();
    second.run_steps(3);
    let layer = &second.state().session.layers[0];
    assert_eq!(
        layer.labels.layers.count(3),
        indices.len() as u64,
        "every edit is back"
    );
    assert!(
        tourlabel::io::label_files::sidecar_path(&ply).exists(),
        "and saved"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn gpu_errors_are_shown_and_a_lost_device_keeps_the_painted_labels() {
    use tourlabel::ui::loader::LoadSource;
    let dir = std::env::temp_dir().join(format!("tl-ui-gpu-lost-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ply = dir.join("room.ply");
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig {
        points_per_m2: 300.0,
        ..Default::default()
    });
    tourlabel::io::ply::write_ply_path(&ply, &scene.reconstruction.to_point_cloud()).unwrap();
    let render_state = common::ui::render_state();
    let device = render_state.device.clone();
    let mut harness = common::ui::app_harness_on(
        render_state,
        vec![LoadSource::Path(ply.clone())],
        egui::vec2(900.0, 560.0),
    );
    let start = Instant::now();
    while harness.state().is_loading() {
        assert!(start.elapsed() < Duration::from_secs(60), "loading");
        std::thread::sleep(Duration::from_millis(50));
        harness.step();
    }
    let n = harness.state().session.layers[0].cloud.len();
    let indices: Vec<u32> = (0..n as u32).step_by(5).collect();
    harness.state_mut().tools.label = 3;
    harness.state_mut().apply_paint_commands(
        vec![tourlabel::ui::paint::PaintCommand::Shape {
            indices: indices.clone(),
            name: "rectangle",
        }],
        false,
    );
    harness.run_steps(2);

    // a validation error (wgpu's default handler panics) is shown and the app goes on
    let _bad = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("deliberately bad"),
        size: 256,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    harness.run_steps(2);
    let shown = |h: &Harness<'static, TourlabelApp>, what: &str| {
        h.state().session.messages.iter().any(|m| m.contains(what))
    };
    assert!(
        shown(&harness, "GPU validation error"),
        "{:?}",
        harness.state().session.messages
    );
    assert!(
        harness
            .query_all_by_label_contains("GPU validation error")
            .count()
            >= 1
    );
    harness.render().expect("the view still renders");

    // the device is lost: the loss is shown, the journal is flushed, painting goes on
    device.destroy();
    let _ = device.poll(wgpu::PollType::wait_indefinitely());
    harness.run_steps(2);
    assert!(
        shown(&harness, "device was lost"),
        "{:?}",
        harness.state().session.messages
    );
    // the session ends without Drop (no flush on exit): the edits are in the journal already
    std::mem::forget(harness);
    let mut second = common::ui::app_harness(vec![LoadSource::Path(ply)], egui::vec2(900.0, 560.0));
    let start = Instant::now();
    while second.state().is_loading() {
        assert!(start.elapsed() < Duration::from_secs(60), "loading");
        std::thread::sleep(Duration::from_millis(50));
        second.step();
    }
    second.run_steps(2);
    assert!(
        second.state().session.layers[0].labels.recovery.is_some(),
        "edits offered"
    );
    second.get_by_label("Recover them").click();
    second.run_steps(3);
    assert_eq!(
        second.state().session.layers[0].labels.layers.count(3),
        indices.len() as u64,
        "every edit painted before the loss is back"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_evaluation_window_scores_a_tour_as_table_1() {
    let table = tourlabel::labels::LabelTable::builtin();
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig::default());
    let dir = std::env::temp_dir().join(format!("tl-ui-table1-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("labels")).unwrap();
    std::fs::create_dir_all(dir.join("results/csail-bp")).unwrap();
    let coloured = |labels: &[u32]| {
        let mut c = scene.reconstruction.to_point_cloud();
        c.colors = labels.iter().map(|&l| table.color(l)).collect();
        c.labels = Some(labels.to_vec());
        c
    };
    let gt = scene.point_labels.clone();
    // Every 9th point predicted as the next label: a known, imperfect prediction.
    let pred: Vec<u32> = gt
        .iter()
        .enumerate()
        .map(|(i, &l)| {
            if i % 9 == 0 {
                (l % table.max_id()) + 1
            } else {
                l
            }
        })
        .collect();
    tourlabel::io::ply::write_ply_path(&dir.join("labels/ground_truth.ply"), &coloured(&gt))
        .unwrap();
    tourlabel::io::ply::write_ply_path(
        &dir.join("results/csail-bp/csail-bp.ply"),
        &coloured(&pred),
    )
    .unwrap();
    let expected = tourlabel::eval::standard_iou(&gt, &pred, &table).unwrap();

    let mut harness = demo_harness();
    let ctx = harness.ctx.clone();
    harness.state_mut().evaluate_tour(dir.clone(), &ctx);
    let start = Instant::now();
    while harness.state().table1_running() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "scoring took over 60 s"
        );
        std::thread::sleep(Duration::from_millis(50));
        harness.step();
    }
    harness.run_steps(3);
    let miou = format!("{:.1}", 100.0 * expected.miou.unwrap());
    assert!(
        harness.query_all_by_label("csail-bp").count() >= 1,
        "the table lists the method"
    );
    assert!(
        harness.query_all_by_label(&miou).count() >= 1,
        "the table shows the method's mIoU {miou}"
    );
    assert!(dir.join("results/table1.md").is_file());
    if let Ok(keep) = std::env::var("UI_TEST_KEEP") {
        harness
            .render()
            .unwrap()
            .save(std::path::Path::new(&keep).join("ui_table1.png"))
            .ok();
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_rectangle_over_an_isolated_label_repaints_only_that_label() {
    use tourlabel::ui::paint::{Tool, ToolAction};
    let mut harness = demo_harness();
    let table = tourlabel::labels::LabelTable::builtin();
    let (bed, rug) = (1, 11);
    assert_eq!(table.name(bed), "bed");
    assert_eq!(table.name(rug), "rug");
    harness.state_mut().set_tool(Tool::Rect);
    harness.state_mut().tools.label = rug;
    harness.state_mut().tools.settings.action = ToolAction::Paint;
    harness.state_mut().tools.settings.visible_only = false;
    // Isolate "bed" with the palette's "only" button of its row.
    {
        let app = harness.state_mut();
        let layer = &mut app.session.layers[0];
        let mut v = layer.labels.visibility.clone();
        v.isolate(&[bed], table.max_id());
        layer.labels.set_visibility(v);
    }
    harness.run_steps(2);
    let before: Vec<u64> = (0..=table.max_id())
        .map(|l| gt_count(&harness, l))
        .collect();
    assert!(before[bed as usize] > 100);
    // A rectangle over the whole central view.
    drag(
        &mut harness,
        egui::pos2(275.0, 40.0),
        egui::pos2(490.0, 550.0),
        6,
    );
    harness.run_steps(2);
    let after: Vec<u64> = (0..=table.max_id())
        .map(|l| gt_count(&harness, l))
        .collect();
    let moved = before[bed as usize] - after[bed as usize];
    assert!(
        moved > 100,
        "bed points under the rectangle were repainted: {moved}"
    );
    assert_eq!(after[rug as usize], before[rug as usize] + moved, "as rug");
    for l in 0..=table.max_id() as usize {
        if l != bed as usize && l != rug as usize {
            assert_eq!(after[l], before[l], "hidden label {l} is untouched");
        }
    }
    assert_eq!(
        harness.state().session.layers[0].labels.history.entries()[0].name,
        "rectangle"
    );
}

#[test]
fn region_grow_previews_then_applies_from_the_panel() {
    use tourlabel::ui::paint::Tool;
    let mut harness = demo_harness();
    harness.state_mut().set_tool(Tool::Grow);
    harness.state_mut().tools.label = 9;
    harness.run_steps(1);
    let c = view_centre();
    harness.hover_at(c);
    harness.step();
    harness.drag_at(c);
    harness.step();
    harness.drop_at(c);
    harness.run_steps(2);
    let preview = harness.state().session.layers[0]
        .labels
        .grow_preview
        .clone()
        .expect("a click grows a region preview");
    assert!(
        preview.len() > 10,
        "the region has {} points",
        preview.len()
    );
    assert_eq!(gt_count(&harness, 9), {
        let l = &harness.state().session.layers[0].labels.layers;
        l.count(9)
    });
    let before = gt_count(&harness, 9);
    let already = preview
        .iter()
        .filter(|&&i| {
            harness.state().session.layers[0]
                .labels
                .layers
                .ground_truth()[i as usize]
                == 9
        })
        .count() as u64;
    harness.get_by_label("Apply as painting").click();
    harness.run_steps(2);
    assert_eq!(
        gt_count(&harness, 9),
        before + preview.len() as u64 - already
    );
    assert!(harness.state().session.layers[0]
        .labels
        .grow_preview
        .is_none());
}

#[test]
fn background_has_its_key_and_the_iou_panel_toggles_unpainted_as_background() {
    use tourlabel::eval::{standard_iou_rules, IouRules, Unpainted};
    use tourlabel::labels::BACKGROUND;
    let mut harness = common::ui::app_harness(Vec::new(), egui::vec2(1100.0, 1000.0));
    let start = Instant::now();
    while harness.state().is_loading() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the demo did not load"
        );
        std::thread::sleep(Duration::from_millis(50));
        harness.step();
    }
    harness.run_steps(3);
    // the palette lists background with its key; the key picks it
    assert!(harness.query_all_by_label("background").count() >= 1);
    assert!(
        harness.query_all_by_label("`").count() >= 1,
        "the key is shown"
    );
    harness.key_press(egui::Key::Backtick);
    harness.run_steps(1);
    assert_eq!(harness.state().tools.label, BACKGROUND);
    // the demo paints no background: the panel says so, and background is never a bar
    assert!(
        harness
            .query_all_by_label_contains("ground truth has no background points")
            .count()
            >= 1
    );
    assert!(
        harness
            .query_all_by_label_contains("mIoU ScanNet rule")
            .count()
            >= 1
    );
    let layer = &harness.state().session.layers[0];
    let scores = layer.labels.scores.clone().unwrap();
    assert!(scores.class(BACKGROUND).is_none() && scores.classes.len() == 11);
    let gt = layer.labels.layers.ground_truth().to_vec();
    let pred = layer.labels.layers.prediction().unwrap().to_vec();

    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        harness
            .render()
            .unwrap()
            .save(std::path::Path::new(&dir).join("ui_background_warning.png"))
            .ok();
    }
    harness.get_by_label("unpainted = background").click();
    harness.run_steps(2);
    let rules = IouRules::default().with_unpainted(Unpainted::Background);
    assert_eq!(harness.state().session.iou_rules(), rules);
    let table = tourlabel::labels::LabelTable::builtin();
    let expected = standard_iou_rules(&gt, &pred, &table, rules).unwrap();
    let live = harness.state().session.layers[0]
        .labels
        .scores
        .clone()
        .unwrap();
    assert_eq!(live, expected);
    assert!(live.miou < scores.miou, "labels on the walls now count");
    assert_eq!(live.miou_scannet, scores.miou_scannet);
    assert!(
        harness
            .query_all_by_label_contains("unpainted points read as background")
            .count()
            >= 1
    );
    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        harness
            .render()
            .unwrap()
            .save(std::path::Path::new(&dir).join("ui_background.png"))
            .ok();
    }
}
