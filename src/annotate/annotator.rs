//! A scripted annotator for measuring time-to-label: it knows the ground truth and, step by step,
//! performs the one tool action that fixes the most wrongly labelled points, through the same
//! selection code the viewer uses (projected views with a depth buffer, visible points only),
//! and adds up each action's cost in seconds. Toolsets compare brush-only (point_labeler-like),
//! rectangle/polygon-only (CloudCompare-like) and every tourlabel tool from a prediction.

use glam::{Vec2, Vec3};

use super::accept::{accepted_points, AcceptScope};
use super::planes::Plane;
use super::select::{ProjectedView, ProjectionOptions, SelectMode, Shape};
use super::superpoints::{SegmentMembers, Superpoints};
use crate::labels::LabelId;

/// Seconds per action, the figures the README states and justifies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionCosts {
    /// Click a superpoint (aim + click).
    pub click: f64,
    /// One brush stroke over a region.
    pub brush: f64,
    /// Drag a rectangle.
    pub rect: f64,
    /// Draw a lasso / polygon.
    pub polygon: f64,
    /// Apply a detected plane from the list.
    pub plane: f64,
    /// Choose an "accept prediction" menu item.
    pub accept: f64,
    /// Pick a label (number key or palette) when it changes.
    pub label_change: f64,
    /// Move the camera to another view.
    pub camera: f64,
}

impl Default for ActionCosts {
    fn default() -> Self {
        ActionCosts {
            click: 1.5,
            brush: 4.0,
            rect: 4.0,
            polygon: 8.0,
            plane: 3.0,
            accept: 5.0,
            label_change: 1.0,
            camera: 3.0,
        }
    }
}

/// Which tools the annotator may use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Toolset {
    /// Brush dabs only, from an empty ground truth (point_labeler-like).
    Brush,
    /// Rectangles and polygons only, from an empty ground truth (CloudCompare-like).
    Shapes,
    /// Superpoint clicks, brush, rectangles, planes and accept-prediction, starting from nothing
    /// but with a method's prediction to accept from.
    All,
}

impl Toolset {
    pub fn name(self) -> &'static str {
        match self {
            Toolset::Brush => "brush only",
            Toolset::Shapes => "rectangle / polygon only",
            Toolset::All => "all tools, from the prediction",
        }
    }
}

/// The annotator's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct AnnotatorSettings {
    pub toolset: Toolset,
    pub costs: ActionCosts,
    /// Stop at this accuracy (share of scored points right), or when no action helps.
    pub target_accuracy: f64,
    pub max_actions: usize,
    /// Views on a ring around the cloud (plus one from above).
    pub views: usize,
    pub viewport: [u32; 2],
    /// Brush radius in pixels.
    pub brush_radius_px: f32,
    /// Point size of the views' depth buffer.
    pub point_size_px: f32,
    /// Superpoint levels the annotator clicks at (finest first).
    pub segment_levels: Vec<usize>,
}

impl Default for AnnotatorSettings {
    fn default() -> Self {
        AnnotatorSettings {
            toolset: Toolset::All,
            costs: ActionCosts::default(),
            target_accuracy: 0.95,
            max_actions: 2000,
            views: 8,
            viewport: [1280, 800],
            brush_radius_px: 30.0,
            point_size_px: 3.0,
            segment_levels: vec![0, 1, 2, 3],
        }
    }
}

/// One action of the run.
#[derive(Debug, Clone, PartialEq)]
pub struct AnnotatorStep {
    pub action: &'static str,
    pub view: usize,
    pub label: LabelId,
    /// Wrong points fixed minus right points broken.
    pub gain: i64,
    /// Simulated seconds so far, including this action.
    pub seconds: f64,
    /// Share of scored points right after this action.
    pub accuracy: f64,
}

/// What the cloud and its helpers give the annotator. `ground_truth` uses `ignore` for points
/// that are not scored (unannotated).
pub struct AnnotatorInput<'a> {
    pub positions: &'a [[f32; 3]],
    pub ground_truth: &'a [LabelId],
    pub ignore: Option<LabelId>,
    /// A method's prediction (for accept-prediction with [`Toolset::All`]).
    pub prediction: Option<&'a [LabelId]>,
    pub superpoints: Option<&'a Superpoints>,
    pub planes: &'a [Plane],
}

