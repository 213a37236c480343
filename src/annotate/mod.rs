//! Headless ground-truth labelling: label layers with live counts, undoable paint operations,
//! screen-space selection (brush, rectangle, lasso/polygon), region grow, superpoints and planes.
//! No GUI here: the viewer calls these functions and draws the results.

mod accept;
pub mod annotator;
mod grow;
mod history;
mod layers;
pub mod planes;
mod select;
pub mod superpoints;

pub use accept::AcceptScope;
pub use grow::{GrowParams, RegionGrower};
pub use history::{History, HistoryEntry, Operation, PaintOptions};
// The change records live in `labels` (the journal in `io` uses them too); kept here as well.
pub use crate::labels::{Change, LabelValues, NewLabels};
pub use layers::{LabelLayers, LabelVisibility, MAX_LABEL_ID};
pub use select::{
    point_in_polygon, DepthRange, ProjectedView, ProjectionOptions, SelectMode, Shape,
    StrokeSelection,
};

use crate::labels::LabelId;

/// Errors of the labelling core: inputs that do not fit the cloud.
#[derive(Debug, thiserror::Error)]
pub enum AnnotateError {
    #[error("label layer has {actual} labels but the cloud has {expected} points")]
    WrongLength { expected: usize, actual: usize },
    #[error("label id {label} is larger than the largest supported id {max}")]
    LabelOutOfRange { label: LabelId, max: LabelId },
    #[error("point index {index} is out of range for a cloud of {len} points")]
    IndexOutOfRange { index: u32, len: usize },
    #[error("the cloud has no prediction layer to copy")]
    NoPrediction,
}
