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
    [-1.5, -0.3],
    [-0.6, 0.75],
];

/// Where the walker looks at the start (yaw, degrees from +x towards +y): north-west, at the
/// lamp and the clock. The gaze turns counter-clockwise once per loop, evenly, while the walker
/// goes clockwise, so the north and south walls are seen up close and the room's middle from
/// east and west.
const START_YAW_DEG: f64 = 115.0;
/// Where on the path (share of its length) the walk starts: a little before the north stop.
/// With the start yaw, chosen so that every object fills at least 2.7% of some frame of a
/// 20-frame walk (the clock, pillow and painting are the hardest).
const PATH_PHASE: f64 = -0.04;

fn catmull_rom(p0: DVec3, p1: DVec3, p2: DVec3, p3: DVec3, s: f64) -> DVec3 {
    let s2 = s * s;
    let s3 = s2 * s;
    0.5 * (2.0 * p1
        + (p2 - p0) * s
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * s2
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * s3)
}

/// The path's point (at eye height, no bob) at spline parameter `u` in [0, 1).
fn path_at(u: f64) -> DVec3 {
    let n = PATH.len();
    let x = u.rem_euclid(1.0) * n as f64;
    let k = (x.floor() as usize).min(n - 1);
    let s = x - k as f64;
    let at = |i: usize| {
        let p = PATH[i % n];
        DVec3::new(p[0], p[1], EYE_HEIGHT)
    };
    catmull_rom(at(k + n - 1), at(k), at(k + 1), at(k + 2), s)
}

/// Samples of the path's arc length: entry i is the length from u = 0 to u = i / (len - 1).
fn arc_lengths() -> &'static [f64] {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        const SAMPLES: usize = 4096;
        let mut table = Vec::with_capacity(SAMPLES + 1);
        let mut total = 0.0;
        let mut last = path_at(0.0);
        table.push(0.0);
        for i in 1..=SAMPLES {
            let p = path_at(i as f64 / SAMPLES as f64);
            total += (p - last).length();
            table.push(total);
            last = p;
        }
        table
    })
}

