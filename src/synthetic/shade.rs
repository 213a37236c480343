//! The CPU renderer of the synthetic room's video frames: f32 rays against the room's boxes,
//! procedural materials, Lambert light from three point lights (one casting shadows), extra rays
//! only on edge pixels; the pixel-centre rays also give each frame's exact label map.

use glam::{DQuat, DVec3, Mat3A, Vec2, Vec3A};

use super::material;
use super::texture::{rgb, Pattern, Surface};
use super::{room, Primitive};
use crate::labels::{LabelId, BACKGROUND, UNLABELED};
use crate::scene::LabelImage;

/// Focal length of the video camera as a share of the image width (as `generate`: about 80°
/// horizontal field of view).
pub const FOCAL_PER_WIDTH: f64 = 0.6;

/// The boxes of the rendered room: [`room`] and a ceiling (label 0, like floor and walls), so
/// that every ray from inside the room hits something.
pub fn video_room() -> Vec<Primitive> {
    let mut prims = room();
    prims.push(Primitive {
        name: "ceiling",
        label: UNLABELED,
        min: DVec3::new(-3.1, -2.6, 2.5),
        max: DVec3::new(3.1, 2.6, 2.6),
        color: [235, 233, 228],
    });
    prims
}

/// The final label a box stands for in the video's ground truth: floor, walls and ceiling are
/// background, as a person labels them (and as `surface_cloud` does).
pub fn truth_label(p: &Primitive) -> LabelId {
    if p.label == UNLABELED {
        BACKGROUND
    } else {
        p.label
    }
}

/// Where a ray hits: ray parameter, box index, face axis (0 x, 1 y, 2 z) and side (0 = the
/// box's min face, 1 = its max face).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: usize,
    pub axis: usize,
    pub side: usize,
}

impl Hit {
    /// The face's outward normal.
    pub fn normal(&self) -> Vec3A {
        let mut n = Vec3A::ZERO;
        n[self.axis] = if self.side == 0 { -1.0 } else { 1.0 };
        n
    }
}

/// 2D world coordinates on a face of this axis: (y, z), (x, z) or (x, y).
pub fn face_uv(axis: usize, p: Vec3A) -> Vec2 {
    match axis {
        0 => Vec2::new(p.y, p.z),
        1 => Vec2::new(p.x, p.z),
        _ => Vec2::new(p.x, p.y),
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Light {
    pos: Vec3A,
    colour: Vec3A,
    shadow: bool,
}

/// The room ready to render: boxes in f32, a material per face, lights.
#[derive(Debug, Clone)]
pub struct VideoScene {
    prims: Vec<Primitive>,
    min: Vec<Vec3A>,
    max: Vec<Vec3A>,
    /// Per box, per face (axis * 2 + side).
    surfaces: Vec<[Surface; 6]>,
    labels: Vec<u8>,
    lights: Vec<Light>,
    ambient: Vec3A,
}

/// One camera view: world -> camera pose (COLMAP conventions) and image size; the principal
/// point is the image centre and the focal length [`FOCAL_PER_WIDTH`] * width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct View {
    pub rotation: DQuat,
    pub translation: DVec3,
    pub width: u32,
    pub height: u32,
}

impl View {
    pub fn focal(&self) -> f64 {
        FOCAL_PER_WIDTH * self.width as f64
    }
    pub fn centre(&self) -> DVec3 {
        -(self.rotation.inverse() * self.translation)
    }

    /// Rays of this view in f32, as the renderer casts them.
    pub fn rays(&self) -> Rays {
        Rays {
            to_world: Mat3A::from_quat(self.rotation.inverse().as_quat().normalize()),
            origin: self.centre().as_vec3a(),
            f: self.focal() as f32,
            cx: self.width as f32 / 2.0,
            cy: self.height as f32 / 2.0,
        }
    }
}

/// The rays of one view: origin and the (unnormalised) direction through any pixel position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rays {
    to_world: Mat3A,
    pub origin: Vec3A,
    pub f: f32,
    cx: f32,
    cy: f32,
}

