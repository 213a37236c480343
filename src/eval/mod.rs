//! Evaluation of a labelling against ground truth: confusion matrices (full and incremental, for
//! live IoU), standard and paper IoU, Sim(3) alignment and label transfer between reconstructions,
//! reports and Table 1 of a tour, and PNG charts. Headless: the GUI panels read these types, nothing here draws UI.

mod align;
mod color;
mod confusion;
pub mod ground_truth;
mod iou;
mod paper;
pub mod plot;
mod report;
mod score;
pub mod tour;
mod transfer;

use std::path::PathBuf;

use crate::labels::LabelId;

pub use align::{
    align_reconstructions, ransac_sim3, refine_icp, umeyama, Alignment, IcpConfig, IcpFit,
    RansacConfig, Sim3,
};
pub use color::{
    classify_cosine, classify_exact, cosine_similarity, CosineClassifier, NEAR_BLACK_MAX_CHANNEL,
};
pub use confusion::{ConfusionMatrix, IncrementalConfusion, LabelChange};
pub use iou::{
    is_labelled, standard_iou, standard_iou_rules, ClassScore, IouRules, Scores, Unpainted,
};
pub use paper::{
    paper_iou, LabelSource, PaperCloud, PaperConfig, Proximity, PAPER_MIN_COSINE, PAPER_PROXIMITY,
};
pub use report::{EvalMode, EvalReport, Table1, TABLE1_METHODS};
pub use score::{score_clouds, Matching, ScoreOptions, Scored};
pub use transfer::{transfer_labels, Transfer, DEFAULT_TRANSFER_FRACTION};

/// Which of the two labellings a message is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layer {
    GroundTruth,
    Prediction,
}

impl std::fmt::Display for Layer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Layer::GroundTruth => "ground truth",
            Layer::Prediction => "prediction",
        })
    }
}

/// Everything that can go wrong while scoring.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("ground truth has {gt} points but the prediction has {pred}: standard IoU needs the same points in the same order")]
    LengthMismatch { gt: usize, pred: usize },
    #[error("{layer} point {point} has label {label}, outside the label table (ids 0..={max}); map it first (e.g. --gt-mapping nyu40)")]
    LabelOutOfTable {
        layer: Layer,
        point: usize,
        label: LabelId,
        max: LabelId,
    },
    #[error("{layer} change names point {point}, but there are only {len} points")]
    PointOutOfRange {
        layer: Layer,
        point: usize,
        len: usize,
    },
    #[error("{layer} change of point {point} says its old label is {claimed}, but it is {actual}")]
    StaleChange {
        layer: Layer,
        point: usize,
        claimed: LabelId,
        actual: LabelId,
    },
    #[error("{what}: {found} correspondences, at least {needed} needed")]
    TooFewCorrespondences {
        what: String,
        found: usize,
        needed: usize,
    },
    #[error(
        "{what}: the points are (nearly) collinear or coincident, so no rotation can be fitted"
    )]
    Degenerate { what: String },
    #[error("{what} is empty")]
    Empty { what: String },
    #[error("{what}: {reason}")]
    Invalid { what: String, reason: String },
    #[error("cannot write chart {path}: {reason}")]
    Chart { path: PathBuf, reason: String },
}
