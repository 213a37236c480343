//! Procedural materials of the rendered room (wood, fabric, wallpaper, tiles, plaster; objects'
//! own faces in `decor`, which builds on these; `material::albedo` picks one per face): functions of a face's 2D world coordinates, so a point looks the same
//! from every view, with multi-octave noise and edges that fade below the pixel footprint.

use glam::{Vec2, Vec3A};

/// What a surface is made of. Sizes are metres in the face's (u, v) coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// Boards `plank` wide (and `length` long, 0 = one piece) with grain along u (or v).
    Wood {
        plank: f32,
        length: f32,
        along_u: bool,
    },
    /// Woven cloth with random-width stripes every `stripe` metres in the accent colour
    /// (in both directions when `plaid`) or, without stripes (`stripe` 0), scattered dots.
    Fabric {
        accent: Vec3A,
        stripe: f32,
        plaid: bool,
    },
    /// Wallpaper: a seeded motif in every `cell`, no two alike, over mottled paper, with a
    /// skirting board along v < 0.1 (vertical faces standing on the floor).
    Wallpaper {
        accent: Vec3A,
        accent2: Vec3A,
        cell: f32,
        stripes: bool,
    },
    /// Square ceramic tiles below `height` (wallpaper above when `above` is set).
    Tiles {
        size: f32,
        height: f32,
        above: Option<(Vec3A, Vec3A)>,
    },
    /// Mottled plaster with sparse spots (the ceiling).
    Plaster,
    /// A rug: borders and a lattice of seeded motifs over the face rectangle.
    Rug { accent: Vec3A, accent2: Vec3A },
    /// A bookcase front: shelf boards and rows of books with coloured spines.
    Books,
    /// Cabinet front: wood with two door panels, a drawer and knobs.
    CabinetFront,
    /// A lit TV picture (ignores the room light) inside a black bezel.
    Screen,
    /// A framed canvas of random shapes.
    Painting,
    /// A clock face with ticks and hands.
    ClockFace,
    /// A floor lamp: metal pole below `shade_from` (z), fabric shade above.
    Lamp { shade_from: f32 },
    /// Plain dark plastic with fine noise (backs and sides of devices).
    Plastic,
}

/// One face's material: pattern, base colour (linear-ish 0..1), seed and the face rectangle
/// (u0, v0, u1, v1) in the face's coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Surface {
    pub pattern: Pattern,
    pub base: Vec3A,
    pub seed: u32,
    pub rect: [f32; 4],
}

impl Surface {
    /// Whether the surface gives its own light (the TV picture): shown as is, unlit.
    pub fn emissive(&self) -> bool {
        matches!(self.pattern, Pattern::Screen)
    }
}

/// An sRGB byte colour as 0..1.
pub fn rgb(c: [u8; 3]) -> Vec3A {
    Vec3A::new(c[0] as f32, c[1] as f32, c[2] as f32) / 255.0
}

#[inline]
pub(super) fn hash(x: i32, y: i32, seed: u32) -> u32 {
    let mut h = (x as u32).wrapping_mul(0x8da6_b343)
        ^ (y as u32).wrapping_mul(0xd816_3841)
        ^ seed.wrapping_mul(0xcb1a_b31f).wrapping_add(0x9e37_79b9);
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    h = h.wrapping_mul(0x297a_2d39);
    h ^= h >> 15;
    h
}

/// A hash as a number in [0, 1).
#[inline]
pub(super) fn h01(x: i32, y: i32, seed: u32) -> f32 {
    (hash(x, y, seed) >> 8) as f32 / 16_777_216.0
}

