//! PatchMatch stereo of one reference image against its source views (CPU, rayon over rows):
//! random depth+normal per pixel, red-black propagation (ACMM's checkerboard, best of each
//! direction), random refinement; cost = bilateral-weighted NCC over a sparse window through the
//! plane-induced homography, the mean of the best `top_k` views; optional geometric term.

use glam::{Mat3, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::undistort::PinholeImage;
use super::{DepthNormalMap, MvsOptions};
use crate::scene::ImageId;

/// The cost of a hypothesis no view supports (1 - NCC lies in 0..=2).
const MAX_COST: f32 = 2.0;
/// Forward-backward reprojection errors are clamped here (pixels), as in ACMM.
const MAX_FB_ERROR: f32 = 3.0;
/// The cost of a source view that does not see the pixel: that of an uncorrelated patch (NCC
/// 0), so that a pixel only two good views see still passes with `top_k` 3 (measured on a
/// 7-frame synthetic walk: the maps' coverage went from 61-82% with the maximum cost 2 here to
/// 62-84%, depth within 2% on textured pixels from 66.6% to 68.9%).
const OUTSIDE_COST: f32 = 1.0;
/// A reference patch whose grey standard deviation is below this (0..1 scale) has no texture.
const MIN_PATCH_STD: f32 = 0.01;
/// Colour sigma of the bilateral weights (0..1 grey), COLMAP's default.
const SIGMA_COLOUR: f32 = 0.2;
/// Farthest propagation candidate along each of the four directions (odd: other colour).
const FAR: i32 = 11;
/// At most this many source views take part in one cost.
pub(crate) const MAX_SOURCES: usize = 32;

/// One pixel's hypothesis: depth along z, camera-frame unit normal, its cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hyp {
    pub d: f32,
    pub n: Vec3,
    pub c: f32,
}

/// The result of PatchMatch on one image, before filtering.
#[derive(Debug, Clone)]
pub(crate) struct State {
    pub id: ImageId,
    pub width: u32,
    pub height: u32,
    pub range: Option<(f32, f32)>,
    pub hyps: Vec<Hyp>,
}

/// A source view relative to the reference: `x_src = r * x_ref + t`.
struct Source<'a> {
    img: &'a PinholeImage,
    r: Mat3,
    t: Vec3,
    k: Mat3,
    map: Option<&'a DepthNormalMap>,
}

struct Ctx<'a> {
    reference: &'a PinholeImage,
    sources: Vec<Source<'a>>,
    k_inv: Mat3,
    offsets: Vec<(f32, f32, f32)>,
    range: (f32, f32),
    top_k: usize,
    geometric_weight: f32,
}

/// The reference patch around one pixel: grey values, bilateral weights, weighted stats.
struct Patch {
    vals: Vec<f32>,
    w: Vec<f32>,
    sw: f32,
    mean: f32,
    var: f32,
}

fn intrinsics(img: &PinholeImage) -> Mat3 {
    Mat3::from_cols(
        Vec3::new(img.fx, 0.0, 0.0),
        Vec3::new(0.0, img.fy, 0.0),
        Vec3::new(img.cx, img.cy, 1.0),
    )
}

