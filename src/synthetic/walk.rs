//! The walk through the synthetic room for `tourlabel synth --video`: a closed, smooth camera
//! path at eye height that looks at the furniture in turn, for any number of frames, and the
//! oracle narration that names the objects each run of frames sees (from the exact label maps).

use std::collections::BTreeMap;

use glam::{DQuat, DVec3};

use super::look_at;
use crate::labels::LabelId;
use crate::posed::{cues_from_counts, LabelCounts};
use crate::subtitles::Cue;

/// Eye height of the walker (metres) and the amplitude of the walking bob.
pub const EYE_HEIGHT: f64 = 1.5;
const BOB: f64 = 0.025;
/// Bob cycles per loop (an integer, so the loop closes).
const BOB_CYCLES: f64 = 9.0;

/// The walker's path: stops (x, y) in walking order, clockwise round the table, similar
/// distances apart; a closed Catmull-Rom spline joins them.
const PATH: [[f64; 2]; 8] = [
    [0.4, 1.2],
    [1.6, 0.9],
    [1.5, -0.3],
    [1.4, -1.1],
    [0.3, -1.1],
    [-1.2, -1.1],
    [-1.6, -0.2],
    [-0.9, 0.9],
];

/// Where the walker looks at the start (yaw, degrees from +x towards +y): north-west, at the
/// lamp and the clock. The gaze turns counter-clockwise once per loop, evenly, while the walker
/// goes clockwise, so the north and south walls are seen up close and the room's middle from
/// east and west; every object fills at least 2.9% of some frame of a 20-frame walk.
const START_YAW_DEG: f64 = 130.0;

fn catmull_rom(p0: DVec3, p1: DVec3, p2: DVec3, p3: DVec3, s: f64) -> DVec3 {
    let s2 = s * s;
    let s3 = s2 * s;
    0.5 * (2.0 * p1
        + (p2 - p0) * s
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * s2
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * s3)
}

/// The walker's eye and look target at loop position `t` (any real; period 1).
pub fn walk_at(t: f64) -> (DVec3, DVec3) {
    use std::f64::consts::TAU;
    let n = PATH.len();
    let t = t.rem_euclid(1.0);
    let x = t * n as f64;
    let k = (x.floor() as usize).min(n - 1);
    let s = x - k as f64;
    let at = |i: usize| {
        let p = PATH[i % n];
        DVec3::new(p[0], p[1], EYE_HEIGHT)
    };
    let mut eye = catmull_rom(at(k + n - 1), at(k), at(k + 1), at(k + 2), s);
    eye.z += BOB * (TAU * BOB_CYCLES * t).sin();
    let yaw = START_YAW_DEG.to_radians() + TAU * t;
    let pitch = PITCH + PITCH_WOBBLE * (3.0 * TAU * t + 1.0).sin();
    let dir = DVec3::new(yaw.cos() * pitch.cos(), yaw.sin() * pitch.cos(), pitch.sin());
    (eye, eye + 2.0 * dir)
}

/// Gaze pitch (radians, down) and its slow nod, three times per loop.
const PITCH: f64 = -0.22;
const PITCH_WOBBLE: f64 = 0.08;

/// World -> camera poses (COLMAP conventions) of `frames` frames spread evenly over one loop:
/// frame k at t = k / frames, so the last frame leads back into the first.
pub fn walk_poses(frames: usize) -> Vec<(DQuat, DVec3)> {
    (0..frames)
        .map(|k| {
            let (eye, target) = walk_at(k as f64 / frames.max(1) as f64);
            look_at(eye, target)
        })
        .collect()
}

/// Share of a frame's pixels an object needs to be named in the narration.
pub const NARRATION_MIN_SHARE: f64 = 0.02;

/// The NYU40 class whose everyday word names each final label in the narration (0: the
/// narrator's word for the label itself): bed, bookshelf, table, chair, cabinet, lamp, TV,
/// pillows, picture, clock, rug. `tests::narration_words_map_back_to_their_labels` checks
/// that the keyword step maps each back to its label.
fn narration_class(label: LabelId) -> u32 {
    match label {
        1 => 4,
        2 => 10,
        3 => 7,
        4 => 5,
        5 => 3,
        6 => 35,
        7 => 25,
        8 => 18,
        9 => 11,
        11 => 20,
        _ => 0,
    }
}