/// Smooth value noise in [0, 1], one lattice cell per unit.
#[inline]
pub(super) fn value_noise(x: f32, y: f32, seed: u32) -> f32 {
    let (xf, yf) = (x.floor(), y.floor());
    let (xi, yi) = (xf as i32, yf as i32);
    let (fx, fy) = (x - xf, y - yf);
    let sx = fx * fx * (3.0 - 2.0 * fx);
    let sy = fy * fy * (3.0 - 2.0 * fy);
    let a = h01(xi, yi, seed);
    let b = h01(xi + 1, yi, seed);
    let c = h01(xi, yi + 1, seed);
    let d = h01(xi + 1, yi + 1, seed);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// How much of a detail with this period (metres) survives a pixel footprint `fw`: 1 when the
/// period spans 4 or more pixels, 0 below 2 (it would alias), smooth between.
#[inline]
pub(super) fn keep(period: f32, fw: f32) -> f32 {
    let r = period / fw.max(1e-6);
    let s = ((r - 2.0) * 0.5).clamp(0.0, 1.0);
    s * s * (3.0 - 2.0 * s)
}

/// Fractal value noise, zero mean, roughly in [-0.5, 0.5]: `octaves` octaves from `freq`
/// cycles per metre up, each finer one half as strong, fading out below the footprint.
pub(super) fn fbm(p: Vec2, freq: f32, octaves: u32, fw: f32, seed: u32) -> f32 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut f = freq;
    for k in 0..octaves {
        let w = keep(1.0 / f, fw);
        if w == 0.0 {
            break;
        }
        let n = value_noise(
            p.x * f + 17.3 * k as f32,
            p.y * f - 9.1 * k as f32,
            seed + k,
        );
        sum += amp * w * (n - 0.5) * 2.0;
        amp *= 0.55;
        f *= 2.03;
    }
    sum * 0.5
}

/// Anti-aliased coverage of a shape with signed distance `d` (metres, positive inside).
#[inline]
pub(super) fn cover(d: f32, fw: f32) -> f32 {
    (d / fw.max(1e-6) + 0.5).clamp(0.0, 1.0)
}

#[inline]
pub(super) fn mix(a: Vec3A, b: Vec3A, t: f32) -> Vec3A {
    a + (b - a) * t
}

/// A colour from a small palette of strong hues, by hash.
pub(super) fn palette(h: f32) -> Vec3A {
    const P: [[u8; 3]; 10] = [
        [180, 40, 40],
        [40, 90, 170],
        [220, 170, 40],
        [40, 130, 80],
        [120, 50, 140],
        [230, 110, 40],
        [30, 30, 40],
        [230, 225, 210],
        [90, 160, 190],
        [150, 90, 50],
    ];
    rgb(P[((h * P.len() as f32) as usize).min(P.len() - 1)])
}

pub(super) fn wood(
    uv: Vec2,
    fw: f32,
    seed: u32,
    base: Vec3A,
    plank: f32,
    length: f32,
    along_u: bool,
) -> Vec3A {
    let (a, c) = if along_u { (uv.x, uv.y) } else { (uv.y, uv.x) };
    let pi = (c / plank).floor();
    let cc = c - pi * plank;
    let (board, along, seam_a) = if length > 0.0 {
        let offset = h01(pi as i32, 7, seed) * length;
        let ji = ((a + offset) / length).floor();
        let ja = a + offset - ji * length;
        (hash(pi as i32, ji as i32, seed), ja, ja.min(length - ja))
    } else {
        (hash(pi as i32, 0, seed), a, f32::INFINITY)
    };
    let bh = (board >> 8) as f32 / 16_777_216.0;
    let bh2 = (board & 0xff) as f32 / 255.0;
    let tint = Vec3A::new(0.78 + 0.4 * bh, 0.8 + 0.3 * bh, 0.82 + 0.25 * bh2);
    let mut col = base * tint;
    // Growth rings, warped by low-frequency noise: curved, irregular stripes along the grain.
    let warp = fbm(Vec2::new(along * 0.7, c * 3.0), 1.0, 3, 0.0, seed ^ board);
    let ring_f = 30.0 + 25.0 * bh2;
    let r = (cc + bh) * ring_f + 6.0 * warp + 0.8 * (along * 1.3 + bh * 9.0).sin();
    let s = 0.5 + 0.5 * (r * std::f32::consts::TAU).sin();
    col *= 1.0 - 0.3 * s * s * keep(1.0 / ring_f, fw);
    // Fibres: noise stretched along the grain.
    let fibre = value_noise(along * 6.0, cc * 220.0, seed ^ board ^ 0x77);
    col *= 1.0 + 0.25 * (fibre - 0.5) * keep(1.0 / 220.0, fw);
    // Knots and stains at many scales.
    col *= 1.0 + 0.35 * fbm(uv, 2.5, 7, fw, seed + 3);
    // Dark seams between boards.
    let seam = cc.min(plank - cc).min(seam_a);
    col *= 1.0 - 0.55 * cover(0.0015 - seam, fw);
    col
}