impl Rays {
    /// World direction through pixel position (`px`, `py`) (COLMAP: pixel centres at +0.5).
    #[inline]
    pub fn dir(&self, px: f32, py: f32) -> Vec3A {
        self.to_world * Vec3A::new((px - self.cx) / self.f, (py - self.cy) / self.f, 1.0)
    }
}

/// A rendered frame and its exact label map (pixel-centre rays).
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedFrame {
    pub rgb: image::RgbImage,
    pub labels: LabelImage,
}

#[inline]
fn safe_inv(d: Vec3A) -> Vec3A {
    let fix = |v: f32| {
        if v.abs() < 1e-20 {
            1e-20f32.copysign(v)
        } else {
            v
        }
    };
    Vec3A::ONE / Vec3A::new(fix(d.x), fix(d.y), fix(d.z))
}

/// The boxes relative to one ray origin (a frame's camera centre), for many rays from it.
pub struct Caster {
    lo: Vec<Vec3A>,
    hi: Vec<Vec3A>,
}

impl Caster {
    /// The nearest box entered along `dir` (t > 0, as `synthetic::cast`: a ray starting inside
    /// a box does not hit it; on a tie the first box wins).
    #[inline]
    pub fn nearest(&self, dir: Vec3A) -> Option<Hit> {
        let inv = safe_inv(dir);
        let mut best_t = f32::INFINITY;
        let mut best = usize::MAX;
        for (i, (lo, hi)) in self.lo.iter().zip(&self.hi).enumerate() {
            let t1 = *lo * inv;
            let t2 = *hi * inv;
            let t_near = t1.min(t2).max_element();
            let t_far = t1.max(t2).min_element();
            if t_near <= t_far && t_near > 0.0 && t_near < best_t {
                best_t = t_near;
                best = i;
            }
        }
        if best == usize::MAX {
            return None;
        }
        let t_min = (self.lo[best] * inv).min(self.hi[best] * inv);
        let axis = if t_min.x >= t_min.y && t_min.x >= t_min.z {
            0
        } else if t_min.y >= t_min.z {
            1
        } else {
            2
        };
        let side = usize::from(inv[axis] < 0.0);
        Some(Hit {
            t: best_t,
            prim: best,
            axis,
            side,
        })
    }
}

impl VideoScene {
    /// The room of [`video_room`] with its materials; `seed` varies textures, not geometry.
    pub fn new(seed: u64) -> Self {
        let prims = video_room();
        let seed32 = (seed ^ (seed >> 32)) as u32;
        let surfaces = prims
            .iter()
            .enumerate()
            .map(|(i, p)| {
                std::array::from_fn(|f| {
                    surface_for(
                        p,
                        f / 2,
                        f % 2,
                        seed32 ^ (i as u32 * 7919 + f as u32 * 104_729),
                    )
                })
            })
            .collect();
        VideoScene {
            min: prims.iter().map(|p| p.min.as_vec3a()).collect(),
            max: prims.iter().map(|p| p.max.as_vec3a()).collect(),
            labels: prims.iter().map(|p| truth_label(p) as u8).collect(),
            surfaces,
            prims,
            lights: vec![
                Light {
                    pos: Vec3A::new(0.2, 0.0, 2.3),
                    colour: Vec3A::new(1.25, 1.2, 1.1),
                    shadow: true,
                },
                Light {
                    pos: Vec3A::new(-2.0, 1.3, 2.2),
                    colour: Vec3A::new(0.55, 0.45, 0.35),
                    shadow: false,
                },
                Light {
                    pos: Vec3A::new(2.0, -1.6, 2.0),
                    colour: Vec3A::new(0.35, 0.42, 0.55),
                    shadow: false,
                },
            ],
            ambient: Vec3A::new(0.33, 0.33, 0.35),
        }
    }

    pub fn primitives(&self) -> &[Primitive] {
        &self.prims
    }

