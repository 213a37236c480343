//! COLMAP's binary model files (cameras.bin, images.bin, points3D.bin): parsing whole files
//! with every short read a `Truncated` error naming the record, and writing them.

use std::io::{self, Write};
use std::path::Path;

use glam::{DQuat, DVec2, DVec3};
use indexmap::IndexMap;

use super::{
    ColmapError, KEYPOINT_BYTES, MIN_CAMERA_BYTES, MIN_IMAGE_BYTES, MIN_POINT_BYTES,
    TRACK_ELEMENT_BYTES,
};
use crate::scene::{
    Camera, CameraId, CameraModel, Image, ImageId, Keypoint, Point3D, Point3DId, TrackElement,
};

/// A cursor over a whole binary file that turns every short read into a `Truncated` error
/// naming the record being read.
struct BinCursor<'a> {
    data: &'a [u8],
    pos: usize,
    path: &'a Path,
    kind: &'static str,
    index: u64,
    id: Option<u64>,
}

impl<'a> BinCursor<'a> {
    fn new(data: &'a [u8], path: &'a Path, kind: &'static str) -> Self {
        Self {
            data,
            pos: 0,
            path,
            kind,
            index: 0,
            id: None,
        }
    }

    fn record(&self) -> String {
        match self.id {
            _ if self.kind.is_empty() => "header".to_string(),
            Some(id) => format!("{} record {} (id {id})", self.kind, self.index),
            None => format!("{} record {}", self.kind, self.index),
        }
    }

    fn start_record(&mut self, index: u64) {
        self.index = index;
        self.id = None;
    }

    fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8], ColmapError> {
        match self.data.get(self.pos..self.pos.saturating_add(n)) {
            Some(bytes) => {
                self.pos += n;
                Ok(bytes)
            }
            None => Err(ColmapError::Truncated {
                path: self.path.to_path_buf(),
                offset: self.pos,
                len: self.data.len(),
                record: self.record(),
                field,
                needed: n,
            }),
        }
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], ColmapError> {
        let bytes = self.take(N, field)?;
        let mut out = [0u8; N];
        out.copy_from_slice(bytes);
        Ok(out)
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, ColmapError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    fn i32(&mut self, field: &'static str) -> Result<i32, ColmapError> {
        Ok(i32::from_le_bytes(self.array(field)?))
    }

    fn u64(&mut self, field: &'static str) -> Result<u64, ColmapError> {
        Ok(u64::from_le_bytes(self.array(field)?))
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, ColmapError> {
        Ok(f64::from_le_bytes(self.array(field)?))
    }

    /// Reads a count and checks that `count * min_bytes` fits in what is left of the file.
    fn count(
        &mut self,
        field: &'static str,
        what: &'static str,
        min_bytes: usize,
    ) -> Result<usize, ColmapError> {
        let offset = self.pos;
        let count = self.u64(field)?;
        let remaining = self.remaining();
        let fits = usize::try_from(count)
            .ok()
            .and_then(|n| n.checked_mul(min_bytes))
            .is_some_and(|bytes| bytes <= remaining);
        if !fits {
            return Err(ColmapError::AbsurdCount {
                path: self.path.to_path_buf(),
                record: self.record(),
                what,
                count,
                offset,
                remaining,
            });
        }
        Ok(count as usize)
    }

    fn finish(&self) -> Result<(), ColmapError> {
        if self.remaining() > 0 {
            return Err(ColmapError::TrailingBytes {
                path: self.path.to_path_buf(),
                offset: self.pos,
                count: self.remaining(),
            });
        }
        Ok(())
    }

    fn duplicate(&self, what: &'static str, id: u64) -> ColmapError {
        ColmapError::DuplicateId {
            path: self.path.to_path_buf(),
            record: self.record(),
            what,
            id,
        }
    }
}

/// Parses the bytes of a cameras.bin.
pub fn parse_cameras_bin(
    data: &[u8],
    path: &Path,
) -> Result<IndexMap<CameraId, Camera>, ColmapError> {
    let mut c = BinCursor::new(data, path, "");
    let n = c.count("camera count", "cameras", MIN_CAMERA_BYTES)?;
    c.kind = "camera";
    let mut cameras = IndexMap::with_capacity(n);
    for index in 0..n as u64 {
        c.start_record(index);
        let id = c.u32("camera id")?;
        c.id = Some(u64::from(id));
        let model_id = c.i32("model id")?;
        let model = CameraModel::from_id(model_id).ok_or_else(|| ColmapError::UnknownModelId {
            path: path.to_path_buf(),
            record: c.record(),
            model_id,
        })?;
        let width = c.u64("width")?;
        let height = c.u64("height")?;
        let mut params = Vec::with_capacity(model.num_params());
        for _ in 0..model.num_params() {
            params.push(c.f64("camera parameter")?);
        }
        let camera = Camera {
            id: CameraId(id),
            model,
            width,
            height,
            params,
        };
        if cameras.insert(camera.id, camera).is_some() {
            return Err(c.duplicate("camera", u64::from(id)));
        }
    }
    c.finish()?;
    Ok(cameras)
}

/// Parses the bytes of an images.bin.
pub fn parse_images_bin(data: &[u8], path: &Path) -> Result<IndexMap<ImageId, Image>, ColmapError> {
    let mut c = BinCursor::new(data, path, "");
    let n = c.count("image count", "images", MIN_IMAGE_BYTES)?;
    c.kind = "image";
    let mut images = IndexMap::with_capacity(n);
    for index in 0..n as u64 {
        c.start_record(index);
        let id = c.u32("image id")?;
        c.id = Some(u64::from(id));
        let q = c.take(32, "rotation quaternion")?;
        let f = |i: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&q[i * 8..i * 8 + 8]);
            f64::from_le_bytes(b)
        };
        // COLMAP order w, x, y, z; DQuat is x, y, z, w.
        let rotation = DQuat::from_xyzw(f(1), f(2), f(3), f(0));
        let translation = DVec3::new(
            c.f64("translation x")?,
            c.f64("translation y")?,
            c.f64("translation z")?,
        );
        let camera_id = CameraId(c.u32("camera id")?);
        let name_start = c.pos;
        let Some(len) = data[name_start..].iter().position(|&b| b == 0) else {
            return Err(ColmapError::MissingNul {
                path: path.to_path_buf(),
                record: c.record(),
                offset: name_start,
            });
        };
        let name = std::str::from_utf8(&data[name_start..name_start + len])
            .map_err(|_| ColmapError::NonUtf8Name {
                path: path.to_path_buf(),
                record: c.record(),
                offset: name_start,
            })?
            .to_string();
        c.pos = name_start + len + 1;
        let num_points = c.count("keypoint count", "keypoints", KEYPOINT_BYTES)?;
        let raw = c.take(num_points * KEYPOINT_BYTES, "keypoints")?;
        let keypoints = raw
            .chunks_exact(KEYPOINT_BYTES)
            .map(|kp| {
                let (x, rest) = kp.split_at(8);
                let (y, pid) = rest.split_at(8);
                let le = |b: &[u8]| {
                    let mut a = [0u8; 8];
                    a.copy_from_slice(b);
                    a
                };
                let pid = u64::from_le_bytes(le(pid));
                Keypoint {
                    xy: DVec2::new(f64::from_le_bytes(le(x)), f64::from_le_bytes(le(y))),
                    point3d_id: (pid != u64::MAX).then_some(Point3DId(pid)),
                }
            })
            .collect();
        let image = Image {
            id: ImageId(id),
            rotation,
            translation,
            camera_id,
            name,
            keypoints,
        };
        if images.insert(image.id, image).is_some() {
            return Err(c.duplicate("image", u64::from(id)));
        }
    }
    c.finish()?;
    Ok(images)
}