impl<'a> Ctx<'a> {
    fn new(
        reference: &'a PinholeImage,
        sources: &[&'a PinholeImage],
        maps: Option<&[&'a DepthNormalMap]>,
        range: (f32, f32),
        options: &MvsOptions,
    ) -> Self {
        let rr = reference.pose;
        let sources = sources
            .iter()
            .take(MAX_SOURCES)
            .enumerate()
            .map(|(i, s)| {
                // x_src = Rs (Rr^T (x_ref - tr)) + ts
                let r = s.pose.r * rr.r.transpose();
                let t = s.pose.t - r * rr.t;
                Source {
                    img: s,
                    r,
                    t,
                    k: intrinsics(s),
                    map: maps
                        .and_then(|m| m.get(i).copied())
                        .filter(|m| m.image_id == s.id),
                }
            })
            .collect();
        let rad = options.window_radius as i32;
        let step = options.window_step.max(1) as usize;
        let sigma_s = options.window_radius as f32;
        let mut offsets = Vec::new();
        for dy in (-rad..=rad).step_by(step) {
            for dx in (-rad..=rad).step_by(step) {
                let s = -((dx * dx + dy * dy) as f32) / (2.0 * sigma_s * sigma_s);
                offsets.push((dx as f32, dy as f32, s));
            }
        }
        Ctx {
            reference,
            sources,
            k_inv: intrinsics(reference).inverse(),
            offsets,
            range,
            top_k: options.top_k.max(1),
            geometric_weight: options.geometric_weight,
        }
    }

    /// The patch at pixel (x, y), or `None` without texture (or outside the undistorted image).
    fn patch(&self, x: u32, y: u32) -> Option<Patch> {
        let img = self.reference;
        if !img.valid[(y * img.width + x) as usize] {
            return None;
        }
        let (u, v) = (x as f32 + 0.5, y as f32 + 0.5);
        let centre = img.sample(u, v);
        let mut vals = Vec::with_capacity(self.offsets.len());
        let mut w = Vec::with_capacity(self.offsets.len());
        let (mut sw, mut s1, mut s2) = (0.0, 0.0, 0.0);
        for &(dx, dy, spatial) in &self.offsets {
            let g = img.sample(u + dx, v + dy);
            let dc = g - centre;
            let wi = (spatial - dc * dc / (2.0 * SIGMA_COLOUR * SIGMA_COLOUR)).exp();
            vals.push(g);
            w.push(wi);
            sw += wi;
            s1 += wi * g;
            s2 += wi * g * g;
        }
        let mean = s1 / sw;
        let var = s2 / sw - mean * mean;
        (var >= MIN_PATCH_STD * MIN_PATCH_STD).then_some(Patch {
            vals,
            w,
            sw,
            mean,
            var,
        })
    }

    /// The cost of plane (depth `d`, normal `n`) at pixel (x, y).
    fn cost(&self, x: u32, y: u32, patch: &Patch, d: f32, n: Vec3) -> f32 {
        let p = Vec3::new(x as f32 + 0.5, y as f32 + 0.5, 1.0);
        let xr = self.k_inv * p * d;
        let dp = n.dot(xr);
        if dp.is_nan() || dp >= -1e-6 || d.is_nan() || d <= 0.0 {
            return MAX_COST;
        }
        let mut costs = [MAX_COST; MAX_SOURCES];
        for (slot, s) in costs.iter_mut().zip(&self.sources) {
            *slot = self.view_cost(s, p, xr, patch, n, dp);
        }
        let used = &mut costs[..self.sources.len()];
        used.sort_unstable_by(f32::total_cmp);
        let k = self.top_k.min(used.len()).max(1);
        used.iter().take(k).sum::<f32>() / k as f32
    }

    fn view_cost(&self, s: &Source, p: Vec3, xr: Vec3, patch: &Patch, n: Vec3, dp: f32) -> f32 {
        let img = s.img;
        // Plane n.x = dp in the reference: x_src ~ (R + t n^T / dp) x_ref.
        let m = s.r + Mat3::from_cols(s.t * n.x, s.t * n.y, s.t * n.z) / dp;
        let h = s.k * m * self.k_inv;
        let hc = h * p;
        if hc.z <= 1e-6 {
            return OUTSIDE_COST;
        }
        let (uc, vc) = (hc.x / hc.z, hc.y / hc.z);
        if !(uc >= 0.0 && vc >= 0.0 && uc < img.width as f32 && vc < img.height as f32) {
            return OUTSIDE_COST;
        }
        let (c0, c1) = (h.x_axis, h.y_axis);
        let (mut s1, mut s2, mut sx) = (0.0f32, 0.0f32, 0.0f32);
        for ((&(dx, dy, _), &vr), &w) in self.offsets.iter().zip(&patch.vals).zip(&patch.w) {
            let q = hc + c0 * dx + c1 * dy;
            if q.z <= 1e-6 {
                return MAX_COST;
            }
            let g = img.sample(q.x / q.z, q.y / q.z);
            s1 += w * g;
            s2 += w * g * g;
            sx += w * g * vr;
        }
        let ms = s1 / patch.sw;
        let var_s = s2 / patch.sw - ms * ms;
        if var_s < MIN_PATCH_STD * MIN_PATCH_STD * 0.25 {
            return MAX_COST;
        }
        let cov = sx / patch.sw - patch.mean * ms;
        let ncc = cov / (patch.var * var_s).sqrt();
        let mut cost = (1.0 - ncc).clamp(0.0, MAX_COST);
        if let Some(map) = s.map {
            cost += self.geometric_weight * fb_error(self.reference, s, map, p, xr);
        }
        cost
    }

    fn random_hyp(&self, rng: &mut ChaCha8Rng, ray: Vec3) -> (f32, Vec3) {
        let (near, far) = self.range;
        let inv = 1.0 / far + rng.random::<f32>() * (1.0 / near - 1.0 / far);
        (1.0 / inv, random_normal(rng, ray))
    }
}

/// Forward-backward reprojection error (pixels, clamped) of reference point `xr` (pixel `p`)
/// through the source view's depth map.
fn fb_error(reference: &PinholeImage, s: &Source, map: &DepthNormalMap, p: Vec3, xr: Vec3) -> f32 {
    let xs = s.r * xr + s.t;
    if xs.z <= 1e-6 {
        return MAX_FB_ERROR;
    }
    let (u, v) = (map.fx * xs.x / xs.z + map.cx, map.fy * xs.y / xs.z + map.cy);
    if !(u >= 0.0 && v >= 0.0 && u < map.width as f32 && v < map.height as f32) {
        return MAX_FB_ERROR;
    }
    let ds = map.depth[v as usize * map.width as usize + u as usize];
    if ds <= 0.0 {
        return MAX_FB_ERROR;
    }
    let back = Vec3::new((u - map.cx) / map.fx, (v - map.cy) / map.fy, 1.0) * ds;
    let xr2 = s.r.transpose() * (back - s.t);
    match reference.project(xr2) {
        Some((u2, v2)) => (((u2 - p.x).powi(2) + (v2 - p.y).powi(2)).sqrt()).min(MAX_FB_ERROR),
        None => MAX_FB_ERROR,
    }
}

/// A random unit normal facing a camera looking along `ray`.
fn random_normal(rng: &mut ChaCha8Rng, ray: Vec3) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.random::<f32>() * 2.0 - 1.0,
            rng.random::<f32>() * 2.0 - 1.0,
            rng.random::<f32>() * 2.0 - 1.0,
        );
        let l2 = v.length_squared();
        if l2 > 1e-4 && l2 <= 1.0 {
            let n = v / l2.sqrt();
            return if n.dot(ray) > 0.0 { -n } else { n };
        }
    }
}

