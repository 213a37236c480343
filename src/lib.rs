//! tourlabel: house-tour videos to semantically labelled 3D point clouds.
//!
//! The headless core (everything but `render` and `ui`) never imports egui or wgpu, so the
//! binary's CLI, the GUI and the tests share it; docs/architecture.md draws the layers and the
//! data path of a tour. Each type has one path: a module's private children are re-exported
//! by the module itself.
//!
//! Where to start:
//!
//! - [`scene`] and [`labels`]: the model (a COLMAP `Reconstruction`, `PointCloud`,
//!   `LabelImage`, the `LabelTable` of final labels).
//! - [`io`]: readers and writers, each over any `Read`/`Write` and over a path
//!   (`io::ply::read_ply` / `read_ply_path`, `io::colmap::read_model`,
//!   `io::cloud::read_cloud_path` for any cloud format, `io::label_files` for label files).
//! - [`tour`]: a tour folder, its settings and steps; [`methods`]: the four labelling methods
//!   as tour steps; [`backproject`]: label maps voted onto points.
//! - [`eval`]: confusion, IoU, alignment and reports; [`annotate`]: label layers, undo history,
//!   selections and superpoints.
//! - `render` (feature `render`): the wgpu point renderer; `ui` (feature `gui`): the app.

#![warn(missing_docs)]

pub mod backproject;
pub mod labels;
pub mod progress;
pub mod scene;
mod text;

// Modules whose items are not all documented yet (issue 25): each allows `missing_docs` until
// its items get their `///` lines; remove an allow when its module is done.
#[allow(missing_docs)]
pub mod annotate;
#[allow(missing_docs)]
pub mod classify;
#[allow(missing_docs)]
pub mod demo;
#[allow(missing_docs)]
pub mod dense;
#[cfg(feature = "embed")]
#[allow(missing_docs)]
pub mod embed;
#[allow(missing_docs)]
pub mod eval;
#[allow(missing_docs)]
pub mod io;
#[allow(missing_docs)]
pub mod keywords;
#[allow(missing_docs)]
pub mod methods;
#[allow(missing_docs)]
pub mod pip;
#[allow(missing_docs)]
pub mod posed;
#[allow(missing_docs)]
pub mod reconstruct;
#[allow(missing_docs)]
pub mod segment;
#[allow(missing_docs)]
pub mod session;
#[cfg(feature = "speech")]
#[allow(missing_docs)]
pub mod speech;
#[allow(missing_docs)]
pub mod subtitles;
#[allow(missing_docs)]
pub mod synthetic;
#[allow(missing_docs)]
pub mod tour;
#[allow(missing_docs)]
pub mod video;

#[cfg(feature = "render")]
#[allow(missing_docs)]
pub mod render;

#[cfg(feature = "gui")]
#[allow(missing_docs)]
pub mod ui;