pub(super) fn fabric(
    uv: Vec2,
    fw: f32,
    seed: u32,
    base: Vec3A,
    accent: Vec3A,
    stripe: f32,
    plaid: bool,
) -> Vec3A {
    let mut col = base;
    if stripe > 0.0 {
        // Stripes of seeded widths: no two stripes alike.
        let band = |x: f32, s: u32| {
            let k = (x / stripe).floor();
            let f = x / stripe - k;
            let w = 0.08 + 0.4 * h01(k as i32, 3, s);
            let centre = 0.5 + 0.3 * (h01(k as i32, 5, s) - 0.5);
            let d = (w * 0.5 - (f - centre).abs()) * stripe;
            cover(d, fw) * (0.5 + 0.5 * h01(k as i32, 9, s))
        };
        let bu = band(uv.x, seed);
        let bv = if plaid { band(uv.y, seed + 1) } else { 0.0 };
        col = mix(col, accent, (bu + bv).min(1.0) * 0.8);
        col = mix(col, accent * 0.5, bu * bv * 0.8);
    } else {
        // Scattered dots, one per 6 cm cell at a seeded place and size.
        let cell = 0.06;
        let g = uv / cell;
        let (cx, cy) = (g.x.floor() as i32, g.y.floor() as i32);
        let centre = Vec2::new(
            cx as f32 + 0.3 + 0.4 * h01(cx, cy, seed),
            cy as f32 + 0.3 + 0.4 * h01(cx, cy, seed + 1),
        );
        let r = 0.08 + 0.17 * h01(cx, cy, seed + 2);
        let d = (r - (g - centre).length()) * cell;
        if h01(cx, cy, seed + 3) < 0.7 {
            col = mix(col, accent, cover(d, fw) * 0.85);
        }
    }
    // Weave: over-under threads, 3 mm apart, only seen close up.
    let p = 0.003;
    let (wu, wv) = (uv.x / p, uv.y / p);
    let over = ((wu.floor() + wv.floor()) as i32 & 1) == 0;
    let t = if over { wu.fract() } else { wv.fract() };
    let thread = (t * std::f32::consts::PI).sin();
    col *= 1.0 - 0.18 * (1.0 - thread) * keep(p, fw);
    // Mottling and folds at many scales.
    col *= 1.0 + 0.3 * fbm(uv, 3.0, 7, fw, seed + 11);
    col
}

/// Signed distance (in cell units) to one of seven motif shapes, `kind` 0..7, radius `r`.
pub(super) fn motif(p: Vec2, kind: u32, r: f32) -> f32 {
    let a = p.abs();
    match kind {
        0 => r - p.length(),
        1 => 0.3 * r - (p.length() - 0.7 * r).abs(),
        2 => r - (a.x + a.y),
        3 => {
            let w = 0.3 * r;
            (w - a.x).min(r - a.y).max((w - a.y).min(r - a.x))
        }
        4 => r - a.x.max(a.y),
        5 => {
            let th = p.y.atan2(p.x);
            r * (0.65 + 0.35 * (5.0 * th).cos()) - p.length()
        }
        _ => (0.35 * r - a.y).min(r - a.x),
    }
}

/// How a wallpaper looks besides its paper colour: motif colours, motif cell size (metres) and
/// whether it has faint stripes (the fields of [`Pattern::Wallpaper`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct WallpaperLook {
    pub accent: Vec3A,
    pub accent2: Vec3A,
    pub cell: f32,
    pub stripes: bool,
}

pub(super) fn wallpaper(uv: Vec2, fw: f32, seed: u32, base: Vec3A, look: WallpaperLook) -> Vec3A {
    let WallpaperLook {
        accent,
        accent2,
        cell,
        stripes,
    } = look;
    let mut col = base;
    if stripes {
        // Faint vertical stripes of seeded widths.
        let k = (uv.x / 0.09).floor();
        let w = 0.2 + 0.5 * h01(k as i32, 1, seed);
        let f = uv.x / 0.09 - k;
        let d = (w * 0.5 - (f - 0.5).abs()) * 0.09;
        col *= 1.0 - 0.12 * cover(d, fw);
    }
    // One motif per cell, rows shifted by seeded offsets, each with its own shape, size,
    // turn and colour; some cells stay empty.
    let row = (uv.y / cell).floor() as i32;
    let x = uv.x / cell + h01(row, 0, seed) * 3.0;
    let col_i = x.floor() as i32;
    let hs = |k: u32| h01(col_i, row, seed.wrapping_add(k * 101));
    if hs(0) < 0.85 {
        let centre = Vec2::new(0.5 + 0.3 * (hs(1) - 0.5), 0.5 + 0.3 * (hs(2) - 0.5));
        let local = Vec2::new(x - col_i as f32, uv.y / cell - row as f32) - centre;
        let angle = hs(3) * std::f32::consts::TAU;
        let (s, c) = angle.sin_cos();
        let q = Vec2::new(c * local.x - s * local.y, s * local.x + c * local.y);
        let kind = (hs(4) * 7.0) as u32;
        let r = 0.12 + 0.2 * hs(5);
        let d = motif(q, kind, r) * cell;
        let paint = match (hs(6) * 3.0) as u32 {
            0 => accent,
            1 => accent2,
            _ => base * 0.55,
        };
        col = mix(col, paint, cover(d, fw) * 0.9);
    }
    // Stains and paper grain at many scales.
    col *= 1.0 + 0.4 * fbm(uv, 1.5, 8, fw, seed + 21);
    col
}