/// A candidate action: its points and the label it paints.
struct Candidate {
    action: &'static str,
    view: usize,
    label: LabelId,
    points: Vec<u32>,
    cost: f64,
}

/// Run the annotator from an empty ground truth; returns every step.
pub fn run_annotator(
    input: &AnnotatorInput<'_>,
    settings: &AnnotatorSettings,
) -> Vec<AnnotatorStep> {
    let n = input.positions.len();
    let scored: Vec<bool> = input
        .ground_truth
        .iter()
        .map(|&g| Some(g) != input.ignore)
        .collect();
    let total = scored.iter().filter(|&&s| s).count().max(1);
    let mut labels = vec![crate::labels::UNLABELED; n];
    let mut right = (0..n)
        .filter(|&i| scored[i] && labels[i] == input.ground_truth[i])
        .count();
    let views = ring_views(input.positions, settings);
    let members: Vec<(usize, SegmentMembers)> = match (settings.toolset, input.superpoints) {
        (Toolset::All, Some(sp)) => settings
            .segment_levels
            .iter()
            .filter(|&&l| l < sp.levels())
            .map(|&l| (l, sp.members(l)))
            .collect(),
        _ => Vec::new(),
    };
    let mut steps = Vec::new();
    let mut seconds = 0.0;
    let mut view_now = usize::MAX;
    let mut label_now = LabelId::MAX;
    while steps.len() < settings.max_actions
        && (right as f64) < settings.target_accuracy * total as f64
    {
        let mut best: Option<(i64, f64, Candidate)> = None;
        let mut consider = |c: Candidate, labels: &[LabelId]| {
            let gain = gain_of(&c.points, c.label, labels, input.ground_truth, &scored);
            if gain <= 0 {
                return;
            }
            let mut cost = c.cost;
            if c.view != usize::MAX && c.view != view_now {
                cost += settings.costs.camera;
            }
            if c.label != label_now {
                cost += settings.costs.label_change;
            }
            // Most points fixed; among equals, the cheaper.
            if best
                .as_ref()
                .is_none_or(|(g, bc, _)| gain > *g || (gain == *g && cost < *bc))
            {
                best = Some((gain, cost, c));
            }
        };
        // View-independent actions.
        if settings.toolset == Toolset::All {
            for c in accept_candidates(input, &members, settings) {
                consider(c, &labels);
            }
            for plane in input.planes {
                let label = majority(&plane.points, input.ground_truth, &scored);
                consider(
                    Candidate {
                        action: "plane",
                        view: usize::MAX,
                        label,
                        points: plane.points.clone(),
                        cost: settings.costs.plane,
                    },
                    &labels,
                );
            }
        }
        for (v, view) in views.iter().enumerate() {
            for c in view_candidates(v, view, input, &labels, &scored, settings) {
                consider(c, &labels);
            }
        }
        for c in segment_candidates(
            &views, view_now, input, &labels, &scored, &members, settings,
        ) {
            consider(c, &labels);
        }
        let Some((gain, cost, c)) = best else {
            break;
        };
        for &i in &c.points {
            let i = i as usize;
            if scored[i] {
                right -= (labels[i] == input.ground_truth[i]) as usize;
                right += (c.label == input.ground_truth[i]) as usize;
            }
            labels[i] = c.label;
        }
        seconds += cost;
        if c.view != usize::MAX {
            view_now = c.view;
        }
        label_now = c.label;
        steps.push(AnnotatorStep {
            action: c.action,
            view: c.view,
            label: c.label,
            gain,
            seconds,
            accuracy: right as f64 / total as f64,
        });
    }
    steps
}

/// Wrong points that `label` makes right, minus right points it makes wrong.
fn gain_of(
    points: &[u32],
    label: LabelId,
    labels: &[LabelId],
    gt: &[LabelId],
    scored: &[bool],
) -> i64 {
    let mut gain = 0i64;
    for &i in points {
        let i = i as usize;
        if !scored[i] || labels[i] == label {
            continue;
        }
        if gt[i] == label {
            gain += 1;
        } else if labels[i] == gt[i] {
            gain -= 1;
        }
    }
    gain
}

/// The most common scored ground-truth label of `points` (what a person would paint there).
fn majority(points: &[u32], gt: &[LabelId], scored: &[bool]) -> LabelId {
    let mut counts = std::collections::HashMap::<LabelId, usize>::new();
    for &i in points {
        if scored[i as usize] {
            *counts.entry(gt[i as usize]).or_default() += 1;
        }
    }
    counts
        .into_iter()
        .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
        .map_or(crate::labels::UNLABELED, |(l, _)| l)
}

