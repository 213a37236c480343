//! Back-projection (the paper's Figure 1): every 3D point of a COLMAP model takes the majority of
//! the labels its track's keypoints see in the per-image label maps, optionally filtered by the
//! labels the subtitles mention, keeping per-point vote provenance. Not segmentation, not I/O of models.
//!
//! Rules, in the order they are applied to each observation (image, point2D index) of a track:
//! 1. the image is not in the model -> dropped as [`DropReason::BadTrack`];
//! 2. the image has no label map -> [`DropReason::MissingMap`];
//! 3. the keypoint does not exist -> [`DropReason::BadTrack`];
//! 4. the keypoint (COLMAP pixel coordinates, centre of the top-left pixel at (0.5, 0.5)) is
//!    scaled to the map: `col = floor(x * map_w / cam_w)`, `row = floor(y * map_h / cam_h)`;
//!    outside the map -> [`DropReason::OutOfBounds`];
//! 5. label 0 (unlabeled: the segmenter saw wall, floor or another class outside the table) is a
//!    vote for unlabeled by default ([`BackprojectSettings::count_unlabeled`]); the subtitle filter
//!    never drops it. With `count_unlabeled = false` it is dropped as [`DropReason::Unlabeled`]
//!    ("no information"), which measured far worse on the synthetic room with noisy masks (one
//!    stray label on a wall point wins), so it is only an option;
//! 6. a label the subtitle filter does not allow for that image -> [`DropReason::Filtered`]
//!    (dropped, not turned into an unlabeled vote);
//! 7. otherwise the label gets one vote.
//!
//! The point takes the label with the most votes; a tie goes to the **smallest label id** among
//! the tied labels (deterministic, independent of track order; so a tie with unlabeled leaves
//! the point unlabeled). A point whose winning label has fewer than `min_votes` votes (or no
//! votes at all) stays unlabeled (0). That is [`VoteMode::Argmax`], the paper's rule.
//!
//! [`VoteMode::Probability`] (module `probability`) reads the segmenter's per-pixel label
//! probabilities instead of its argmax, and `smooth` optionally averages each point's votes with
//! its nearest neighbours'. [`backproject_with`] runs whichever the settings say.

mod explain;
mod maps;
mod pool;
mod probability;
mod smooth;

pub use explain::explain_point;
pub use maps::{load_label_maps, load_probability_maps, read_label_map, ProbabilityMaps};
pub use pool::{pool_over_segments, pool_with_segments, SegmentPooling};
pub use probability::backproject_probability;
pub use smooth::smooth_scores;

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use indexmap::IndexMap;
use rayon::prelude::*;

use crate::labels::{LabelId, UNLABELED};
use crate::scene::{ImageId, LabelImage, PointCloud, Reconstruction, TrackElement};
use crate::segment::probmap::ProbabilityMap;

