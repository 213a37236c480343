//! Screen-space selection on the synthetic scene from a known camera: the brush, rectangle and
//! lasso / polygon selections equal sets computed independently here (f64 pinhole projection,
//! brute-force nearest depth per pixel for "visible only").
#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;

use glam::{DMat4, DVec3, Vec2};
use tourlabel::annotate::{ProjectedView, ProjectionOptions, SelectMode, Shape, StrokeSelection};
use tourlabel::scene::Image;
use tourlabel::synthetic::{generate, SyntheticConfig, SyntheticScene};

const NEAR: f64 = 0.05;
const FAR: f64 = 100.0;
/// Points this close (px) to a shape edge or a pixel boundary may fall either way in f32.
const EPS: f64 = 1e-3;

struct Expected {
    /// (point index, u, v, depth) of every point in front of the camera and on screen.
    on_screen: Vec<(u32, f64, f64, f64)>,
    /// Point indices passing the depth test.
    front: BTreeSet<u32>,
    /// Points whose projection is too close to a pixel boundary or the depth threshold.
    ambiguous: BTreeSet<u32>,
}

struct Fixture {
    scene: SyntheticScene,
    positions: Vec<[f32; 3]>,
    image: Image,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    w: u32,
    h: u32,
}

fn fixture(image_index: usize) -> Fixture {
    let scene = generate(&SyntheticConfig::default());
    let positions = scene.reconstruction.to_point_cloud().positions;
    let image = scene.reconstruction.images[image_index].clone();
    let camera = &scene.reconstruction.cameras[&image.camera_id];
    let (f, c) = (camera.focal(), camera.principal_point());
    let (w, h) = (camera.width as u32, camera.height as u32);
    Fixture {
        positions,
        image,
        fx: f.x,
        fy: f.y,
        cx: c.x,
        cy: c.y,
        w,
        h,
        scene,
    }
}

/// The view-projection of a COLMAP image (x right, y down, z forward camera) for 0..1 depth and
/// y-up NDC, the convention `ProjectedView` documents.
fn view_proj(fx: &Fixture) -> glam::Mat4 {
    let (w, h) = (fx.w as f64, fx.h as f64);
    let rows = [
        [2.0 * fx.fx / w, 0.0, 2.0 * fx.cx / w - 1.0, 0.0],
        [0.0, -2.0 * fx.fy / h, 1.0 - 2.0 * fx.cy / h, 0.0],
        [0.0, 0.0, FAR / (FAR - NEAR), -FAR * NEAR / (FAR - NEAR)],
        [0.0, 0.0, 1.0, 0.0],
    ];
    let proj = DMat4::from_cols_array_2d(&rows).transpose();
    let world_to_camera = DMat4::from_rotation_translation(fx.image.rotation, fx.image.translation);
    (proj * world_to_camera).as_mat4()
}

