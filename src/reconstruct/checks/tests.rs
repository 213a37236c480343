//! The model checks on constructed models: clean walks pass; jumps, collapsed and blown-up
//! scales, few frames, large errors, short tracks and disagreeing sub-models fail.

#![allow(clippy::unwrap_used)]

use super::*;
use crate::scene::{Camera, CameraId, Image, ImageId, Point3D, Point3DId, TrackElement};

/// A model whose camera `i` sits at `centre(i)` (image `{i:04}.jpg`), with `points` points
/// spread over a 5 m room (a fixed pseudo-random scatter), each seen by 3 cameras with
/// reprojection error 0.6 px.
pub(crate) fn walk(
    frames: &[usize],
    centre: impl Fn(usize) -> DVec3,
    points: usize,
) -> Reconstruction {
    let mut rec = Reconstruction::default();
    rec.cameras.insert(
        CameraId(1),
        Camera::pinhole(CameraId(1), 640, 480, 500.0, 500.0, 320.0, 240.0),
    );
    for &i in frames {
        let id = ImageId(i as u32 + 1);
        rec.images.insert(
            id,
            Image {
                id,
                rotation: glam::DQuat::IDENTITY,
                translation: -centre(i),
                camera_id: CameraId(1),
                name: format!("{i:04}.jpg"),
                keypoints: Vec::new(),
            },
        );
    }
    let ids: Vec<ImageId> = rec.images.keys().copied().collect();
    let mut seed = 12345u64;
    let mut unit = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for p in 0..points {
        let xyz = DVec3::new(unit() * 5.0 - 2.5, unit() * 2.5, unit() * 5.0 - 2.5);
        let track = (0..3)
            .filter_map(|k| ids.get((p + k) % ids.len().max(1)))
            .map(|&image_id| TrackElement {
                image_id,
                point2d_idx: 0,
            })
            .collect();
        let id = Point3DId(p as u64 + 1);
        rec.points3d.insert(
            id,
            Point3D {
                id,
                xyz,
                rgb: [0; 3],
                error: 0.6,
                track,
            },
        );
    }
    rec
}

fn names(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("{i:04}.jpg")).collect()
}

/// 30 frames walking 10 cm a frame along an arc through the room.
fn arc(i: usize) -> DVec3 {
    let a = i as f64 * 0.05;
    DVec3::new(1.5 * a.cos(), 1.5, 1.5 * a.sin())
}

fn failed(c: &ModelChecks) -> Vec<CheckKind> {
    c.failures().map(|f| f.check).collect()
}

#[test]
fn a_clean_walk_passes_every_check() {
    let all: Vec<usize> = (0..30).collect();
    let rec = walk(&all, arc, 400);
    let c = check_model(&rec, &[&rec], &names(30));
    assert!(c.passed(), "{}", c.verdict());
    assert_eq!((c.registered, c.frames, c.models), (30, 30, 1));
    assert_eq!(c.sentence(), "30 of 30 frames registered in 1 model");
    let step = c.median_step.unwrap();
    assert!((step - 0.075).abs() < 1e-3, "{step}");
    // 90% of a 5 x 2.5 x 5 box: about 0.9 * 7.5
    let extent = c.scene_extent.unwrap();
    assert!((6.0..7.5).contains(&extent), "{extent}");
    assert_eq!(c.checks.len(), 7);
    assert!(c.verdict().contains("all checks passed"));
}

#[test]
fn frames_in_natural_order_make_the_path() {
    // "10.jpg" follows "9.jpg": in byte order it would sit between "1" and "2", and the step
    // 29 -> 3 (7.8 m, 26 steps) of this straight 30 cm-a-frame walk would be a jump.
    let frames: Vec<String> = (0..30).map(|i| format!("{i}.jpg")).collect();
    let line = |i: usize| DVec3::new(-4.35 + 0.3 * i as f64, 1.2, 0.0);
    let mut rec = walk(&(0..30).collect::<Vec<_>>(), line, 400);
    for im in rec.images.values_mut() {
        let i: usize = im.name.trim_end_matches(".jpg").parse().unwrap();
        im.name = format!("{i}.jpg");
    }
    let c = check_model(&rec, &[&rec], &frames);
    assert!(c.passed(), "{}", c.verdict());
}

