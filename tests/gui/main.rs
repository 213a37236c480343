//! The rendering (offscreen wgpu on lavapipe) and egui_kittest UI tests, one module a file, in one
//! test binary (one link of egui + wgpu instead of five). One area: `cargo test --test gui ui::`.

#[path = "../common/mod.rs"]
mod common;

mod render;
mod render_limits;
mod ui;
mod ui_colours;
mod ui_file_dialog;
mod ui_label_meaning;
mod ui_pipeline;
mod ui_segments;
mod ui_unsaved;
