//! UI tests of the tour pipeline window with egui_kittest on a real wgpu adapter (lavapipe in
//! CI): a tour made from ../shared/data/kitchen frames and an SRT opens from the app's sources,
//! its steps run from the Tour tab's buttons, the timeline shows the cues and keyword chips, a
//! thumbnail click shows the frame large; imported masks give the Segmentation tab's histogram;
//! a back-projection run from the Methods tab opens a layer whose points explain their votes.
#![cfg(feature = "gui")]
#![allow(clippy::unwrap_used, clippy::expect_used)]

use crate::common;
use crate::common::ui::step_until;

use std::path::{Path, PathBuf};
use std::time::Duration;

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use tourlabel::tour::Tour;
use tourlabel::ui::loader::LoadSource;
use tourlabel::ui::pipeline::SegmenterPick;
use tourlabel::ui::TourlabelApp;

const SRT: &str = "1\n00:00:00,500 --> 00:00:01,500\nHere is the kitchen table with two chairs\n\n\
2\n00:00:02,600 --> 00:00:03,400\nand a rug under the plant\n";

fn harness(sources: Vec<LoadSource>) -> Harness<'static, TourlabelApp> {
    common::ui::app_harness(sources, egui::vec2(1280.0, 900.0))
}

/// Step the UI until `done` holds (fails after `limit`).
fn no_errors(h: &Harness<'static, TourlabelApp>) {
    assert!(
        h.state()
            .panels
            .pipeline
            .messages
            .iter()
            .all(|m| !m.contains("failed") && !m.contains("cannot") && !m.contains("error")),
        "panel messages: {:?}",
        h.state().panels.pipeline.messages
    );
}

fn save_screenshot(h: &mut Harness<'static, TourlabelApp>, name: &str) {
    let img = h.render().expect("render the UI");
    img.save(std::env::temp_dir().join(name)).unwrap();
}

/// Four kitchen photos at 160 px wide and the SRT, as a tour folder.
fn kitchen_tour(root: &Path) -> PathBuf {
    let frames = root.join("photos");
    std::fs::create_dir_all(&frames).unwrap();
    for i in 0..4 {
        let img = image::open(common::shared(&format!("data/kitchen/{i:02}.jpg"))).unwrap();
        img.resize(160, 160, image::imageops::FilterType::Triangle)
            .to_rgb8()
            .save(frames.join(format!("{i:02}.jpg")))
            .unwrap();
    }
    let srt = root.join("tour.srt");
    std::fs::write(&srt, SRT).unwrap();
    let dir = root.join("tour");
    let mut tour = Tour::create(&frames, &dir).unwrap();
    tour.config.inputs.subtitles = Some(srt);
    tour.save().unwrap();
    dir
}

