//! UI tests with egui_kittest on a real wgpu adapter (lavapipe in CI): the app opens the demo
//! scene, the layers panel lists it, and switching the colour mode changes the rendered view.
#![cfg(feature = "gui")]

use std::time::{Duration, Instant};

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use tourlabel::render::ColorMode;
use tourlabel::ui::{TourlabelApp, ViewerSettings};

fn demo_harness() -> Harness<'static, TourlabelApp> {
    let render_state = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    );
    let ctx = egui::Context::default();
    let app = TourlabelApp::new(
        render_state.clone(),
        ViewerSettings::default(),
        Vec::new(),
        &ctx,
    );
    let mut harness = Harness::builder()
        .with_size(egui::vec2(900.0, 560.0))
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(
            render_state,
        ))
        .build_ui_state(|ui, app: &mut TourlabelApp| app.show(ui), app);
    let start = Instant::now();
    while harness.state().is_loading() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the demo did not load within 60 s"
        );
        std::thread::sleep(Duration::from_millis(50));
        harness.step();
    }
    harness.run_steps(3);
    harness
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
    assert_eq!(harness.state().layers.len(), 1, "the demo layer is loaded");
    assert!(
        harness.query_all_by_label("demo room (synthetic)").count() >= 1,
        "the layers panel lists the demo"
    );
    let layer = &harness.state().layers[0];
    assert!(
        layer.iou.is_some(),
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
        .map(|l| l.color)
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
    use tourlabel::render::gpu::{ERROR_CORRECT, ERROR_WRONG};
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
