//! Back-projection on the synthetic room with oracle label maps: exact recovery, graceful loss
//! under randomised mask pixels, the subtitle filters dropping exactly the unmentioned labels,
//! provenance that accounts for every observation, and label maps at another resolution.

#![allow(clippy::unwrap_used)]

use std::collections::{BTreeSet, HashMap};

use indexmap::IndexMap;
use rand::{Rng, SeedableRng};
use tourlabel::backproject::{
    backproject, explain_point, load_label_maps, BackprojectSettings, SubtitleFilter,
};
use tourlabel::labels::{LabelId, UNLABELED};
use tourlabel::scene::{ImageId, LabelImage};
use tourlabel::synthetic::{generate, SyntheticConfig, SyntheticScene};

fn scene() -> SyntheticScene {
    generate(&SyntheticConfig::default())
}

fn accuracy(a: &[LabelId], b: &[LabelId]) -> f64 {
    a.iter().zip(b).filter(|(x, y)| x == y).count() as f64 / a.len() as f64
}

#[test]
fn oracle_maps_recover_ground_truth_exactly() {
    let s = scene();
    assert!(
        s.point_labels.len() > 1000,
        "synthetic scene too small: {}",
        s.point_labels.len()
    );
    let bp = backproject(
        &s.reconstruction,
        &s.label_images,
        &SubtitleFilter::None,
        &BackprojectSettings::default(),
    );
    assert_eq!(bp.labels.len(), s.reconstruction.points3d.len());
    assert_eq!(bp.labels, s.point_labels);
    // provenance accounts for every observation; labelled points have no dissent
    for ((p, v), &truth) in s
        .reconstruction
        .points3d
        .values()
        .zip(&bp.votes)
        .zip(&s.point_labels)
    {
        assert_eq!((v.used + v.dropped()) as usize, p.track.len());
        assert_eq!(v.votes, vec![(truth, p.track.len() as u32)]);
    }
    // unlabeled as "no information": same labels, the walls' observations are dropped instead
    let ignore = BackprojectSettings {
        count_unlabeled: false,
        ..BackprojectSettings::paper()
    };
    let bp2 = backproject(
        &s.reconstruction,
        &s.label_images,
        &SubtitleFilter::None,
        &ignore,
    );
    assert_eq!(bp2.labels, s.point_labels);
    for ((p, v), &truth) in s
        .reconstruction
        .points3d
        .values()
        .zip(&bp2.votes)
        .zip(&s.point_labels)
    {
        if truth == UNLABELED {
            assert_eq!((v.used, v.dropped_unlabeled as usize), (0, p.track.len()));
        }
    }
    // the labelled cloud is in points3D order, keeps the model's colours and carries the labels
    let cloud = bp.to_point_cloud(&s.reconstruction);
    assert_eq!(cloud.labels.as_deref(), Some(&s.point_labels[..]));
    assert_eq!(cloud.colors, s.reconstruction.to_point_cloud().colors);
}

/// Replace `share` of the pixels of every map by a uniformly random label 0..=11 (seeded).
fn randomise(
    maps: &IndexMap<ImageId, LabelImage>,
    share: f64,
    seed: u64,
) -> IndexMap<ImageId, LabelImage> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    maps.iter()
        .map(|(&id, m)| {
            let mut m = m.clone();
            for px in m.labels.iter_mut() {
                if rng.random::<f64>() < share {
                    *px = rng.random_range(0..=11);
                }
            }
            (id, m)
        })
        .collect()
}