/// Errors of loading label maps for back-projection.
#[derive(Debug, thiserror::Error)]
pub enum BackprojectError {
    #[error("cannot read label map {path}: {reason}")]
    /// A label map could not be read or decoded.
    ReadMap {
        /// The map.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    #[error("label map {path} is {found}, expected an 8-bit grey PNG of final label ids")]
    /// A label map is not an 8-bit grey PNG.
    MapFormat {
        /// The map.
        path: PathBuf,
        /// What the file is instead.
        found: String,
    },
    #[error("no label map in {dir} matches any of the model's {images} images (expected <frame stem>.png)")]
    /// No label map in the folder belongs to an image of the model.
    NoMaps {
        /// The folder of label maps.
        dir: PathBuf,
        /// The model's number of images.
        images: usize,
    },
    #[error(transparent)]
    /// A probability map could not be read.
    ProbabilityMap(#[from] crate::segment::probmap::ProbMapError),
}

/// Which labels a keypoint may vote for, from the subtitles.
#[derive(Debug, Clone, Default, PartialEq)]
pub enum SubtitleFilter {
    /// Every label votes.
    #[default]
    None,
    /// Only labels mentioned anywhere in the video.
    WholeVideo(BTreeSet<LabelId>),
    /// Only labels mentioned in each frame's cue window; an image without an entry allows nothing.
    PerImage(HashMap<ImageId, BTreeSet<LabelId>>),
}

impl SubtitleFilter {
    /// A per-image filter from frame names (as in the model's images, e.g. "0001.jpg", or their
    /// stems "0001") to the labels allowed there. Names that match no image are ignored.
    pub fn per_image_by_name(
        reconstruction: &Reconstruction,
        by_name: &HashMap<String, BTreeSet<LabelId>>,
    ) -> Self {
        let mut map = HashMap::new();
        for image in reconstruction.images.values() {
            let stem = Path::new(&image.name)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned());
            let allowed = by_name
                .get(&image.name)
                .or_else(|| stem.as_ref().and_then(|s| by_name.get(s)));
            if let Some(allowed) = allowed {
                map.insert(image.id, allowed.clone());
            }
        }
        SubtitleFilter::PerImage(map)
    }

    /// A short name for summaries: "none", "whole-video", "per-frame".
    pub fn kind(&self) -> &'static str {
        match self {
            SubtitleFilter::None => "none",
            SubtitleFilter::WholeVideo(_) => "whole-video",
            SubtitleFilter::PerImage(_) => "per-frame",
        }
    }
}

/// How an observation votes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VoteMode {
    /// One vote for the label of the label map's pixel (the paper's rule).
    #[default]
    Argmax,
    /// Each observation adds the probabilities of its allowed labels (bilinear at the
    /// keypoint, from the segmenter's `.prob` maps; a one-hot of the label map where an image
    /// has none); a filtered label's mass is dropped.
    Probability,
}

impl VoteMode {
    /// Parse `argmax` or `probability` (the CLI's and tour.toml's spelling).
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "argmax" => Ok(VoteMode::Argmax),
            "probability" => Ok(VoteMode::Probability),
            other => Err(format!("{other:?}: expected argmax or probability")),
        }
    }

    /// The spelling [`VoteMode::parse`] reads.
    pub fn name(self) -> &'static str {
        match self {
            VoteMode::Argmax => "argmax",
            VoteMode::Probability => "probability",
        }
    }
}

/// 3D smoothing of the votes: each point's vote shares blended with the mean of its
/// `neighbours` nearest points' (`weight` 0 = own votes only, 1 = neighbours only).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Smoothing {
    /// Nearest neighbours averaged (0 = off).
    pub neighbours: usize,
    /// Share of the neighbours' mean in the blend (0 = own votes only, 1 = neighbours only).
    pub weight: f32,
}

impl Smoothing {
    /// No smoothing.
    pub const OFF: Smoothing = Smoothing {
        neighbours: 0,
        weight: 0.0,
    };

    /// Whether smoothing changes anything (some neighbours, some weight).
    pub fn is_on(&self) -> bool {
        self.neighbours > 0 && self.weight > 0.0
    }
}

impl Default for Smoothing {
    fn default() -> Self {
        Smoothing::OFF
    }
}

/// Settings of the vote. Every field has a default, so a tour.toml `[backproject]` table may
/// name only what it changes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BackprojectSettings {
    /// A point needs at least this many votes for its winning label (argmax) or observations
    /// (probability), else it stays unlabeled.
    pub min_votes: u32,
    /// Label 0 in a map is a vote for unlabeled (true) or no information (false).
    pub count_unlabeled: bool,
    /// How observations vote: the map's label (argmax) or the segmenter's probabilities.
    pub vote: VoteMode,
    /// Probability votes: weight of the unlabeled mass (background, unmapped classes) against
    /// the labels' (1). Below 1 a label that is likely but not most likely can win.
    pub unlabeled_weight: f32,
    /// Probability votes: the winning label's mean weighted score per observation must reach
    /// this, else the point stays unlabeled.
    pub min_score: f32,
    /// 3D smoothing of the votes over nearest points (off by default).
    pub smoothing: Smoothing,
    /// Segment-level votes (after the smoothing).
    pub segments: SegmentPooling,
}

