//! File formats: COLMAP models (bin and txt), PLY, LAS/LAZ, PCD and E57 point clouds (one entry for
//! all of them in `cloud`), label files (one module per format, all under `label_files`);
//! readers take any `Read` or a path, writers write atomically (temp file, fsync, rename) so a
//! crash never leaves half a file.

pub mod asprs;
pub mod atomic;
pub mod cloud;
mod cloud_common;
pub mod colmap;
mod csv_labels;
pub mod e57;
mod journal;
mod kitti;
mod label_common;
pub mod label_files;
pub mod label_meaning;
mod label_table_file;
mod labelled_ply;
pub mod las;
pub mod pcd;
pub mod ply;
pub mod scannet;
mod sidecar;
mod text_labels;