#[test]
fn accuracy_falls_gracefully_with_randomised_mask_pixels() {
    let s = scene();
    let mut last = 1.0;
    let ignore = BackprojectSettings {
        count_unlabeled: false,
        ..BackprojectSettings::paper()
    };
    // (share of pixels randomised, lowest accepted accuracy)
    for (k, floor) in [(0.10, 0.995), (0.30, 0.98), (0.50, 0.92)] {
        let maps = randomise(&s.label_images, k, 11);
        let bp = backproject(
            &s.reconstruction,
            &maps,
            &SubtitleFilter::None,
            &BackprojectSettings::default(),
        );
        let acc = accuracy(&bp.labels, &s.point_labels);
        let acc_ignore = accuracy(
            &backproject(&s.reconstruction, &maps, &SubtitleFilter::None, &ignore).labels,
            &s.point_labels,
        );
        // a single observation would be right with probability 1 - k + k/12
        let single = 1.0 - k + k / 12.0;
        println!(
            "{:.0}% randomised: accuracy {:.2}% (unlabeled ignored: {:.2}%; one observation alone: {:.1}%)",
            k * 100.0,
            acc * 100.0,
            acc_ignore * 100.0,
            single * 100.0
        );
        assert!(acc >= floor, "{k}: accuracy {acc} < {floor}");
        assert!(
            acc > single - 0.02,
            "{k}: voting {acc} should not be worse than one observation {single}"
        );
        assert!(acc <= last, "accuracy should not rise with more noise");
        assert!(
            acc > acc_ignore,
            "counting unlabeled votes is the better default"
        );
        last = acc;
    }
}

#[test]
fn whole_video_filter_drops_exactly_the_unmentioned_labels() {
    let s = scene();
    let mentioned: BTreeSet<LabelId> = [1, 3, 4, 9].into_iter().collect();
    let bp = backproject(
        &s.reconstruction,
        &s.label_images,
        &SubtitleFilter::WholeVideo(mentioned.clone()),
        &BackprojectSettings::default(),
    );
    let mut filtered_points = 0;
    for ((p, v), (&got, &truth)) in s
        .reconstruction
        .points3d
        .values()
        .zip(&bp.votes)
        .zip(bp.labels.iter().zip(&s.point_labels))
    {
        if mentioned.contains(&truth) {
            assert_eq!(got, truth);
        } else {
            assert_eq!(got, UNLABELED);
            if truth != UNLABELED {
                assert_eq!(v.dropped_filtered as usize, p.track.len());
                filtered_points += 1;
            }
        }
    }
    assert!(
        filtered_points > 100,
        "the filter should have something to drop: {filtered_points}"
    );
}

#[test]
fn per_frame_filter_keeps_a_label_only_where_its_frames_mention_it() {
    let s = scene();
    // image k mentions labels k % 11 + 1 and (k + 5) % 11 + 1; frames named as the images
    let mut by_name: HashMap<String, BTreeSet<LabelId>> = HashMap::new();
    for (k, im) in s.reconstruction.images.values().enumerate() {
        let set = [(k % 11 + 1) as LabelId, ((k + 5) % 11 + 1) as LabelId]
            .into_iter()
            .collect();
        by_name.insert(im.name.clone(), set);
    }
    let filter = SubtitleFilter::per_image_by_name(&s.reconstruction, &by_name);
    let SubtitleFilter::PerImage(per) = &filter else {
        panic!("per-image filter expected")
    };
    assert_eq!(per.len(), s.reconstruction.images.len());
    let bp = backproject(
        &s.reconstruction,
        &s.label_images,
        &filter,
        &BackprojectSettings::default(),
    );
    let mut kept = 0;
    for ((p, v), (&got, &truth)) in s
        .reconstruction
        .points3d
        .values()
        .zip(&bp.votes)
        .zip(bp.labels.iter().zip(&s.point_labels))
    {
        let allowed = p
            .track
            .iter()
            .filter(|t| per[&t.image_id].contains(&truth))
            .count();
        if truth == UNLABELED {
            assert_eq!(got, UNLABELED);
            continue;
        }
        assert_eq!(v.used as usize, allowed);
        assert_eq!(v.dropped_filtered as usize, p.track.len() - allowed);
        assert_eq!(got, if allowed > 0 { truth } else { UNLABELED });
        kept += usize::from(allowed > 0);
    }
    assert!(kept > 100 && kept < s.point_labels.len(), "kept {kept}");
    // min_votes = 3: only points with 3 allowed observations keep their label
    let strict = backproject(
        &s.reconstruction,
        &s.label_images,
        &filter,
        &BackprojectSettings {
            min_votes: 3,
            ..BackprojectSettings::paper()
        },
    );
    for ((p, &got), &truth) in s
        .reconstruction
        .points3d
        .values()
        .zip(&strict.labels)
        .zip(&s.point_labels)
    {
        let allowed = p
            .track
            .iter()
            .filter(|t| per[&t.image_id].contains(&truth))
            .count();
        let expected = if truth != UNLABELED && allowed >= 3 {
            truth
        } else {
            UNLABELED
        };
        assert_eq!(got, expected);
    }
}

