//! Every headless integration test (core, CLI, formats, methods, evaluation, speech), one module a
//! file, in one test binary: each binary links the whole crate, so one binary instead of 26 keeps
//! the build small on disk and quick to link. Run one area with `cargo test --test headless cli::`.

#[path = "../common/mod.rs"]
mod common;

mod backproject;
mod backproject_colmap;
mod cli;
mod cloud_formats;
mod colmap_io;
mod dense;
mod e57_io;
mod embed;
mod eval;
mod fuzz_regressions;
mod journal;
mod keyword_sentences;
mod keywords;
mod label_files;
mod label_meaning;
mod methods;
mod ply_io;
mod posed;
mod real_walk;
mod reconstruct;
mod reconstruct_backends;
mod scannet_files;
mod scannet_real;
mod segment;
mod select;
mod speech;
mod subtitles;
mod superpoints;
mod synth_tour;
mod synth_video;
mod undo_redo;
mod video;
mod video_input;
