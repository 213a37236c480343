//! Undo / redo property test: random edit sequences (paint, erase, protect-labelled paint,
//! merged stroke dabs, per-point sets, copy prediction, interleaved undo / redo) checked against
//! a model that keeps a full snapshot per step; undo all restores the original labels, redo all
//! the final ones, counts always match a recount, and every reported change replays exactly.
#![allow(clippy::unwrap_used)]

use proptest::prelude::*;
use tourlabel::annotate::{Change, History, LabelLayers, PaintOptions};

const N: usize = 64;

#[derive(Debug, Clone)]
enum Edit {
    Paint {
        indices: Vec<u32>,
        label: u32,
        protect: bool,
        stroke: bool,
    },
    EndStroke,
    Erase(Vec<u32>),
    Set(Vec<(u32, u32)>),
    CopyPrediction {
        protect: bool,
    },
    Undo,
    Redo,
}

fn edit() -> impl Strategy<Value = Edit> {
    let idx = prop::collection::vec(0..N as u32, 0..20);
    prop_oneof![
        4 => (idx.clone(), 0u32..6, any::<bool>(), any::<bool>()).prop_map(|(indices, label, protect, stroke)| Edit::Paint { indices, label, protect, stroke }),
        1 => Just(Edit::EndStroke),
        1 => idx.prop_map(Edit::Erase),
        1 => prop::collection::vec((0..N as u32, 0u32..6), 0..20).prop_map(Edit::Set),
        1 => any::<bool>().prop_map(|protect| Edit::CopyPrediction { protect }),
        2 => Just(Edit::Undo),
        1 => Just(Edit::Redo),
    ]
}

fn recount(labels: &[u32]) -> Vec<(u32, u64)> {
    let mut m = std::collections::BTreeMap::new();
    for &l in labels {
        *m.entry(l).or_insert(0u64) += 1;
    }
    m.into_iter().collect()
}

fn replay(before: &[u32], change: &Change<'_>) -> Vec<u32> {
    let mut out = before.to_vec();
    for (i, old, new) in change.iter() {
        assert_eq!(
            out[i as usize], old,
            "change reports a wrong old label for point {i}"
        );
        out[i as usize] = new;
    }
    out
}

/// Model paint: the labels after painting `indices` with `label`.
fn model_paint(state: &[u32], indices: &[u32], label: u32, protect: bool) -> Vec<u32> {
    let mut s = state.to_vec();
    for &i in indices {
        if !(protect && s[i as usize] != 0) {
            s[i as usize] = label;
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]
    #[test]
    fn undo_all_restores_original_and_redo_all_restores_final(
        initial in prop::collection::vec(0u32..6, N),
        prediction in prop::collection::vec(0u32..6, N),
        edits in prop::collection::vec(edit(), 1..40),
    ) {
        let mut layers = LabelLayers::from_ground_truth(initial.clone()).unwrap();
        layers.set_prediction(Some(prediction.clone())).unwrap();
        let mut history = History::new();
        // Model: snapshots[k] = labels after k applied operations; `cursor` applied.
        let mut snapshots = vec![initial.clone()];
        let mut cursor = 0usize;
        // Whether the last model operation is a stroke that a `stroke` paint may extend.
        let mut open_stroke: Option<u32> = None;
        for e in &edits {
            let before = layers.ground_truth().to_vec();
            let top = snapshots[cursor].clone();
            let (next, change_after) = match e {
                Edit::Paint { indices, label, protect, stroke } => {
                    let opts = PaintOptions { protect_labelled: *protect, continue_stroke: *stroke };
                    let next = model_paint(&top, indices, *label, *protect);
                    let ch = history.paint(&mut layers, indices, *label, opts, "brush").unwrap().map(|c| replay(&before, &c));
                    if next != top {
                        let merge = *stroke && open_stroke == Some(*label) && cursor + 1 == snapshots.len();
                        snapshots.truncate(cursor + 1);
                        if merge {
                            snapshots[cursor] = next.clone();
                        } else {
                            snapshots.push(next.clone());
                            cursor += 1;
                        }
                        open_stroke = stroke.then_some(*label);
                    }
                    (Some(next), ch)
                }
                Edit::EndStroke => {
                    history.end_stroke();
                    open_stroke = None;
                    (None, None)
                }
                Edit::Erase(indices) => {
                    let next = model_paint(&top, indices, 0, false);
                    let ch = history.erase(&mut layers, indices, "erase").unwrap().map(|c| replay(&before, &c));
                    if next != top {
                        snapshots.truncate(cursor + 1);
                        snapshots.push(next.clone());
                        cursor += 1;
                        open_stroke = None;
                    }
                    (Some(next), ch)
                }
                Edit::Set(pairs) => {
                    let (idx, labels): (Vec<u32>, Vec<u32>) = pairs.iter().copied().unzip();
                    let mut next = top.clone();
                    for &(i, l) in pairs {
                        next[i as usize] = l;
                    }
                    let ch = history.set_labels(&mut layers, &idx, &labels, false, "set").unwrap().map(|c| replay(&before, &c));
                    // A per-point set may change points and change them back; it is recorded
                    // when any write changed a label.
                    if ch.is_some() {
                        snapshots.truncate(cursor + 1);
                        snapshots.push(next.clone());
                        cursor += 1;
                        open_stroke = None;
                    }
                    (Some(next), ch)
                }
                Edit::CopyPrediction { protect } => {
                    let next: Vec<u32> = top.iter().zip(&prediction).map(|(&t, &p)| if *protect && t != 0 { t } else { p }).collect();
                    let ch = history.copy_prediction(&mut layers, *protect).unwrap().map(|c| replay(&before, &c));
                    if next != top {
                        snapshots.truncate(cursor + 1);
                        snapshots.push(next.clone());
                        cursor += 1;
                        open_stroke = None;
                    }
                    (Some(next), ch)
                }
                Edit::Undo => {
                    let ch = history.undo(&mut layers).map(|c| replay(&before, &c));
                    cursor = cursor.saturating_sub(1);
                    open_stroke = None;
                    (Some(snapshots[cursor].clone()), ch)
                }
                Edit::Redo => {
                    let ch = history.redo(&mut layers).map(|c| replay(&before, &c));
                    if cursor + 1 < snapshots.len() {
                        cursor += 1;
                    }
                    open_stroke = None;
                    (Some(snapshots[cursor].clone()), ch)
                }
            };
            if let Some(next) = next {
                prop_assert_eq!(layers.ground_truth(), &next[..], "after {:?}", e);
            }
            if let Some(replayed) = change_after {
                prop_assert_eq!(&replayed[..], layers.ground_truth(), "reported change of {:?} does not replay", e);
            }
            prop_assert_eq!(layers.counts(), recount(layers.ground_truth()));
            prop_assert_eq!(history.entries().iter().filter(|h| h.applied).count(), cursor);
        }
        let final_labels = snapshots.last().unwrap().clone();
        while history.undo(&mut layers).is_some() {}
        prop_assert_eq!(layers.ground_truth(), &initial[..]);
        prop_assert_eq!(layers.counts(), recount(&initial));
        while history.redo(&mut layers).is_some() {}
        prop_assert_eq!(layers.ground_truth(), &final_labels[..]);
        prop_assert_eq!(layers.counts(), recount(&final_labels));
    }
}
