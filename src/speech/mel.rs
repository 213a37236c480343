//! Whisper's audio frontend: the 80-bin log-mel spectrogram of 16 kHz mono samples, computed
//! exactly as `whisper.audio.log_mel_spectrogram` does (STFT, slaney mel filters, log10 with a
//! dynamic-range clamp), with the DFT done as one matrix product.

use ndarray::{s, Array2, ArrayView2, Axis};

/// Whisper's sample rate (Hz).
pub const SAMPLE_RATE: usize = 16_000;
/// STFT window length (`N_FFT`).
pub const N_FFT: usize = 400;
/// STFT hop (`HOP_LENGTH`): one mel frame is 10 ms.
pub const HOP_LENGTH: usize = 160;
/// Mel bins of the models this crate runs (`N_MELS`).
pub const N_MELS: usize = 80;
/// Samples in one 30 s window (`N_SAMPLES`).
pub const N_SAMPLES: usize = 30 * SAMPLE_RATE;
/// Mel frames in one 30 s window (`N_FRAMES`).
pub const N_FRAMES: usize = N_SAMPLES / HOP_LENGTH;

const N_BINS: usize = N_FFT / 2 + 1;

/// Slaney-style Hz -> mel (librosa `hz_to_mel(htk=False)`): linear below 1 kHz, log above.
fn hz_to_mel(hz: f64) -> f64 {
    let f_sp = 200.0 / 3.0;
    let min_log_hz = 1000.0;
    let min_log_mel = min_log_hz / f_sp;
    let logstep = 6.4f64.ln() / 27.0;
    if hz >= min_log_hz {
        min_log_mel + (hz / min_log_hz).ln() / logstep
    } else {
        hz / f_sp
    }
}

/// Inverse of [`hz_to_mel`] (librosa `mel_to_hz(htk=False)`).
fn mel_to_hz(mel: f64) -> f64 {
    let f_sp = 200.0 / 3.0;
    let min_log_hz = 1000.0;
    let min_log_mel = min_log_hz / f_sp;
    let logstep = 6.4f64.ln() / 27.0;
    if mel >= min_log_mel {
        min_log_hz * (logstep * (mel - min_log_mel)).exp()
    } else {
        f_sp * mel
    }
}

/// The mel filter bank `[n_mels, N_FFT/2+1]`, as `librosa.filters.mel(sr=16000, n_fft=400,
/// n_mels, fmin=0, fmax=8000, htk=False, norm="slaney")` (the matrix Whisper ships in
/// mel_filters.npz): triangles between neighbouring mel points, area-normalised.
pub fn mel_filters(n_mels: usize) -> Array2<f32> {
    let fmax = SAMPLE_RATE as f64 / 2.0;
    let fft_freqs: Vec<f64> = (0..N_BINS)
        .map(|i| i as f64 * fmax / (N_BINS - 1) as f64)
        .collect();
    let (mel_lo, mel_hi) = (hz_to_mel(0.0), hz_to_mel(fmax));
    let mel_points: Vec<f64> = (0..n_mels + 2)
        .map(|i| mel_to_hz(mel_lo + (mel_hi - mel_lo) * i as f64 / (n_mels + 1) as f64))
        .collect();
    let mut weights = Array2::<f32>::zeros((n_mels, N_BINS));
    for m in 0..n_mels {
        let (left, centre, right) = (mel_points[m], mel_points[m + 1], mel_points[m + 2]);
        let norm = 2.0 / (right - left);
        for (k, &f) in fft_freqs.iter().enumerate() {
            let lower = (f - left) / (centre - left);
            let upper = (right - f) / (right - centre);
            weights[[m, k]] = (lower.min(upper).max(0.0) * norm) as f32;
        }
    }
    weights
}

/// `torch.hann_window(400)` (periodic): 0.5 - 0.5 cos(2 pi n / N).
fn hann_window() -> Vec<f32> {
    (0..N_FFT)
        .map(|n| (0.5 - 0.5 * (2.0 * std::f64::consts::PI * n as f64 / N_FFT as f64).cos()) as f32)
        .collect()
}

