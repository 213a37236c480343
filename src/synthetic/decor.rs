//! The patterns of single objects' faces in the rendered room (rug, bookcase, cabinet front,
//! TV picture, painting, clock face), laid out in the face's rectangle from the same noise and
//! anti-aliased shape helpers as the room's materials in `texture`.

use glam::{Vec2, Vec3A};

use super::texture::{cover, fabric, fbm, h01, mix, motif, palette, rgb, wood, Surface};

pub(super) fn rug(uv: Vec2, fw: f32, s: &Surface, accent: Vec3A, accent2: Vec3A) -> Vec3A {
    let [u0, v0, u1, v1] = s.rect;
    let p = uv - Vec2::new(u0, v0);
    let edge = p.x.min(u1 - uv.x).min(p.y).min(v1 - uv.y);
    let cream = rgb([225, 210, 175]);
    let field = if edge < 0.07 {
        accent2
    } else if edge < 0.16 {
        // A band of small diamonds running around the rug.
        let along = if (p.x.min(u1 - uv.x)) < (p.y.min(v1 - uv.y)) {
            p.y
        } else {
            p.x
        };
        let k = (along / 0.09).floor();
        let q = Vec2::new(along / 0.09 - k - 0.5, (edge - 0.115) / 0.09);
        let d = motif(q, 2, 0.4) * 0.09;
        mix(cream, accent, cover(d, fw))
    } else {
        // The field: a lattice of seeded motifs in seeded colours.
        let cell = 0.22;
        let g = p / cell;
        let (i, j) = (g.x.floor() as i32, g.y.floor() as i32);
        let f = g - Vec2::new(i as f32, j as f32) - Vec2::splat(0.5);
        let back = mix(s.base, accent2, 0.3 * h01(i, j, s.seed));
        let kind = (h01(i, j, s.seed + 1) * 7.0) as u32;
        let d = motif(f, kind, 0.3 + 0.12 * h01(i, j, s.seed + 2)) * cell;
        let paint = if h01(i, j, s.seed + 3) < 0.5 {
            accent
        } else {
            cream
        };
        mix(back, paint, cover(d, fw))
    };
    fabric(uv, fw, s.seed, field, field, 0.0, false)
}

pub(super) fn books(uv: Vec2, fw: f32, s: &Surface) -> Vec3A {
    let [u0, v0, u1, v1] = s.rect;
    let wood_col = rgb([120, 85, 55]);
    let board = |uv: Vec2| wood(uv, fw, s.seed, wood_col, 0.5, 0.0, true);
    let side = (uv.x - u0).min(u1 - uv.x);
    let rows = 5.0;
    let row_h = (v1 - v0) / rows;
    let rv = (uv.y - v0) / row_h;
    let row = rv.floor().min(rows - 1.0);
    let in_row = (rv - row) * row_h;
    let top = v1 - uv.y;
    if side < 0.03 || in_row < 0.025 || top < 0.025 {
        return board(uv);
    }
    // Books: 2.5 cm slots merged into books of 1 to 4 slots, seeded heights and colours.
    let slot = 0.025;
    let k = ((uv.x - u0) / slot).floor() as i32;
    let mut start = k;
    while start > k - 3 && h01(start, row as i32, s.seed) > 0.45 {
        start -= 1;
    }
    let mut end = k + 1;
    while end < k + 4 && h01(end, row as i32, s.seed) > 0.45 {
        end += 1;
    }
    let id = (start, row as i32);
    let hb = |n: u32| h01(id.0, id.1, s.seed.wrapping_add(n * 31));
    let height = (0.55 + 0.4 * hb(1)) * (row_h - 0.025);
    let back = rgb([45, 32, 25]) * (1.0 + 0.4 * fbm(uv, 4.0, 4, fw, s.seed + 2));
    if hb(7) < 0.08 || in_row - 0.025 > height {
        return back;
    }
    let x = uv.x - u0 - start as f32 * slot;
    let width = (end - start) as f32 * slot;
    let gap = x.min(width - x);
    let mut col = palette(hb(2)) * (0.75 + 0.4 * hb(3));
    // Bands and a title block on the spine.
    let y = (in_row - 0.025) / height;
    let band = (0.03 - (y - 0.15 - 0.7 * hb(4)).abs()) * height;
    col = mix(col, rgb([220, 190, 90]), cover(band, fw) * 0.9);
    let title = (0.12 - (y - 0.5).abs()).min(width * 0.3 - (x - width * 0.5).abs() / height);
    col = mix(col, rgb([235, 230, 215]), cover(title * height, fw) * 0.8);
    col *= 1.0 + 0.3 * fbm(uv, 8.0, 5, fw, s.seed + 4);
    mix(col, back, cover(0.0015 - gap, fw))
}

