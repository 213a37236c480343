//! COLMAP's text model files (cameras.txt, images.txt, points3D.txt): parsing with errors that
//! name the file and line, and writing in COLMAP's layout with exact floats.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use glam::{DQuat, DVec2, DVec3};
use indexmap::IndexMap;

use super::ColmapError;
use crate::scene::{
    Camera, CameraId, CameraModel, Image, ImageId, Keypoint, Point3D, Point3DId, TrackElement,
};

pub(super) fn text(bytes: Vec<u8>, path: &Path) -> Result<String, ColmapError> {
    String::from_utf8(bytes).map_err(|e| {
        let good = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..good].iter().filter(|&&b| b == b'\n').count();
        ColmapError::NonUtf8Text {
            path: path.to_path_buf(),
            line,
        }
    })
}

/// The lines of a text model file, with 1-based numbers, and what its `# Number of ...:`
/// header declared. A file with that header was written by COLMAP or a writer like ours, so it
/// is held to it: the record count must match and the last line must end in a newline (that is
/// how a cut file is told from a short one).
struct TextFile<'a> {
    path: &'a Path,
    lines: Vec<(usize, &'a str)>,
    declared: Option<u64>,
    last_line_terminated: bool,
}

impl<'a> TextFile<'a> {
    fn new(content: &'a str, path: &'a Path, header_key: &str) -> Result<Self, ColmapError> {
        let mut lines = Vec::new();
        let mut declared = None;
        for (i, raw) in content.split_inclusive('\n').enumerate() {
            let line = raw.strip_suffix('\n').unwrap_or(raw);
            let line = line.strip_suffix('\r').unwrap_or(line);
            if let Some(comment) = line.trim_start().strip_prefix('#') {
                if let Some(rest) = comment.trim_start().strip_prefix(header_key) {
                    let number = rest.split(',').next().unwrap_or("").trim();
                    let n = number.parse::<u64>().map_err(|_| ColmapError::Parse {
                        path: path.to_path_buf(),
                        line: i + 1,
                        reason: format!("bad count in header: {number:?}"),
                    })?;
                    declared = Some(n);
                }
            }
            lines.push((i + 1, line));
        }
        let last_line_terminated = content.is_empty() || content.ends_with('\n');
        Ok(Self {
            path,
            lines,
            declared,
            last_line_terminated,
        })
    }

    fn is_skipped(line: &str) -> bool {
        let t = line.trim();
        t.is_empty() || t.starts_with('#')
    }

    fn finish(&self, what: &'static str, found: usize) -> Result<(), ColmapError> {
        if let Some(declared) = self.declared {
            if !self.last_line_terminated {
                return Err(ColmapError::Parse {
                    path: self.path.to_path_buf(),
                    line: self.lines.len(),
                    reason: "the last line has no line end (file truncated?)".into(),
                });
            }
            if declared != found as u64 {
                return Err(ColmapError::CountMismatch {
                    path: self.path.to_path_buf(),
                    what,
                    declared,
                    found: found as u64,
                });
            }
        }
        Ok(())
    }
}

/// White-space separated fields of one line, parsed with errors naming the line and field.
struct Fields<'a> {
    rest: &'a str,
    path: &'a Path,
    line: usize,
}

impl<'a> Fields<'a> {
    fn new(text: &'a str, path: &'a Path, line: usize) -> Self {
        Self {
            rest: text,
            path,
            line,
        }
    }

    fn err(&self, reason: String) -> ColmapError {
        ColmapError::Parse {
            path: self.path.to_path_buf(),
            line: self.line,
            reason,
        }
    }

    /// The next field, if any.
    fn next(&mut self) -> Option<&'a str> {
        let trimmed = self.rest.trim_start();
        if trimmed.is_empty() {
            self.rest = trimmed;
            return None;
        }
        let end = trimmed.find(char::is_whitespace).unwrap_or(trimmed.len());
        let (token, rest) = trimmed.split_at(end);
        self.rest = rest;
        Some(token)
    }

    /// What is left of the line, without surrounding white space.
    fn remainder(&self) -> &'a str {
        self.rest.trim()
    }

    fn token(&mut self, field: &str) -> Result<&'a str, ColmapError> {
        self.next()
            .ok_or_else(|| self.err(format!("missing {field}")))
    }

    fn parse<T: std::str::FromStr>(&mut self, field: &str) -> Result<T, ColmapError> {
        let token = self.token(field)?;
        token
            .parse()
            .map_err(|_| self.err(format!("bad {field}: {token:?}")))
    }
}

