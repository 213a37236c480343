//! File formats: COLMAP models (bin and txt), PLY, LAS/LAZ, PCD and E57 point clouds (one entry for
//! all of them in `cloud`), label files; readers take any `Read` or a path, writers write
//! atomically (temp file, fsync, rename) so a crash never leaves half a file.

pub mod asprs;
pub mod atomic;
pub mod cloud;
pub mod colmap;
pub mod e57;
pub mod label_files;
pub mod las;
pub mod pcd;
pub mod ply;