#[test]
fn tour_steps_timeline_thumbnails_and_segmentation_histogram() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = kitchen_tour(tmp.path());
    // a tour folder given to the app (as `tourlabel view TOUR`) opens in the pipeline panel
    let mut h = harness(vec![LoadSource::Path(dir.clone())]);
    h.run_steps(2);
    assert!(
        h.state().panels.pipeline.open,
        "the pipeline window is open"
    );
    assert!(h.state().session.layers.is_empty() && h.state().loads.jobs.is_empty());
    h.get_by_label("Run all steps").click();
    h.run_steps(1);
    step_until(&mut h, "tour steps", Duration::from_secs(60), |a| {
        !a.panels.pipeline.is_busy()
    });
    no_errors(&h);
    // The note of a new tour was orange; a step done is green (MessageKind::Done).
    assert_eq!(
        h.state().panels.pipeline.last_message,
        tourlabel::ui::pipeline::MessageKind::Done,
        "{:?}",
        h.state().panels.pipeline.messages
    );
    let tour = Tour::open(&dir).unwrap();
    let frames = tour.load_frames().unwrap();
    assert_eq!(frames.frames.len(), 4);
    let keywords = tour.load_keywords().unwrap();
    h.get_by_label(&format!(
        "4 frames, 2 cues, {} keywords",
        keywords.vocabulary.keywords.len()
    ));
    // the timeline: one box per cue, keyword chips with their final labels
    h.get_by_label("cue 1");
    h.get_by_label("cue 2");
    for chip in ["chair -> chair", "rug -> rug", "plant (unmapped)"] {
        assert!(
            h.query_all_by_label(chip).count() >= 1,
            "keyword chip {chip:?} is shown"
        );
    }
    assert!(h.query_all_by_label_contains("-> table").count() >= 1);
    // a thumbnail click shows the frame large with its keywords (cue 1 is within 2 s of 1.0 s)
    let second = &frames.frames[1];
    step_until(&mut h, "thumbnails", Duration::from_secs(20), |a| {
        !a.panels.pipeline.images.is_loading()
    });
    h.get_by_label(&format!(
        "frame {} ({:.1} s)",
        second.number, second.timestamp
    ))
    .click();
    h.run_steps(2);
    step_until(&mut h, "large frame", Duration::from_secs(20), |a| {
        !a.panels.pipeline.images.is_loading()
    });
    h.get_by_label_contains(&format!(
        "Frame {} at {:.2} s",
        second.number, second.timestamp
    ));
    h.get_by_label("Keywords:");
    assert_eq!(h.state().panels.pipeline.tour_tab.selected_frame, Some(1));
    assert!(
        h.query_all_by_label("chair -> chair").count() >= 2,
        "the frame's keyword chips are shown besides the timeline's"
    );
    save_screenshot(&mut h, "tourlabel_pipeline_tour.png");

    // the mapping table: map ADE20K "plant" onto painting, save, and the keywords step re-runs
    let mut edited = h
        .state()
        .panels
        .pipeline
        .data
        .as_ref()
        .unwrap()
        .table
        .clone();
    let plant = edited.ade_class_by_name("plant").unwrap().index;
    edited.set_ade_final(plant, Some(9)).unwrap();
    h.state_mut().panels.pipeline.tour_tab.table_edit = Some(edited.clone());
    h.run_steps(1);
    h.get_by_label("Save mapping and re-run Keywords")
        .scroll_to_me();
    h.run_steps(3);
    save_screenshot(&mut h, "tourlabel_pipeline_mapping.png");
    h.get_by_label("Save mapping and re-run Keywords").click();
    h.run_steps(1);
    step_until(
        &mut h,
        "keywords after the edit",
        Duration::from_secs(60),
        |a| !a.panels.pipeline.is_busy(),
    );
    no_errors(&h);
    let saved = tourlabel::labels::LabelTable::load(&tour.labels_toml()).unwrap();
    assert_eq!(saved, edited, "the tour's labels.toml holds the edit");
    assert_eq!(
        h.state().panels.pipeline.data.as_ref().unwrap().table,
        edited
    );
    assert!(h.query_all_by_label("plant -> painting").count() >= 1);
    assert_eq!(h.query_all_by_label("plant (unmapped)").count(), 0);

    // A keyword mapped by embedding shows its score; Accept stages a [keywords] synonym.
    {
        use tourlabel::keywords::{
            AdeRef, EmbeddingMatch, FoundBy, LabelRef, MappedBy, VocabularyEntry,
        };
        let data = h.state_mut().panels.pipeline.data.as_mut().unwrap();
        let kw = data.keywords.as_mut().unwrap();
        let mut k = kw.vocabulary.keywords[0].keyword.clone();
        let blanket = AdeRef {
            index: 132,
            name: "blanket".into(),
        };
        k.text = "coverlet".into();
        k.said = "coverlet".into();
        k.found_by = FoundBy::Guess;
        k.ade20k = vec![blanket.clone()];
        k.label = Some(LabelRef {
            id: 8,
            name: "cloth".into(),
        });
        k.mapped_by = Some(MappedBy::Embedding);
        k.embedding = Some(EmbeddingMatch {
            class: blanket,
            score: 0.705,
            threshold: 0.5,
        });
        kw.vocabulary.keywords.push(VocabularyEntry {
            keyword: k,
            cue_count: 1,
        });
    }
    h.state_mut().panels.pipeline.tour_tab.table_edit = None;
    h.run_steps(2);
    h.get_by_label("by embedding 0.70");
    h.get_by_label("Accept").scroll_to_me();
    h.run_steps(3);
    h.get_by_label("Accept").click();
    h.run_steps(3);
    let staged = h
        .state()
        .panels
        .pipeline
        .tour_tab
        .table_edit
        .clone()
        .unwrap();
    assert_eq!(
        staged.keyword_synonyms().get("coverlet"),
        Some(&vec!["blanket".to_string()])
    );
    h.get_by_label("edited (unsaved)");
    assert!(h.query_all_by_label_contains("by table").count() >= 1);
    h.state_mut().panels.pipeline.tour_tab.table_edit = None;
    h.run_steps(1);

    // Segmentation: import masks made here, with known pixel counts per label
    let masks_in = tmp.path().join("masks-in");
    std::fs::create_dir_all(&masks_in).unwrap();
    let mut expected = Vec::new();
    for (i, f) in frames.frames.iter().enumerate() {
        let (w, ht) = image::image_dimensions(tour.frames_dir().join(&f.file)).unwrap();
        let split = (w as usize * (i + 1)) / 5;
        let mask = image::GrayImage::from_fn(w, ht, |x, y| {
            if (x as usize) < split {
                image::Luma([3]) // table
            } else if y < ht / 3 {
                image::Luma([11]) // rug
            } else {
                image::Luma([0])
            }
        });
        let stem = Path::new(&f.file).file_stem().unwrap().to_str().unwrap();
        mask.save(masks_in.join(format!("{stem}.png"))).unwrap();
        let table = split * ht as usize;
        let rug = (w as usize - split) * (ht / 3) as usize;
        let none = (w * ht) as usize - table - rug;
        expected.push([(0u32, none), (3, table), (11, rug)]);
    }
    h.get_by_label("Segmentation").click();
    h.run_steps(2);
    {
        let s = &mut h.state_mut().panels.pipeline.segmentation;
        s.pick = SegmenterPick::Import;
        s.import_dir = masks_in.display().to_string();
        s.overlays = false;
    }
    h.run_steps(1);
    h.get_by_label("Segment all frames").click();
    h.run_steps(1);
    step_until(&mut h, "segmentation", Duration::from_secs(60), |a| {
        !a.panels.pipeline.is_busy()
    });
    no_errors(&h);
    assert_eq!(
        h.state().panels.pipeline.segmentation.view.as_deref(),
        Some("import-masks-in")
    );
    for (page, counts) in expected.iter().enumerate() {
        if page > 0 {
            h.get_by_label("Next >").click();
            h.run_steps(2);
        }
        assert_eq!(h.state().panels.pipeline.segmentation.page, page);
        let shown = h
            .state()
            .panels
            .pipeline
            .segmentation
            .histogram()
            .unwrap()
            .to_vec();
        assert_eq!(shown, counts.to_vec(), "histogram of frame {page}");
        for (_, n) in counts {
            assert!(
                h.query_all_by_label(&format!("{n} px")).count() >= 1,
                "frame {page}: {n} px is listed"
            );
        }
        if page == 1 {
            save_screenshot(&mut h, "tourlabel_pipeline_segmentation.png");
        }
    }
}