/// Parses the bytes of a points3D.bin.
pub fn parse_points3d_bin(
    data: &[u8],
    path: &Path,
) -> Result<IndexMap<Point3DId, Point3D>, ColmapError> {
    let mut c = BinCursor::new(data, path, "");
    let n = c.count("point count", "points", MIN_POINT_BYTES)?;
    c.kind = "point3D";
    let mut points = IndexMap::with_capacity(n);
    for index in 0..n as u64 {
        c.start_record(index);
        let fixed = c.take(MIN_POINT_BYTES, "point fields")?;
        let le8 = |at: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&fixed[at..at + 8]);
            a
        };
        let id = u64::from_le_bytes(le8(0));
        c.id = Some(id);
        let xyz = DVec3::new(
            f64::from_le_bytes(le8(8)),
            f64::from_le_bytes(le8(16)),
            f64::from_le_bytes(le8(24)),
        );
        let rgb = [fixed[32], fixed[33], fixed[34]];
        let error = f64::from_le_bytes(le8(35));
        let track_len = u64::from_le_bytes(le8(43));
        let fits = usize::try_from(track_len)
            .ok()
            .and_then(|t| t.checked_mul(TRACK_ELEMENT_BYTES))
            .filter(|&bytes| bytes <= c.remaining());
        let Some(track_bytes) = fits else {
            return Err(ColmapError::AbsurdCount {
                path: path.to_path_buf(),
                record: c.record(),
                what: "track elements",
                count: track_len,
                offset: c.pos - 8,
                remaining: c.remaining(),
            });
        };
        let raw = c.take(track_bytes, "track")?;
        let track = raw
            .chunks_exact(TRACK_ELEMENT_BYTES)
            .map(|e| TrackElement {
                image_id: ImageId(u32::from_le_bytes([e[0], e[1], e[2], e[3]])),
                point2d_idx: u32::from_le_bytes([e[4], e[5], e[6], e[7]]),
            })
            .collect();
        let point = Point3D {
            id: Point3DId(id),
            xyz,
            rgb,
            error,
            track,
        };
        if points.insert(point.id, point).is_some() {
            return Err(c.duplicate("point3D", id));
        }
    }
    c.finish()?;
    Ok(points)
}

// Writers over any `Write` (not atomic by themselves; `write_model_*` are)

/// Writes cameras.bin content. The caller makes sure the parameters fit the models
/// ([`Camera::validate`]); `write_model_*` do.
pub fn write_cameras_bin(
    mut w: impl Write,
    cameras: &IndexMap<CameraId, Camera>,
) -> io::Result<()> {
    w.write_all(&(cameras.len() as u64).to_le_bytes())?;
    for cam in cameras.values() {
        w.write_all(&cam.id.0.to_le_bytes())?;
        w.write_all(&cam.model.id().to_le_bytes())?;
        w.write_all(&cam.width.to_le_bytes())?;
        w.write_all(&cam.height.to_le_bytes())?;
        for p in &cam.params {
            w.write_all(&p.to_le_bytes())?;
        }
    }
    Ok(())
}

/// Writes images.bin content.
pub fn write_images_bin(mut w: impl Write, images: &IndexMap<ImageId, Image>) -> io::Result<()> {
    w.write_all(&(images.len() as u64).to_le_bytes())?;
    let mut buf = Vec::new();
    for im in images.values() {
        buf.clear();
        buf.extend_from_slice(&im.id.0.to_le_bytes());
        let q = im.rotation;
        for v in [
            q.w,
            q.x,
            q.y,
            q.z,
            im.translation.x,
            im.translation.y,
            im.translation.z,
        ] {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        buf.extend_from_slice(&im.camera_id.0.to_le_bytes());
        buf.extend_from_slice(im.name.as_bytes());
        buf.push(0);
        buf.extend_from_slice(&(im.keypoints.len() as u64).to_le_bytes());
        for kp in &im.keypoints {
            buf.extend_from_slice(&kp.xy.x.to_le_bytes());
            buf.extend_from_slice(&kp.xy.y.to_le_bytes());
            buf.extend_from_slice(&kp.point3d_id.map_or(u64::MAX, |p| p.0).to_le_bytes());
        }
        w.write_all(&buf)?;
    }
    Ok(())
}

/// Writes points3D.bin content.
pub fn write_points3d_bin(
    mut w: impl Write,
    points: &IndexMap<Point3DId, Point3D>,
) -> io::Result<()> {
    w.write_all(&(points.len() as u64).to_le_bytes())?;
    let mut buf = Vec::with_capacity(1 << 16);
    for p in points.values() {
        buf.extend_from_slice(&p.id.0.to_le_bytes());
        for v in [p.xyz.x, p.xyz.y, p.xyz.z] {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        buf.extend_from_slice(&p.rgb);
        buf.extend_from_slice(&p.error.to_le_bytes());
        buf.extend_from_slice(&(p.track.len() as u64).to_le_bytes());
        for e in &p.track {
            buf.extend_from_slice(&e.image_id.0.to_le_bytes());
            buf.extend_from_slice(&e.point2d_idx.to_le_bytes());
        }
        if buf.len() >= 1 << 16 {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}