#[test]
fn half_resolution_maps_are_scaled_and_explained() {
    let s = scene();
    // maps at half size by taking the top-left pixel of each 2x2 block
    let half: IndexMap<ImageId, LabelImage> = s
        .label_images
        .iter()
        .map(|(&id, m)| {
            let mut h = LabelImage::new(m.width / 2, m.height / 2);
            for y in 0..h.height {
                for x in 0..h.width {
                    h.set(x, y, m.get(2 * x, 2 * y).unwrap());
                }
            }
            (id, h)
        })
        .collect();
    let bp = backproject(
        &s.reconstruction,
        &half,
        &SubtitleFilter::None,
        &BackprojectSettings::default(),
    );
    let acc = accuracy(&bp.labels, &s.point_labels);
    println!("half-resolution maps: accuracy {:.2}%", acc * 100.0);
    assert!(acc > 0.97, "{acc}");
    assert!(bp.votes.iter().all(|v| v.dropped_out_of_bounds == 0));
    // the explanation of a point names the half-resolution pixels it looked at
    let (pid, p) = s.reconstruction.points3d.first().unwrap();
    let records = explain_point(
        &s.reconstruction,
        &half,
        None,
        &SubtitleFilter::None,
        &BackprojectSettings::paper(),
        *pid,
    )
    .unwrap();
    assert_eq!(records.len(), p.track.len());
    for r in &records {
        let xy = r.xy.unwrap();
        assert_eq!(
            r.map_pixel,
            Some([(xy[0] / 2.0).floor() as u32, (xy[1] / 2.0).floor() as u32])
        );
        assert!(!r.image_name.is_empty());
    }
}

#[test]
fn label_maps_load_from_png_by_frame_stem() {
    let s = scene();
    let dir = tempfile::tempdir().unwrap();
    // write every second image's map; the rest are missing
    for (k, (id, m)) in s.label_images.iter().enumerate() {
        if k % 2 == 0 {
            let name = &s.reconstruction.images[id].name;
            let stem = std::path::Path::new(name)
                .file_stem()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            image::GrayImage::from_raw(m.width, m.height, m.labels.clone())
                .unwrap()
                .save(dir.path().join(format!("{stem}.png")))
                .unwrap();
        }
    }
    let maps = load_label_maps(&s.reconstruction, dir.path()).unwrap();
    assert_eq!(maps.len(), s.label_images.len().div_ceil(2));
    for (id, m) in &maps {
        assert_eq!(m, &s.label_images[id]);
    }
    let bp = backproject(
        &s.reconstruction,
        &maps,
        &SubtitleFilter::None,
        &BackprojectSettings::default(),
    );
    assert!(bp.votes.iter().any(|v| v.dropped_missing_map > 0));
    let empty = tempfile::tempdir().unwrap();
    let err = load_label_maps(&s.reconstruction, empty.path()).unwrap_err();
    assert!(err.to_string().contains("no label map"), "{err}");
    // an RGB PNG is refused with its name
    let (id0, m0) = maps.first().unwrap();
    let stem = std::path::Path::new(&s.reconstruction.images[id0].name)
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    image::RgbImage::new(m0.width, m0.height)
        .save(empty.path().join(format!("{stem}.png")))
        .unwrap();
    let err = load_label_maps(&s.reconstruction, empty.path()).unwrap_err();
    assert!(err.to_string().contains(&format!("{stem}.png")), "{err}");
}
