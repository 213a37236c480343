//! The albedo of a face of the rendered room: picks the material of its [`Pattern`], from
//! `texture` (wood, fabric, wallpaper, tiles, plaster, lamp, plastic) or `decor` (the faces of
//! objects: rug, books, cabinet, screen, painting, clock). Above both, so `decor` builds on
//! `texture` and neither imports the other back.

use glam::{Vec2, Vec3A};

use super::decor;
use super::texture::{
    fabric, fbm, keep, plaster, rgb, skirting, tiles, value_noise, wallpaper, wood, Pattern,
    Surface, WallpaperLook,
};

/// The albedo (0..1) of surface `s` at face coordinates `uv`, footprint `fw` metres per pixel.
pub fn albedo(s: &Surface, uv: Vec2, fw: f32) -> Vec3A {
    let c = match s.pattern {
        Pattern::Wood {
            plank,
            length,
            along_u,
        } => wood(uv, fw, s.seed, s.base, plank, length, along_u),
        Pattern::Fabric {
            accent,
            stripe,
            plaid,
        } => fabric(uv, fw, s.seed, s.base, accent, stripe, plaid),
        Pattern::Wallpaper {
            accent,
            accent2,
            cell,
            stripes,
        } => {
            if uv.y < 0.1 && s.rect[1] <= 0.0 {
                skirting(uv, fw, s.seed)
            } else {
                wallpaper(
                    uv,
                    fw,
                    s.seed,
                    s.base,
                    WallpaperLook {
                        accent,
                        accent2,
                        cell,
                        stripes,
                    },
                )
            }
        }
        Pattern::Tiles {
            size,
            height,
            above,
        } => match above {
            Some((a, b)) if uv.y >= height => wallpaper(
                uv,
                fw,
                s.seed ^ 0x55,
                s.base,
                WallpaperLook {
                    accent: a,
                    accent2: b,
                    cell: 0.3,
                    stripes: false,
                },
            ),
            _ if uv.y < 0.1 => skirting(uv, fw, s.seed),
            _ => tiles(uv, fw, s.seed, s.base, size),
        },
        Pattern::Plaster => plaster(uv, fw, s.seed, s.base),
        Pattern::Rug { accent, accent2 } => decor::rug(uv, fw, s, accent, accent2),
        Pattern::Books => decor::books(uv, fw, s),
        Pattern::CabinetFront => decor::cabinet(uv, fw, s),
        Pattern::Screen => decor::screen(uv, fw, s),
        Pattern::Painting => decor::painting(uv, fw, s),
        Pattern::ClockFace => decor::clock(uv, fw, s),
        Pattern::Lamp { shade_from } => {
            if uv.y >= shade_from {
                let cream = rgb([235, 220, 185]);
                let pleat = 0.5 + 0.5 * (uv.x * std::f32::consts::TAU / 0.012).sin();
                let c = fabric(uv, fw, s.seed, cream, cream, 0.0, false);
                c * (1.0 - 0.12 * pleat * keep(0.012, fw))
            } else {
                let streak = fbm(Vec2::new(uv.x * 20.0, uv.y), 4.0, 5, fw, s.seed);
                s.base * (1.0 + 0.6 * streak + 0.3 * fbm(uv, 3.0, 3, fw, s.seed + 9))
            }
        }
        Pattern::Plastic => {
            s.base * (1.0 + 0.9 * fbm(uv, 6.0, 7, fw, s.seed))
                + Vec3A::splat(
                    0.04 * value_noise(uv.x * 40.0, uv.y * 40.0, s.seed + 1) * keep(0.025, fw),
                )
        }
    };
    c.clamp(Vec3A::ZERO, Vec3A::ONE)
}
