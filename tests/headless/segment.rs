//! 2D segmentation: the real ADE20K model against an independent Python onnxruntime run, model
//! description errors, the fixture models (u8/argmax closed-set, dense CLIP) with exact answers,
//! overlays at alpha 0.5 and mask import round trips.

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::Path;

use image::{Rgb, RgbImage};
use tourlabel::labels::LabelTable;
use tourlabel::progress::Progress;
use tourlabel::scene::LabelImage;
use tourlabel::segment::import::MaskImporter;
use tourlabel::segment::labelmap::read_label_map;
use tourlabel::segment::list_frames;
use tourlabel::segment::overlay::{overlay, PAPER_ALPHA};
use tourlabel::segment::{segment_frames, Frame, FrameInput, Segmenter, Vocabulary};

#[cfg(feature = "onnx")]
use tourlabel::segment::closed_set::ClosedSetSegmenter;
#[cfg(feature = "onnx")]
use tourlabel::segment::open_vocab::OpenVocabSegmenter;

/// A frame of four vertical stripes: red, green, blue, black (each `w / 4` wide).
fn stripes(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, _| {
        Rgb(match x * 4 / w {
            0 => [255, 0, 0],
            1 => [0, 255, 0],
            2 => [0, 0, 255],
            _ => [0, 0, 0],
        })
    })
}

/// A frame of four quadrants: red, green / blue, black.
fn quadrants(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        Rgb(match (x * 2 / w, y * 2 / h) {
            (0, 0) => [255, 0, 0],
            (1, 0) => [0, 255, 0],
            (0, 1) => [0, 0, 255],
            _ => [0, 0, 0],
        })
    })
}

#[cfg(feature = "onnx")]
#[test]
fn ade20k_model_agrees_with_python_onnxruntime() {
    common::segment::use_test_onnxruntime();
    let table = LabelTable::builtin();
    let model = common::shared("models/ade20k-deeplabv3-mnv2/model.onnx");
    // The bare .onnx is recognised by its sha256 (built-in preset).
    let mut seg = ClosedSetSegmenter::load(&model, &table, 0).expect("load ADE20K model");
    assert_eq!(seg.name(), "ade20k-deeplabv3-mnv2");
    let out = tempfile::tempdir().unwrap();
    let frames = [
        "data/kitchen/00.jpg",
        "data/scannet-scene0000_00/00000.jpg",
        "data/scannet-scene0000_00/00011.jpg",
        "data/scannet-scene0000_00/00102.jpg",
    ];
    for rel in frames {
        let path = common::shared(rel);
        let image = tourlabel::segment::labelmap::read_frame(&path).unwrap();
        let (w, h) = image.dimensions();
        let s = seg
            .segment(
                &Frame {
                    stem: "f".into(),
                    image,
                },
                &Vocabulary::default(),
            )
            .unwrap();
        assert_eq!(
            (s.width, s.height, s.source_class.len()),
            (w, h, (w * h) as usize)
        );
        let ref_png = out.path().join("ref.png");
        let status = std::process::Command::new(common::python())
            .arg(common::root().join("scripts/ade20k_reference.py"))
            .arg(&model)
            .arg(&path)
            .arg(&ref_png)
            .status()
            .expect("run python");
        assert!(status.success(), "python reference failed for {rel}");
        let reference = image::open(&ref_png).unwrap().to_luma8();
        assert_eq!(reference.dimensions(), (w, h));
        let agree = reference
            .as_raw()
            .iter()
            .zip(&s.source_class)
            .filter(|(&a, &b)| a as u16 == b)
            .count();
        let frac = agree as f64 / (w * h) as f64;
        let top: Vec<String> = s
            .source_fractions()
            .iter()
            .take(7)
            .map(|(n, f)| format!("{n} {:.1}%", f * 100.0))
            .collect();
        eprintln!(
            "{rel}: agreement with Python {:.3}%; classes: {}",
            frac * 100.0,
            top.join(", ")
        );
        assert!(
            frac >= 0.99,
            "{rel}: only {:.3}% of pixels agree with the Python reference",
            frac * 100.0
        );
        // Unmapped classes (wall, floor, ...) are unlabeled; mapped ones carry their final label.
        for (i, &c) in s.source_class.iter().enumerate().step_by(997) {
            let want = if c == 0 {
                0
            } else {
                table.ade_to_final(c as u32)
            };
            assert_eq!(s.final_labels.labels[i] as u32, want);
        }
        assert!(s
            .confidence
            .iter()
            .all(|&c| (0.0..=1.0 + 1e-5).contains(&c)));
        let first = &s.source_fractions()[0].0;
        let expected_top = if rel.contains("kitchen") {
            "floor"
        } else if rel.ends_with("00000.jpg") {
            "wall"
        } else {
            first.as_str()
        };
        assert_eq!(first, expected_top, "{rel}: largest class");
    }
}

