//! The two label layers of a labelled cloud (ground truth, which the user paints, and an optional
//! prediction), per-label point counts kept up to date on every write, and label visibility
//! (hide / show / isolate) as a per-point mask for the renderer. Edits go through `history`.

use super::AnnotateError;
use crate::labels::{LabelId, UNLABELED};

/// Largest label id a layer accepts (SemanticKITTI keeps 16 bits of class).
pub const MAX_LABEL_ID: LabelId = u16::MAX as LabelId;

fn check_labels(labels: &[LabelId]) -> Result<(), AnnotateError> {
    match labels.iter().find(|&&l| l > MAX_LABEL_ID) {
        Some(&label) => Err(AnnotateError::LabelOutOfRange {
            label,
            max: MAX_LABEL_ID,
        }),
        None => Ok(()),
    }
}

/// Ground truth and prediction on the same points, with ground-truth counts per label.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelLayers {
    ground_truth: Vec<LabelId>,
    prediction: Option<Vec<LabelId>>,
    /// `counts[id]` = number of ground-truth points with label `id`.
    counts: Vec<u64>,
}

impl LabelLayers {
    /// `n` unlabeled points, no prediction.
    pub fn new(n: usize) -> Self {
        LabelLayers {
            ground_truth: vec![UNLABELED; n],
            prediction: None,
            counts: vec![n as u64],
        }
    }

    /// Layers starting from existing ground truth (e.g. a loaded sidecar).
    pub fn from_ground_truth(ground_truth: Vec<LabelId>) -> Result<Self, AnnotateError> {
        check_labels(&ground_truth)?;
        let mut counts = Vec::new();
        for &l in &ground_truth {
            let l = l as usize;
            if l >= counts.len() {
                counts.resize(l + 1, 0);
            }
            counts[l] += 1;
        }
        Ok(LabelLayers {
            ground_truth,
            prediction: None,
            counts,
        })
    }

    pub fn len(&self) -> usize {
        self.ground_truth.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ground_truth.is_empty()
    }

    /// The ground-truth labels in point order.
    pub fn ground_truth(&self) -> &[LabelId] {
        &self.ground_truth
    }

    pub fn prediction(&self) -> Option<&[LabelId]> {
        self.prediction.as_deref()
    }

    /// Set (or clear) the prediction layer; it must have one label per point.
    pub fn set_prediction(
        &mut self,
        prediction: Option<Vec<LabelId>>,
    ) -> Result<(), AnnotateError> {
        if let Some(p) = &prediction {
            if p.len() != self.len() {
                return Err(AnnotateError::WrongLength {
                    expected: self.len(),
                    actual: p.len(),
                });
            }
            check_labels(p)?;
        }
        self.prediction = prediction;
        Ok(())
    }

    /// Ground-truth points with label `id`.
    pub fn count(&self, id: LabelId) -> u64 {
        self.counts.get(id as usize).copied().unwrap_or(0)
    }

    /// (label, count) for every label with at least one ground-truth point, by id.
    pub fn counts(&self) -> Vec<(LabelId, u64)> {
        self.counts
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(l, &c)| (l as LabelId, c))
            .collect()
    }

    /// Write one ground-truth label, keeping counts; returns the previous label.
    /// Callers (history) have checked `index` and `label`.
    #[inline]
    pub(crate) fn write(&mut self, index: usize, label: LabelId) -> LabelId {
        let old = self.ground_truth[index];
        if old != label {
            self.counts[old as usize] -= 1;
            let l = label as usize;
            if l >= self.counts.len() {
                self.counts.resize(l + 1, 0);
            }
            self.counts[l] += 1;
            self.ground_truth[index] = label;
        }
        old
    }

    pub(crate) fn check_label(label: LabelId) -> Result<(), AnnotateError> {
        check_labels(&[label])
    }

    pub(crate) fn check_indices(&self, indices: &[u32]) -> Result<(), AnnotateError> {
        match indices.iter().find(|&&i| i as usize >= self.len()) {
            Some(&index) => Err(AnnotateError::IndexOutOfRange {
                index,
                len: self.len(),
            }),
            None => Ok(()),
        }
    }
}

/// Which labels are drawn and selectable. Hidden labels' points are skipped by the renderer and
/// by selection, so points behind them become reachable.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LabelVisibility {
    /// `hidden[id]`; ids past the end are visible.
    hidden: Vec<bool>,
}

impl LabelVisibility {
    /// Everything visible.
    pub fn all_visible() -> Self {
        Self::default()
    }

    pub fn is_visible(&self, id: LabelId) -> bool {
        !self.hidden.get(id as usize).copied().unwrap_or(false)
    }

    pub fn set_visible(&mut self, id: LabelId, visible: bool) {
        let i = id as usize;
        if i >= self.hidden.len() {
            if visible {
                return;
            }
            self.hidden.resize(i + 1, false);
        }
        self.hidden[i] = !visible;
    }

    pub fn hide(&mut self, id: LabelId) {
        self.set_visible(id, false);
    }

    pub fn show(&mut self, id: LabelId) {
        self.set_visible(id, true);
    }

    pub fn show_all(&mut self) {
        self.hidden.clear();
    }

    /// Show only `ids`; every other label id up to `max_id` (and beyond) is hidden.
    pub fn isolate(&mut self, ids: &[LabelId], max_id: LabelId) {
        let top = ids.iter().copied().max().unwrap_or(0).max(max_id) as usize;
        self.hidden = vec![true; top + 1];
        for &id in ids {
            self.hidden[id as usize] = false;
        }
        // Ids beyond the vector default to visible; make "isolate" hide them too by extending
        // to the largest id any layer may hold.
        self.hidden.resize(MAX_LABEL_ID as usize + 1, true);
    }

    /// Per-point visibility of `labels` (true = drawn and selectable).
    pub fn point_mask(&self, labels: &[LabelId]) -> Vec<bool> {
        labels.iter().map(|&l| self.is_visible(l)).collect()
    }

    /// True when no label is hidden (callers may then skip the mask).
    pub fn everything_visible(&self) -> bool {
        !self.hidden.iter().any(|&h| h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_follow_writes() {
        let mut layers = LabelLayers::from_ground_truth(vec![0, 1, 1, 3]).unwrap();
        assert_eq!(layers.counts(), vec![(0, 1), (1, 2), (3, 1)]);
        layers.write(0, 7);
        layers.write(1, 3);
        assert_eq!(layers.counts(), vec![(1, 1), (3, 2), (7, 1)]);
        assert_eq!(layers.count(0), 0);
    }

    #[test]
    fn prediction_must_match_length() {
        let mut layers = LabelLayers::new(3);
        assert!(matches!(
            layers.set_prediction(Some(vec![1, 2])),
            Err(AnnotateError::WrongLength {
                expected: 3,
                actual: 2
            })
        ));
        assert!(layers.prediction().is_none());
        layers.set_prediction(Some(vec![1, 2, 3])).unwrap();
        assert_eq!(layers.prediction(), Some(&[1, 2, 3][..]));
    }

    #[test]
    fn hide_show_isolate() {
        let mut v = LabelVisibility::all_visible();
        v.hide(3);
        assert_eq!(v.point_mask(&[0, 3, 4]), vec![true, false, true]);
        v.show(3);
        assert!(v.everything_visible());
        v.isolate(&[2], 11);
        assert_eq!(
            v.point_mask(&[0, 2, 11, 500]),
            vec![false, true, false, false]
        );
        v.show_all();
        assert!(v.is_visible(500));
    }
}