/// `n` turned by a random vector of length up to `scale`, kept facing the camera.
fn perturb_normal(rng: &mut ChaCha8Rng, n: Vec3, ray: Vec3, scale: f32) -> Vec3 {
    let v = Vec3::new(
        rng.random::<f32>() * 2.0 - 1.0,
        rng.random::<f32>() * 2.0 - 1.0,
        rng.random::<f32>() * 2.0 - 1.0,
    );
    let m = (n + v * scale).normalize_or_zero();
    if m.dot(ray) < -1e-3 {
        m
    } else {
        n
    }
}

fn row_rng(seed: u64, image: u64, pass: u64, y: u32) -> ChaCha8Rng {
    let mix = seed
        ^ image.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ pass.wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (y as u64).wrapping_mul(0x1656_67B1_9E37_79F9);
    ChaCha8Rng::seed_from_u64(mix)
}

impl Ctx<'_> {
    /// Random start: one random plane per pixel.
    fn init(&self, seed: u64, image: u64) -> Vec<Hyp> {
        let img = self.reference;
        let w = img.width;
        let mut hyps = vec![
            Hyp {
                d: 0.0,
                n: Vec3::NEG_Z,
                c: MAX_COST
            };
            (w * img.height) as usize
        ];
        hyps.par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(y, row)| {
                let y = y as u32;
                let mut rng = row_rng(seed, image, 0, y);
                for (x, h) in row.iter_mut().enumerate() {
                    let x = x as u32;
                    let ray = img.ray(x as f32 + 0.5, y as f32 + 0.5);
                    let (d, n) = self.random_hyp(&mut rng, ray);
                    let c = self
                        .patch(x, y)
                        .map_or(MAX_COST, |patch| self.cost(x, y, &patch, d, n));
                    *h = Hyp { d, n, c };
                }
            });
        hyps
    }

    /// Recompute every pixel's cost for its current plane (after the cost changed).
    fn rescore(&self, hyps: &mut [Hyp]) {
        let w = self.reference.width as usize;
        hyps.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, h) in row.iter_mut().enumerate() {
                let (x, y) = (x as u32, y as u32);
                h.c = self
                    .patch(x, y)
                    .map_or(MAX_COST, |patch| self.cost(x, y, &patch, h.d, h.n));
            }
        });
    }

    /// One red or black half-sweep of iteration `it`.
    fn half_sweep(&self, hyps: &[Hyp], colour: u32, it: usize, seed: u64, image: u64) -> Vec<Hyp> {
        let img = self.reference;
        let (w, h) = (img.width as i32, img.height as i32);
        let mut next = hyps.to_vec();
        let scale = 0.5f32.powi(it as i32);
        let pass = 1 + it as u64 * 2 + colour as u64;
        next.par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(y, row)| {
                let y = y as i32;
                let mut rng = row_rng(seed, image, pass, y as u32);
                let start = ((colour as i32 + y) % 2) as usize;
                for x in (start..w as usize).step_by(2) {
                    let xi = x as i32;
                    let Some(patch) = self.patch(x as u32, y as u32) else {
                        continue;
                    };
                    let ray = img.ray(xi as f32 + 0.5, y as f32 + 0.5);
                    let mut best = hyps[(y * w) as usize + x];
                    let try_hyp = |d: f32, n: Vec3, best: &mut Hyp| {
                        if !(d >= self.range.0 * 0.5 && d <= self.range.1 * 2.0) {
                            return;
                        }
                        let c = self.cost(x as u32, y as u32, &patch, d, n);
                        if c < best.c {
                            *best = Hyp { d, n, c };
                        }
                    };
                    // Propagation: in each direction the neighbour plane of lowest cost.
                    for (sx, sy) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                        let mut pick: Option<(Hyp, i32, i32)> = None;
                        let mut dist = 1;
                        while dist <= FAR {
                            let (nx, ny) = (xi + sx * dist, y + sy * dist);
                            if nx < 0 || ny < 0 || nx >= w || ny >= h {
                                break;
                            }
                            let cand = hyps[(ny * w + nx) as usize];
                            if cand.c < MAX_COST && pick.is_none_or(|(p, _, _)| cand.c < p.c) {
                                pick = Some((cand, nx, ny));
                            }
                            dist += 2;
                        }
                        if let Some((cand, nx, ny)) = pick {
                            // The neighbour's plane, intersected with this pixel's ray.
                            let nray = img.ray(nx as f32 + 0.5, ny as f32 + 0.5);
                            let dp = cand.n.dot(nray * cand.d);
                            let denom = cand.n.dot(ray);
                            let d = if denom < -1e-6 { dp / denom } else { cand.d };
                            try_hyp(d, cand.n, &mut best);
                        }
                    }
                    // Refinement: perturbed and random planes.
                    let (rd, rn) = self.random_hyp(&mut rng, ray);
                    let dd = best.d * (1.0 + 0.1 * scale * (rng.random::<f32>() * 2.0 - 1.0));
                    let pn = perturb_normal(&mut rng, best.n, ray, 0.3 * scale);
                    let (bd, bn) = (best.d, best.n);
                    try_hyp(dd, pn, &mut best);
                    try_hyp(dd, bn, &mut best);
                    try_hyp(bd, pn, &mut best);
                    try_hyp(rd, rn, &mut best);
                    row[x] = best;
                }
            });
        next
    }

    fn iterate(
        &self,
        mut hyps: Vec<Hyp>,
        from: usize,
        to: usize,
        seed: u64,
        image: u64,
    ) -> Vec<Hyp> {
        for it in from..to {
            for colour in 0..2 {
                hyps = self.half_sweep(&hyps, colour, it, seed, image);
            }
        }
        hyps
    }
}