    /// The ground-truth label of box `prim` ([`truth_label`]).
    pub fn label(&self, prim: usize) -> u8 {
        self.labels[prim]
    }

    /// The material of one face of box `prim`.
    pub fn surface(&self, prim: usize, axis: usize, side: usize) -> &Surface {
        &self.surfaces[prim][axis * 2 + side]
    }

    /// The nearest box along a ray from `origin` (f32, as the renderer casts it).
    pub fn cast(&self, origin: Vec3A, dir: Vec3A) -> Option<Hit> {
        self.caster(origin).nearest(dir)
    }

    /// A caster for rays from `origin`.
    pub fn caster(&self, origin: Vec3A) -> Caster {
        Caster {
            lo: self.min.iter().map(|m| *m - origin).collect(),
            hi: self.max.iter().map(|m| *m - origin).collect(),
        }
    }

    /// Whether any box lies on the segment from `p` to `p + d` (the point's own box excluded
    /// by starting just off its face).
    fn occluded(&self, p: Vec3A, d: Vec3A) -> bool {
        let inv = safe_inv(d);
        for (lo, hi) in self.min.iter().zip(&self.max) {
            let t1 = (*lo - p) * inv;
            let t2 = (*hi - p) * inv;
            let t_near = t1.min(t2).max_element();
            let t_far = t1.max(t2).min_element();
            if t_near <= t_far && t_near > 0.0 && t_near < 1.0 {
                return true;
            }
        }
        false
    }

    /// The lit colour (0..1) at point `p` on the hit face, footprint `fw` metres per pixel;
    /// also whether the main light is blocked there.
    pub fn shade(&self, hit: &Hit, p: Vec3A, fw: f32) -> (Vec3A, bool) {
        let s = self.surface(hit.prim, hit.axis, hit.side);
        let albedo = material::albedo(s, face_uv(hit.axis, p), fw);
        if s.emissive() {
            return (albedo, false);
        }
        let n = hit.normal();
        // Light bounced off the floor reaches faces that look down (the ceiling) too.
        let mut light = self.ambient * (1.0 + 0.6 * (-n.z).max(0.0));
        let mut shadowed = false;
        for l in &self.lights {
            let d = l.pos - p;
            let ndl = n.dot(d);
            if ndl <= 0.0 {
                continue;
            }
            let dist2 = d.length_squared();
            if l.shadow && self.occluded(p + n * 1e-4, d) {
                shadowed = true;
                continue;
            }
            light += l.colour * (ndl / dist2.sqrt() / (1.0 + dist2 / 6.0));
        }
        (albedo * light, shadowed)
    }

