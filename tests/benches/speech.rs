//! Benchmark of speech to subtitles: the log-mel frontend on 30 s of audio, and, when Whisper
//! base is installed (`tourlabel setup whisper`), transcribing an espeak-ng recording of the
//! test sentence; the real-time factor is the time per iteration divided by the clip length
//! that is printed first.

use std::hint::black_box;
use std::process::Command;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use tourlabel::progress::Progress;
use tourlabel::speech::mel::{log_mel_spectrogram, N_MELS, N_SAMPLES, SAMPLE_RATE};
use tourlabel::speech::{read_audio, SpeechModel};
use tourlabel::video::Ffmpeg;

const SENTENCE: &str = "Welcome to this house tour. Here is the bed, a lamp and a large rug.";

fn bench_mel(c: &mut Criterion) {
    let samples: Vec<f32> = (0..N_SAMPLES)
        .map(|i| (i as f32 * 440.0 * std::f32::consts::TAU / SAMPLE_RATE as f32).sin() * 0.3)
        .collect();
    c.bench_function("log_mel 30 s + 30 s padding", |b| {
        b.iter(|| log_mel_spectrogram(black_box(&samples), N_MELS, N_SAMPLES))
    });
}

fn espeak_samples() -> Option<Vec<f32>> {
    let dir = tempfile::tempdir().ok()?;
    let wav = dir.path().join("speech.wav");
    let ok = Command::new("espeak-ng")
        .arg("-w")
        .arg(&wav)
        .arg(SENTENCE)
        .status()
        .ok()?
        .success();
    if !ok {
        return None;
    }
    read_audio(&Ffmpeg::locate().ok()?, &wav).ok()
}

fn bench_transcribe(c: &mut Criterion) {
    let model = match SpeechModel::load_named("base") {
        Ok(m) => m,
        Err(e) => {
            eprintln!("skipping transcribe bench: {e}");
            return;
        }
    };
    let Some(samples) = espeak_samples() else {
        eprintln!("skipping transcribe bench: espeak-ng or ffmpeg missing");
        return;
    };
    let seconds = samples.len() as f64 / SAMPLE_RATE as f64;
    eprintln!("espeak-ng clip: {seconds:.2} s of audio");
    let mut group = c.benchmark_group("transcribe");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(40));
    group.bench_function(format!("whisper base, {seconds:.2} s espeak clip"), |b| {
        b.iter(|| {
            model
                .transcribe(black_box(&samples), Some("en"), &Progress::new())
                .map(|t| t.segments.len())
        })
    });
    group.finish();
}

criterion_group!(benches, bench_mel, bench_transcribe);
criterion_main!(benches);