#[cfg(feature = "onnx")]
#[test]
fn description_errors_are_clear_and_corrupt_models_do_not_crash() {
    common::segment::use_test_onnxruntime();
    let table = LabelTable::builtin();
    let dir = tempfile::tempdir().unwrap();
    let model = common::segment::fixture_model("tiny-u8-argmax.onnx");
    let good =
        std::fs::read_to_string(common::segment::fixture_model("tiny-u8-argmax.toml")).unwrap();
    let good = good.replace(
        "file = \"tiny-u8-argmax.onnx\"",
        &format!("file = {:?}", model.display().to_string()),
    );
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let err = |p: &Path| {
        ClosedSetSegmenter::load(p, &table, 1)
            .unwrap_err()
            .to_string()
    };

    assert!(ClosedSetSegmenter::load(&write("good.toml", &good), &table, 1).is_ok());
    let e = err(&write(
        "name.toml",
        &good.replace("name = \"image\"", "name = \"pixels\""),
    ));
    assert!(
        e.contains("no input named \"pixels\"") && e.contains("image"),
        "{e}"
    );
    let e = err(&write(
        "shape.toml",
        &good.replace("width = 16", "width = 17"),
    ));
    assert!(e.contains("shape") && e.contains("17"), "{e}");
    let e = err(&write(
        "dtype.toml",
        &good.replace("dtype = \"u8\"", "dtype = \"f32\""),
    ));
    assert!(e.contains("Uint8"), "{e}");
    let e = err(&write(
        "out.toml",
        &good.replace("name = \"classes\"", "name = \"logits\""),
    ));
    assert!(
        e.contains("no output named \"logits\"") && e.contains("classes"),
        "{e}"
    );
    let e = err(&write(
        "missing.toml",
        &good.replace(
            &format!("{:?}", model.display().to_string()),
            "\"nope.onnx\"",
        ),
    ));
    assert!(
        e.contains("nope.onnx") && e.contains("does not exist"),
        "{e}"
    );
    let e = err(&dir.path().join("absent.toml"));
    assert!(
        e.contains("absent.toml") && e.contains("does not exist"),
        "{e}"
    );
    let e = err(&write("syntax.toml", "[model\nname ="));
    assert!(e.contains("syntax.toml"), "{e}");

    // A corrupt .onnx with a description beside it: an error, not a crash.
    std::fs::write(
        dir.path().join("corrupt.onnx"),
        b"\x08\x01garbage that is not protobuf",
    )
    .unwrap();
    write(
        "corrupt.toml",
        &good.replace(
            &format!("{:?}", model.display().to_string()),
            "\"corrupt.onnx\"",
        ),
    );
    let e = err(&dir.path().join("corrupt.onnx"));
    assert!(
        e.contains("corrupt.onnx") && e.contains("cannot load"),
        "{e}"
    );
    // A bare .onnx without description and unknown sha256.
    std::fs::copy(&model, dir.path().join("unknown.onnx")).unwrap();
    let e = err(&dir.path().join("unknown.onnx"));
    assert!(
        e.contains("no model description") && e.contains("unknown.toml"),
        "{e}"
    );
}