impl BackprojectSettings {
    /// The paper's rules: one argmax vote per observation, unlabeled pixels vote, majority.
    pub fn paper() -> Self {
        Self {
            min_votes: 1,
            count_unlabeled: true,
            vote: VoteMode::Argmax,
            unlabeled_weight: 1.0,
            min_score: 0.0,
            smoothing: Smoothing::OFF,
            segments: SegmentPooling::OFF,
        }
    }
}

impl Default for BackprojectSettings {
    /// Chosen on the real ScanNet benchmark (scripts/bench_scannet.py; tuned on frames 0-74,
    /// checked on the held-out frames 75-149, see docs/benchmarks.md): probability votes with
    /// the unlabeled mass weighted 0.1 (ADE20K gives most of an object's pixels a large "wall"
    /// or "floor" share, so a label that is merely likely must win over it), smoothing over 32
    /// neighbours at weight 0.5 (it labels points no frame saw and repairs isolated votes).
    /// Segment-level votes stay off: they win on ScanNet's mesh vertices in both directions of
    /// `scripts/bench_scannet.py --cross-validate` but cost accuracy on sparse SfM points
    /// (test `synth_tour::a_synthetic_tour_video_through_real_colmap_scores_near_exact_with_oracle_masks`),
    /// which is what a video tour has.
    fn default() -> Self {
        Self {
            vote: VoteMode::Probability,
            unlabeled_weight: 0.1,
            smoothing: Smoothing {
                neighbours: 32,
                weight: 0.5,
            },
            ..Self::paper()
        }
    }
}

/// Why an observation did not vote.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DropReason {
    /// The label is not allowed by the subtitle filter for this image.
    Filtered,
    /// The keypoint falls outside the label map (or the camera has no size).
    OutOfBounds,
    /// The label map says 0 (unlabeled) there and unlabeled votes are not counted.
    Unlabeled,
    /// The image has no label map.
    MissingMap,
    /// The track names an image or keypoint the model does not have.
    BadTrack,
}

/// Vote provenance of one 3D point: what the UI shows when the point is clicked.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct PointVotes {
    /// (label, votes), sorted by label id; only labels with at least one vote (label 0 when
    /// unlabeled votes are counted). Probability votes: each observation's most likely
    /// allowed label (or unlabeled), for the same overview.
    pub votes: Vec<(LabelId, u32)>,
    /// Probability votes (and smoothing): the weighted score per label (mean per observation,
    /// after smoothing when on), sorted by label id, zeros left out. Empty for plain argmax.
    pub scores: Vec<(LabelId, f32)>,
    /// Observations that voted.
    pub used: u32,
    /// Observations whose label the subtitle filter does not allow.
    pub dropped_filtered: u32,
    /// Observations whose keypoint falls outside its label map.
    pub dropped_out_of_bounds: u32,
    /// Observations of label 0 not counted (`count_unlabeled` off).
    pub dropped_unlabeled: u32,
    /// Observations in images without a label map.
    pub dropped_missing_map: u32,
    /// Track entries naming a missing image or keypoint.
    pub dropped_bad_track: u32,
    /// The winning label had a tie (broken towards the smallest id).
    pub tied: bool,
}

impl PointVotes {
    /// All observations that did not vote.
    pub fn dropped(&self) -> u32 {
        self.dropped_filtered
            + self.dropped_out_of_bounds
            + self.dropped_unlabeled
            + self.dropped_missing_map
            + self.dropped_bad_track
    }

    fn drop(&mut self, reason: DropReason) {
        match reason {
            DropReason::Filtered => self.dropped_filtered += 1,
            DropReason::OutOfBounds => self.dropped_out_of_bounds += 1,
            DropReason::Unlabeled => self.dropped_unlabeled += 1,
            DropReason::MissingMap => self.dropped_missing_map += 1,
            DropReason::BadTrack => self.dropped_bad_track += 1,
        }
    }

    fn vote(&mut self, label: LabelId) {
        self.used += 1;
        match self.votes.iter_mut().find(|(l, _)| *l == label) {
            Some((_, n)) => *n += 1,
            None => self.votes.push((label, 1)),
        }
    }