pub(super) fn cabinet(uv: Vec2, fw: f32, s: &Surface) -> Vec3A {
    let [u0, v0, u1, v1] = s.rect;
    let mut col = wood(uv, fw, s.seed, s.base, 0.6, 0.0, false);
    let (w, h) = (u1 - u0, v1 - v0);
    let p = uv - Vec2::new(u0, v0);
    let groove = |d: f32| cover(0.002 - d.abs(), fw);
    // Drawer on top, two doors below, each with an inset panel.
    let drawer_bottom = h - 0.25;
    let mut g =
        groove(p.y - drawer_bottom) + groove(p.x - w * 0.5) * f32::from(p.y < drawer_bottom);
    for (a, b, c, d) in [
        (0.0, w * 0.5, 0.0, drawer_bottom),
        (w * 0.5, w, 0.0, drawer_bottom),
        (0.0, w, drawer_bottom, h),
    ] {
        let inset = 0.05;
        let inside = (p.x - a - inset)
            .min(b - inset - p.x)
            .min(p.y - c - inset)
            .min(d - inset - p.y);
        g += groove(inside);
    }
    col *= 1.0 - 0.5 * g.min(1.0);
    // Knobs: metal discs.
    let metal = rgb([200, 190, 150]);
    for k in [
        Vec2::new(w * 0.5 - 0.05, drawer_bottom - 0.15),
        Vec2::new(w * 0.5 + 0.05, drawer_bottom - 0.15),
        Vec2::new(w * 0.5, drawer_bottom + 0.125),
    ] {
        col = mix(col, metal, cover(0.015 - (p - k).length(), fw));
    }
    col
}

pub(super) fn screen(uv: Vec2, fw: f32, s: &Surface) -> Vec3A {
    let [u0, v0, u1, v1] = s.rect;
    let bezel = (uv.x - u0).min(u1 - uv.x).min(uv.y - v0).min(v1 - uv.y);
    let black = rgb([18, 18, 22]) * (1.0 + 0.5 * fbm(uv, 10.0, 4, fw, s.seed));
    let (w, h) = (u1 - u0, v1 - v0);
    let p = Vec2::new((uv.x - u0) / w, (uv.y - v0) / h);
    // A landscape: sky, sun, two ranges of hills, a lake; a news ticker along the bottom.
    let sky = mix(rgb([250, 200, 150]), rgb([60, 110, 200]), p.y);
    let mut col = sky * (1.0 + 0.3 * fbm(uv, 6.0, 4, fw, s.seed + 1));
    let sun = 0.07 - (Vec2::new((p.x - 0.7) * w / h, p.y - 0.75)).length();
    col = mix(col, rgb([255, 240, 180]), cover(sun * h, fw));
    for (k, (level, colour)) in [(0.55, [90, 110, 140]), (0.38, [50, 110, 60])]
        .into_iter()
        .enumerate()
    {
        let ridge = level
            + 0.25
                * fbm(
                    Vec2::new(uv.x, k as f32),
                    4.0,
                    5,
                    0.0,
                    s.seed + 2 + k as u32,
                );
        let shade = 1.0 + 0.5 * fbm(uv, 12.0, 5, fw, s.seed + 5 + k as u32);
        col = mix(col, rgb(colour) * shade, cover((ridge - p.y) * h, fw));
    }
    let ticker = 0.1 - p.y;
    if ticker > -0.02 {
        let bar = rgb([150, 20, 30]);
        let k = (p.x * 30.0).floor() as i32;
        let word = h01(k, 0, s.seed + 9) < 0.7;
        let text_d = (0.03 - (p.y - 0.05).abs()) * h;
        let mut t = mix(col, bar, cover(ticker * h, fw));
        if word {
            t = mix(
                t,
                rgb([240, 240, 240]),
                cover(text_d, fw) * cover(ticker * h, fw),
            );
        }
        col = t;
    }
    mix(black, col, cover(bezel - 0.025, fw))
}