/// The walker's eye and look target at loop position `t` (any real; period 1): the walker
/// goes round the path at an even pace and the gaze turns at an even rate.
pub fn walk_at(t: f64) -> (DVec3, DVec3) {
    use std::f64::consts::TAU;
    let t = t.rem_euclid(1.0);
    // The spline parameter where the walked length is t of the loop.
    let table = arc_lengths();
    let total = table[table.len() - 1];
    let goal = (t + PATH_PHASE).rem_euclid(1.0) * total;
    let i = table
        .partition_point(|&l| l <= goal)
        .clamp(1, table.len() - 1);
    let (a, b) = (table[i - 1], table[i]);
    let u = (i - 1) as f64 + if b > a { (goal - a) / (b - a) } else { 0.0 };
    let mut eye = path_at(u / (table.len() - 1) as f64);
    eye.z += BOB * (TAU * BOB_CYCLES * t).sin();
    let yaw = START_YAW_DEG.to_radians() + TAU * t;
    let pitch = PITCH + PITCH_WOBBLE * (3.0 * TAU * t + std::f64::consts::FRAC_PI_2).sin();
    let dir = DVec3::new(
        yaw.cos() * pitch.cos(),
        yaw.sin() * pitch.cos(),
        pitch.sin(),
    );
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
    let fps = if fps.is_finite() && fps > 0.0 {
        fps
    } else {
        1.0
    };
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
mod tests {
    use std::collections::BTreeSet;

    use super::*;
    use crate::keywords::KeywordExtractor;
    use crate::labels::LabelTable;
    use crate::synthetic::shade::{VideoScene, View};

    /// Label pixel counts of a walk of `n` frames at 160 x 120.
    fn walk_counts(n: usize) -> Vec<[usize; 256]> {
        let scene = VideoScene::new(7);
        walk_poses(n)
            .into_iter()
            .map(|(rotation, translation)| {
                let view = View {
                    rotation,
                    translation,
                    width: 160,
                    height: 120,
                };
                label_pixel_counts(&scene.render(&view).labels.labels)
            })
            .collect()
    }

    fn keyword_labels(extractor: &KeywordExtractor, text: &str) -> BTreeSet<LabelId> {
        extractor
            .extract(text)
            .iter()
            .filter_map(|k| k.label.as_ref().map(|l| l.id))
            .collect()
    }

    #[test]
    fn walk_is_smooth_and_closes_its_loop() {
        for n in [20usize, 300] {
            let poses = walk_poses(n);
            let centre = |k: usize| {
                let (q, t) = poses[k % n];
                -(q.inverse() * t)
            };
            let mut steps = Vec::new();
            let mut turns = Vec::new();
            // Step k -> k + 1, and the last frame back to the first.
            for k in 0..n {
                steps.push((centre(k + 1) - centre(k)).length());
                turns.push(poses[k].0.angle_between(poses[(k + 1) % n].0).to_degrees());
            }
            let mean = steps.iter().sum::<f64>() / n as f64;
            let max_step = steps.iter().cloned().fold(0.0, f64::max);
            let min_step = steps.iter().cloned().fold(f64::INFINITY, f64::min);
            let max_turn = turns.iter().cloned().fold(0.0, f64::max);
            // One loop of about 9.5 m; the gaze turns once round, evenly.
            assert!(
                (8.0..11.0).contains(&(mean * n as f64)),
                "{n}: loop {}",
                mean * n as f64
            );
            assert!(
                max_step < 1.1 * mean && min_step > 0.9 * mean,
                "{n}: {steps:?}"
            );
            assert!(max_turn < 1.2 * 360.0 / n as f64, "{n}: {turns:?}");
            assert!(
                turns[n - 1] < 1.2 * 360.0 / n as f64,
                "{n}: the loop does not close"
            );
        }
        let (a, b) = (walk_at(0.0), walk_at(1.0));
        assert!((a.0 - b.0).length() < 1e-9 && (a.1 - b.1).length() < 1e-9);
        // The walker stays in the free space of the room, off the furniture and walls.
        for k in 0..200 {
            let (eye, _) = walk_at(k as f64 / 200.0);
            assert!((1.4..1.6).contains(&eye.z));
            assert!(eye.x.abs() < 2.6 && eye.y.abs() < 2.1, "{eye}");
            for p in crate::synthetic::room() {
                let inside = eye.x > p.min.x - 0.15
                    && eye.x < p.max.x + 0.15
                    && eye.y > p.min.y - 0.15
                    && eye.y < p.max.y + 0.15;
                assert!(
                    !inside || p.max.z < 0.1,
                    "walks through the {} at {eye}",
                    p.name
                );
            }
        }
    }

    #[test]
    fn a_short_walk_names_every_object() {
        let counts = walk_counts(20);
        let best: Vec<f64> = (1..=11)
            .map(|l| {
                let share = |c: &[usize; 256]| c[l] as f64 / c.iter().sum::<usize>() as f64;
                (counts.iter().map(share).fold(0.0, f64::max) * 1000.0).round() / 10.0
            })
            .collect();
        eprintln!("largest share (%) of labels 1..=11 in a frame: {best:?}");
        let named: BTreeSet<LabelId> = counts
            .iter()
            .flat_map(|c| named_labels(c).into_keys())
            .collect();
        assert_eq!(named, (1..=11).collect(), "objects no frame names");
    }

    #[test]
    fn narration_words_map_back_to_their_labels() {
        let table = LabelTable::builtin();
        let extractor = KeywordExtractor::new(&table);
        // Each object alone, and every cue of a walk: the keyword step finds exactly the
        // labels the frames of the cue name.
        for label in 1..=11u32 {
            let mut c = [0usize; 256];
            c[label as usize] = 100;
            c[12] = 900;
            let cues = narration_cues(&[c], 1.0);
            assert_eq!(cues.len(), 1);
            assert_eq!(
                keyword_labels(&extractor, &cues[0].text),
                BTreeSet::from([label]),
                "{label} ({}): {:?}",
                table.name(label),
                cues[0].text
            );
        }
        let counts = walk_counts(20);
        let fps = 2.0;
        let cues = narration_cues(&counts, fps);
        assert!(cues.len() >= 5, "{cues:?}");
        let mut covered = 0;
        for cue in &cues {
            let frames: Vec<usize> = (0..counts.len())
                .filter(|&k| (k as f64 / fps) >= cue.start && (k as f64 / fps) < cue.end)
                .collect();
            assert!(!frames.is_empty(), "{cue:?}");
            covered += frames.len();
            // Half a frame either side of its frames.
            let first = frames[0] as f64 / fps;
            let last = frames[frames.len() - 1] as f64 / fps;
            assert!(
                (cue.start - (first - 0.25).max(0.0)).abs() < 1e-9,
                "{cue:?}"
            );
            assert!((cue.end - (last + 0.25)).abs() < 1e-9, "{cue:?}");
            for &k in &frames {
                let named: BTreeSet<LabelId> = named_labels(&counts[k]).into_keys().collect();
                assert_eq!(
                    keyword_labels(&extractor, &cue.text),
                    named,
                    "{cue:?} frame {k}"
                );
            }
        }
        let unnamed = counts.iter().filter(|c| named_labels(c).is_empty()).count();
        assert_eq!(covered + unnamed, counts.len());
    }
}