    /// Majority with ties to the smallest id; unlabeled when below `min_votes`.
    fn decide(&mut self, min_votes: u32) -> LabelId {
        self.votes.sort_unstable_by_key(|&(l, _)| l);
        let mut best: Option<(LabelId, u32)> = None;
        self.tied = false;
        for &(l, n) in &self.votes {
            match best {
                Some((_, bn)) if n < bn => {}
                Some((_, bn)) if n == bn => self.tied = true,
                _ => {
                    best = Some((l, n));
                    self.tied = false;
                }
            }
        }
        match best {
            Some((l, n)) if n >= min_votes.max(1) => l,
            _ => UNLABELED,
        }
    }
}

/// What one observation of a point saw (for the UI's per-observation list).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ObservationRecord {
    /// The image of the observation.
    pub image_id: ImageId,
    /// Its file name.
    pub image_name: String,
    /// The keypoint's index in the image.
    pub point2d_idx: u32,
    /// Keypoint in image pixels (COLMAP convention), when the keypoint exists.
    pub xy: Option<[f64; 2]>,
    /// Label-map pixel (col, row) looked up, when inside the map.
    pub map_pixel: Option<[u32; 2]>,
    /// The label found there, when looked up.
    pub label: Option<LabelId>,
    /// Probability votes: the probabilities sampled there (label, p), labels above 0.5%, with
    /// filtered labels included (they did not count: see `filtered`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub probabilities: Vec<(LabelId, f32)>,
    /// Labels among `probabilities` the subtitle filter dropped.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub filtered: Vec<LabelId>,
    /// `None` when it voted.
    pub dropped: Option<DropReason>,
}

/// Result of back-projecting label maps onto a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Backprojection {
    /// One label per point, in the model's points3D order.
    pub labels: Vec<LabelId>,
    /// Provenance per point, same order.
    pub votes: Vec<PointVotes>,
}

impl Backprojection {
    /// Number of points per label.
    pub fn label_counts(&self) -> std::collections::BTreeMap<LabelId, usize> {
        let mut counts = std::collections::BTreeMap::new();
        for &l in &self.labels {
            *counts.entry(l).or_insert(0) += 1;
        }
        counts
    }

    /// The model's points with these labels as their `label` property, keeping the model's own
    /// colours (so the scene stays visible in any viewer; the label colours are the viewer's).
    pub fn to_point_cloud(&self, reconstruction: &Reconstruction) -> PointCloud {
        labelled_cloud(reconstruction, &self.labels)
    }
}

/// The model's points (in points3D order) with their own RGB and `labels` as the label
/// property. Result PLYs used to carry the label colours as RGB, which lost the scene's colours
/// and drew unlabelled points black; a viewer colours by the label property instead.
pub fn labelled_cloud(reconstruction: &Reconstruction, labels: &[LabelId]) -> PointCloud {
    let mut cloud = reconstruction.to_point_cloud();
    cloud.labels = Some(labels.to_vec());
    cloud
}

/// Per-image data prepared once: keypoints, the map and its scale, the allowed labels.
struct ImageLookup<'a> {
    keypoints: &'a [crate::scene::Keypoint],
    map: Option<&'a LabelImage>,
    /// Probability votes: the image's label probabilities, when the segmenter wrote them.
    probs: Option<&'a ProbabilityMap>,
    /// The camera's size (0 when unknown).
    cam_w: f64,
    cam_h: f64,
    scale_x: f64,
    scale_y: f64,
    /// allowed[label] for label 0..=255 (u8 maps).
    allowed: [bool; 256],
}

struct Prepared<'a> {
    images: Vec<ImageLookup<'a>>,
    /// Image id -> index into `images`: dense (by id) for the usual small ids, else hashed.
    dense: Vec<u32>,
    sparse: HashMap<ImageId, u32>,
    count_unlabeled: bool,
}

/// Largest image id indexed densely (a 64 MiB table at most).
const DENSE_IDS: u32 = 1 << 24;

