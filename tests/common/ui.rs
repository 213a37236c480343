//! The app in an egui_kittest harness on a real wgpu adapter (lavapipe in CI), for the UI tests.

use egui_kittest::Harness;
use tourlabel::ui::loader::LoadSource;
use tourlabel::ui::{TourlabelApp, ViewerSettings};

/// The app on `sources` (the demo when empty) in a harness of `size` points; loads run in the
/// background, so callers step until `is_loading()` is false when they need the layers.
pub fn app_harness(sources: Vec<LoadSource>, size: egui::Vec2) -> Harness<'static, TourlabelApp> {
    app_harness_on(render_state(), sources, size)
}

/// A wgpu render state like the one eframe hands the app (keep a clone to reach its device).
pub fn render_state() -> egui_wgpu::RenderState {
    egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    )
}

/// `app_harness` on a given render state.
pub fn app_harness_on(
    render_state: egui_wgpu::RenderState,
    sources: Vec<LoadSource>,
    size: egui::Vec2,
) -> Harness<'static, TourlabelApp> {
    let ctx = egui::Context::default();
    let app = TourlabelApp::new(
        render_state.clone(),
        ViewerSettings::default(),
        sources,
        &ctx,
    );
    Harness::builder()
        .with_size(size)
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(
            render_state,
        ))
        .build_ui_state(|ui, app: &mut TourlabelApp| app.show(ui), app)
}

/// Step the harness until `done` holds (at most `limit`), then three more frames.
pub fn step_until(
    harness: &mut Harness<'static, TourlabelApp>,
    what: &str,
    limit: std::time::Duration,
    done: impl Fn(&TourlabelApp) -> bool,
) {
    let start = std::time::Instant::now();
    while !done(harness.state()) {
        assert!(start.elapsed() < limit, "{what}: not done within {limit:?}");
        std::thread::sleep(std::time::Duration::from_millis(30));
        harness.step();
    }
    harness.run_steps(3);
}

/// `app_harness_on` with given settings (remembered answers, recent files).
pub fn app_harness_with(
    settings: ViewerSettings,
    sources: Vec<LoadSource>,
    size: egui::Vec2,
) -> Harness<'static, TourlabelApp> {
    let render_state = render_state();
    let ctx = egui::Context::default();
    let app = TourlabelApp::new(render_state.clone(), settings, sources, &ctx);
    Harness::builder()
        .with_size(size)
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(
            render_state,
        ))
        .build_ui_state(|ui, app: &mut TourlabelApp| app.show(ui), app)
}