/// Photometric PatchMatch of `reference` against `sources` (best first) in `range`; `None` or
/// no sources give an empty state.
pub(crate) fn run(
    reference: &PinholeImage,
    sources: &[&PinholeImage],
    range: Option<(f32, f32)>,
    options: &MvsOptions,
    image: u64,
) -> State {
    let (Some(r), false) = (range, sources.is_empty()) else {
        return State::empty(reference, range);
    };
    let ctx = Ctx::new(reference, sources, None, r, options);
    let hyps = ctx.init(options.seed, image);
    let hyps = ctx.iterate(hyps, 0, options.iterations, options.seed, image);
    State {
        id: reference.id,
        width: reference.width,
        height: reference.height,
        range,
        hyps,
    }
}

/// The geometric pass: the cost adds the forward-backward error against `maps` (the sources'
/// photometric maps, in the sources' order), starting from `state`.
pub(crate) fn refine(
    reference: &PinholeImage,
    sources: &[&PinholeImage],
    maps: &[&DepthNormalMap],
    state: State,
    options: &MvsOptions,
    image: u64,
) -> State {
    let Some(r) = state.range else {
        return state;
    };
    if sources.is_empty() || state.hyps.len() != (reference.width * reference.height) as usize {
        return state;
    }
    let ctx = Ctx::new(reference, sources, Some(maps), r, options);
    let mut hyps = state.hyps;
    ctx.rescore(&mut hyps);
    let from = options.iterations;
    let hyps = ctx.iterate(
        hyps,
        from,
        from + options.geometric_iterations,
        options.seed,
        image,
    );
    State { hyps, ..state }
}

