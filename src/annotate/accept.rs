//! "Accept prediction": copy a method's predicted labels into the ground truth selectively (one
//! class, the selection, or the points that agree with their superpoint's majority), as one
//! undoable operation, so a person starts from the prediction and corrects what is wrong.

use super::history::History;
use super::layers::LabelLayers;
use super::{AnnotateError, Change};
use crate::labels::{LabelId, UNLABELED};

/// Which predicted labels to accept.
#[derive(Debug, Clone, Copy)]
pub enum AcceptScope<'a> {
    /// Every point predicted as this label.
    Class(LabelId),
    /// These points (the selection), whatever they are predicted as.
    Selection(&'a [u32]),
    /// Points whose prediction is the clear majority of their segment (`segments`: every
    /// point's superpoint): the label must be predicted for more than
    /// [`SEGMENT_MAJORITY_SHARE`] of the segment's points, unlabelled points counted, so a wall
    /// segment that is mostly unlabelled keeps its scattered wrong votes for the person.
    AgreesWithSegment(&'a [u32]),
    /// Every point with a prediction.
    All,
}

/// The share of a segment's points (unlabelled predictions counted) that one label must exceed
/// for [`AcceptScope::AgreesWithSegment`] to accept it there.
pub const SEGMENT_MAJORITY_SHARE: f64 = 0.5;

/// The points `scope` accepts, ascending; points predicted unlabeled are never accepted.
pub fn accepted_points(
    prediction: &[LabelId],
    scope: AcceptScope<'_>,
) -> Result<Vec<u32>, AnnotateError> {
    let n = prediction.len();
    let predicted = |i: usize| prediction[i] != UNLABELED;
    Ok(match scope {
        AcceptScope::Class(label) => (0..n)
            .filter(|&i| prediction[i] == label && label != UNLABELED)
            .map(|i| i as u32)
            .collect(),
        AcceptScope::All => (0..n).filter(|&i| predicted(i)).map(|i| i as u32).collect(),
        AcceptScope::Selection(indices) => {
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= n) {
                return Err(AnnotateError::IndexOutOfRange { index: bad, len: n });
            }
            let mut out: Vec<u32> = indices
                .iter()
                .copied()
                .filter(|&i| predicted(i as usize))
                .collect();
            out.sort_unstable();
            out.dedup();
            out
        }
        AcceptScope::AgreesWithSegment(segments) => {
            if segments.len() != n {
                return Err(AnnotateError::WrongLength {
                    expected: n,
                    actual: segments.len(),
                });
            }
            let majority = segment_majorities(prediction, segments);
            (0..n)
                .filter(|&i| predicted(i) && majority[segments[i] as usize] == prediction[i])
                .map(|i| i as u32)
                .collect()
        }
    })
}

/// The clear majority prediction of each segment: the label predicted for more than
/// [`SEGMENT_MAJORITY_SHARE`] of the segment's points, where points predicted unlabeled count
/// as votes too (so a segment that is mostly unpredicted has no majority). UNLABELED where no
/// label has that share.
pub fn segment_majorities(prediction: &[LabelId], segments: &[u32]) -> Vec<LabelId> {
    let count = segments.iter().max().map_or(0, |&m| m as usize + 1);
    let labels = prediction.iter().max().map_or(1, |&m| m as usize + 1);
    let mut votes = vec![0u32; count * labels];
    let mut sizes = vec![0u32; count];
    for (&s, &p) in segments.iter().zip(prediction) {
        votes[s as usize * labels + p as usize] += 1;
        sizes[s as usize] += 1;
    }
    votes
        .chunks(labels)
        .zip(&sizes)
        .map(|(v, &size)| {
            // Only one label can hold more than half, so the first such is the majority.
            v.iter()
                .enumerate()
                .find(|&(label, &n)| {
                    label as LabelId != UNLABELED
                        && f64::from(n) > SEGMENT_MAJORITY_SHARE * f64::from(size)
                })
                .map_or(UNLABELED, |(label, _)| label as LabelId)
        })
        .collect()
}

