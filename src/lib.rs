//! tourlabel: house-tour videos to semantically labelled 3D point clouds.
//!
//! The headless core (everything but `render` and `ui`) never imports egui or wgpu, so the CLI,
//! the GUI and the tests share it; see the README's architecture section for the layers.

pub mod io;
pub mod labels;
pub mod progress;
pub mod scene;
pub mod synthetic;
pub mod demo;

#[cfg(feature = "render")]
pub mod render;

#[cfg(feature = "gui")]
pub mod ui;

pub mod cli;