/// Real DFT basis `[N_FFT, 2 * bins]`: cosines then (negated) sines, so that a windowed frame
/// times this matrix gives the real and imaginary parts of `torch.stft`'s one-sided output.
fn dft_basis() -> Array2<f32> {
    let mut basis = Array2::<f32>::zeros((N_FFT, 2 * N_BINS));
    for n in 0..N_FFT {
        for k in 0..N_BINS {
            // reduce n*k mod N first so the angle stays small and exact
            let phase = ((n * k) % N_FFT) as f64 * 2.0 * std::f64::consts::PI / N_FFT as f64;
            basis[[n, k]] = phase.cos() as f32;
            basis[[n, N_BINS + k]] = -phase.sin() as f32;
        }
    }
    basis
}

/// The log-mel spectrogram `[n_mels, frames]` of `samples` (16 kHz mono, -1..1), with
/// `padding` zero samples appended first, as `log_mel_spectrogram(audio, n_mels, padding)`:
/// centre reflect padding of n_fft/2, periodic Hann window, |STFT|^2 without the last frame,
/// slaney mel filters, log10(max(x, 1e-10)), clamped to (max - 8), then (x + 4) / 4.
pub fn log_mel_spectrogram(samples: &[f32], n_mels: usize, padding: usize) -> Array2<f32> {
    let mut audio = Vec::with_capacity(samples.len() + padding);
    audio.extend_from_slice(samples);
    audio.resize(samples.len() + padding, 0.0);
    let half = N_FFT / 2;
    // torch.stft(center=True, pad_mode="reflect"): mirror without repeating the edge sample.
    let len = audio.len();
    let reflect = |i: isize| -> f32 {
        if len == 1 {
            return audio[0];
        }
        let period = 2 * (len as isize - 1);
        let mut j = i.rem_euclid(period);
        if j >= len as isize {
            j = period - j;
        }
        audio[j as usize]
    };
    // frames = 1 + len / hop; the last one is dropped (`stft[..., :-1]`).
    let n_frames = len / HOP_LENGTH;
    let window = hann_window();
    let mut frames = Array2::<f32>::zeros((n_frames, N_FFT));
    for (t, mut row) in frames.axis_iter_mut(Axis(0)).enumerate() {
        let start = (t * HOP_LENGTH) as isize - half as isize;
        for (n, x) in row.iter_mut().enumerate() {
            *x = reflect(start + n as isize) * window[n];
        }
    }
    let spectrum = frames.dot(&dft_basis());
    let re = spectrum.slice(s![.., ..N_BINS]);
    let im = spectrum.slice(s![.., N_BINS..]);
    let power = &re * &re + &im * &im; // [frames, bins]
    let filters = mel_filters(n_mels);
    let mel = filters.dot(&power.t()); // [n_mels, frames]
    let mut log_spec = mel.mapv(|x| x.max(1e-10).log10());
    let max = log_spec.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    log_spec.mapv_inplace(|x| (x.max(max - 8.0) + 4.0) / 4.0);
    log_spec
}

/// Frames `[start, start + N_FRAMES)` of a spectrogram, zero-padded past its end
/// (`whisper.audio.pad_or_trim` on the mel axis).
pub fn window(mel: ArrayView2<f32>, start: usize) -> Array2<f32> {
    let mut out = Array2::<f32>::zeros((mel.nrows(), N_FRAMES));
    let end = (start + N_FRAMES).min(mel.ncols());
    if start < end {
        out.slice_mut(s![.., ..end - start])
            .assign(&mel.slice(s![.., start..end]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mel_scale_round_trips_and_is_slaney() {
        for hz in [0.0, 100.0, 999.0, 1000.0, 4000.0, 8000.0] {
            assert!((mel_to_hz(hz_to_mel(hz)) - hz).abs() < 1e-9);
        }
        // 1 kHz is 15 slaney mels; linear below.
        assert!((hz_to_mel(1000.0) - 15.0).abs() < 1e-12);
        assert!((hz_to_mel(500.0) - 7.5).abs() < 1e-12);
    }

    #[test]
    fn thirty_seconds_give_three_thousand_frames() {
        let mel = log_mel_spectrogram(&vec![0.0; 1000], N_MELS, N_SAMPLES);
        assert_eq!(mel.dim(), (N_MELS, (1000 + N_SAMPLES) / HOP_LENGTH));
    }
}