impl History {
    /// Accept the prediction for `scope` into the ground truth as one operation; with
    /// `protect_labelled`, points that already have a label keep it.
    pub fn accept_prediction(
        &mut self,
        layers: &mut LabelLayers,
        scope: AcceptScope<'_>,
        protect_labelled: bool,
    ) -> Result<Option<Change<'_>>, AnnotateError> {
        let prediction = layers.prediction().ok_or(AnnotateError::NoPrediction)?;
        let indices = accepted_points(prediction, scope)?;
        let labels: Vec<LabelId> = indices.iter().map(|&i| prediction[i as usize]).collect();
        let name = match scope {
            AcceptScope::Class(_) => "accept prediction (class)",
            AcceptScope::Selection(_) => "accept prediction (selection)",
            AcceptScope::AgreesWithSegment(_) => "accept prediction (agrees with segment)",
            AcceptScope::All => "accept prediction",
        };
        self.set_labels(layers, &indices, &labels, protect_labelled, name)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn scopes_pick_the_right_points() {
        let prediction = [1, 1, 2, 0, 2, 2, 1];
        assert_eq!(
            accepted_points(&prediction, AcceptScope::Class(2)).unwrap(),
            [2, 4, 5]
        );
        assert!(accepted_points(&prediction, AcceptScope::Class(0))
            .unwrap()
            .is_empty());
        assert_eq!(
            accepted_points(&prediction, AcceptScope::All).unwrap(),
            [0, 1, 2, 4, 5, 6]
        );
        assert_eq!(
            accepted_points(&prediction, AcceptScope::Selection(&[6, 3, 0, 6])).unwrap(),
            [0, 6]
        );
        // segment 0 = points 0..3 (2 of 3 are 1: point 2 disagrees); segment 1 = 3..7 (2 of 4
        // are 2: half is not a clear majority, so nothing there is accepted)
        let segments = [0, 0, 0, 1, 1, 1, 1];
        assert_eq!(segment_majorities(&prediction, &segments), [1, 0]);
        assert_eq!(
            accepted_points(&prediction, AcceptScope::AgreesWithSegment(&segments)).unwrap(),
            [0, 1]
        );
        assert!(accepted_points(&prediction, AcceptScope::Selection(&[7])).is_err());
        assert!(accepted_points(&prediction, AcceptScope::AgreesWithSegment(&[0])).is_err());
    }

    #[test]
    fn unlabelled_votes_count_so_scattered_noise_on_a_wall_is_left_alone() {
        // A wall segment of 10 points: 8 unpredicted, 2 noisy "clock" votes; a chair segment
        // of 5 points: 4 chair, 1 unpredicted.
        let mut prediction = vec![0; 15];
        prediction[3] = 9;
        prediction[7] = 9;
        prediction[10..14].fill(4);
        let segments: Vec<u32> = (0..15).map(|i| u32::from(i >= 10)).collect();
        assert_eq!(segment_majorities(&prediction, &segments), [0, 4]);
        assert_eq!(
            accepted_points(&prediction, AcceptScope::AgreesWithSegment(&segments)).unwrap(),
            [10, 11, 12, 13]
        );
        // The noise alone in its segment is its clear majority, though: the share is of the
        // whole segment, not of the points that have a prediction.
        assert_eq!(segment_majorities(&[0, 9, 9], &[0, 1, 1]), [0, 9]);
    }

    #[test]
    fn accepting_is_one_undo_step_and_respects_protected_labels() {
        let mut layers = LabelLayers::new(4);
        layers.set_prediction(Some(vec![3, 3, 5, 5])).unwrap();
        let mut history = History::new();
        history
            .paint(&mut layers, &[1], 7, Default::default(), "paint")
            .unwrap();
        history.end_stroke();
        let change = history
            .accept_prediction(&mut layers, AcceptScope::All, true)
            .unwrap()
            .unwrap();
        assert_eq!(change.len(), 3);
        assert_eq!(layers.ground_truth(), &[3, 7, 5, 5]);
        history.undo(&mut layers);
        assert_eq!(layers.ground_truth(), &[0, 7, 0, 0]);
        let mut empty = LabelLayers::new(2);
        assert!(matches!(
            History::new().accept_prediction(&mut empty, AcceptScope::All, false),
            Err(AnnotateError::NoPrediction)
        ));
    }
}