impl State {
    fn empty(reference: &PinholeImage, range: Option<(f32, f32)>) -> Self {
        State {
            id: reference.id,
            width: reference.width,
            height: reference.height,
            range,
            hyps: vec![
                Hyp {
                    d: 0.0,
                    n: Vec3::ZERO,
                    c: MAX_COST
                };
                (reference.width * reference.height) as usize
            ],
        }
    }

    /// The map of every pixel whose cost is below `max_cost` (no neighbour filter).
    pub fn to_map(&self, img: &PinholeImage, max_cost: f32) -> DepthNormalMap {
        let (depth, normal) = self
            .hyps
            .iter()
            .map(|h| {
                if h.c < max_cost && h.d > 0.0 {
                    (h.d, h.n.to_array())
                } else {
                    (0.0, [0.0; 3])
                }
            })
            .unzip();
        DepthNormalMap {
            image_id: self.id,
            width: self.width,
            height: self.height,
            depth,
            normal,
            fx: img.fx,
            fy: img.fy,
            cx: img.cx,
            cy: img.cy,
        }
    }

    /// The final map: cost below the options' `max_cost`, and at least 2 of the 8 neighbours
    /// within 2% of the pixel's depth (removes speckles).
    pub fn filtered(&self, img: &PinholeImage, options: &MvsOptions) -> DepthNormalMap {
        let mut map = self.to_map(img, options.max_cost);
        let (w, h) = (self.width as i32, self.height as i32);
        let depth = map.depth.clone();
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) as usize;
                let d = depth[i];
                if d <= 0.0 {
                    continue;
                }
                let mut support = 0;
                for (dx, dy) in [
                    (-1, -1),
                    (0, -1),
                    (1, -1),
                    (-1, 0),
                    (1, 0),
                    (-1, 1),
                    (0, 1),
                    (1, 1),
                ] {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx >= 0 && ny >= 0 && nx < w && ny < h {
                        let dn = depth[(ny * w + nx) as usize];
                        if dn > 0.0 && (dn - d).abs() < 0.02 * d {
                            support += 1;
                        }
                    }
                }
                if support < 2 {
                    map.depth[i] = 0.0;
                    map.normal[i] = [0.0; 3];
                }
            }
        }
        map
    }
}