#[test]
fn methods_tab_runs_backprojection_and_explains_a_point() {
    use tourlabel::synthetic::{generate, SyntheticConfig};
    let s = generate(&SyntheticConfig {
        num_images: 8,
        ..SyntheticConfig::default()
    });
    let tmp = tempfile::tempdir().unwrap();
    let frames = tmp.path().join("frames-in");
    std::fs::create_dir_all(&frames).unwrap();
    let masks_tmp = tmp.path().join("masks-tmp");
    std::fs::create_dir_all(&masks_tmp).unwrap();
    for (id, m) in &s.label_images {
        let name = &s.reconstruction.images[id].name;
        // frames: the label colours, so the crops show what was voted
        let preview = tourlabel::segment::labelmap::preview(m, &s.table);
        preview.save(frames.join(name)).unwrap();
        let stem = Path::new(name)
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        image::GrayImage::from_raw(m.width, m.height, m.labels.clone())
            .unwrap()
            .save(masks_tmp.join(format!("{stem}.png")))
            .unwrap();
    }
    let model = tmp.path().join("model");
    tourlabel::io::colmap::write_model_bin(&model, &s.reconstruction).unwrap();
    let dir = tmp.path().join("tour");
    let mut tour = Tour::create(&frames, &dir).unwrap();
    tour.config.inputs.colmap_model = Some(model);
    tour.save().unwrap();
    std::fs::rename(&masks_tmp, {
        std::fs::create_dir_all(dir.join("masks")).unwrap();
        tour.masks_dir("csail")
    })
    .unwrap();

    let mut h = harness(vec![LoadSource::Path(dir.clone())]);
    h.run_steps(2);
    h.get_by_label("Methods").click();
    h.run_steps(2);
    h.get_by_label("none").click(); // no keywords in this tour: no subtitle filter
    h.run_steps(1);
    // The paper's argmax votes: oracle masks must give the ground truth exactly (the default
    // smoothing moves edge points), and the button must set them.
    h.get_by_label("paper rules").click();
    h.run_steps(1);
    assert_eq!(
        h.state().panels.pipeline.methods.backproject,
        tourlabel::backproject::BackprojectSettings::paper()
    );
    assert_eq!(
        h.state().panels.pipeline.methods.selected,
        [false, true, false, false],
        "csail-bp is the default"
    );
    // The -colmap methods' pose source: tour.toml's until one is picked.
    assert_eq!(h.state().panels.pipeline.methods.overlay_poses, None);
    h.get_by_label("original frames' poses").click();
    h.run_steps(1);
    assert_eq!(
        h.state().panels.pipeline.methods.overlay_poses,
        Some(tourlabel::reconstruct::OverlayPoses::Original)
    );
    h.get_by_label("as tour.toml").click();
    h.run_steps(1);
    assert_eq!(h.state().panels.pipeline.methods.overlay_poses, None);
    // The points the -bp methods vote on: tour.toml's choice until one is picked.
    assert_eq!(h.state().panels.pipeline.methods.dense, None);
    h.get_by_label("dense cloud").click();
    h.run_steps(1);
    assert_eq!(h.state().panels.pipeline.methods.dense, Some(true));
    h.get_by_label("as tour.toml's [settings.dense]").click();
    h.run_steps(1);
    assert_eq!(h.state().panels.pipeline.methods.dense, None);
    h.get_by_label("Run methods").click();
    h.run_steps(1);
    let ply = dir.join("results/csail-bp/csail-bp.ply");
    let source = LoadSource::Path(ply.clone());
    step_until(
        &mut h,
        "csail-bp and its layer",
        Duration::from_secs(60),
        |a| {
            !a.panels.pipeline.is_busy()
                && a.loads.jobs.is_empty()
                && a.session.layers.iter().any(|l| l.view.source == source)
        },
    );
    no_errors(&h);
    let layer = h
        .state()
        .session
        .layers
        .iter()
        .find(|l| l.view.source == source)
        .unwrap();
    assert_eq!(layer.cloud.labels.as_deref(), Some(&s.point_labels[..]));

    // the point with the longest track, explained
    let (index, point) = s
        .reconstruction
        .points3d
        .values()
        .enumerate()
        .max_by_key(|(_, p)| p.track.len())
        .unwrap();
    h.state_mut().panels.pipeline.point_clicked(&source, index);
    h.run_steps(1);
    assert_eq!(
        h.state().panels.pipeline.tab,
        tourlabel::ui::pipeline::PipelineTab::Methods
    );
    let n = point.track.len();
    step_until(&mut h, "observation crops", Duration::from_secs(20), |a| {
        a.panels
            .pipeline
            .methods
            .point
            .as_ref()
            .is_some_and(|p| p.crops_loaded() == n.min(48))
    });
    h.get_by_label(&format!("{n} observations"));
    for el in &point.track {
        let name = &s.reconstruction.images[&el.image_id].name;
        assert!(
            h.query_all_by_label(name).count() >= 1,
            "observation in {name} is listed"
        );
    }
    assert_eq!(
        h.query_all_by_label("voted").count(),
        n,
        "oracle masks: all vote"
    );
    let p = h.state().panels.pipeline.methods.point.as_ref().unwrap();
    assert_eq!(p.label, s.point_labels[index]);
    assert!(p.observations.iter().all(|o| o.label == Some(p.label)));
    save_screenshot(&mut h, "tourlabel_pipeline_methods.png");

    // the app's hook: with the window closed, a click (no drag) on a point of the layer in the
    // 3D view opens the window on that point's provenance
    h.state_mut().panels.pipeline.open = false;
    h.run_steps(2);
    let mut hit = None;
    'search: for fy in [0.5, 0.4, 0.6, 0.3, 0.7] {
        for fx in [0.5, 0.4, 0.6, 0.3, 0.7] {
            let pos = egui::pos2(250.0 + fx * 780.0, 40.0 + fy * 850.0);
            h.hover_at(pos);
            h.run_steps(2);
            if let Some(hover) = &h.state().viewports.hover {
                hit = Some((pos, hover.pick.index));
                break 'search;
            }
        }
    }
    let (pos, index) = hit.expect("some point of the layer is under the cursor");
    for pressed in [true, false] {
        h.event(egui::Event::PointerButton {
            pos,
            button: egui::PointerButton::Primary,
            pressed,
            modifiers: Default::default(),
        });
    }
    h.run_steps(2);
    assert!(
        h.state().panels.pipeline.open,
        "the click opened the window"
    );
    let p = h.state().panels.pipeline.methods.point.as_ref().unwrap();
    assert_eq!(p.point_index, index);
    let track = &s.reconstruction.points3d[index].track;
    assert_eq!(p.observations.len(), track.len());
}

