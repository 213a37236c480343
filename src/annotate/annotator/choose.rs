//! How the annotator chooses in one view: candidate actions planned from the visible points
//! (brush sweeps and shapes over the regions it sees wrong, clicks on the segments and planes
//! it sees, accept-prediction for the classes it sees), each judged by the visible wrong points
//! it would fix minus the visible right points it would break, per second of its full cost.

use std::collections::HashMap;

use glam::Vec2;

use super::sweep::{path_length, Grid};
use super::{
    is_accept, AnnotatorSettings, Candidate, Fixed, Hand, Paint, Seen, StepCost, Toolset,
    ACCEPT_AGREE, ACCEPT_CLASS,
};
use crate::annotate::{ProjectedView, SelectMode, Shape, StrokeSelection};
use crate::labels::{LabelId, UNLABELED};

/// Per group (a segment, a plane, a predicted class): what the annotator saw of its points.
#[derive(Default)]
pub(super) struct Tally {
    /// (label, points of that true label, of them not labelled so now, right points of it).
    pub by_label: Vec<(LabelId, u32, u32, u32)>,
    pub right: u32,
    pub wrong: u32,
}

impl Tally {
    pub fn add(&mut self, truth: LabelId, now: LabelId) {
        let k = match self.by_label.iter().position(|e| e.0 == truth) {
            Some(k) => k,
            None => {
                self.by_label.push((truth, 0, 0, 0));
                self.by_label.len() - 1
            }
        };
        let e = &mut self.by_label[k];
        e.1 += 1;
        if now == truth {
            e.3 += 1;
            self.right += 1;
        } else {
            e.2 += 1;
            self.wrong += 1;
        }
    }

    /// The label most of its seen points are (ties to the smaller id).
    pub fn majority(&self) -> Option<LabelId> {
        self.by_label
            .iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
            .map(|e| e.0)
    }

    /// Seen wrong points that `label` makes right minus seen right points it breaks.
    pub fn gain_for(&self, label: LabelId) -> i64 {
        let (fix, right) = self
            .by_label
            .iter()
            .find(|e| e.0 == label)
            .map_or((0, 0), |e| (e.2, e.3));
        fix as i64 - (self.right - right) as i64
    }
}

/// The candidate with the most seen gain per second in this view, with its full cost.
pub(super) fn best_candidate(
    seen: &Seen,
    view: &ProjectedView,
    fixed: &Fixed<'_>,
    labels: &[LabelId],
    scored: &[bool],
    hand: &Hand,
    settings: &AnnotatorSettings,
) -> Option<(Candidate, StepCost)> {
    let gt = fixed.input.ground_truth;
    let mut out = Vec::new();
    let toolset = settings.toolset;
    // The labels with the most visible wrong points.
    let mut wrong_by_label = HashMap::<LabelId, usize>::new();
    for &(_, _, truth, now) in seen {
        if let Some(t) = truth.filter(|&t| t != now) {
            *wrong_by_label.entry(t).or_default() += 1;
        }
    }
    if wrong_by_label.is_empty() {
        return None;
    }
    let mut top: Vec<(LabelId, usize)> = wrong_by_label.into_iter().collect();
    top.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    top.truncate(settings.labels_per_view);

    let seen_gain = |points: &[u32], label: LabelId| -> i64 {
        // Selections are visible-only: every point is one the annotator sees.
        let mut g = 0;
        for &i in points {
            let i = i as usize;
            if scored[i] && labels[i] != label {
                g += (gt[i] == label) as i64 - (labels[i] == gt[i]) as i64;
            }
        }
        g
    };
    let mut stroke = StrokeSelection::new(labels.len());
    for &(label, _) in &top {
        if matches!(toolset, Toolset::Brush | Toolset::All) {
            for &radius in &settings.brush_radii_px {
                let grid = Grid::new(seen, view.viewport(), radius, label);
                let careful = grid.regions(settings.regions_per_label, true);
                let quick = grid.regions(settings.regions_per_label, false);
                for region in careful.into_iter().chain(quick) {
                    let path = grid.sweep(&region);
                    stroke.clear();
                    if path.len() == 1 {
                        stroke.add_dab(view, path[0], radius, SelectMode::VisibleOnly);
                    }
                    for w in path.windows(2) {
                        stroke.add_segment(view, w[0], w[1], radius, SelectMode::VisibleOnly);
                    }
                    let points = stroke.indices().to_vec();
                    out.push(Candidate {
                        action: "brush sweep",
                        label,
                        seen_gain: seen_gain(&points, label),
                        paint: Paint::Points(points),
                        cost: settings.costs.stroke(path_length(&path), radius),
                        radius: Some(radius),
                    });
                }
            }
        }
        if matches!(toolset, Toolset::Shapes | Toolset::All) {
            let cell = settings.brush_radii_px.first().copied().unwrap_or(30.0);
            let grid = Grid::new(seen, view.viewport(), cell, label);
            let mut shapes = Vec::new();
            let careful = grid.regions(settings.regions_per_label, true);
            let quick = grid.regions(settings.regions_per_label, false);
            for region in careful.into_iter().chain(quick) {
                let (a, b) = grid.bounds(&region);
                shapes.push(Shape::Rect { a, b });
                let outline = grid.outline(&region);
                if outline.len() >= 3 {
                    shapes.push(Shape::Polygon(outline));
                }
            }
            // The box around all of the label's visible wrong points, and around the middle
            // 80% of them (stray points left out).
            let wrong: Vec<Vec2> = seen
                .iter()
                .filter(|&&(_, _, t, now)| t == Some(label) && now != label)
                .map(|e| e.1)
                .collect();
            for (lo_q, hi_q) in [(0.0, 1.0), (0.1, 0.9)] {
                let (a, b) = quantile_box(&wrong, lo_q, hi_q);
                shapes.push(Shape::Rect { a, b });
            }
            for shape in shapes {
                let (action, cost) = match &shape {
                    Shape::Polygon(v) => {
                        ("polygon", settings.costs.polygon_vertex * v.len() as f64)
                    }
                    _ => ("rectangle", settings.costs.rect),
                };
                let points = view.select(&shape, SelectMode::VisibleOnly);
                out.push(Candidate {
                    action,
                    label,
                    seen_gain: seen_gain(&points, label),
                    paint: Paint::Points(points),
                    cost,
                    radius: None,
                });
            }
        }
    }
    if toolset == Toolset::All {
        all_tools_candidates(seen, fixed, settings, &mut out);
    }
    let mut best: Option<(Candidate, StepCost)> = None;
    for c in out {
        if c.seen_gain <= 0 {
            continue;
        }
        let accept = is_accept(c.action);
        let cost = StepCost {
            action: c.cost,
            label_pick: if !accept && hand.label != Some(c.label) {
                settings.costs.label_pick
            } else {
                0.0
            },
            brush_resize: match c.radius {
                Some(r) if hand.radius != Some(r) => settings.costs.brush_resize,
                _ => 0.0,
            },
            ..StepCost::default()
        };
        let rate = c.seen_gain as f64 / cost.total().max(1e-9);
        let better = best.as_ref().is_none_or(|(b, bc)| {
            let br = b.seen_gain as f64 / bc.total().max(1e-9);
            rate > br || (rate == br && c.seen_gain > b.seen_gain)
        });
        if better {
            best = Some((c, cost));
        }
    }
    best
}

