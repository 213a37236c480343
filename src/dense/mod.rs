//! Dense reconstruction: clouds denser than the sparse COLMAP model (CPU multi-view stereo here).
pub mod mvs;