    /// Render one frame: colour with edge anti-aliasing, and the exact label map.
    pub fn render(&self, view: &View) -> RenderedFrame {
        let (w, h) = (view.width as usize, view.height as usize);
        let rays = view.rays();
        let (origin, f) = (rays.origin, rays.f);
        let rel = self.caster(origin);
        let sample = |px: f32, py: f32| -> (Vec3A, u16, u8) {
            let dir = rays.dir(px, py);
            match rel.nearest(dir) {
                Some(hit) => {
                    let p = origin + dir * hit.t;
                    let len = dir.length();
                    let cos = (dir[hit.axis].abs() / len).max(0.05);
                    let fw = hit.t * len / f / cos.sqrt();
                    let (c, shadowed) = self.shade(&hit, p, fw);
                    let key =
                        ((hit.prim * 6 + hit.axis * 2 + hit.side) * 2) as u16 + u16::from(shadowed);
                    (c, key, self.labels[hit.prim])
                }
                None => (Vec3A::ZERO, u16::MAX, UNLABELED as u8),
            }
        };
        let mut colour = vec![Vec3A::ZERO; w * h];
        let mut keys = vec![0u16; w * h];
        let mut labels = LabelImage::new(view.width, view.height);
        for y in 0..h {
            for x in 0..w {
                let (c, k, l) = sample(x as f32 + 0.5, y as f32 + 0.5);
                let i = y * w + x;
                colour[i] = c;
                keys[i] = k;
                labels.labels[i] = l;
            }
        }
        // Edges (face, box or shadow changes to a 4-neighbour): 4 more rays on a rotated grid.
        const OFFSETS: [(f32, f32); 4] = [
            (0.125, 0.375),
            (-0.375, 0.125),
            (-0.125, -0.375),
            (0.375, -0.125),
        ];
        let mut out = image::RgbImage::new(view.width, view.height);
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let k = keys[i];
                let edge = (x + 1 < w && keys[i + 1] != k)
                    || (x > 0 && keys[i - 1] != k)
                    || (y + 1 < h && keys[i + w] != k)
                    || (y > 0 && keys[i - w] != k);
                let mut c = colour[i];
                if edge {
                    for (dx, dy) in OFFSETS {
                        c += sample(x as f32 + 0.5 + dx, y as f32 + 0.5 + dy).0;
                    }
                    c /= 5.0;
                }
                let c = (c.clamp(Vec3A::ZERO, Vec3A::ONE) * 255.0 + Vec3A::splat(0.5)).to_array();
                out.put_pixel(
                    x as u32,
                    y as u32,
                    image::Rgb([c[0] as u8, c[1] as u8, c[2] as u8]),
                );
            }
        }
        RenderedFrame { rgb: out, labels }
    }
}