enum Outcome {
    Vote(LabelId, [u32; 2]),
    Drop(DropReason, Option<[u32; 2]>, Option<LabelId>),
}

impl<'a> Prepared<'a> {
    fn new(
        reconstruction: &'a Reconstruction,
        maps: &'a IndexMap<ImageId, LabelImage>,
        probs: Option<&'a ProbabilityMaps>,
        filter: &SubtitleFilter,
        count_unlabeled: bool,
    ) -> Self {
        let mut images = Vec::with_capacity(reconstruction.images.len());
        let max_id = reconstruction
            .images
            .keys()
            .map(|id| id.0)
            .max()
            .unwrap_or(0);
        let mut dense = if max_id < DENSE_IDS {
            vec![u32::MAX; max_id as usize + 1]
        } else {
            Vec::new()
        };
        let mut sparse = HashMap::new();
        for image in reconstruction.images.values() {
            let map = maps.get(&image.id);
            let (cam_w, cam_h) = reconstruction
                .cameras
                .get(&image.camera_id)
                .map(|c| (c.width as f64, c.height as f64))
                .unwrap_or((0.0, 0.0));
            let (scale_x, scale_y) = match map {
                Some(m) if cam_w > 0.0 && cam_h > 0.0 => {
                    (m.width as f64 / cam_w, m.height as f64 / cam_h)
                }
                // No usable camera size: every lookup is out of bounds.
                _ => (f64::NAN, f64::NAN),
            };
            let mut allowed = [false; 256];
            match filter {
                SubtitleFilter::None => allowed = [true; 256],
                SubtitleFilter::WholeVideo(set) => mark(&mut allowed, set),
                SubtitleFilter::PerImage(per) => {
                    if let Some(set) = per.get(&image.id) {
                        mark(&mut allowed, set);
                    }
                }
            }
            let slot = images.len() as u32;
            match dense.get_mut(image.id.0 as usize) {
                Some(d) => *d = slot,
                None => {
                    sparse.insert(image.id, slot);
                }
            }
            images.push(ImageLookup {
                keypoints: &image.keypoints,
                map,
                probs: probs.and_then(|p| p.get(&image.id)),
                cam_w,
                cam_h,
                scale_x,
                scale_y,
                allowed,
            });
        }
        Prepared {
            images,
            dense,
            sparse,
            count_unlabeled,
        }
    }

    #[inline]
    fn observe(&self, el: &TrackElement) -> Outcome {
        let Some(im) = self.images.get(self.slot(el.image_id) as usize) else {
            return Outcome::Drop(DropReason::BadTrack, None, None);
        };
        self.observe_in(im, el.point2d_idx)
    }

    /// What keypoint `point2d_idx` of image `im` sees (rules 2 to 7 of the module docs).
    #[inline]
    fn observe_in(&self, im: &ImageLookup<'_>, point2d_idx: u32) -> Outcome {
        let Some(map) = im.map else {
            return Outcome::Drop(DropReason::MissingMap, None, None);
        };
        let Some(kp) = im.keypoints.get(point2d_idx as usize) else {
            return Outcome::Drop(DropReason::BadTrack, None, None);
        };
        let fx = (kp.xy.x * im.scale_x).floor();
        let fy = (kp.xy.y * im.scale_y).floor();
        // NaN comparisons are false, so a camera without size lands here too.
        if !(fx >= 0.0 && fy >= 0.0 && fx < map.width as f64 && fy < map.height as f64) {
            return Outcome::Drop(DropReason::OutOfBounds, None, None);
        }
        let (col, row) = (fx as u32, fy as u32);
        let Some(&label) = map
            .labels
            .get(row as usize * map.width as usize + col as usize)
        else {
            // A map whose pixel buffer is shorter than its size says.
            return Outcome::Drop(DropReason::OutOfBounds, None, None);
        };
        let pixel = [col, row];
        if label == 0 {
            if self.count_unlabeled {
                Outcome::Vote(UNLABELED, pixel)
            } else {
                Outcome::Drop(DropReason::Unlabeled, Some(pixel), Some(UNLABELED))
            }
        } else if !im.allowed[label as usize] {
            Outcome::Drop(DropReason::Filtered, Some(pixel), Some(label as LabelId))
        } else {
            Outcome::Vote(label as LabelId, pixel)
        }
    }
}

