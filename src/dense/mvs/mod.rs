//! CPU multi-view stereo for a posed COLMAP model: per-image depth and normal maps by PatchMatch
//! (undistorted greyscale at a working resolution), then fusion into one cloud with visibility.
//! Not for sparse reconstruction (that is `reconstruct`) nor for RGB-D fusion.
//!
//! Memory: every image is kept once at the working resolution as f32 grey (4 B/pixel) while the
//! maps are made, and each map holds f32 depth and a normal (16 B/pixel) plus, during PatchMatch
//! of one image, its cost and state (about 24 B/pixel, one image at a time). A 300-frame tour at
//! 1000 px (1000 x 750) is 300 * 0.75 MP * (4 + 16) B = 4.5 GB at the peak of `depth_maps`; at
//! the default 640 px (640 x 480) it is 300 * 0.31 MP * 20 B = 1.8 GB. Fusion reloads every image
//! at once (grey, colour and a validity flag: 8 B/pixel) beside the maps and adds a consumed flag
//! per pixel (1 B): 25 B/pixel, 5.6 GB at 1000 px and 2.3 GB at 640 px for 300 frames (computed
//! from the layouts, not measured).

mod fusion;
mod patchmatch;
mod select;
mod undistort;

#[cfg(test)]
mod real_tests;
#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::progress::{Cancelled, Progress};
use crate::scene::{ImageId, Reconstruction};

pub use undistort::working_size;

/// Settings of [`depth_maps`] and [`fuse`].
#[derive(Debug, Clone, PartialEq)]
pub struct MvsOptions {
    /// Long side in pixels of the depth maps; larger images are downscaled (never upscaled).
    pub max_image_size: u32,
    /// PatchMatch iterations with the photometric cost (each: a red and a black half-sweep).
    pub iterations: usize,
    /// Extra iterations whose cost adds the forward-backward reprojection error against the
    /// source views' maps (ACMM's geometric consistency); 0 turns the pass off.
    pub geometric_iterations: usize,
    /// Weight of the reprojection error (pixels, clamped to 3) in the geometric cost.
    pub geometric_weight: f32,
    /// Half size of the matching window in pixels (radius 4: a 9 x 9 window).
    pub window_radius: u32,
    /// Step between the window's samples (2: every second pixel, 25 samples for radius 4).
    pub window_step: u32,
    /// Source views per reference image (best shared sparse points with a good angle).
    pub source_views: usize,
    /// The cost of a hypothesis is the mean of its best `top_k` source-view costs.
    pub top_k: usize,
    /// Triangulation angles (degrees) that count for source-view selection.
    pub min_triangulation_angle: f64,
    pub max_triangulation_angle: f64,
    /// Depth range of an image: these percentiles of its sparse points' depths, widened by
    /// `depth_margin` (0.25: 25% below the low one and above the high one).
    pub depth_percentiles: (f64, f64),
    pub depth_margin: f64,
    /// Sparse points an image must see to get a depth range; fewer gives an empty map.
    pub min_sparse_points: usize,
    /// A pixel keeps its depth only if its cost (1 - NCC, mean of the best views) is below this.
    pub max_cost: f32,
    /// Fusion: views (the reference included) that must agree on a point.
    pub min_views: usize,
    /// Fusion: largest reprojection error, in pixels of the working resolution.
    pub max_reprojection_error: f32,
    /// Fusion: largest relative depth difference between agreeing views.
    pub max_relative_depth_diff: f32,
    /// Fusion: largest angle between agreeing normals, degrees.
    pub max_normal_angle: f32,
    /// Seed of PatchMatch's random hypotheses (the result is deterministic for a seed).
    pub seed: u64,
}