/// The closed-set segmenter with the real ADE20K model in ../shared, run from the tab: the
/// histogram shown is that of the label map written to masks/csail/, counted here from the PNG.
#[cfg(feature = "onnx")]
#[test]
fn closed_set_segmentation_from_the_tab() {
    common::segment::use_test_onnxruntime();
    let tmp = tempfile::tempdir().unwrap();
    let dir = kitchen_tour(tmp.path());
    let mut h = harness(vec![LoadSource::Path(dir.clone())]);
    h.run_steps(2);
    h.get_by_label("Frames").click();
    h.run_steps(1);
    step_until(&mut h, "frames", Duration::from_secs(30), |a| {
        !a.panels.pipeline.is_busy()
    });
    h.get_by_label("Segmentation").click();
    h.run_steps(2);
    let model = common::shared("models/ade20k-deeplabv3-mnv2/model.onnx");
    h.state_mut().panels.pipeline.segmentation.model = model.display().to_string();
    h.run_steps(1);
    h.get_by_label("Segment all frames").click();
    h.run_steps(1);
    step_until(
        &mut h,
        "closed-set segmentation",
        Duration::from_secs(90),
        |a| !a.panels.pipeline.is_busy(),
    );
    no_errors(&h);
    assert_eq!(
        h.state().panels.pipeline.segmentation.view.as_deref(),
        Some("csail")
    );
    let tour = Tour::open(&dir).unwrap();
    let first = &tour.load_frames().unwrap().frames[0];
    let stem = Path::new(&first.file)
        .file_stem()
        .unwrap()
        .to_str()
        .unwrap();
    let mask = image::open(tour.masks_dir("csail").join(format!("{stem}.png")))
        .unwrap()
        .to_luma8();
    let mut counts = std::collections::BTreeMap::new();
    for p in mask.pixels() {
        *counts.entry(u32::from(p[0])).or_insert(0usize) += 1;
    }
    let expected: Vec<(u32, usize)> = counts.into_iter().collect();
    let shown = h
        .state()
        .panels
        .pipeline
        .segmentation
        .histogram()
        .unwrap()
        .to_vec();
    assert_eq!(shown, expected);
    assert!(
        tour.dir()
            .join("overlays/csail")
            .join(format!("{stem}.png"))
            .is_file(),
        "overlay frames for the -colmap methods"
    );
    save_screenshot(&mut h, "tourlabel_pipeline_closed_set.png");
}