fn mark(allowed: &mut [bool; 256], set: &BTreeSet<LabelId>) {
    for &l in set {
        if let Some(a) = allowed.get_mut(l as usize) {
            *a = true;
        }
    }
}

/// What one keypoint of an image says, precomputed per image (see [`Prepared::keypoint_codes`]):
/// a label id below 256 votes for that label; the flags below mark drops.
const CODE_FILTERED: u16 = 0x100;
const CODE_OUT_OF_BOUNDS: u16 = 0x200;
const CODE_UNLABELED: u16 = 0x300;
/// Distinct labels counted on the stack per point; more spill into the point's vote list.
const VOTE_SLOTS: usize = 16;

impl Prepared<'_> {
    /// The outcome of every keypoint of image `slot` as a code (label, or drop flag | label),
    /// `None` when the image has no label map. One pass over an image's keypoints touches only
    /// that image's map, so the label-map lookups stay in cache instead of jumping between 200
    /// maps for every point.
    fn keypoint_codes(&self, slot: usize) -> Option<Vec<u16>> {
        let im = self.images.get(slot)?;
        im.map?;
        Some(
            (0..im.keypoints.len() as u32)
                .map(|idx| match self.observe_in(im, idx) {
                    Outcome::Vote(l, _) => l as u16,
                    Outcome::Drop(DropReason::Filtered, _, Some(l)) => CODE_FILTERED | l as u16,
                    Outcome::Drop(DropReason::Unlabeled, _, _) => CODE_UNLABELED,
                    Outcome::Drop(..) => CODE_OUT_OF_BOUNDS,
                })
                .collect(),
        )
    }

    /// The image slot of an image id (`u32::MAX` when the model has no such image).
    #[inline]
    fn slot(&self, image_id: ImageId) -> u32 {
        match self.dense.get(image_id.0 as usize) {
            Some(&d) => d,
            None if self.dense.is_empty() => {
                self.sparse.get(&image_id).copied().unwrap_or(u32::MAX)
            }
            None => u32::MAX,
        }
    }
}

/// Back-project `maps` (label map per image id) onto every point of `reconstruction`.
/// Runs in parallel: first over images (each keypoint's outcome from that image's map), then
/// over points (the votes of a track are lookups in those small per-image tables); the result is
/// in points3D order and the same as applying [`Prepared::observe`] to every track element.
pub fn backproject(
    reconstruction: &Reconstruction,
    maps: &IndexMap<ImageId, LabelImage>,
    filter: &SubtitleFilter,
    settings: &BackprojectSettings,
) -> Backprojection {
    let prepared = Prepared::new(reconstruction, maps, None, filter, settings.count_unlabeled);
    let codes: Vec<Option<Vec<u16>>> = (0..prepared.images.len())
        .into_par_iter()
        .map(|slot| prepared.keypoint_codes(slot))
        .collect();
    let points: Vec<_> = reconstruction.points3d.values().collect();
    let (labels, votes): (Vec<LabelId>, Vec<PointVotes>) = points
        .par_iter()
        .with_min_len(4096)
        .map(|p| {
            let mut v = PointVotes::default();
            // Votes per label in a small stack list: tracks are short, so at most a handful
            // of distinct labels; the Vec in PointVotes is allocated once at the right size.
            let mut counts = [(0u16, 0u32); VOTE_SLOTS];
            let mut distinct = 0usize;
            let mut overflow = false;
            for el in &p.track {
                let slot = prepared.slot(el.image_id);
                let Some(image_codes) = codes.get(slot as usize) else {
                    v.drop(DropReason::BadTrack);
                    continue;
                };
                let Some(image_codes) = image_codes else {
                    v.drop(DropReason::MissingMap);
                    continue;
                };
                let Some(&code) = image_codes.get(el.point2d_idx as usize) else {
                    v.drop(DropReason::BadTrack);
                    continue;
                };
                match code & 0xFF00 {
                    0 => match counts[..distinct].iter_mut().find(|(l, _)| *l == code) {
                        Some((_, n)) => {
                            *n += 1;
                            v.used += 1;
                        }
                        None if distinct < VOTE_SLOTS => {
                            counts[distinct] = (code, 1);
                            distinct += 1;
                            v.used += 1;
                        }
                        None => {
                            overflow = true;
                            v.vote(code as LabelId);
                        }
                    },
                    CODE_FILTERED => v.drop(DropReason::Filtered),
                    CODE_UNLABELED => v.drop(DropReason::Unlabeled),
                    _ => v.drop(DropReason::OutOfBounds),
                }
            }
            if overflow {
                v.votes
                    .extend(counts[..distinct].iter().map(|&(l, n)| (l as LabelId, n)));
            } else {
                v.votes = counts[..distinct]
                    .iter()
                    .map(|&(l, n)| (l as LabelId, n))
                    .collect();
            }
            let label = v.decide(settings.min_votes);
            (label, v)
        })
        .unzip();
    Backprojection { labels, votes }
}