fn expected(fx: &Fixture, options: &ProjectionOptions) -> Expected {
    let mut on_screen = Vec::new();
    for (i, p) in fx.positions.iter().enumerate() {
        let pc = fx
            .image
            .world_to_camera(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
        if pc.z <= NEAR || pc.z >= FAR {
            continue;
        }
        let u = fx.fx * pc.x / pc.z + fx.cx;
        let v = fx.fy * pc.y / pc.z + fx.cy;
        if u >= 0.0 && v >= 0.0 && u <= fx.w as f64 && v <= fx.h as f64 {
            on_screen.push((i as u32, u, v, pc.z));
        }
    }
    // Brute force: every point covers a `side` x `side` square of pixels around its own pixel.
    let s = options.depth_buffer_scale as f64;
    let (bw, bh) = (
        (fx.w as f64 * s).ceil() as i64,
        (fx.h as f64 * s).ceil() as i64,
    );
    let side = ((options.point_size_px * options.depth_buffer_scale).round() as i64).max(1);
    let lo = (side - 1) / 2;
    let pixel = |u: f64, v: f64| {
        (
            ((u * s).floor() as i64).min(bw - 1),
            ((v * s).floor() as i64).min(bh - 1),
        )
    };
    let mut zbuf = vec![f64::INFINITY; (bw * bh) as usize];
    for &(_, u, v, z) in &on_screen {
        let (px, py) = pixel(u, v);
        for y in (py - lo).max(0)..=(py - lo + side - 1).min(bh - 1) {
            for x in (px - lo).max(0)..=(px - lo + side - 1).min(bw - 1) {
                let d = &mut zbuf[(y * bw + x) as usize];
                *d = d.min(z);
            }
        }
    }
    let near_boundary = |t: f64| (t * s - (t * s).round()).abs() < EPS;
    let rel = options.depth_tolerance_relative as f64;
    let mut front = BTreeSet::new();
    let mut ambiguous = BTreeSet::new();
    for &(i, u, v, z) in &on_screen {
        let (px, py) = pixel(u, v);
        let limit = zbuf[(py * bw + px) as usize] * (1.0 + rel);
        if z <= limit {
            front.insert(i);
        }
        if near_boundary(u) || near_boundary(v) || (z - limit).abs() < 1e-4 * z {
            ambiguous.insert(i);
        }
    }
    Expected {
        on_screen,
        front,
        ambiguous,
    }
}

/// Compare a selection with the expected set, ignoring points that are ambiguous in f32.
fn assert_same(what: &str, got: &[u32], want: &BTreeSet<u32>, ambiguous: &BTreeSet<u32>) {
    let got_set: BTreeSet<u32> = got.iter().copied().collect();
    assert_eq!(
        got_set.len(),
        got.len(),
        "{what}: a point was selected twice"
    );
    let extra: Vec<u32> = got_set
        .difference(want)
        .filter(|i| !ambiguous.contains(i))
        .copied()
        .collect();
    let missing: Vec<u32> = want
        .difference(&got_set)
        .filter(|i| !ambiguous.contains(i))
        .copied()
        .collect();
    assert!(
        extra.is_empty() && missing.is_empty(),
        "{what}: {} extra {extra:?}, {} missing {missing:?}",
        extra.len(),
        missing.len()
    );
    assert!(
        want.len() > 50,
        "{what}: the test shape selects only {} points",
        want.len()
    );
    let ambiguous_here = got_set
        .union(want)
        .filter(|i| ambiguous.contains(i))
        .count();
    assert!(
        ambiguous_here * 20 < want.len(),
        "{what}: {ambiguous_here} of {} points are ambiguous",
        want.len()
    );
}

fn expect_shape(
    exp: &Expected,
    mode: SelectMode,
    inside: impl Fn(f64, f64) -> Option<bool>,
) -> (BTreeSet<u32>, BTreeSet<u32>) {
    let mut want = BTreeSet::new();
    let mut ambiguous = exp.ambiguous.clone();
    for &(i, u, v, _) in &exp.on_screen {
        match inside(u, v) {
            Some(true) if mode == SelectMode::Through || exp.front.contains(&i) => {
                want.insert(i);
            }
            Some(_) => {}
            None => {
                ambiguous.insert(i);
            }
        }
    }
    (want, ambiguous)
}

fn options() -> ProjectionOptions {
    ProjectionOptions {
        point_size_px: 4.0,
        depth_buffer_scale: 1.0,
        depth_tolerance_relative: 0.03,
        ..Default::default()
    }
}

#[test]
fn brush_selects_projected_points_within_radius() {
    let fx = fixture(0);
    let opts = options();
    let view = ProjectedView::new(&fx.positions, None, view_proj(&fx), [fx.w, fx.h], &opts);
    let exp = expected(&fx, &opts);
    assert_eq!(view.projected_count(), exp.on_screen.len());
    for (centre, radius) in [
        (Vec2::new(160.0, 120.0), 30.0f32),
        (Vec2::new(40.0, 200.0), 45.0),
        (Vec2::new(315.0, 5.0), 60.0),
    ] {
        for mode in [SelectMode::VisibleOnly, SelectMode::Through] {
            let got = view.select(&Shape::Brush { centre, radius }, mode);
            let (c, r) = (centre.as_dvec2(), radius as f64);
            let (want, amb) = expect_shape(&exp, mode, |u, v| {
                let d = ((u - c.x).powi(2) + (v - c.y).powi(2)).sqrt();
                if (d - r).abs() < EPS {
                    None
                } else {
                    Some(d <= r)
                }
            });
            assert_same(
                &format!("brush {centre} r{radius} {mode:?}"),
                &got,
                &want,
                &amb,
            );
        }
    }
}

#[test]
fn rectangle_selects_projected_points_inside() {
    let fx = fixture(5);
    let opts = options();
    let view = ProjectedView::new(&fx.positions, None, view_proj(&fx), [fx.w, fx.h], &opts);
    let exp = expected(&fx, &opts);
    let (a, b) = (Vec2::new(250.5, 30.25), Vec2::new(70.75, 180.5));
    for mode in [SelectMode::VisibleOnly, SelectMode::Through] {
        let got = view.select(&Shape::Rect { a, b }, mode);
        let (want, amb) = expect_shape(&exp, mode, |u, v| {
            let edge = [
                (u - 70.75).abs(),
                (u - 250.5).abs(),
                (v - 30.25).abs(),
                (v - 180.5).abs(),
            ];
            if edge.iter().any(|&e| e < EPS) {
                None
            } else {
                Some((70.75..=250.5).contains(&u) && (30.25..=180.5).contains(&v))
            }
        });
        assert_same(&format!("rect {mode:?}"), &got, &want, &amb);
    }
}

/// Even-odd crossing count, written out independently of the library.
fn inside_even_odd(u: f64, v: f64, poly: &[(f64, f64)]) -> Option<bool> {
    let mut crossings = 0;
    for k in 0..poly.len() {
        let (x0, y0) = poly[k];
        let (x1, y1) = poly[(k + 1) % poly.len()];
        if (y0 <= v && v < y1) || (y1 <= v && v < y0) {
            let x = x0 + (v - y0) / (y1 - y0) * (x1 - x0);
            if (x - u).abs() < EPS {
                return None;
            }
            if x > u {
                crossings += 1;
            }
        }
        if (v - y0).abs() < EPS {
            return None;
        }
    }
    Some(crossings % 2 == 1)
}

#[test]
fn lasso_and_polygon_select_by_even_odd_rule() {
    let fx = fixture(11);
    let opts = options();
    let view = ProjectedView::new(&fx.positions, None, view_proj(&fx), [fx.w, fx.h], &opts);
    let exp = expected(&fx, &opts);
    // A pentagram (self-crossing: its centre is outside by even-odd) and a wavy lasso path.
    let star: Vec<(f64, f64)> = (0..5)
        .map(|k| {
            let a = (90.0f64 + 144.0 * k as f64).to_radians();
            (160.0 + 100.0 * a.cos(), 120.0 + 100.0 * a.sin())
        })
        .collect();
    let lasso: Vec<(f64, f64)> = (0..200)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / 200.0;
            let r = 70.0 + 20.0 * (5.0 * a).sin();
            (120.0 + r * a.cos(), 130.0 + 0.8 * r * a.sin())
        })
        .collect();
    for (name, poly) in [("pentagram", star), ("lasso", lasso)] {
        let shape = Shape::Polygon(
            poly.iter()
                .map(|&(x, y)| Vec2::new(x as f32, y as f32))
                .collect(),
        );
        // Use the f32-rounded vertices for the expectation too.
        let poly32: Vec<(f64, f64)> = poly
            .iter()
            .map(|&(x, y)| (x as f32 as f64, y as f32 as f64))
            .collect();
        for mode in [SelectMode::VisibleOnly, SelectMode::Through] {
            let got = view.select(&shape, mode);
            let (want, amb) = expect_shape(&exp, mode, |u, v| inside_even_odd(u, v, &poly32));
            assert_same(&format!("{name} {mode:?}"), &got, &want, &amb);
        }
    }
}

