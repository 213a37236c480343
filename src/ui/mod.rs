//! The egui desktop app (egui only here): app state, panels, painting tools, viewports,
//! background loading, and the bridge that puts the wgpu renderer into egui's frame.
//! Computation lives in core and render.

pub mod app;
pub mod bridge;
pub mod file_dialog;
pub mod format;
pub mod layer_view;
pub mod loader;
pub mod paint;
pub mod panels;
pub mod pipeline;
pub mod segment_jobs;
pub mod settings;
pub mod view;
pub mod viewports;

use std::path::PathBuf;

pub use app::{DialogPurpose, TourlabelApp, ViewerSettings};

/// Open the viewer window on `paths` (PLY files, COLMAP model folders, tour folders; the demo
/// room when empty). Blocks until the window closes.
pub fn run_app(paths: Vec<PathBuf>) -> anyhow::Result<()> {
    let options = eframe::NativeOptions {
        renderer: eframe::Renderer::Wgpu,
        viewport: egui::ViewportBuilder::default()
            .with_title("tourlabel")
            .with_inner_size([1280.0, 800.0])
            .with_drag_and_drop(true),
        persist_window: true,
        ..Default::default()
    };
    eframe::run_native(
        "tourlabel",
        options,
        Box::new(move |cc| Ok(Box::new(TourlabelApp::from_creation_context(cc, paths)?))),
    )
    .map_err(|e| anyhow::anyhow!("the viewer window failed: {e}"))
}