impl Default for MvsOptions {
    fn default() -> Self {
        MvsOptions {
            max_image_size: 640,
            iterations: 4,
            geometric_iterations: 1,
            geometric_weight: 0.2,
            window_radius: 4,
            window_step: 2,
            source_views: 6,
            top_k: 3,
            min_triangulation_angle: 3.0,
            max_triangulation_angle: 45.0,
            depth_percentiles: (0.01, 0.99),
            depth_margin: 0.25,
            min_sparse_points: 8,
            max_cost: 0.5,
            min_views: 2,
            max_reprojection_error: 2.0,
            max_relative_depth_diff: 0.01,
            max_normal_angle: 20.0,
            seed: 1,
        }
    }
}

impl MvsOptions {
    fn check(&self) -> Result<(), MvsError> {
        let bad = |reason: String| Err(MvsError::BadOptions { reason });
        if !(16..=16384).contains(&self.max_image_size) {
            return bad(format!(
                "max image size {} px: give 16 to 16384",
                self.max_image_size
            ));
        }
        if self.window_radius == 0 || self.window_radius > 15 || self.window_step == 0 {
            return bad(format!(
                "window radius {} step {}: give a radius of 1 to 15 and a step of at least 1",
                self.window_radius, self.window_step
            ));
        }
        if !(1..=patchmatch::MAX_SOURCES).contains(&self.source_views) || self.top_k == 0 {
            return bad(format!(
                "{} source views, top_k {}: give 1 to {} views and a top_k of at least 1",
                self.source_views,
                self.top_k,
                patchmatch::MAX_SOURCES
            ));
        }
        let (lo, hi) = self.depth_percentiles;
        if !(0.0..=1.0).contains(&lo) || !(0.0..=1.0).contains(&hi) || lo >= hi {
            return bad(format!(
                "depth percentiles {lo}..{hi}: give 0 <= low < high <= 1"
            ));
        }
        if !(self.depth_margin.is_finite() && (0.0..1.0).contains(&self.depth_margin)) {
            return bad(format!(
                "depth margin {}: give 0 to below 1",
                self.depth_margin
            ));
        }
        if self.min_views == 0 {
            return bad("fusion needs min_views of at least 1".into());
        }
        Ok(())
    }
}

/// One image's depth and normal map at the working resolution, for a pinhole camera.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthNormalMap {
    pub image_id: ImageId,
    pub width: u32,
    pub height: u32,
    /// Row-major; metres along the camera's z axis; 0 = no depth.
    pub depth: Vec<f32>,
    /// Row-major unit normals in the camera frame (pointing towards the camera); zero where no
    /// depth.
    pub normal: Vec<[f32; 3]>,
    /// Pinhole intrinsics of this resolution, COLMAP convention (pixel centres at +0.5).
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl DepthNormalMap {
    /// Share of pixels with a depth.
    pub fn coverage(&self) -> f64 {
        let n = self.depth.iter().filter(|&&d| d > 0.0).count();
        n as f64 / self.depth.len().max(1) as f64
    }
}

/// The fused cloud: one entry per point in all vectors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MvsCloud {
    pub positions: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    /// Unit normals in the world frame.
    pub normals: Vec<[f32; 3]>,
    /// Per point, the image ids of the views that agree on it (the reference first).
    pub views: Vec<Vec<ImageId>>,
}

impl MvsCloud {
    pub fn len(&self) -> usize {
        self.positions.len()
    }
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }
}

/// What can go wrong making depth maps or fusing them; each message names the image or file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MvsError {
    /// The model has no registered images.
    #[error("the model has no registered images: nothing for multi-view stereo")]
    NoImages,
    /// An image's file could not be read or decoded.
    #[error("image {name} (id {id}): cannot read {path}: {reason}")]
    ImageRead {
        id: u32,
        name: String,
        path: PathBuf,
        reason: String,
    },
    /// An image's file has another size than its camera.
    #[error("image {name} (id {id}): {path} is {width}x{height} px, its camera {camera} is {camera_width}x{camera_height}")]
    ImageSize {
        id: u32,
        name: String,
        path: PathBuf,
        width: u32,
        height: u32,
        camera: u32,
        camera_width: u64,
        camera_height: u64,
    },
    /// An image names a camera the model does not have, or the camera's parameters are bad.
    #[error("image {name} (id {id}): camera {camera}: {reason}")]
    BadCamera {
        id: u32,
        name: String,
        camera: u32,
        reason: String,
    },
    /// A depth map given to [`fuse`] does not fit the model.
    #[error("depth map of image id {id}: {reason}")]
    BadMap { id: u32, reason: String },
    /// The options are out of range.
    #[error("multi-view stereo options: {reason}")]
    BadOptions { reason: String },
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
}