pub(super) fn skirting(uv: Vec2, fw: f32, seed: u32) -> Vec3A {
    let white = rgb([235, 232, 225]);
    let mut col = white * (1.0 + 0.1 * fbm(uv, 8.0, 4, fw, seed + 5));
    // A groove near the top and a shadow line at the top edge.
    col *= 1.0 - 0.35 * cover(0.002 - (uv.y - 0.085).abs(), fw);
    col *= 1.0 - 0.5 * cover(0.002 - (0.1 - uv.y), fw);
    col
}

pub(super) fn tiles(uv: Vec2, fw: f32, seed: u32, base: Vec3A, size: f32) -> Vec3A {
    let g = uv / size;
    let (i, j) = (g.x.floor() as i32, g.y.floor() as i32);
    let f = g - Vec2::new(i as f32, j as f32);
    let h = h01(i, j, seed);
    let mut col = base * (0.82 + 0.3 * h);
    if h01(i, j, seed + 1) < 0.18 {
        // A decorated tile: a seeded motif in an accent colour.
        let kind = (h01(i, j, seed + 2) * 7.0) as u32;
        let d = motif(f - Vec2::splat(0.5), kind, 0.32) * size;
        col = mix(col, palette(h01(i, j, seed + 3)), cover(d, fw) * 0.8);
    }
    // Glaze: a soft gradient per tile and fine noise.
    col *= 1.0 + 0.08 * (f.x - 0.5) * (h - 0.5) + 0.15 * fbm(uv, 6.0, 6, fw, seed + 4);
    let grout = f.x.min(1.0 - f.x).min(f.y).min(1.0 - f.y) * size;
    mix(col, rgb([120, 115, 105]), cover(0.002 - grout, fw))
}

pub(super) fn plaster(uv: Vec2, fw: f32, seed: u32, base: Vec3A) -> Vec3A {
    let mut col = base * (1.0 + 0.45 * fbm(uv, 1.2, 9, fw, seed));
    let cell = 0.18;
    let g = uv / cell;
    let (cx, cy) = (g.x.floor() as i32, g.y.floor() as i32);
    if h01(cx, cy, seed + 1) < 0.5 {
        let centre = Vec2::new(
            cx as f32 + 0.25 + 0.5 * h01(cx, cy, seed + 2),
            cy as f32 + 0.25 + 0.5 * h01(cx, cy, seed + 3),
        );
        let r = 0.05 + 0.15 * h01(cx, cy, seed + 4);
        let d = (r - (g - centre).length()) * cell;
        col *= 1.0 - 0.3 * cover(d, fw);
    }
    col
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_is_in_range_and_smooth() {
        let mut last = value_noise(0.0, 0.3, 1);
        for k in 1..2000 {
            let n = value_noise(k as f32 * 0.01, 0.3, 1);
            assert!((0.0..=1.0).contains(&n));
            assert!((n - last).abs() < 0.05, "jump at {k}");
            last = n;
        }
    }

    #[test]
    fn detail_fades_below_the_footprint() {
        // Coarse footprint: fine octaves are gone, so nearby points agree more.
        let spread = |fw: f32| {
            let v: Vec<f32> = (0..200)
                .map(|k| fbm(Vec2::new(k as f32 * 0.0007, 0.1), 2.0, 9, fw, 3))
                .collect();
            v.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f32>()
        };
        assert!(spread(0.05) < 0.5 * spread(0.0002));
        assert_eq!(keep(0.001, 0.001), 0.0);
        assert_eq!(keep(0.01, 0.001), 1.0);
    }
}