/// Back-project with the vote the settings name, then the optional 3D smoothing: the entry
/// point of the methods. `probs` are the segmenter's probability maps (probability votes only;
/// images without one vote with a one-hot of their label map).
pub fn backproject_with(
    reconstruction: &Reconstruction,
    maps: &IndexMap<ImageId, LabelImage>,
    probs: Option<&ProbabilityMaps>,
    filter: &SubtitleFilter,
    settings: &BackprojectSettings,
) -> Backprojection {
    match settings.vote {
        VoteMode::Argmax if !settings.smoothing.is_on() && !settings.segments.enabled => {
            backproject(reconstruction, maps, filter, settings)
        }
        VoteMode::Argmax => {
            let mut bp = backproject(reconstruction, maps, filter, settings);
            let planes = probability::planes_of(maps, None);
            let mut shares = vec![0f32; bp.votes.len() * planes];
            for (v, out) in bp.votes.iter().zip(shares.chunks_exact_mut(planes)) {
                let winner = v.votes.iter().map(|&(_, n)| n).max().unwrap_or(0);
                if v.used == 0 || winner < settings.min_votes.max(1) {
                    continue;
                }
                for &(l, n) in &v.votes {
                    if let Some(o) = out.get_mut(l as usize) {
                        *o = n as f32 / v.used as f32;
                    }
                }
            }
            let shares = smooth_scores(reconstruction, &shares, planes, settings.smoothing);
            let shares = pool_over_segments(reconstruction, &shares, planes, settings.segments);
            probability::decide_all(&mut bp, &shares, planes, 0.0);
            bp
        }
        VoteMode::Probability => {
            let (mut bp, shares, planes) =
                backproject_probability(reconstruction, maps, probs, filter, settings);
            let shares = if settings.smoothing.is_on() {
                smooth_scores(reconstruction, &shares, planes, settings.smoothing)
            } else {
                shares
            };
            let shares = pool_over_segments(reconstruction, &shares, planes, settings.segments);
            probability::decide_all(&mut bp, &shares, planes, settings.min_score);
            bp
        }
    }
}

