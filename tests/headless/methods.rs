//! The method combinations as tour steps: a tour made from a synthetic model (`--colmap`) and
//! oracle masks gives a csail-bp result folder that lines up with the model; missing
//! segmentation outputs give errors naming the step to run.

#![allow(clippy::unwrap_used)]

use tourlabel::methods::steps::{run_method_in_tour, FilterMode, RunOptions};
use tourlabel::methods::{Method, MethodError, MethodSummary};
use tourlabel::progress::Progress;
use tourlabel::synthetic::{generate, SyntheticConfig};
use tourlabel::tour::Tour;

#[test]
fn backprojection_in_a_tour_with_its_own_model() {
    let s = generate(&SyntheticConfig {
        num_images: 8,
        ..SyntheticConfig::default()
    });
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("frames-in");
    std::fs::create_dir_all(&frames).unwrap();
    for im in s.reconstruction.images.values() {
        image::RgbImage::new(32, 24)
            .save(frames.join(&im.name))
            .unwrap();
    }
    let model = tmp.path().join("model");
    tourlabel::io::colmap::write_model_bin(&model, &s.reconstruction).unwrap();
    let mut tour = Tour::create(&frames, &tmp.path().join("tour")).unwrap();
    tour.config.inputs.colmap_model = Some(model.clone());
    tour.save().unwrap();
    let masks = tour.masks_dir("csail");
    std::fs::create_dir_all(&masks).unwrap();
    for (id, m) in &s.label_images {
        let stem = std::path::Path::new(&s.reconstruction.images[id].name)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        image::GrayImage::from_raw(m.width, m.height, m.labels.clone())
            .unwrap()
            .save(masks.join(format!("{stem}.png")))
            .unwrap();
    }
    let options = RunOptions {
        segmenters: Default::default(),
        filter: FilterMode::None,
        // The paper's argmax votes: oracle masks give the ground truth exactly (the default
        // smoothing would move edge points).
        backproject: tourlabel::backproject::BackprojectSettings::paper(),
        classifier: Default::default(),
        colmap: Default::default(),
        dense: None,
    };
    let bp = Method::parse_list("csail-bp").unwrap()[0];
    let summary = run_method_in_tour(&tour, bp, &options, &Progress::new()).unwrap();
    let out = tour.results_dir().join("csail-bp");
    let cloud = tourlabel::io::ply::read_ply_path(&out.join("csail-bp.ply")).unwrap();
    assert_eq!(cloud.labels.as_deref(), Some(&s.point_labels[..]));
    let back: MethodSummary =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(back, summary);
    let stages: Vec<_> = summary.timings.iter().map(|t| t.stage.as_str()).collect();
    assert_eq!(
        stages,
        [
            "reading model",
            "reading label maps",
            "back-projection",
            "writing results"
        ]
    );

    // the frame filter needs keywords.json
    let frame = RunOptions {
        filter: FilterMode::Frame,
        ..options.clone()
    };
    let err = run_method_in_tour(&tour, bp, &frame, &Progress::new()).unwrap_err();
    assert!(matches!(err, MethodError::NoKeywords { .. }), "{err}");
    assert!(err.to_string().contains("tourlabel keywords"), "{err}");
    // no ovseg masks, no overlays
    let err = run_method_in_tour(
        &tour,
        Method::parse_list("ovseg-bp").unwrap()[0],
        &options,
        &Progress::new(),
    )
    .unwrap_err();
    assert!(
        matches!(err, MethodError::NoMasks { .. }) && err.to_string().contains("tourlabel segment"),
        "{err}"
    );
    let err = run_method_in_tour(
        &tour,
        Method::parse_list("csail-colmap").unwrap()[0],
        &options,
        &Progress::new(),
    )
    .unwrap_err();
    assert!(
        matches!(err, MethodError::NoOverlays { .. }) && err.to_string().contains("overlays"),
        "{err}"
    );
}