fn accept_candidates(
    input: &AnnotatorInput<'_>,
    members: &[(usize, SegmentMembers)],
    settings: &AnnotatorSettings,
) -> Vec<Candidate> {
    let Some(prediction) = input.prediction else {
        return Vec::new();
    };
    let mut out = Vec::new();
    // Accept is per class here (one label per candidate keeps the gain exact); "agrees with its
    // superpoint" restricted to one class is what a person does class by class.
    let top = prediction.iter().max().copied().unwrap_or(0);
    let segments = input
        .superpoints
        .zip(members.first())
        .map(|(sp, (level, _))| sp.segments_at(*level));
    for class in 1..=top {
        if let Ok(points) = accepted_points(prediction, AcceptScope::Class(class)) {
            if let Some(seg) = &segments {
                if let Ok(agree) = accepted_points(prediction, AcceptScope::AgreesWithSegment(seg))
                {
                    let agree: Vec<u32> = agree
                        .into_iter()
                        .filter(|&i| prediction[i as usize] == class)
                        .collect();
                    out.push(Candidate {
                        action: "accept prediction (agrees with segment)",
                        view: usize::MAX,
                        label: class,
                        points: agree,
                        cost: settings.costs.accept,
                    });
                }
            }
            out.push(Candidate {
                action: "accept prediction (class)",
                view: usize::MAX,
                label: class,
                points,
                cost: settings.costs.accept,
            });
        }
    }
    out
}

/// Candidates in one view: brush dabs and rectangles around visible wrong points, superpoint
/// clicks on visible wrong points.
fn view_candidates(
    v: usize,
    view: &ProjectedView,
    input: &AnnotatorInput<'_>,
    labels: &[LabelId],
    scored: &[bool],
    settings: &AnnotatorSettings,
) -> Vec<Candidate> {
    let gt = input.ground_truth;
    let is_wrong = |i: u32| scored[i as usize] && labels[i as usize] != gt[i as usize];
    let wrong: Vec<(u32, Vec2)> = view
        .visible_points()
        .filter(|&(i, _)| is_wrong(i))
        .collect();
    let mut out = Vec::new();
    if matches!(settings.toolset, Toolset::Brush | Toolset::All) {
        // Points hidden behind others: a small brush with "Visible only" off (one more click).
        let hidden: Vec<(u32, Vec2)> = view
            .projected_points()
            .filter(|&(i, _)| is_wrong(i))
            .collect();
        let stride = hidden.len().div_ceil(16).max(1);
        for &(seed, at) in hidden.iter().step_by(stride) {
            // At the small brush size, and zoomed in on the point (one more camera move).
            for (radius, zoom) in [
                (0.15 * settings.brush_radius_px, 0.0),
                (1.0, settings.costs.camera),
            ] {
                out.push(Candidate {
                    action: "brush stroke (through)",
                    view: v,
                    label: gt[seed as usize],
                    points: view.select(&Shape::Brush { centre: at, radius }, SelectMode::Through),
                    cost: settings.costs.brush + settings.costs.label_change + zoom,
                });
            }
        }
    }
    if wrong.is_empty() {
        return out;
    }
    // Seeds spread over the wrong points (a person aims at the largest wrong area).
    let stride = wrong.len().div_ceil(48).max(1);
    let seeds: Vec<(u32, Vec2)> = wrong.iter().copied().step_by(stride).collect();
    let toolset = settings.toolset;
    if matches!(toolset, Toolset::Brush | Toolset::All) {
        // The brush at its size, and shrunk (a person resizes it for the last few points).
        for radius in [1.0, 0.4, 0.15].map(|f| f * settings.brush_radius_px) {
            for &(seed, at) in &seeds {
                let points = view.select(
                    &Shape::Brush { centre: at, radius },
                    SelectMode::VisibleOnly,
                );
                out.push(Candidate {
                    action: "brush stroke",
                    view: v,
                    label: gt[seed as usize],
                    points,
                    cost: settings.costs.brush,
                });
            }
        }
    }
    if matches!(toolset, Toolset::Shapes | Toolset::All) {
        // Per wrong label: the box around its visible wrong points (and the middle 80% of it,
        // which leaves out stray points far away), and for Shapes the polygon of its convex hull.
        let mut by_label = std::collections::BTreeMap::<LabelId, Vec<Vec2>>::new();
        for &(i, at) in &wrong {
            by_label.entry(gt[i as usize]).or_default().push(at);
        }
        for (label, pts) in by_label {
            for (lo_q, hi_q) in [(0.0, 1.0), (0.1, 0.9)] {
                let (lo, hi) = quantile_box(&pts, lo_q, hi_q);
                out.push(Candidate {
                    action: "rectangle",
                    view: v,
                    label,
                    points: view.select(&Shape::Rect { a: lo, b: hi }, SelectMode::VisibleOnly),
                    cost: settings.costs.rect,
                });
            }
            if toolset == Toolset::Shapes && pts.len() >= 3 {
                let hull = convex_hull(&pts);
                if hull.len() >= 3 {
                    out.push(Candidate {
                        action: "polygon",
                        view: v,
                        label,
                        points: view.select(&Shape::Polygon(hull), SelectMode::VisibleOnly),
                        cost: settings.costs.polygon,
                    });
                }
            }
        }
    }
    out
}

