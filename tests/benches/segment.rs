//! Per-frame time of the closed-set ADE20K segmenter (resize + normalise + ONNX Runtime +
//! bilinear logit upsampling + argmax at frame resolution) on ../shared/data/kitchen/00.jpg,
//! and its parts: resize + normalise, the ONNX Runtime session run alone (the session opened as
//! the segmenter opens it), and upsampling + argmax of that run's 513x513x151 logits.
//! Compare with `scripts/bench_segment.py` at the same thread count (TOURLABEL_BENCH_THREADS,
//! default 2). Needs ORT_DYLIB_PATH (or the user cache) for libonnxruntime.so.

use std::path::PathBuf;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};

#[path = "cpu_time.rs"]
mod cpu_time;
use cpu_time::report_cpu;
use ort::value::TensorRef;
use tourlabel::labels::LabelTable;
use tourlabel::segment::closed_set::{open_session, ClosedSetSegmenter};
use tourlabel::segment::preprocess::{fit_frame, to_f32_tensor, Layout, ResizePolicy};
use tourlabel::segment::upsample::{upsample_argmax, Confidence, InputToFrame, ScoreGrid};
use tourlabel::segment::{Frame, Segmenter, Vocabulary};

/// One session run of the ADE20K model on `input` (NHWC 513x513); the logits when asked.
fn run_model(session: &mut ort::session::Session, input: &[f32], keep_logits: bool) -> Vec<f32> {
    let tensor = TensorRef::from_array_view(([1usize, 513, 513, 3], input)).expect("input tensor");
    let out = session
        .run(ort::inputs!["sub_7" => tensor])
        .expect("inference");
    if !keep_logits {
        return Vec::new();
    }
    let (_, data) = out
        .get("ResizeBilinear_2")
        .expect("logits output")
        .try_extract_tensor::<f32>()
        .expect("logits");
    data.to_vec()
}

fn shared(rel: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared")
        .join(rel);
    assert!(p.exists(), "{} is missing", p.display());
    p
}

fn bench(c: &mut Criterion) {
    let threads: usize = std::env::var("TOURLABEL_BENCH_THREADS")
        .ok()
        .and_then(|t| t.parse().ok())
        .unwrap_or(2);
    let table = LabelTable::builtin();
    let model = shared("models/ade20k-deeplabv3-mnv2/model.onnx");
    let mut seg = match ClosedSetSegmenter::load(&model, &table, threads) {
        Ok(s) => s,
        Err(e) => panic!("cannot load the ADE20K model: {e}"),
    };
    let image = match tourlabel::segment::labelmap::read_frame(&shared("data/kitchen/00.jpg")) {
        Ok(i) => i,
        Err(e) => panic!("{e}"),
    };
    let frame = Frame {
        stem: "00".into(),
        image,
    };
    let vocab = Vocabulary::default();
    let mut g = c.benchmark_group("segment");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_secs(3));
    g.bench_function(format!("ade20k_kitchen_1558x1039_threads{threads}"), |b| {
        b.iter(|| {
            seg.segment(&frame, &vocab)
                .map(|s| s.source_class.len())
                .unwrap_or(0)
        })
    });
    g.bench_function("preprocess_resize_normalise_513", |b| {
        b.iter(|| {
            let f = fit_frame(&frame.image, 513, 513, ResizePolicy::Stretch, [0, 0, 0]);
            to_f32_tensor(&f, Layout::NHWC, [1.0 / 127.5; 3], [-1.0; 3]).len()
        })
    });
    // The session run alone, on the tensor the segmenter feeds it.
    let mut session = match open_session(&model, threads) {
        Ok(s) => s,
        Err(e) => panic!("cannot open the ADE20K model: {e}"),
    };
    let fitted = fit_frame(&frame.image, 513, 513, ResizePolicy::Stretch, [0, 0, 0]);
    let input = to_f32_tensor(&fitted, Layout::NHWC, [1.0 / 127.5; 3], [-1.0; 3]);
    g.bench_function("onnxruntime_run_only_513", |b| {
        b.iter(|| run_model(&mut session, &input, false).len())
    });
    let logits = run_model(&mut session, &input, true);
    let (fw, fh) = (frame.image.width() as usize, frame.image.height() as usize);
    let upsample = || {
        let grid = ScoreGrid {
            data: &logits,
            width: 513,
            height: 513,
            channels: 151,
            layout: Layout::NHWC,
        };
        let fit = InputToFrame {
            input_w: 513,
            input_h: 513,
            placement: fitted.placement,
            frame_w: fw,
            frame_h: fh,
        };
        upsample_argmax(grid, fit, Confidence::Softmax, None)
            .class
            .len()
    };
    g.bench_function("upsample_argmax_513x513x151_to_1558x1039", |b| {
        b.iter(&upsample)
    });
    g.finish();
    report_cpu("segment full", 5, || {
        seg.segment(&frame, &vocab)
            .map(|s| s.source_class.len())
            .unwrap_or(0)
    });
    report_cpu("onnxruntime run only", 5, || {
        run_model(&mut session, &input, false).len()
    });
    report_cpu("upsample + argmax", 5, &upsample);
}

criterion_group!(benches, bench);
criterion_main!(benches);