/// Segment clicks, planes and accept-prediction, judged from what the view shows of them.
fn all_tools_candidates(
    seen: &Seen,
    fixed: &Fixed<'_>,
    settings: &AnnotatorSettings,
    out: &mut Vec<Candidate>,
) {
    let input = fixed.input;
    let costs = &settings.costs;
    if let Some(sp) = input.superpoints {
        for (m, (level, _)) in fixed.members.iter().enumerate() {
            let mut tallies = HashMap::<u32, Tally>::new();
            for &(i, _, truth, now) in seen {
                let (Some(t), Some(s)) = (truth, sp.segment_of(*level, i as usize)) else {
                    continue;
                };
                tallies.entry(s).or_default().add(t, now);
            }
            for (s, tally) in tallies {
                if tally.wrong == 0 {
                    continue;
                }
                let Some(label) = tally.majority() else {
                    continue;
                };
                out.push(Candidate {
                    action: "segment click",
                    label,
                    paint: Paint::Segment(m, s),
                    seen_gain: tally.gain_for(label),
                    cost: costs.click,
                    radius: None,
                });
            }
        }
    }
    if !input.planes.is_empty() {
        let mut tallies = HashMap::<u32, Tally>::new();
        for &(i, _, truth, now) in seen {
            let (Some(t), Some(&k)) = (truth, fixed.plane_of.get(i as usize)) else {
                continue;
            };
            if k != u32::MAX {
                tallies.entry(k).or_default().add(t, now);
            }
        }
        for (k, tally) in tallies {
            if let (true, Some(label)) = (tally.wrong > 0, tally.majority()) {
                out.push(Candidate {
                    action: "plane",
                    label,
                    paint: Paint::Plane(k as usize),
                    seen_gain: tally.gain_for(label),
                    cost: costs.plane,
                    radius: None,
                });
            }
        }
    }
    if let Some(pred) = input.prediction {
        let mut class = HashMap::<LabelId, Tally>::new();
        let mut agree = HashMap::<LabelId, Tally>::new();
        for &(i, _, truth, now) in seen {
            let (Some(t), Some(&p)) = (truth, pred.get(i as usize)) else {
                continue;
            };
            if p == UNLABELED {
                continue;
            }
            class.entry(p).or_default().add(t, now);
            if fixed.agrees[i as usize] {
                agree.entry(p).or_default().add(t, now);
            }
        }
        for (tallies, agrees, action) in [(class, false, ACCEPT_CLASS), (agree, true, ACCEPT_AGREE)]
        {
            for (label, tally) in tallies {
                out.push(Candidate {
                    action,
                    label,
                    paint: Paint::Accept(label, agrees),
                    seen_gain: tally.gain_for(label),
                    cost: costs.accept,
                    radius: None,
                });
            }
        }
    }
}

/// The box between the `lo_q` and `hi_q` quantiles of the points in x and y.
fn quantile_box(points: &[Vec2], lo_q: f64, hi_q: f64) -> (Vec2, Vec2) {
    if points.is_empty() {
        return (Vec2::ZERO, Vec2::ZERO);
    }
    let mut xs: Vec<f32> = points.iter().map(|p| p.x).collect();
    let mut ys: Vec<f32> = points.iter().map(|p| p.y).collect();
    xs.sort_by(f32::total_cmp);
    ys.sort_by(f32::total_cmp);
    let q = |v: &[f32], t: f64| v[((v.len() - 1) as f64 * t).round() as usize];
    (
        Vec2::new(q(&xs, lo_q), q(&ys, lo_q)),
        Vec2::new(q(&xs, hi_q), q(&ys, hi_q)),
    )
}
