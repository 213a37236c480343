//! File formats: COLMAP models (bin and txt), PLY point clouds, label files; readers take any
//! `Read`, writers write atomically (temp file, fsync, rename) so a crash never leaves half a file.

pub mod atomic;
pub mod colmap;
pub mod label_files;
pub mod ply;