/// The Tour tab's Transcribe button: Whisper base turns a spoken house tour (espeak-ng) into the
/// tour's transcript, and the keywords step then finds the furniture it names.
#[cfg(feature = "speech")]
#[test]
fn transcribe_button_turns_speech_into_keywords() {
    if let Err(e) = tourlabel::speech::SpeechModel::load_named("base") {
        panic!(
            "Whisper base is required by this test but cannot be loaded: {e}. Install it with \
             `tourlabel setup whisper --model base` (scripts/setup-test-env does)"
        );
    }
    let tmp = tempfile::tempdir().unwrap();
    let video = common::speech::espeak_video(tmp.path(), common::speech::SENTENCE);
    let dir = tmp.path().join("tour");
    Tour::create(&video, &dir).unwrap();

    let mut h = harness(vec![LoadSource::Path(dir.clone())]);
    h.run_steps(2);
    h.get_by_label("Transcribe").click();
    h.run_steps(1);
    assert!(
        h.state().panels.pipeline.is_busy(),
        "transcription runs in the background"
    );
    step_until(&mut h, "transcribe", Duration::from_secs(180), |a| {
        !a.panels.pipeline.is_busy()
    });
    no_errors(&h);
    let tour = Tour::open(&dir).unwrap();
    assert!(tour.transcript_srt().is_file(), "the transcript is written");
    let keywords = tour.load_keywords().unwrap();
    let labels: Vec<String> = keywords
        .vocabulary
        .keywords
        .iter()
        .filter_map(|k| k.keyword.label.as_ref().map(|l| l.name.clone()))
        .collect();
    let transcript = std::fs::read_to_string(tour.transcript_srt()).unwrap();
    for want in ["bed", "lamp", "rug"] {
        assert!(
            labels.iter().any(|l| l == want),
            "{want} in {labels:?}; transcript {transcript:?}"
        );
    }
    assert!(
        h.query_all_by_label("rug -> rug").count() >= 1,
        "the timeline shows the chips"
    );
}