/// Parses the text of a cameras.txt.
pub fn parse_cameras_txt(
    content: &str,
    path: &Path,
) -> Result<IndexMap<CameraId, Camera>, ColmapError> {
    let file = TextFile::new(content, path, "Number of cameras:")?;
    let mut cameras = IndexMap::new();
    for &(line, text) in &file.lines {
        if TextFile::is_skipped(text) {
            continue;
        }
        let mut f = Fields::new(text, path, line);
        let id = CameraId(f.parse("CAMERA_ID")?);
        let model_name = f.token("MODEL")?;
        let model = CameraModel::from_name(model_name)
            .or_else(|| model_name.parse().ok().and_then(CameraModel::from_id))
            .ok_or_else(|| ColmapError::UnknownModelName {
                path: path.to_path_buf(),
                line,
                name: model_name.into(),
            })?;
        let width = f.parse("WIDTH")?;
        let height = f.parse("HEIGHT")?;
        let mut params = Vec::with_capacity(model.num_params());
        while let Some(token) = f.next() {
            params.push(
                token
                    .parse::<f64>()
                    .map_err(|_| f.err(format!("bad camera parameter: {token:?}")))?,
            );
        }
        let camera = Camera {
            id,
            model,
            width,
            height,
            params,
        };
        let record = || format!("line {line} (camera id {})", id.0);
        camera.validate().map_err(|source| ColmapError::BadCamera {
            path: path.to_path_buf(),
            record: record(),
            source,
        })?;
        if cameras.insert(id, camera).is_some() {
            return Err(ColmapError::DuplicateId {
                path: path.to_path_buf(),
                record: record(),
                what: "camera",
                id: u64::from(id.0),
            });
        }
    }
    file.finish("cameras", cameras.len())?;
    Ok(cameras)
}

/// Parses the text of an images.txt: per image a pose line and a keypoint line (which may be
/// empty; it is the line right after the pose line, as COLMAP reads it).
pub fn parse_images_txt(
    content: &str,
    path: &Path,
) -> Result<IndexMap<ImageId, Image>, ColmapError> {
    let file = TextFile::new(content, path, "Number of images:")?;
    let mut images = IndexMap::new();
    let mut lines = file.lines.iter();
    while let Some(&(line, text)) = lines.next() {
        if TextFile::is_skipped(text) {
            continue;
        }
        let mut f = Fields::new(text, path, line);
        let id = ImageId(f.parse("IMAGE_ID")?);
        let qw: f64 = f.parse("QW")?;
        let qx: f64 = f.parse("QX")?;
        let qy: f64 = f.parse("QY")?;
        let qz: f64 = f.parse("QZ")?;
        let tx: f64 = f.parse("TX")?;
        let ty: f64 = f.parse("TY")?;
        let tz: f64 = f.parse("TZ")?;
        let camera_id = CameraId(f.parse("CAMERA_ID")?);
        // The name is the rest of the line, so names with spaces survive.
        let name = f.remainder();
        if name.is_empty() {
            return Err(f.err("missing NAME".into()));
        }
        let keypoints = match lines.next() {
            Some(&(kp_line, kp_text)) => parse_keypoints(kp_text, path, kp_line)?,
            None if file.declared.is_some() => {
                return Err(ColmapError::Parse {
                    path: path.to_path_buf(),
                    line,
                    reason: format!("image {} has no POINTS2D line (file truncated?)", id.0),
                })
            }
            None => Vec::new(),
        };
        let image = Image {
            id,
            rotation: DQuat::from_xyzw(qx, qy, qz, qw),
            translation: DVec3::new(tx, ty, tz),
            camera_id,
            name: name.to_string(),
            keypoints,
        };
        if images.insert(id, image).is_some() {
            return Err(ColmapError::DuplicateId {
                path: path.to_path_buf(),
                record: format!("line {line}"),
                what: "image",
                id: u64::from(id.0),
            });
        }
    }
    file.finish("images", images.len())?;
    Ok(images)
}

fn parse_keypoints(text: &str, path: &Path, line: usize) -> Result<Vec<Keypoint>, ColmapError> {
    let mut f = Fields::new(text, path, line);
    let mut keypoints = Vec::new();
    while let Some(x) = f.next() {
        let x: f64 = x
            .parse()
            .map_err(|_| f.err(format!("bad keypoint {} X: {x:?}", keypoints.len())))?;
        let y: f64 = f.parse("keypoint Y")?;
        let pid = f.token("keypoint POINT3D_ID")?;
        let point3d_id = if pid == "-1" {
            None
        } else {
            let id: u64 = pid.parse().map_err(|_| {
                f.err(format!(
                    "bad keypoint {} POINT3D_ID: {pid:?}",
                    keypoints.len()
                ))
            })?;
            (id != u64::MAX).then_some(Point3DId(id))
        };
        keypoints.push(Keypoint {
            xy: DVec2::new(x, y),
            point3d_id,
        });
    }
    Ok(keypoints)
}