/// Segment a quadrants frame (red, green / blue, black) with the recognised model at `rel` and
/// check red -> bed, green -> chair, blue -> table, black -> wall (unlabeled).
#[cfg(feature = "onnx")]
fn recognised_model_labels_the_quadrants(rel: &str, origin: &str) {
    common::segment::use_test_onnxruntime();
    let table = LabelTable::builtin();
    let model = common::segment::fixture_model(rel);
    assert!(
        !model.with_extension("toml").exists(),
        "the fixture has no description"
    );
    let mut seg = ClosedSetSegmenter::load(&model, &table, 1).unwrap();
    assert!(
        seg.description().origin.contains(origin),
        "{}",
        seg.description().origin
    );
    let frame = Frame {
        stem: "q".into(),
        image: quadrants(64, 48),
    };
    let s = seg.segment(&frame, &Vocabulary::default()).unwrap();
    let name = |x: u32, y: u32| table.name(u32::from(s.final_labels.get(x, y).unwrap()));
    assert_eq!(name(10, 10), "bed", "red");
    assert_eq!(name(50, 10), "chair", "green");
    assert_eq!(name(10, 40), "table", "blue");
    assert_eq!(
        s.final_labels.get(50, 40),
        Some(0),
        "black is wall: unlabeled"
    );
    assert_eq!(s.source_names[19], "chair");
}

#[cfg(feature = "onnx")]
#[test]
fn a_hugging_face_segformer_export_works_with_no_description() {
    recognised_model_labels_the_quadrants("segformer/model.onnx", "Hugging Face");
}

#[cfg(feature = "onnx")]
#[test]
fn an_mmdeploy_export_works_with_no_description() {
    recognised_model_labels_the_quadrants("mmseg/end2end.onnx", "mmsegmentation");
}

#[cfg(feature = "onnx")]
#[test]
fn a_segformer_without_its_config_json_says_which_file_to_copy() {
    common::segment::use_test_onnxruntime();
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model.onnx");
    std::fs::copy(
        common::segment::fixture_model("segformer/model.onnx"),
        &model,
    )
    .unwrap();
    let e = ClosedSetSegmenter::load(&model, &LabelTable::builtin(), 1)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("config.json") && e.contains(&model.display().to_string()),
        "{e}"
    );
}

#[cfg(feature = "onnx")]
#[test]
fn u8_argmax_model_works_from_its_description_alone() {
    common::segment::use_test_onnxruntime();
    let table = LabelTable::builtin();
    // The bare .onnx finds tiny-u8-argmax.toml beside it.
    let mut seg = ClosedSetSegmenter::load(
        &common::segment::fixture_model("tiny-u8-argmax.onnx"),
        &table,
        1,
    )
    .unwrap();
    let frame = Frame {
        stem: "q".into(),
        image: quadrants(32, 32),
    };
    let s = seg.segment(&frame, &Vocabulary::default()).unwrap();
    for y in 0..32u32 {
        for x in 0..32u32 {
            let i = (y * 32 + x) as usize;
            let (class, label) = match (x / 16, y / 16) {
                (0, 0) => (5, 1),  // red -> "bed" -> bed
                (1, 0) => (9, 4),  // green -> "armchair" -> chair
                (0, 1) => (20, 0), // blue -> "wall" -> unlabeled
                _ => (0, 0),       // black -> background
            };
            assert_eq!(
                (s.source_class[i], s.final_labels.labels[i]),
                (class, label),
                "pixel {x},{y}"
            );
        }
    }
    assert_eq!(s.source_names[9], "armchair");
    // Keep-only-keyword-labels: with vocabulary ["chair"], the bed quadrant becomes unlabeled.
    seg.set_keep_only_keyword_labels(true);
    let s = seg
        .segment(&frame, &Vocabulary::from_keywords(&["chair"]))
        .unwrap();
    assert_eq!(s.final_labels.get(3, 3), Some(0));
    assert_eq!(s.final_labels.get(20, 3), Some(4));

    // The same model letterboxed: a 32x16 frame lands in rows 4..12 of the 16x16 input, and the
    // class map is mapped back through that placement (padding never shows).
    let dir = tempfile::tempdir().unwrap();
    let model = common::segment::fixture_model("tiny-u8-argmax.onnx");
    let text = std::fs::read_to_string(common::segment::fixture_model("tiny-u8-argmax.toml"))
        .unwrap()
        .replace(
            "resize = \"stretch\"",
            "resize = \"letterbox\"\npad = [255, 0, 0]",
        )
        .replace(
            "file = \"tiny-u8-argmax.onnx\"",
            &format!("file = {:?}", model.display().to_string()),
        );
    std::fs::write(dir.path().join("lb.toml"), text).unwrap();
    let mut seg = ClosedSetSegmenter::load(&dir.path().join("lb.toml"), &table, 1).unwrap();
    let s = seg
        .segment(
            &Frame {
                stem: "q".into(),
                image: quadrants(32, 16),
            },
            &Vocabulary::default(),
        )
        .unwrap();
    for y in 0..16u32 {
        for x in 0..32u32 {
            let want = [[5u16, 9], [20, 0]][(y / 8) as usize][(x / 16) as usize];
            assert_eq!(
                s.source_class[(y * 32 + x) as usize],
                want,
                "letterboxed pixel {x},{y}"
            );
        }
    }
}