#[test]
fn a_path_that_jumps_fails_continuity() {
    let all: Vec<usize> = (0..30).collect();
    // Frames 15.. are moved 4 m away: one step of 4 m where the others are 7.5 cm.
    let torn = walk(
        &all,
        |i| {
            arc(i)
                + if i >= 15 {
                    DVec3::new(0.0, 0.0, 4.0)
                } else {
                    DVec3::ZERO
                }
        },
        400,
    );
    let c = check_model(&torn, &[&torn], &names(30));
    assert_eq!(failed(&c), [CheckKind::Continuity], "{}", c.verdict());
    assert!(
        c.verdict().contains("1 jumps in 29 steps"),
        "{}",
        c.verdict()
    );
    // One frame misplaced: two jumps (there and back).
    let odd = walk(
        &all,
        |i| {
            if i == 7 {
                DVec3::new(-2.0, 0.0, -2.0)
            } else {
                arc(i)
            }
        },
        400,
    );
    let c = check_model(&odd, &[&odd], &names(30));
    assert_eq!(c.checks[1].figure, Some(2.0), "{}", c.verdict());
    assert!(!c.passed());
}

#[test]
fn unregistered_frames_widen_the_allowed_step() {
    // Frames 10-19 missing: the step from 9 to 20 spans 11 frames (82 cm), not a jump.
    let some: Vec<usize> = (0..10).chain(20..40).collect();
    let rec = walk(&some, arc, 400);
    let c = check_model(&rec, &[&rec], &names(40));
    assert!(c.passed(), "{}", c.verdict());
    assert_eq!(c.registered, 30);
}

#[test]
fn a_collapsed_or_blown_up_scale_fails() {
    let all: Vec<usize> = (0..30).collect();
    // Cameras 10 um apart in a 5 m room: the path collapsed to a point.
    let collapsed = walk(&all, |i| DVec3::new(1e-5 * i as f64, 1.0, 0.0), 400);
    let c = check_model(&collapsed, &[&collapsed], &names(30));
    assert_eq!(failed(&c), [CheckKind::Baseline], "{}", c.verdict());
    // Cameras 4 m apart, a path of 116 m around a 5 m room of points.
    let blown = walk(&all, |i| DVec3::new(4.0 * i as f64, 1.0, 0.0), 400);
    let c = check_model(&blown, &[&blown], &names(30));
    assert_eq!(
        failed(&c),
        [CheckKind::Baseline, CheckKind::PathExtent],
        "{}",
        c.verdict()
    );
    // The walk climbing 25 m among points 2.5 m tall (cf. the global mapper's broken model).
    let tall = walk(
        &all,
        |i| arc(i) + DVec3::new(0.0, 25.0 * (i as f64 / 29.0), 0.0),
        400,
    );
    let c = check_model(&tall, &[&tall], &names(30));
    assert!(
        failed(&c).contains(&CheckKind::PathExtent),
        "{}",
        c.verdict()
    );
}

#[test]
fn few_registered_frames_fail_and_warn() {
    let rec = walk(&(0..14).collect::<Vec<_>>(), arc, 400);
    let c = check_model(&rec, &[&rec], &names(75));
    assert_eq!(failed(&c), [CheckKind::RegisteredShare], "{}", c.verdict());
    assert!(
        c.verdict().contains("14 of 75 frames (19%)"),
        "{}",
        c.verdict()
    );
    let warning = registered_warning(14, 75).unwrap();
    assert!(
        warning.contains("19%") && warning.contains("--fps"),
        "{warning}"
    );
    // 60 of 75 passes the checks but is still warned about; 70 of 75 is not.
    let rec = walk(&(0..60).collect::<Vec<_>>(), arc, 400);
    assert!(check_model(&rec, &[&rec], &names(75)).passed());
    assert!(registered_warning(60, 75).is_some());
    assert!(registered_warning(70, 75).is_none());
    assert_eq!(
        registered_sentence(60, 75, 2),
        "60 of 75 frames registered in 2 models"
    );
}

#[test]
fn large_errors_short_tracks_and_no_points_fail() {
    let all: Vec<usize> = (0..30).collect();
    let mut rec = walk(&all, arc, 400);
    for p in rec.points3d.values_mut() {
        p.error = 3.1;
        p.track.truncate(2);
    }
    let c = check_model(&rec, &[&rec], &names(30));
    assert_eq!(
        failed(&c),
        [CheckKind::ReprojectionError, CheckKind::TrackLength],
        "{}",
        c.verdict()
    );
    let empty = walk(&all, arc, 0);
    let c = check_model(&empty, &[&empty], &names(30));
    assert!(!c.passed());
    assert!(c.verdict().contains("no points"), "{}", c.verdict());
}

