//! File formats: COLMAP models (bin and txt), PLY, LAS/LAZ, PCD and E57 point clouds (one entry for
//! all of them in `cloud`), label files (one module per format, all under `label_files`);
//! readers take any `Read` or a path, writers write atomically (temp file, fsync, rename) so a
//! crash never leaves half a file.

pub mod asprs;
pub mod atomic;
pub mod cloud;
pub mod cloud_common;
pub mod colmap;
pub mod csv_labels;
pub mod e57;
pub mod journal;
pub mod kitti;
pub mod label_common;
pub mod label_files;
pub mod label_meaning;
pub mod label_table_file;
pub mod labelled_ply;
pub mod las;
pub mod pcd;
pub mod ply;
pub mod scannet;
pub mod sidecar;
pub mod text_labels;