/// Superpoint clicks: every segment with a visible wrong point, clicked in the current view when
/// it is visible there (no camera move), else in the first view that shows it.
fn segment_candidates(
    views: &[ProjectedView],
    view_now: usize,
    input: &AnnotatorInput<'_>,
    labels: &[LabelId],
    scored: &[bool],
    members: &[(usize, SegmentMembers)],
    settings: &AnnotatorSettings,
) -> Vec<Candidate> {
    let (Toolset::All, Some(sp)) = (settings.toolset, input.superpoints) else {
        return Vec::new();
    };
    let gt = input.ground_truth;
    let mut order: Vec<usize> = (0..views.len()).collect();
    if view_now < views.len() {
        order.retain(|&v| v != view_now);
        order.insert(0, view_now);
    }
    let mut out = Vec::new();
    for (level, m) in members {
        let mut seen = std::collections::HashSet::new();
        for &v in &order {
            for (i, _) in views[v].visible_points() {
                if !scored[i as usize] || labels[i as usize] == gt[i as usize] {
                    continue;
                }
                let Some(s) = sp.segment_of(*level, i as usize) else {
                    continue;
                };
                if !seen.insert(s) {
                    continue;
                }
                let points = m.points(s).to_vec();
                let label = majority(&points, gt, scored);
                out.push(Candidate {
                    action: "segment click",
                    view: v,
                    label,
                    points,
                    cost: settings.costs.click,
                });
            }
        }
    }
    out
}

/// The box between the `lo_q` and `hi_q` quantiles of the points in x and y.
fn quantile_box(points: &[Vec2], lo_q: f64, hi_q: f64) -> (Vec2, Vec2) {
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

/// Convex hull (monotone chain), counter-clockwise.
fn convex_hull(points: &[Vec2]) -> Vec<Vec2> {
    let mut p: Vec<Vec2> = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: Vec2, a: Vec2, b: Vec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<Vec2> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop();
    }
    hull
}