#[cfg(feature = "onnx")]
#[test]
fn fixture_clip_assigns_each_stripe_its_keyword() {
    common::segment::use_test_onnxruntime();
    let table = LabelTable::builtin();
    let mut seg =
        OpenVocabSegmenter::load(&common::segment::fixture_model("clip"), &table, 1).unwrap();
    assert_eq!(seg.prompts("bed"), vec!["a photo of a bed."]);
    assert_eq!(
        seg.prompts("tv"),
        vec!["a photo of a tv.", "a photo of a television receiver."]
    );
    let vocab = Vocabulary::from_keywords(&["chair", "bed", "vase"]);
    // Frame = model input size (32x32, no resampling), 4x4 patches of 8x8 pixels.
    let frame = Frame {
        stem: "s".into(),
        image: stripes(32, 32),
    };
    let s = seg.segment(&frame, &vocab).unwrap();
    assert_eq!(s.source_names, vec!["background", "chair", "bed", "vase"]);
    for y in 0..32u32 {
        for x in 0..32u32 {
            let i = (y * 32 + x) as usize;
            // red -> bed (keyword 2, label 1), green -> chair (1, label 4), blue -> vase (3,
            // unmapped: segmented but unlabeled), black -> below threshold -> background.
            let (class, label) = match x / 8 {
                0 => (2, 1),
                1 => (1, 4),
                2 => (3, 0),
                _ => (0, 0),
            };
            assert_eq!(
                (s.source_class[i], s.final_labels.labels[i]),
                (class, label),
                "pixel {x},{y}"
            );
        }
    }
    // Inside a stripe the similarity is exactly 1 (unit vectors).
    assert!((s.confidence[4 * 32 + 3] - 1.0).abs() < 1e-5);
    // No keywords: everything background.
    let s = seg.segment(&frame, &Vocabulary::default()).unwrap();
    assert!(s.source_class.iter().all(|&c| c == 0));
    // A larger frame (64x48): stripe boundaries fall half way between patch centres.
    let frame = Frame {
        stem: "s".into(),
        image: stripes(64, 48),
    };
    let s = seg.segment(&frame, &vocab).unwrap();
    for x in 0..64u32 {
        let want = [2, 1, 3, 0][(x / 16) as usize];
        assert_eq!(s.source_class[(20 * 64 + x) as usize], want, "column {x}");
    }
}

#[test]
fn overlay_at_half_alpha_is_exact_on_a_synthetic_frame() {
    let table = LabelTable::builtin();
    let frame = RgbImage::from_fn(24, 12, |x, y| {
        Rgb([(x * 10) as u8, (y * 20) as u8, ((x + y) * 7) as u8])
    });
    let mut labels = LabelImage::new(24, 12);
    for y in 0..12 {
        for x in 0..24 {
            labels.set(x, y, ((x / 2) % 12) as u8);
        }
    }
    let o = overlay(&frame, &labels, &table, PAPER_ALPHA).unwrap();
    for y in 0..12 {
        for x in 0..24 {
            let l = labels.get(x, y).unwrap() as u32;
            let f = frame.get_pixel(x, y).0;
            let c = table.color(l);
            let want: [u8; 3] = if l == 0 {
                f
            } else {
                std::array::from_fn(|k| (f[k] as u32 + c[k] as u32).div_ceil(2) as u8)
            };
            assert_eq!(o.get_pixel(x, y).0, want, "pixel {x},{y} label {l}");
        }
    }
}

