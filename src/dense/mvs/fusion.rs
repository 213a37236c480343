//! Fusion of depth+normal maps into one cloud, as COLMAP's StereoFusion: each unconsumed pixel
//! of a reference map gathers the pixels of its neighbour views that agree (depth, reprojection,
//! normal); a point needs `min_views` views and consumes the pixels it was made of.

use std::collections::HashMap;
use std::path::Path;

use glam::Vec3;
use rayon::prelude::*;

use super::undistort::{self, PinholeImage};
use super::{select, DepthNormalMap, MvsCloud, MvsError, MvsOptions};
use crate::progress::Progress;
use crate::scene::{ImageId, Reconstruction};

/// A map checked against the model, with its pose.
struct Fusable<'a> {
    map: &'a DepthNormalMap,
    img: PinholeImage,
}

impl Fusable<'_> {
    fn ray(&self, x: usize, y: usize) -> Vec3 {
        let m = self.map;
        Vec3::new(
            (x as f32 + 0.5 - m.cx) / m.fx,
            (y as f32 + 0.5 - m.cy) / m.fy,
            1.0,
        )
    }
    fn project(&self, p_cam: Vec3) -> Option<(f32, f32)> {
        if p_cam.z <= 1e-6 {
            return None;
        }
        let m = self.map;
        Some((
            m.fx * p_cam.x / p_cam.z + m.cx,
            m.fy * p_cam.y / p_cam.z + m.cy,
        ))
    }
}

fn check_map(model: &Reconstruction, map: &DepthNormalMap) -> Result<(), MvsError> {
    let bad = |reason: String| {
        Err(MvsError::BadMap {
            id: map.image_id.0,
            reason,
        })
    };
    if !model.images.contains_key(&map.image_id) {
        return bad("the model has no image with this id".into());
    }
    let n = map.width as usize * map.height as usize;
    if n == 0 || map.depth.len() != n || map.normal.len() != n {
        return bad(format!(
            "{}x{} px but {} depths and {} normals",
            map.width,
            map.height,
            map.depth.len(),
            map.normal.len()
        ));
    }
    if !(map.fx > 0.0 && map.fy > 0.0 && map.cx.is_finite() && map.cy.is_finite()) {
        return bad(format!(
            "intrinsics fx {} fy {} cx {} cy {} do not make a camera",
            map.fx, map.fy, map.cx, map.cy
        ));
    }
    Ok(())
}

pub(crate) fn fuse(
    model: &Reconstruction,
    maps: &[DepthNormalMap],
    image_dir: &Path,
    options: &MvsOptions,
    progress: &Progress,
) -> Result<MvsCloud, MvsError> {
    for map in maps {
        check_map(model, map)?;
    }
    progress.stage("multi-view stereo: reading colours for fusion");
    let views = maps
        .par_iter()
        .map(|map| {
            progress.check()?;
            let image = model.images.get(&map.image_id).ok_or(MvsError::BadMap {
                id: map.image_id.0,
                reason: "the model has no image with this id".into(),
            })?;
            let img = undistort::load(model, image, image_dir, map.width.max(map.height), true)?;
            if (img.width, img.height) != (map.width, map.height) {
                return Err(MvsError::BadMap {
                    id: map.image_id.0,
                    reason: format!(
                        "{}x{} px, but image {} at that long side is {}x{}",
                        map.width, map.height, image.name, img.width, img.height
                    ),
                });
            }
            Ok(Fusable { map, img })
        })
        .collect::<Result<Vec<_>, MvsError>>()?;
    let index: HashMap<ImageId, usize> = views
        .iter()
        .enumerate()
        .map(|(i, v)| (v.map.image_id, i))
        .collect();
    // Fusion looks at twice as many neighbours as stereo used, best first.
    let wide = MvsOptions {
        source_views: options.source_views * 2,
        ..options.clone()
    };
    let neighbours: Vec<Vec<usize>> = views
        .iter()
        .map(|v| {
            model.images.get(&v.map.image_id).map_or(Vec::new(), |im| {
                select::plan(model, im, &wide)
                    .source_ids
                    .iter()
                    .filter_map(|id| index.get(id).copied())
                    .collect()
            })
        })
        .collect();

    progress.stage("multi-view stereo: fusion");
    let cos_max = options.max_normal_angle.to_radians().cos();
    let max_err2 = options.max_reprojection_error * options.max_reprojection_error;
    let mut consumed: Vec<Vec<bool>> = views
        .iter()
        .map(|v| vec![false; v.map.depth.len()])
        .collect();
    let mut cloud = MvsCloud::default();
    let mut members: Vec<(usize, usize, Vec3)> = Vec::new();
    for (r, view) in views.iter().enumerate() {
        progress.check()?;
        progress.set_done(r, views.len());
        let (w, h) = (view.map.width as usize, view.map.height as usize);
        let pose = view.img.pose;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let d = view.map.depth[i];
                if d <= 0.0 || consumed[r][i] {
                    continue;
                }
                consumed[r][i] = true;
                let xw = pose.to_world(view.ray(x, y) * d);
                let nw = pose.r.transpose() * Vec3::from_array(view.map.normal[i]);
                let (pu, pv) = (x as f32 + 0.5, y as f32 + 0.5);
                members.clear();
                members.push((r, i, xw));
                for &j in &neighbours[r] {
                    let other = &views[j];
                    let Some((u, v)) = other.project(other.img.pose.to_cam(xw)) else {
                        continue;
                    };
                    let (ow, oh) = (other.map.width as usize, other.map.height as usize);
                    if !(u >= 0.0 && v >= 0.0 && u < ow as f32 && v < oh as f32) {
                        continue;
                    }
                    let (ox, oy) = (u as usize, v as usize);
                    let k = oy * ow + ox;
                    let dj = other.map.depth[k];
                    if dj <= 0.0 || consumed[j][k] {
                        continue;
                    }
                    let zj = other.img.pose.to_cam(xw).z;
                    if (dj - zj).abs() > options.max_relative_depth_diff * zj {
                        continue;
                    }
                    let yw = other.img.pose.to_world(other.ray(ox, oy) * dj);
                    let Some((ru, rv)) = view.project(pose.to_cam(yw)) else {
                        continue;
                    };
                    if (ru - pu).powi(2) + (rv - pv).powi(2) > max_err2 {
                        continue;
                    }
                    let nj = other.img.pose.r.transpose() * Vec3::from_array(other.map.normal[k]);
                    if nj.dot(nw) < cos_max {
                        continue;
                    }
                    members.push((j, k, yw));
                }
                if members.len() < options.min_views {
                    continue;
                }
                let mut p = Vec3::ZERO;
                let mut n = Vec3::ZERO;
                let mut c = [0.0f32; 3];
                let mut ids = Vec::with_capacity(members.len());
                for &(j, k, yw) in &members {
                    consumed[j][k] = true;
                    p += yw;
                    n += views[j].img.pose.r.transpose() * Vec3::from_array(views[j].map.normal[k]);
                    let rgb = views[j].img.rgb.get(k).copied().unwrap_or([0; 3]);
                    for (ck, v) in c.iter_mut().zip(rgb) {
                        *ck += v as f32;
                    }
                    ids.push(views[j].map.image_id);
                }
                let m = members.len() as f32;
                cloud.positions.push((p / m).to_array());
                cloud.normals.push(n.normalize_or_zero().to_array());
                cloud
                    .colors
                    .push(c.map(|v| (v / m).round().clamp(0.0, 255.0) as u8));
                cloud.views.push(ids);
            }
        }
    }
    progress.set_done(views.len(), views.len());
    Ok(cloud)
}