#[test]
fn visible_only_follows_the_nearest_surface() {
    // Through a brush over the whole frame, visible-only points mostly carry the label the
    // ray-cast label image shows at their pixel; "through" includes many occluded ones.
    let fx = fixture(3);
    let opts = options();
    let view = ProjectedView::new(&fx.positions, None, view_proj(&fx), [fx.w, fx.h], &opts);
    let exp = expected(&fx, &opts);
    let label_image = &fx.scene.label_images[&fx.image.id];
    let agree = |sel: &[u32]| -> f64 {
        let mut ok = 0;
        for &i in sel {
            let &(_, u, v, _) = exp
                .on_screen
                .iter()
                .find(|e| e.0 == i)
                .expect("selected point is on screen");
            let px = label_image
                .get(
                    (u.floor() as u32).min(fx.w - 1),
                    (v.floor() as u32).min(fx.h - 1),
                )
                .unwrap_or(0);
            ok += (px as u32 == fx.scene.point_labels[i as usize]) as usize;
        }
        ok as f64 / sel.len().max(1) as f64
    };
    let all = Shape::Rect {
        a: Vec2::ZERO,
        b: Vec2::new(fx.w as f32, fx.h as f32),
    };
    let visible = view.select(&all, SelectMode::VisibleOnly);
    let through = view.select(&all, SelectMode::Through);
    assert!(
        visible.len() < through.len(),
        "nothing was occluded: {} vs {}",
        visible.len(),
        through.len()
    );
    let (a_vis, a_thr) = (agree(&visible), agree(&through));
    assert!(
        a_vis > 0.9,
        "visible-only agrees with the label image for only {a_vis:.3}"
    );
    assert!(
        a_vis > a_thr + 0.05,
        "visible-only {a_vis:.3} is no better than through {a_thr:.3}"
    );
}