/// The material of face (`axis`, `side`) of box `p`.
fn surface_for(p: &Primitive, axis: usize, side: usize, seed: u32) -> Surface {
    let (min, max) = (p.min.as_vec3a(), p.max.as_vec3a());
    let (lo, hi) = (face_uv(axis, min), face_uv(axis, max));
    let rect = [lo.x, lo.y, hi.x, hi.y];
    let face = (axis, side);
    let wood = |plank: f32, length: f32, along_u: bool| Pattern::Wood {
        plank,
        length,
        along_u,
    };
    let wallpaper = |a: [u8; 3], b: [u8; 3], cell: f32, stripes: bool| Pattern::Wallpaper {
        accent: rgb(a),
        accent2: rgb(b),
        cell,
        stripes,
    };
    let (pattern, base) = match p.name {
        "floor" => (wood(0.14, 1.1, true), [170, 120, 75]),
        "wall west" => (
            wallpaper([150, 60, 60], [60, 90, 120], 0.26, false),
            [225, 215, 190],
        ),
        "wall north" => (
            wallpaper([70, 110, 80], [200, 150, 60], 0.3, true),
            [215, 220, 205],
        ),
        "wall south" => (
            wallpaper([40, 60, 120], [170, 90, 120], 0.22, false),
            [220, 212, 220],
        ),
        "wall east" => (
            Pattern::Tiles {
                size: 0.15,
                height: 1.1,
                above: Some((rgb([120, 70, 40]), rgb([60, 120, 130]))),
            },
            [205, 215, 220],
        ),
        "ceiling" => (Pattern::Plaster, [238, 236, 230]),
        "rug" if face == (2, 1) => (
            Pattern::Rug {
                accent: rgb([210, 160, 60]),
                accent2: rgb([40, 50, 90]),
            },
            [150, 40, 50],
        ),
        "rug" => (
            Pattern::Fabric {
                accent: rgb([40, 50, 90]),
                stripe: 0.0,
                plaid: false,
            },
            [150, 40, 50],
        ),
        "table" if axis == 2 => (wood(0.2, 0.0, true), [150, 100, 60]),
        "table" => (wood(0.8, 0.0, true), [130, 85, 50]),
        "chair" => (
            Pattern::Fabric {
                accent: rgb([200, 180, 120]),
                stripe: 0.07,
                plaid: false,
            },
            [40, 100, 110],
        ),
        "bed" => (
            Pattern::Fabric {
                accent: rgb([60, 70, 140]),
                stripe: 0.16,
                plaid: true,
            },
            [210, 205, 230],
        ),
        "pillow" => (
            Pattern::Fabric {
                accent: rgb([200, 90, 80]),
                stripe: 0.0,
                plaid: false,
            },
            [240, 238, 230],
        ),
        "cabinet" if face == (1, 0) => (Pattern::CabinetFront, [165, 115, 70]),
        "cabinet" => (wood(0.6, 0.0, false), [150, 105, 65]),
        "shelf" if face == (0, 0) => (Pattern::Books, [120, 85, 55]),
        "shelf" => (wood(0.4, 0.0, false), [110, 80, 55]),
        "lamp" if axis == 2 => (
            Pattern::Fabric {
                accent: rgb([190, 165, 120]),
                stripe: 0.0,
                plaid: false,
            },
            [235, 220, 185],
        ),
        "lamp" => (Pattern::Lamp { shade_from: 1.2 }, [70, 70, 75]),
        "screen" if face == (1, 1) => (Pattern::Screen, [20, 20, 24]),
        "screen" => (Pattern::Plastic, [40, 40, 48]),
        "painting" if face == (0, 1) => (Pattern::Painting, [170, 130, 60]),
        "painting" => (wood(0.05, 0.0, true), [170, 130, 60]),
        "clock" if face == (1, 0) => (Pattern::ClockFace, [60, 40, 30]),
        "clock" => (wood(0.04, 0.0, true), [90, 60, 40]),
        _ => (Pattern::Plaster, p.color),
    };
    Surface {
        pattern,
        base: rgb(base),
        seed,
        rect,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::walk::walk_poses;

    fn walk_views(n: usize, width: u32, height: u32) -> Vec<View> {
        walk_poses(n)
            .into_iter()
            .map(|(rotation, translation)| View {
                rotation,
                translation,
                width,
                height,
            })
            .collect()
    }

    #[test]
    fn label_maps_are_the_exact_pixel_centre_labels() {
        // The label map of the renderer is what `generate` computes: the f64 ray through each
        // pixel centre, against the same boxes, mapped to final labels.
        let scene = VideoScene::new(7);
        let prims = video_room();
        for view in walk_views(10, 200, 150) {
            let frame = scene.render(&view);
            let f = view.focal();
            let (w, h) = (view.width as f64, view.height as f64);
            let to_world = view.rotation.inverse();
            let mut wrong = 0;
            for y in 0..view.height {
                for x in 0..view.width {
                    let ray = DVec3::new(
                        (x as f64 + 0.5 - w / 2.0) / f,
                        (y as f64 + 0.5 - h / 2.0) / f,
                        1.0,
                    );
                    let want = super::super::cast(&prims, view.centre(), to_world * ray)
                        .map_or(0, |(_, i)| truth_label(&prims[i]) as u8);
                    wrong += usize::from(frame.labels.get(x, y) != Some(want));
                }
            }
            assert_eq!(wrong, 0, "pixels whose label differs from the exact one");
        }
    }

    #[test]
    fn every_face_has_its_own_texture_that_varies_inside_it() {
        let scene = VideoScene::new(7);
        // Per visible face: 16 x 16 albedo samples over the face at a fine footprint.
        let mut faces = Vec::new();
        for (i, p) in scene.primitives().iter().enumerate() {
            for axis in 0..3 {
                for side in 0..2 {
                    let s = scene.surface(i, axis, side);
                    let [u0, v0, u1, v1] = s.rect;
                    let samples: Vec<Vec3A> = (0..256)
                        .map(|k| {
                            let uv = Vec2::new(
                                u0 + (u1 - u0) * ((k % 16) as f32 + 0.5) / 16.0,
                                v0 + (v1 - v0) * ((k / 16) as f32 + 0.5) / 16.0,
                            );
                            material::albedo(s, uv, 0.002)
                        })
                        .collect();
                    faces.push((p.name, axis, side, samples));
                }
            }
        }
        let front = |name: &str| match name {
            "wall west" | "painting" => (0, 1),
            "wall east" | "shelf" => (0, 0),
            "wall north" | "cabinet" | "clock" => (1, 0),
            "wall south" | "screen" => (1, 1),
            "ceiling" => (2, 0),
            _ => (2, 1),
        };
        for (name, axis, side, samples) in &faces {
            // Walls, floor and ceiling are seen from the room's side only.
            let shell = name.starts_with("wall") || *name == "floor" || *name == "ceiling";
            if shell && (*axis, *side) != front(name) {
                continue;
            }
            let mean = samples.iter().copied().sum::<Vec3A>() / samples.len() as f32;
            let spread =
                samples.iter().map(|c| (*c - mean).length()).sum::<f32>() / samples.len() as f32;
            assert!(
                spread > 0.02,
                "{name} face {axis}/{side} is nearly flat: {spread}"
            );
        }
        // The faces the walk sees most (each box's faces towards the room), pairwise different.
        let fronts: Vec<_> = faces.iter().filter(|f| (f.1, f.2) == front(f.0)).collect();
        assert_eq!(fronts.len(), scene.primitives().len());
        for (i, a) in fronts.iter().enumerate() {
            for b in &fronts[i + 1..] {
                let d =
                    a.3.iter()
                        .zip(&b.3)
                        .map(|(x, y)| (*x - *y).length())
                        .sum::<f32>()
                        / 256.0;
                assert!(d > 0.05, "{} and {} look alike ({d})", a.0, b.0);
            }
        }
    }

    /// Mean |dx| + |dy| of the grey image in each cell of a 4 x 4 grid, with the share of
    /// object (not background) pixels in the cell.
    fn contrast_grid(grey: &[f32], labels: &LabelImage) -> Vec<(f32, f32)> {
        let (w, h) = (labels.width as usize, labels.height as usize);
        let mut out = Vec::new();
        for gy in 0..4 {
            for gx in 0..4 {
                let (mut g, mut objects, mut n) = (0.0, 0usize, 0usize);
                for y in gy * h / 4..((gy + 1) * h / 4).min(h - 1) {
                    for x in gx * w / 4..((gx + 1) * w / 4).min(w - 1) {
                        let i = y * w + x;
                        g += (grey[i + 1] - grey[i]).abs() + (grey[i + w] - grey[i]).abs();
                        objects += usize::from(labels.labels[i] != BACKGROUND as u8);
                        n += 1;
                    }
                }
                out.push((g / n as f32, objects as f32 / n as f32));
            }
        }
        out
    }

    #[test]
    fn frames_have_local_contrast_for_feature_matching() {
        // A proxy for SIFT: every cell of a 4 x 4 grid that shows an object has a mean
        // gradient of at least 3 grey levels a pixel (untextured boxes give well under 1
        // inside a face; the control below, flat colours with the same edges, stays under).
        let scene = VideoScene::new(7);
        for view in walk_views(8, 320, 240) {
            let frame = scene.render(&view);
            let grey: Vec<f32> = frame
                .rgb
                .pixels()
                .map(|p| 0.3 * p[0] as f32 + 0.59 * p[1] as f32 + 0.11 * p[2] as f32)
                .collect();
            let flat: Vec<f32> = frame
                .labels
                .labels
                .iter()
                .map(|&l| l as f32 * 15.0)
                .collect();
            let control = contrast_grid(&flat, &frame.labels);
            for (cell, ((g, objects), (c, _))) in contrast_grid(&grey, &frame.labels)
                .into_iter()
                .zip(control)
                .enumerate()
            {
                if objects > 0.25 {
                    assert!(g >= 3.0, "cell {cell}: mean gradient {g:.2}");
                    assert!(c < g, "cell {cell}: flat control {c:.2} >= {g:.2}");
                }
                // Walls, floor and ceiling are textured too.
                assert!(g >= 1.5, "cell {cell}: mean gradient {g:.2}");
            }
        }
    }
}
