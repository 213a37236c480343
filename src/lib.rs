//! tourlabel: house-tour videos to semantically labelled 3D point clouds.
//!
//! The headless core (everything but `render` and `ui`) never imports egui or wgpu, so the CLI,
//! the GUI and the tests share it; see the README's architecture section for the layers.

pub mod annotate;
pub mod backproject;
pub mod classify;
pub mod cli;
pub mod demo;
pub mod dense;
#[cfg(feature = "embed")]
pub mod embed;
pub mod eval;
pub mod io;
pub mod keywords;
pub mod labels;
pub mod methods;
pub mod pip;
pub mod posed;
pub mod progress;
pub mod reconstruct;
pub mod scene;
pub mod segment;
pub mod session;
#[cfg(feature = "speech")]
pub mod speech;
pub mod subtitles;
pub mod synthetic;
pub mod tour;
pub mod video;

#[cfg(feature = "render")]
pub mod render;

#[cfg(feature = "gui")]
pub mod ui;