#[test]
fn hidden_points_are_not_drawn_or_selected_and_uncover_those_behind() {
    let fx = fixture(0);
    let opts = options();
    let vp = view_proj(&fx);
    let all = Shape::Rect {
        a: Vec2::ZERO,
        b: Vec2::new(fx.w as f32, fx.h as f32),
    };
    let full = ProjectedView::new(&fx.positions, None, vp, [fx.w, fx.h], &opts);
    let visible_before: BTreeSet<u32> = full
        .select(&all, SelectMode::VisibleOnly)
        .into_iter()
        .collect();
    // Hide every label except walls/floor (unlabeled, 0).
    let mask: Vec<bool> = fx.scene.point_labels.iter().map(|&l| l == 0).collect();
    let masked = ProjectedView::new(&fx.positions, Some(&mask), vp, [fx.w, fx.h], &opts);
    let visible_after: BTreeSet<u32> = masked
        .select(&all, SelectMode::VisibleOnly)
        .into_iter()
        .collect();
    assert!(visible_after.iter().all(|&i| mask[i as usize]));
    let uncovered = visible_after.difference(&visible_before).count();
    assert!(
        uncovered > 20,
        "hiding objects uncovered only {uncovered} wall points"
    );
}

#[test]
fn stroke_segment_covers_dabs_along_the_path_once() {
    let fx = fixture(0);
    let opts = options();
    let view = ProjectedView::new(&fx.positions, None, view_proj(&fx), [fx.w, fx.h], &opts);
    let mut stroke = StrokeSelection::new(fx.positions.len());
    stroke.add_segment(
        &view,
        Vec2::new(40.0, 120.0),
        Vec2::new(280.0, 120.0),
        15.0,
        SelectMode::Through,
    );
    // The capsule around the segment, computed directly (dabs every 7.5 px leave no gaps
    // wider than the brush).
    let exp = expected(&fx, &opts);
    let got: BTreeSet<u32> = stroke.indices().iter().copied().collect();
    assert_eq!(got.len(), stroke.indices().len());
    for &(i, u, v, _) in &exp.on_screen {
        let dx = if u < 40.0 {
            40.0 - u
        } else if u > 280.0 {
            u - 280.0
        } else {
            0.0
        };
        let d = (dx * dx + (v - 120.0).powi(2)).sqrt();
        if d < 14.5 {
            assert!(
                got.contains(&i),
                "point {i} at ({u:.1},{v:.1}) inside the stroke was missed"
            );
        }
        if d > 15.0 + EPS {
            assert!(
                !got.contains(&i),
                "point {i} at ({u:.1},{v:.1}) outside the stroke was selected"
            );
        }
    }
}