/// Depth and normal maps for every registered image of `model`, read from `image_dir` by the
/// image's name: PatchMatch with the photometric cost, then (if enabled) the geometric pass,
/// then the cost and neighbour filter. A missing or unreadable file is an error naming it; an
/// image with too few sparse points or no usable source view gets an empty map (all zero).
pub fn depth_maps(
    model: &Reconstruction,
    image_dir: &Path,
    options: &MvsOptions,
    progress: &Progress,
) -> Result<Vec<DepthNormalMap>, MvsError> {
    options.check()?;
    if model.images.is_empty() {
        return Err(MvsError::NoImages);
    }
    progress.stage("multi-view stereo: reading and undistorting images");
    let images: Vec<&crate::scene::Image> = model.images.values().collect();
    let loaded = images
        .par_iter()
        .map(|im| {
            progress.check()?;
            undistort::load(model, im, image_dir, options.max_image_size, false)
        })
        .collect::<Result<Vec<_>, MvsError>>()?;
    let index: std::collections::HashMap<ImageId, usize> =
        loaded.iter().enumerate().map(|(i, v)| (v.id, i)).collect();
    let plans: Vec<select::Plan> = images
        .iter()
        .map(|im| select::plan(model, im, options))
        .collect();

    let total = images.len() * (1 + usize::from(options.geometric_iterations > 0));
    progress.stage("multi-view stereo: PatchMatch");
    let mut done = 0;
    let mut states = Vec::with_capacity(images.len());
    for (k, plan) in plans.iter().enumerate() {
        progress.check()?;
        let sources = plan.sources(&index, &loaded);
        let state = patchmatch::run(&loaded[k], &sources, plan.depth_range, options, k as u64);
        states.push(state);
        done += 1;
        progress.set_done(done, total);
    }
    if options.geometric_iterations > 0 {
        progress.stage("multi-view stereo: geometric consistency");
        let photometric: Vec<DepthNormalMap> = states
            .iter()
            .zip(&loaded)
            .map(|(s, img)| s.to_map(img, options.max_cost))
            .collect();
        let mut refined = Vec::with_capacity(states.len());
        for (k, (plan, state)) in plans.iter().zip(states).enumerate() {
            progress.check()?;
            let sources = plan.sources(&index, &loaded);
            let maps: Vec<&DepthNormalMap> = plan
                .source_ids
                .iter()
                .filter_map(|id| index.get(id).map(|&i| &photometric[i]))
                .collect();
            refined.push(patchmatch::refine(
                &loaded[k], &sources, &maps, state, options, k as u64,
            ));
            done += 1;
            progress.set_done(done, total);
        }
        states = refined;
    }
    Ok(states
        .iter()
        .zip(&loaded)
        .map(|(s, img)| s.filtered(img, options))
        .collect())
}

/// Fuse the maps into one cloud with per-point visibility (see `fusion`): the images are read
/// again from `image_dir` for the points' colours.
pub fn fuse(
    model: &Reconstruction,
    maps: &[DepthNormalMap],
    image_dir: &Path,
    options: &MvsOptions,
    progress: &Progress,
) -> Result<MvsCloud, MvsError> {
    options.check()?;
    fusion::fuse(model, maps, image_dir, options, progress)
}