/// A segmenter that paints a fixed label map (for import round trips without ONNX).
struct Painted(LabelImage);

impl Segmenter for Painted {
    fn name(&self) -> &str {
        "painted"
    }
    fn settings_hash(&self) -> String {
        "painted-v1".into()
    }
    fn segment(
        &mut self,
        _frame: &Frame,
        _v: &Vocabulary,
    ) -> Result<tourlabel::segment::Segmentation, tourlabel::segment::SegmentError> {
        let l = self.0.clone();
        let n = l.labels.len();
        Ok(tourlabel::segment::Segmentation {
            width: l.width,
            height: l.height,
            source_class: l.labels.iter().map(|&v| v as u16).collect(),
            final_labels: l,
            confidence: vec![1.0; n],
            source_names: vec![],
            probabilities: None,
        })
    }
}

#[test]
fn mask_import_round_trips_label_maps_and_colour_previews() {
    let table = LabelTable::builtin();
    let tour = tempfile::tempdir().unwrap();
    let frames_dir = tour.path().join("frames");
    std::fs::create_dir_all(&frames_dir).unwrap();
    for i in 0..3 {
        quadrants(12, 8)
            .save(frames_dir.join(format!("{i:05}.jpg")))
            .unwrap();
    }
    let mut labels = LabelImage::new(12, 8);
    for y in 0..8 {
        for x in 0..12 {
            labels.set(x, y, ((x + y) % 12) as u8);
        }
    }
    let frames: Vec<FrameInput> = list_frames(&frames_dir)
        .unwrap()
        .into_iter()
        .map(|path| FrameInput {
            path,
            vocabulary: Vocabulary::default(),
        })
        .collect();
    let progress = Progress::new();
    let run = segment_frames(
        &mut Painted(labels.clone()),
        &frames,
        tour.path(),
        &table,
        &progress,
    )
    .unwrap();
    assert_eq!(run.segmented, 3);
    assert!((progress.fraction() - 1.0).abs() < 1e-12);
    assert_eq!(read_label_map(&run.masks[2]).unwrap(), labels);

    // Grey label maps back in through import:DIR.
    let mut imp = MaskImporter::open(&tour.path().join("masks/painted"), &table).unwrap();
    assert_eq!(imp.name(), "import-painted");
    let run2 = segment_frames(&mut imp, &frames, tour.path(), &table, &progress).unwrap();
    assert_eq!(run2.segmented, 3);
    for m in &run2.masks {
        assert_eq!(read_label_map(m).unwrap(), labels);
    }
    // Colour previews back in: label colours map to their ids exactly.
    let mut imp = MaskImporter::open(&tour.path().join("masks/painted/preview"), &table).unwrap();
    let image = RgbImage::new(12, 8);
    let s = imp
        .segment(
            &Frame {
                stem: "00001".into(),
                image,
            },
            &Vocabulary::default(),
        )
        .unwrap();
    assert_eq!(s.final_labels, labels);
    // 16-bit class-id masks with a class list.
    let dir16 = tempfile::tempdir().unwrap();
    std::fs::write(
        dir16.path().join("classes.txt"),
        (0..300)
            .map(|i| {
                if i == 299 {
                    "rug".into()
                } else {
                    format!("thing{i}")
                }
            })
            .collect::<Vec<_>>()
            .join("\n"),
    )
    .unwrap();
    let g = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(4, 1, |x, _| {
        image::Luma([if x == 0 { 299 } else { 1 }])
    });
    g.save(dir16.path().join("00000.png")).unwrap();
    let mut imp = MaskImporter::open(dir16.path(), &table).unwrap();
    let s = imp
        .segment(
            &Frame {
                stem: "00000".into(),
                image: RgbImage::new(4, 1),
            },
            &Vocabulary::default(),
        )
        .unwrap();
    assert_eq!(s.source_class, vec![299, 1, 1, 1]);
    assert_eq!(s.final_labels.labels, vec![11, 0, 0, 0]);
}