/// Parses the text of a points3D.txt.
pub fn parse_points3d_txt(
    content: &str,
    path: &Path,
) -> Result<IndexMap<Point3DId, Point3D>, ColmapError> {
    let file = TextFile::new(content, path, "Number of points:")?;
    let mut points = IndexMap::new();
    for &(line, text) in &file.lines {
        if TextFile::is_skipped(text) {
            continue;
        }
        let mut f = Fields::new(text, path, line);
        let id = Point3DId(f.parse("POINT3D_ID")?);
        let xyz = DVec3::new(f.parse("X")?, f.parse("Y")?, f.parse("Z")?);
        let rgb = [f.parse("R")?, f.parse("G")?, f.parse("B")?];
        let error = f.parse("ERROR")?;
        let mut track = Vec::new();
        while let Some(image) = f.next() {
            let image_id = ImageId(
                image
                    .parse()
                    .map_err(|_| f.err(format!("bad track IMAGE_ID: {image:?}")))?,
            );
            let point2d_idx = f.parse("track POINT2D_IDX")?;
            track.push(TrackElement {
                image_id,
                point2d_idx,
            });
        }
        let point = Point3D {
            id,
            xyz,
            rgb,
            error,
            track,
        };
        if points.insert(id, point).is_some() {
            return Err(ColmapError::DuplicateId {
                path: path.to_path_buf(),
                record: format!("line {line}"),
                what: "point3D",
                id: id.0,
            });
        }
    }
    file.finish("points", points.len())?;
    Ok(points)
}

/// Writes cameras.txt content in COLMAP's layout. Floats are written in Rust's shortest
/// round-trip form, so reading them back gives the same bits.
pub fn write_cameras_txt(
    mut w: impl Write,
    cameras: &IndexMap<CameraId, Camera>,
) -> io::Result<()> {
    writeln!(w, "# Camera list with one line of data per camera:")?;
    writeln!(w, "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]")?;
    writeln!(w, "# Number of cameras: {}", cameras.len())?;
    let mut line = String::new();
    for cam in cameras.values() {
        line.clear();
        let _ = write!(
            line,
            "{} {} {} {}",
            cam.id.0,
            cam.model.name(),
            cam.width,
            cam.height
        );
        for p in &cam.params {
            let _ = write!(line, " {p}");
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Writes images.txt content in COLMAP's layout (two lines per image; -1 = no 3D point).
pub fn write_images_txt(mut w: impl Write, images: &IndexMap<ImageId, Image>) -> io::Result<()> {
    let observations: usize = images
        .values()
        .map(|im| {
            im.keypoints
                .iter()
                .filter(|k| k.point3d_id.is_some())
                .count()
        })
        .sum();
    let mean = if images.is_empty() {
        0.0
    } else {
        observations as f64 / images.len() as f64
    };
    writeln!(w, "# Image list with two lines of data per image:")?;
    writeln!(
        w,
        "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME"
    )?;
    writeln!(w, "#   POINTS2D[] as (X, Y, POINT3D_ID)")?;
    writeln!(
        w,
        "# Number of images: {}, mean observations per image: {mean}",
        images.len()
    )?;
    let mut line = String::new();
    for im in images.values() {
        line.clear();
        let (q, t) = (im.rotation, im.translation);
        let _ = writeln!(
            line,
            "{} {} {} {} {} {} {} {} {} {}",
            im.id.0, q.w, q.x, q.y, q.z, t.x, t.y, t.z, im.camera_id.0, im.name
        );
        for (i, kp) in im.keypoints.iter().enumerate() {
            if i > 0 {
                line.push(' ');
            }
            let _ = match kp.point3d_id {
                Some(p) => write!(line, "{} {} {}", kp.xy.x, kp.xy.y, p.0),
                None => write!(line, "{} {} -1", kp.xy.x, kp.xy.y),
            };
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Writes points3D.txt content in COLMAP's layout.
pub fn write_points3d_txt(
    mut w: impl Write,
    points: &IndexMap<Point3DId, Point3D>,
) -> io::Result<()> {
    let observations: usize = points.values().map(|p| p.track.len()).sum();
    let mean = if points.is_empty() {
        0.0
    } else {
        observations as f64 / points.len() as f64
    };
    writeln!(w, "# 3D point list with one line of data per point:")?;
    writeln!(
        w,
        "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)"
    )?;
    writeln!(
        w,
        "# Number of points: {}, mean track length: {mean}",
        points.len()
    )?;
    let mut line = String::new();
    for p in points.values() {
        line.clear();
        let _ = write!(
            line,
            "{} {} {} {} {} {} {} {}",
            p.id.0, p.xyz.x, p.xyz.y, p.xyz.z, p.rgb[0], p.rgb[1], p.rgb[2], p.error
        );
        for e in &p.track {
            let _ = write!(line, " {} {}", e.image_id.0, e.point2d_idx);
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    Ok(())
}