pub(super) fn painting(uv: Vec2, fw: f32, s: &Surface) -> Vec3A {
    let [u0, v0, u1, v1] = s.rect;
    let frame_d = (uv.x - u0).min(u1 - uv.x).min(uv.y - v0).min(v1 - uv.y);
    let gold = rgb([170, 130, 60]);
    let frame = gold
        * (0.7 + 0.6 * (frame_d / 0.05).clamp(0.0, 1.0))
        * (1.0 + 0.4 * fbm(uv, 20.0, 3, fw, s.seed));
    let (w, h) = (u1 - u0, v1 - v0);
    let p = Vec2::new(uv.x - u0, uv.y - v0);
    let hs = |k: u32| h01(k as i32, 0, s.seed.wrapping_add(7));
    let mut col = mix(palette(hs(0)), palette(hs(1)), p.y / h) * 0.9;
    for k in 0..16u32 {
        let c = Vec2::new(w * hs(10 + 6 * k), h * hs(11 + 6 * k));
        let r = 0.04 + 0.16 * hs(12 + 6 * k);
        let q = p - c;
        let d = match (hs(13 + 6 * k) * 3.0) as u32 {
            0 => r - q.length(),
            1 => (r - q.x.abs()).min(0.5 * r - q.y.abs()),
            _ => (q.y + 0.5 * r).min(0.5 * r - 0.5 * q.y - 0.87 * q.x.abs()),
        };
        col = mix(col, palette(hs(14 + 6 * k)), cover(d, fw));
    }
    col *= 1.0 + 0.35 * fbm(uv, 8.0, 6, fw, s.seed + 3);
    mix(frame, col, cover(frame_d - 0.05, fw))
}

pub(super) fn clock(uv: Vec2, fw: f32, s: &Surface) -> Vec3A {
    let [u0, v0, u1, v1] = s.rect;
    let c = Vec2::new((u0 + u1) * 0.5, (v0 + v1) * 0.5);
    let q = uv - c;
    let r = q.length();
    let case = rgb([60, 40, 30]) * (1.0 + 0.4 * fbm(uv, 15.0, 4, fw, s.seed));
    let face_r = 0.5 * (u1 - u0).min(v1 - v0) - 0.02;
    let mut col = rgb([245, 240, 225]) * (1.0 + 0.1 * fbm(uv, 20.0, 4, fw, s.seed + 1));
    // Ticks: 60 minute ticks, longer and thicker each hour.
    let th = q.y.atan2(q.x);
    let step = std::f32::consts::TAU / 60.0;
    let k = (th / step).round();
    let hour = (k as i32).rem_euclid(5) == 0;
    let tangential = (th - k * step).abs() * r;
    let (len, width) = if hour { (0.03, 0.004) } else { (0.012, 0.0015) };
    let tick = (width - tangential).min(len - (face_r - 0.01 - r).abs() * 2.0);
    col = mix(col, rgb([20, 20, 20]), cover(tick, fw));
    // Hands at ten past ten, a red second hand, and a hub.
    let hand = |angle: f32, length: f32, width: f32| {
        let dir = Vec2::new(angle.cos(), angle.sin());
        let along = q.dot(dir).clamp(-0.015, length);
        width - (q - dir * along).length()
    };
    let pi = std::f32::consts::PI;
    col = mix(
        col,
        rgb([15, 15, 15]),
        cover(hand(pi * 0.5 + pi / 3.0 * 1.1, 0.08, 0.005), fw),
    );
    col = mix(
        col,
        rgb([15, 15, 15]),
        cover(hand(pi * 0.5 - pi / 3.0, 0.125, 0.0035), fw),
    );
    col = mix(col, rgb([200, 30, 30]), cover(hand(-0.4, 0.13, 0.0012), fw));
    col = mix(col, rgb([40, 40, 40]), cover(0.007 - r, fw));
    let rim = (r - face_r).abs();
    let face = mix(col, rgb([90, 90, 95]), cover(0.006 - rim, fw));
    mix(case, face, cover(face_r + 0.006 - r, fw))
}