/// The Methods tab says which COLMAP backend the tour's reconstruction will use: pycolmap when it
/// is set up; the binary alone with a warning and a "Set up pycolmap" button; neither in red with
/// the reason and the same button.
#[test]
fn methods_tab_names_the_colmap_backend_and_offers_pycolmap() {
    let pycolmap_python = std::env::var_os("TOURLABEL_PYCOLMAP_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::root().join(".venv-pycolmap/bin/python3"));
    assert!(
        pycolmap_python.exists(),
        "{} is missing: scripts/test sets up pycolmap",
        pycolmap_python.display()
    );
    let cases: [(&str, &Path, &str); 3] = [
        ("colmap", &pycolmap_python, "pycolmap"),
        ("colmap", Path::new("/nonexistent/python3"), "binary"),
        (
            "/nonexistent/colmap",
            Path::new("/nonexistent/python3"),
            "none",
        ),
    ];
    for (colmap, python, expect) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let dir = kitchen_tour(tmp.path());
        let mut tour = Tour::open(&dir).unwrap();
        let mut colmap_table = toml::Table::new();
        colmap_table.insert("colmap".into(), toml::Value::String(colmap.into()));
        colmap_table.insert(
            "pycolmap_python".into(),
            toml::Value::String(python.display().to_string()),
        );
        tour.config
            .settings
            .other
            .insert("colmap".into(), toml::Value::Table(colmap_table));
        tour.save().unwrap();

        let mut h = harness(vec![LoadSource::Path(dir.clone())]);
        h.run_steps(2);
        h.get_by_label("Methods").click();
        step_until(&mut h, "the backend found", Duration::from_secs(30), |a| {
            a.panels.pipeline.methods.backend.found().is_some()
        });
        h.run_steps(2);
        let found = h
            .state()
            .panels
            .pipeline
            .methods
            .backend
            .found()
            .cloned()
            .unwrap();
        let setup_buttons = h.query_all_by_label("Set up pycolmap").count();
        match expect {
            "pycolmap" => {
                assert!(found.is_pycolmap, "{found:?}");
                let d = found.description.unwrap();
                assert!(d.starts_with("pycolmap 4."), "{d}");
                h.get_by_label(&d);
                assert_eq!(setup_buttons, 0);
            }
            "binary" => {
                assert!(!found.is_pycolmap, "{found:?}");
                let d = found.description.unwrap();
                assert!(d.starts_with("colmap 3."), "{d}");
                h.get_by_label("only the binary: real walks often split");
                assert_eq!(setup_buttons, 1);
                save_screenshot(&mut h, "tourlabel_pipeline_colmap_binary.png");
            }
            _ => {
                assert_eq!(found.description, None);
                let e = found.error.unwrap();
                assert!(e.contains("/nonexistent/colmap"), "{e}");
                h.get_by_label(&e);
                assert_eq!(setup_buttons, 1);
            }
        }
    }
}