#[test]
fn sub_models_sharing_frames_must_agree() {
    let rec = walk(&(0..30).collect::<Vec<_>>(), arc, 400);
    // A second model of frames 25-40 in its own frame (scaled, turned, moved): it agrees.
    let sim = crate::eval::Sim3 {
        scale: 0.3,
        rotation: glam::DQuat::from_rotation_y(1.0),
        translation: DVec3::new(4.0, -1.0, 2.0),
    };
    let other = walk(&(25..40).collect::<Vec<_>>(), |i| sim.apply(arc(i)), 100);
    let c = check_model(&rec, &[&rec, &other], &names(40));
    let sub = &c.checks[6];
    assert_eq!(sub.check, CheckKind::SubModels);
    assert!(sub.passed && sub.figure.unwrap() < 1e-9, "{sub:?}");
    assert_eq!(c.models, 2);
    // The shared frames placed elsewhere in the second model: they disagree.
    // The shared frames zigzag in the second model (50 cm either side of its path, where
    // their steps are 2 cm): no similarity lines them up.
    let bent = walk(
        &(25..40).collect::<Vec<_>>(),
        |i| sim.apply(arc(i)) + DVec3::new(0.0, if i % 2 == 0 { 0.5 } else { -0.5 }, 0.0),
        100,
    );
    let c = check_model(&rec, &[&rec, &bent], &names(40));
    assert_eq!(failed(&c), [CheckKind::SubModels], "{:?}", c.checks[6]);
    assert!(c.checks[6].figure.unwrap() > 0.5, "{:?}", c.checks[6]);
    // No shared frames: nothing to compare.
    let apart = walk(&(30..40).collect::<Vec<_>>(), arc, 100);
    let c = check_model(&rec, &[&rec, &apart], &names(40));
    assert!(
        c.passed() && c.checks[6].figure.is_none(),
        "{}",
        c.verdict()
    );
}

/// The measured failure in small: a walk whose second half turned back at a weak link,
/// against a probe mapping that got it straight.
#[test]
fn a_probe_from_another_start_that_disagrees_fails_stability() {
    let frames: Vec<usize> = (0..30).collect();
    let rec = walk(&frames, arc, 400);
    let sim = crate::eval::Sim3 {
        scale: 2.0,
        rotation: glam::DQuat::from_rotation_y(0.4),
        translation: DVec3::new(1.0, 0.0, -3.0),
    };
    // The same walk in another frame: it agrees.
    let same = walk(&frames, |i| sim.apply(arc(i)), 100);
    let ok = stability_check(&rec, &[("0004.jpg".into(), same.clone())]);
    assert_eq!(ok.check, CheckKind::Stability);
    assert!(ok.passed && ok.figure.unwrap() < 1e-9, "{ok:?}");
    // Folded after frame 15: from there on the path turns back about the camera at 15.
    let pivot = arc(15);
    let fold = glam::DQuat::from_rotation_y(std::f64::consts::PI);
    let folded = walk(
        &frames,
        |i| {
            let c = arc(i);
            if i > 15 {
                pivot + fold * (c - pivot)
            } else {
                c
            }
        },
        100,
    );
    let bad = stability_check(
        &folded,
        &[
            ("0004.jpg".into(), same.clone()),
            ("0026.jpg".into(), same.clone()),
        ],
    );
    assert!(!bad.passed, "{bad:?}");
    assert!(bad.figure.unwrap() > MAX_SUBMODEL_RESIDUAL, "{bad:?}");
    assert!(bad.detail.contains("2 mapping(s)"), "{}", bad.detail);
    // Half the probes against it is enough (one folded probe agrees, one straight does not)...
    let tie = stability_check(
        &folded,
        &[
            ("0004.jpg".into(), folded.clone()),
            ("0026.jpg".into(), same.clone()),
        ],
    );
    assert!(!tie.passed, "{tie:?}");
    // ... but one odd probe among agreeing ones is not.
    let odd = stability_check(
        &rec,
        &[
            ("0004.jpg".into(), same.clone()),
            ("0011.jpg".into(), same.clone()),
            ("0026.jpg".into(), folded.clone()),
        ],
    );
    assert!(odd.passed, "{odd:?}");
    assert!(
        odd.detail.contains("1 disagree (from 0026.jpg)"),
        "{}",
        odd.detail
    );
    // A probe holding under half the frames is not compared; none at all passes unmeasured.
    let short = walk(&(0..10).collect::<Vec<_>>(), |i| sim.apply(arc(i)), 50);
    let none = stability_check(&folded, &[("0004.jpg".into(), short)]);
    assert!(none.passed && none.figure.is_none(), "{none:?}");
    assert!(stability_check(&folded, &[]).passed);
}

#[test]
fn checks_round_trip_through_json() {
    let rec = walk(&(0..5).collect::<Vec<_>>(), arc, 50);
    let c = check_model(&rec, &[&rec], &names(5));
    let text = serde_json::to_string(&c).unwrap();
    assert!(text.contains("\"registered-share\""), "{text}");
    let back: ModelChecks = serde_json::from_str(&text).unwrap();
    assert_eq!(back, c);
}