impl BackprojectSettings {
    /// The weight of unlabeled mass in probability votes (0 when unlabeled does not vote).
    fn unlabeled_weight_or_zero(&self) -> f32 {
        if self.count_unlabeled {
            self.unlabeled_weight.max(0.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scene::{Camera, CameraId, CameraModel, Image, Keypoint, Point3D, Point3DId};
    use glam::{DQuat, DVec2, DVec3};

    /// One camera 100x50, one image with keypoints at given pixels, one point per keypoint.
    fn tiny(keypoints: &[(f64, f64)]) -> Reconstruction {
        let mut rec = Reconstruction::default();
        rec.cameras.insert(
            CameraId(1),
            Camera {
                id: CameraId(1),
                model: CameraModel::Pinhole,
                width: 100,
                height: 50,
                params: vec![50.0, 50.0, 50.0, 25.0],
            },
        );
        let kps = keypoints
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Keypoint {
                xy: DVec2::new(x, y),
                point3d_id: Some(Point3DId(i as u64)),
            })
            .collect();
        rec.images.insert(
            ImageId(1),
            Image {
                id: ImageId(1),
                rotation: DQuat::IDENTITY,
                translation: DVec3::ZERO,
                camera_id: CameraId(1),
                name: "a.jpg".into(),
                keypoints: kps,
            },
        );
        for i in 0..keypoints.len() {
            rec.points3d.insert(
                Point3DId(i as u64),
                Point3D {
                    id: Point3DId(i as u64),
                    xyz: DVec3::ZERO,
                    rgb: [1, 2, 3],
                    error: 0.0,
                    track: vec![TrackElement {
                        image_id: ImageId(1),
                        point2d_idx: i as u32,
                    }],
                },
            );
        }
        rec
    }

    #[test]
    fn scaling_uses_floor_of_scaled_coordinates() {
        // Map at half resolution: 50x25. x = 99.9 -> col 49; x = 1.99 -> col 0; x = 2.0 -> col 1.
        let rec = tiny(&[
            (99.9, 49.9),
            (1.99, 0.5),
            (2.0, 2.0),
            (100.0, 10.0),
            (-0.01, 10.0),
        ]);
        let mut map = LabelImage::new(50, 25);
        map.set(49, 24, 3);
        map.set(0, 0, 4);
        map.set(1, 1, 5);
        let maps: IndexMap<_, _> = [(ImageId(1), map)].into_iter().collect();
        let bp = backproject(
            &rec,
            &maps,
            &SubtitleFilter::None,
            &BackprojectSettings::default(),
        );
        assert_eq!(bp.labels, vec![3, 4, 5, 0, 0]);
        assert_eq!(bp.votes[3].dropped_out_of_bounds, 1);
        assert_eq!(bp.votes[4].dropped_out_of_bounds, 1);
    }

    #[test]
    fn tie_goes_to_smallest_id_and_min_votes_applies() {
        let mut v = PointVotes::default();
        for l in [7, 3, 7, 3, 9] {
            v.vote(l);
        }
        assert_eq!(v.decide(1), 3);
        assert!(v.tied);
        assert_eq!(v.decide(3), UNLABELED);
        let mut w = PointVotes::default();
        for l in [7, 3, 7] {
            w.vote(l);
        }
        assert_eq!(w.decide(2), 7);
        assert!(!w.tied);
    }

    #[test]
    fn missing_map_and_bad_track_are_recorded() {
        let mut rec = tiny(&[(10.0, 10.0)]);
        if let Some(p) = rec.points3d.get_mut(&Point3DId(0)) {
            p.track.push(TrackElement {
                image_id: ImageId(1),
                point2d_idx: 99,
            });
            p.track.push(TrackElement {
                image_id: ImageId(42),
                point2d_idx: 0,
            });
        }
        let bp = backproject(
            &rec,
            &IndexMap::new(),
            &SubtitleFilter::None,
            &BackprojectSettings::default(),
        );
        assert_eq!(bp.labels, vec![0]);
        assert_eq!(bp.votes[0].dropped_missing_map, 2);
        assert_eq!(bp.votes[0].dropped_bad_track, 1);
        let mut map = LabelImage::new(100, 50);
        map.set(10, 10, 2);
        let maps: IndexMap<_, _> = [(ImageId(1), map)].into_iter().collect();
        let rec_ex = explain_point(
            &rec,
            &maps,
            None,
            &SubtitleFilter::None,
            &BackprojectSettings::default(),
            Point3DId(0),
        )
        .unwrap_or_default();
        assert_eq!(rec_ex.len(), 3);
        assert_eq!(rec_ex[0].label, Some(2));
        assert_eq!(rec_ex[0].dropped, None);
        assert_eq!(rec_ex[0].map_pixel, Some([10, 10]));
        assert_eq!(rec_ex[1].dropped, Some(DropReason::BadTrack));
        assert_eq!(rec_ex[2].dropped, Some(DropReason::BadTrack));
    }
}
