//! Dot products and matrix-vector products for the decoder's single-token steps, which read
//! every weight once per token and are bound by memory bandwidth: contiguous f32 rows, 16
//! independent partial sums (vectorised), results written in place, rayon over row blocks.

use rayon::prelude::*;

/// Lanes summed independently before the final reduction (two AVX registers).
const LANES: usize = 16;

/// `a . b` over the common length, 16 independent partial sums (vectorisable).
#[inline(always)]
fn dot_lanes(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0f32; LANES];
    let (a_blocks, b_blocks) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (a_tail, b_tail) = (a_blocks.remainder(), b_blocks.remainder());
    for (x, y) in a_blocks.zip(b_blocks) {
        for j in 0..LANES {
            acc[j] += x[j] * y[j];
        }
    }
    let mut sum = 0f32;
    for (x, y) in a_tail.iter().zip(b_tail) {
        sum += x * y;
    }
    // Pairwise reduction of the lanes.
    let mut width = LANES / 2;
    while width > 0 {
        for j in 0..width {
            acc[j] += acc[j + width];
        }
        width /= 2;
    }
    acc[0] + sum
}

/// `y[r] = w[r] . x` for every row `r` of the row-major `w` (`y.len()` rows of `cols`).
#[inline(always)]
fn gemv_rows(w: &[f32], cols: usize, x: &[f32], y: &mut [f32]) {
    for (row, out) in w.chunks_exact(cols).zip(y.iter_mut()) {
        *out = dot_lanes(row, x);
    }
}

/// `y[r] = w[r] . x` on this thread; `w` holds `y.len()` rows of `cols` values.
pub fn gemv(w: &[f32], cols: usize, x: &[f32], y: &mut [f32]) {
    if cols == 0 {
        y.fill(0.0);
        return;
    }
    gemv_rows(w, cols, x, y);
}

/// `a . b` over the common length.
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut y = [0f32];
    gemv(a, a.len().min(b.len()).max(1), b, &mut y);
    y[0]
}

/// `out += alpha * x` over the common length.
pub fn axpy(alpha: f32, x: &[f32], out: &mut [f32]) {
    for (o, v) in out.iter_mut().zip(x) {
        *o += alpha * v;
    }
}

/// `y[r] = w[r] . x` with blocks of rows on rayon threads (no copy of `w`).
pub fn par_gemv(w: &[f32], cols: usize, x: &[f32], y: &mut [f32]) {
    let rows = y.len();
    let chunk = rows
        .div_ceil(rayon::current_num_threads().max(1) * 4)
        .max(64);
    y.par_chunks_mut(chunk)
        .enumerate()
        .for_each(|(block, out)| {
            let start = block * chunk * cols;
            let end = (start + out.len() * cols).min(w.len());
            gemv(&w[start.min(end)..end], cols, x, out);
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive_dot(a: &[f32], b: &[f32]) -> f64 {
        a.iter().zip(b).map(|(x, y)| *x as f64 * *y as f64).sum()
    }

    #[test]
    fn gemv_matches_f64_reference_for_odd_sizes() {
        for (rows, cols) in [(1, 1), (3, 15), (70, 17), (200, 64), (130, 515)] {
            let w: Vec<f32> = (0..rows * cols)
                .map(|i| ((i * 7919) % 1000) as f32 / 500.0 - 1.0)
                .collect();
            let x: Vec<f32> = (0..cols).map(|i| (i as f32 * 0.37).sin()).collect();
            let mut y = vec![f32::NAN; rows];
            par_gemv(&w, cols, &x, &mut y);
            for r in 0..rows {
                let want = naive_dot(&w[r * cols..(r + 1) * cols], &x);
                assert!(
                    (y[r] as f64 - want).abs() < 1e-4 * (1.0 + want.abs()),
                    "rows {rows} cols {cols} row {r}: {} vs {want}",
                    y[r]
                );
            }
            let d = dot(&w[..cols], &x);
            assert!((d as f64 - naive_dot(&w[..cols], &x)).abs() < 1e-4 * (1.0 + d.abs() as f64));
        }
    }

    #[test]
    fn axpy_adds_scaled_values() {
        let x: Vec<f32> = (0..37).map(|i| i as f32).collect();
        let mut out = vec![1f32; 37];
        axpy(0.5, &x, &mut out);
        for (i, v) in out.iter().enumerate() {
            assert_eq!(*v, 1.0 + 0.5 * i as f32);
        }
    }
}