/// Pixels per label value of a label map.
pub fn label_pixel_counts(labels: &[u8]) -> [usize; 256] {
    let mut counts = [0usize; 256];
    for &l in labels {
        counts[l as usize] += 1;
    }
    counts
}

/// The object labels (1..=11) a frame names: those with at least [`NARRATION_MIN_SHARE`] of
/// its pixels, with their pixel counts.
pub fn named_labels(counts: &[usize; 256]) -> BTreeMap<LabelId, usize> {
    let total: usize = counts.iter().sum();
    (1..=11u32)
        .filter_map(|l| {
            let n = counts[l as usize];
            (n > 0 && n as f64 >= NARRATION_MIN_SHARE * total as f64).then_some((l, n))
        })
        .collect()
}

/// The narration: one cue per run of consecutive frames that name the same objects, frame k
/// at time k / fps, spanning its frames with half a frame either side (as the posed tours'
/// oracle narrator, whose sentences it uses). `counts` are the frames' label pixel counts.
pub fn narration_cues(counts: &[[usize; 256]], fps: f64) -> Vec<Cue> {
    let fps = if fps.is_finite() && fps > 0.0 { fps } else { 1.0 };
    let per_frame: Vec<(f64, LabelCounts)> = counts
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let named = named_labels(c)
                .into_iter()
                .map(|(l, n)| (l, BTreeMap::from([(narration_class(l), n)])))
                .collect();
            (((k as f64 / fps) * 1e6).round() / 1e6, named)
        })
        .collect();
    cues_from_counts(&per_frame, fps, true)
}

#[cfg(test)]
mod explore {
    use super::*;
    use crate::synthetic::shade::{VideoScene, View};

    #[test]
    #[ignore]
    fn explore_walk() {
        let scene = VideoScene::new(7);
        let n: usize = std::env::var("N").ok().and_then(|s| s.parse().ok()).unwrap_or(20);
        let poses = walk_poses(n);
        let mut best = [0f64; 12];
        let mut max_rot: f64 = 0.0;
        let mut max_pos: f64 = 0.0;
        for k in 0..n {
            let (q, t) = poses[k];
            let (q2, t2) = poses[(k + 1) % n];
            let c1 = -(q.inverse() * t);
            let c2 = -(q2.inverse() * t2);
            max_rot = max_rot.max(q.angle_between(q2).to_degrees());
            max_pos = max_pos.max((c1 - c2).length());
            let v = View { rotation: q, translation: t, width: 160, height: 120 };
            let f = v.focal() as f32;
            let to_world = glam::Mat3A::from_quat(q.inverse().as_quat());
            let o = c1.as_vec3a();
            let mut counts = [0usize; 256];
            for y in 0..120 {
                for x in 0..160 {
                    let d = to_world * glam::Vec3A::new((x as f32 + 0.5 - 80.0) / f, (y as f32 + 0.5 - 60.0) / f, 1.0);
                    let l = scene.cast(o, d).map(|h| crate::synthetic::shade::truth_label(&scene.primitives()[h.prim])).unwrap_or(0);
                    counts[l as usize] += 1;
                }
            }
            let named = named_labels(&counts);
            let mut line = format!("{k:3} rot {:5.1} ", q.angle_between(q2).to_degrees());
            for l in 1..=11u32 {
                let s = counts[l as usize] as f64 / 19200.0;
                best[l as usize] = best[l as usize].max(s);
                if named.contains_key(&l) { line += &format!("{l}:{:.0} ", s * 100.0); }
            }
            eprintln!("{line}");
        }
        eprintln!("best share per label {:?}", best.iter().map(|b| (b * 1000.0).round() / 10.0).collect::<Vec<_>>());
        eprintln!("max rot {max_rot:.1} deg, max step {max_pos:.2} m");
        for c in narration_cues(&[], 1.0) { eprintln!("{c:?}"); }
    }
}