/// `views` cameras on a ring around the cloud's centre, looking at it from 35 degrees above, and
/// one from straight above; the up axis is the one along which the cloud is thinnest.
pub fn ring_views(positions: &[[f32; 3]], settings: &AnnotatorSettings) -> Vec<ProjectedView> {
    if positions.is_empty() {
        return Vec::new();
    }
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for p in positions {
        lo = lo.min(Vec3::from(*p));
        hi = hi.max(Vec3::from(*p));
    }
    let centre = (lo + hi) * 0.5;
    let extent = hi - lo;
    let up_axis = if extent.z <= extent.x && extent.z <= extent.y {
        2
    } else if extent.y <= extent.x {
        1
    } else {
        0
    };
    let up = Vec3::AXES[up_axis];
    let (a, b) = (Vec3::AXES[(up_axis + 1) % 3], Vec3::AXES[(up_axis + 2) % 3]);
    let radius = extent.length().max(1e-6) * 0.5;
    let [w, h] = settings.viewport;
    let aspect = w as f32 / h.max(1) as f32;
    let fov = 60f32.to_radians();
    let distance = radius / (fov * 0.5).sin() * 1.05;
    let proj =
        glam::camera::rh::proj::directx::perspective(fov, aspect, distance * 0.01, distance * 4.0);
    let options = ProjectionOptions {
        point_size_px: settings.point_size_px,
        ..ProjectionOptions::default()
    };
    let mut eyes: Vec<Vec3> = (0..settings.views)
        .map(|k| {
            let t = std::f32::consts::TAU * k as f32 / settings.views.max(1) as f32;
            let dir = (a * t.cos() + b * t.sin()) * 35f32.to_radians().cos()
                + up * 35f32.to_radians().sin();
            centre + dir * distance
        })
        .collect();
    eyes.push(centre + up * distance);
    eyes.iter()
        .map(|&eye| {
            let view_up = if (eye - centre).normalize().dot(up).abs() > 0.99 {
                a
            } else {
                up
            };
            let view = glam::camera::rh::view::look_at_mat4(eye, centre, view_up);
            ProjectedView::new(positions, None, proj * view, settings.viewport, &options)
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::progress::Progress;

    /// Two flat squares far apart, each one object of its own colour.
    fn two_squares() -> (Vec<[f32; 3]>, Vec<[u8; 3]>, Vec<LabelId>) {
        let mut p = Vec::new();
        let mut c = Vec::new();
        let mut l = Vec::new();
        for (k, (x0, colour, label)) in [(0.0, [250, 0, 0], 1), (3.0, [0, 0, 250], 2)]
            .into_iter()
            .enumerate()
        {
            let _ = k;
            for i in 0..20 {
                for j in 0..20 {
                    p.push([x0 + i as f32 * 0.05, j as f32 * 0.05, 0.0]);
                    c.push(colour);
                    l.push(label);
                }
            }
        }
        (p, c, l)
    }

    #[test]
    fn two_objects_take_two_segment_clicks() {
        let (p, c, gt) = two_squares();
        let sp = super::super::superpoints::compute(&p, &c, &Default::default(), &Progress::new())
            .unwrap();
        let input = AnnotatorInput {
            positions: &p,
            ground_truth: &gt,
            ignore: None,
            prediction: None,
            superpoints: Some(&sp),
            planes: &[],
        };
        let settings = AnnotatorSettings {
            target_accuracy: 1.0,
            segment_levels: vec![sp.levels() - 1],
            ..AnnotatorSettings::default()
        };
        let steps = run_annotator(&input, &settings);
        let actions: Vec<&str> = steps.iter().map(|s| s.action).collect();
        assert_eq!(actions, ["segment click", "segment click"], "{steps:?}");
        assert_eq!(steps[1].accuracy, 1.0);
        // first click: a camera move, a label pick and the click; the second: a label and a click
        let c = ActionCosts::default();
        assert!((steps[1].seconds - (c.camera + 2.0 * (c.label_change + c.click))).abs() < 1e-9);
    }

    #[test]
    fn a_perfect_prediction_is_accepted_class_by_class() {
        let (p, _, gt) = two_squares();
        let input = AnnotatorInput {
            positions: &p,
            ground_truth: &gt,
            ignore: None,
            prediction: Some(&gt),
            superpoints: None,
            planes: &[],
        };
        let settings = AnnotatorSettings {
            target_accuracy: 1.0,
            ..AnnotatorSettings::default()
        };
        let steps = run_annotator(&input, &settings);
        assert_eq!(steps.len(), 2, "{steps:?}");
        assert!(steps
            .iter()
            .all(|s| s.action.starts_with("accept prediction")));
    }

    #[test]
    fn rectangles_label_separate_objects_and_the_brush_needs_many_strokes() {
        let (p, _, gt) = two_squares();
        let input = AnnotatorInput {
            positions: &p,
            ground_truth: &gt,
            ignore: None,
            prediction: None,
            superpoints: None,
            planes: &[],
        };
        let shapes = run_annotator(
            &input,
            &AnnotatorSettings {
                toolset: Toolset::Shapes,
                target_accuracy: 1.0,
                ..AnnotatorSettings::default()
            },
        );
        assert_eq!(shapes.len(), 2, "{shapes:?}");
        assert_eq!(shapes.last().unwrap().accuracy, 1.0);
        let brush = run_annotator(
            &input,
            &AnnotatorSettings {
                toolset: Toolset::Brush,
                target_accuracy: 1.0,
                brush_radius_px: 10.0,
                ..AnnotatorSettings::default()
            },
        );
        assert!(brush.len() > 2, "{}", brush.len());
        assert_eq!(brush.last().unwrap().accuracy, 1.0);
    }
}
