//! COLMAP sparse models: read and write cameras/images/points3D in COLMAP's binary (.bin) and
//! text (.txt) formats (3.8 and 4.x; rigs, frames and project.ini are ignored), keeping record
//! order, and cross-check tracks against keypoints. No geometry here; that lives in `scene`.
//!
//! Binary layout (little-endian), as COLMAP writes it:
//! - cameras.bin: u64 count; per camera u32 id, i32 model id, u64 width, u64 height, f64 params.
//! - images.bin: u64 count; per image u32 id, f64 qw qx qy qz, f64 tx ty tz, u32 camera id,
//!   NUL-terminated name, u64 keypoint count, per keypoint f64 x, f64 y, u64 point3D id
//!   (u64::MAX = none).
//! - points3D.bin: u64 count; per point u64 id, f64 x y z, u8 r g b, f64 error, u64 track
//!   length, per element u32 image id, u32 keypoint index.
//!
//! Text files hold the same records one per line (images: two lines, the second listing the
//! keypoints as `X Y POINT3D_ID` with -1 for none) after `#` comment headers.

use std::collections::HashSet;
use std::fmt::Write as _;
use std::fs;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec2, DVec3};
use indexmap::IndexMap;

use crate::io::atomic::{write_atomic, AtomicWriteError};
use crate::scene::camera::CameraError;
use crate::scene::{
    Camera, CameraId, CameraModel, Image, ImageId, Keypoint, Point3D, Point3DId, Reconstruction,
    TrackElement,
};

/// What went wrong reading or writing a COLMAP model; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ColmapError {
    #[error("cannot read {path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("{path}: truncated at byte {offset} (file has {len} bytes): {record}: {field} needs {needed} bytes")]
    Truncated {
        path: PathBuf,
        offset: usize,
        len: usize,
        record: String,
        field: &'static str,
        needed: usize,
    },
    #[error("{path}: {record}: {count} {what} declared at byte {offset}, more than the {remaining} bytes left can hold (file truncated or count corrupt)")]
    AbsurdCount {
        path: PathBuf,
        record: String,
        what: &'static str,
        count: u64,
        offset: usize,
        remaining: usize,
    },
    #[error("{path}: {record}: unknown camera model id {model_id}")]
    UnknownModelId {
        path: PathBuf,
        record: String,
        model_id: i32,
    },
    #[error("{path}: line {line}: unknown camera model {name:?}")]
    UnknownModelName {
        path: PathBuf,
        line: usize,
        name: String,
    },
    #[error("{path}: {record}: {source}")]
    BadCamera {
        path: PathBuf,
        record: String,
        source: CameraError,
    },
    #[error("{path}: {record}: image name at byte {offset} is not valid UTF-8")]
    NonUtf8Name {
        path: PathBuf,
        record: String,
        offset: usize,
    },
    #[error("{path}: {record}: image name at byte {offset} has no terminating NUL before the end of the file (truncated?)")]
    MissingNul {
        path: PathBuf,
        record: String,
        offset: usize,
    },
    #[error(
        "{path}: {count} unexpected bytes after the last record, at byte {offset} (corrupt count?)"
    )]
    TrailingBytes {
        path: PathBuf,
        offset: usize,
        count: usize,
    },
    #[error("{path}: line {line}: {reason}")]
    Parse {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{path}: line {line}: not UTF-8 text")]
    NonUtf8Text { path: PathBuf, line: usize },
    #[error("{path}: the header says {declared} {what} but the file holds {found} (truncated?)")]
    CountMismatch {
        path: PathBuf,
        what: &'static str,
        declared: u64,
        found: u64,
    },
    #[error("{path}: {record}: duplicate {what} id {id}")]
    DuplicateId {
        path: PathBuf,
        record: String,
        what: &'static str,
        id: u64,
    },
    #[error("{path}: {record}: camera id {camera_id} is not in the model's cameras")]
    UnknownCamera {
        path: PathBuf,
        record: String,
        camera_id: u32,
    },
    #[error("{dir}: no COLMAP model: {reason}")]
    NoModel { dir: PathBuf, reason: String },
    #[error("{path}: not a COLMAP model file (expected a .bin or .txt name)")]
    UnknownFileKind { path: PathBuf },
    #[error("cannot write {path}: {record}: {reason}")]
    Unwritable {
        path: PathBuf,
        record: String,
        reason: String,
    },
    #[error(transparent)]
    Write(#[from] AtomicWriteError),
}

/// The two on-disk encodings of a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelFormat {
    Bin,
    Txt,
}

impl ModelFormat {
    pub fn extension(self) -> &'static str {
        match self {
            ModelFormat::Bin => "bin",
            ModelFormat::Txt => "txt",
        }
    }
}

/// What a checked load found besides the model itself.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelReport {
    /// The encoding the model was read from.
    pub format: ModelFormat,
    /// Track/keypoint inconsistencies (see [`consistency_issues`]); empty for a sound model.
    pub issues: Vec<String>,
}

const CAMERAS: &str = "cameras";
const IMAGES: &str = "images";
const POINTS3D: &str = "points3D";

/// Encoded size of the fixed part of each record, used to reject counts the file cannot hold
/// before allocating for them.
const MIN_CAMERA_BYTES: usize = 4 + 4 + 8 + 8 + 3 * 8;
const MIN_IMAGE_BYTES: usize = 4 + 4 * 8 + 3 * 8 + 4 + 1 + 8;
const KEYPOINT_BYTES: usize = 8 + 8 + 8;
const MIN_POINT_BYTES: usize = 8 + 3 * 8 + 3 + 8 + 8;
const TRACK_ELEMENT_BYTES: usize = 4 + 4;

/// How many detailed messages [`consistency_issues`] lists before summarising the rest.
const MAX_LISTED_ISSUES: usize = 100;

// ---------------------------------------------------------------------------------------------
// Whole models

/// The format of the model in `dir`: binary when all three .bin files are there (preferred),
/// else text when all three .txt files are.
pub fn detect_format(dir: &Path) -> Result<ModelFormat, ColmapError> {
    let complete = |format: ModelFormat| {
        [CAMERAS, IMAGES, POINTS3D]
            .iter()
            .all(|stem| dir.join(format!("{stem}.{}", format.extension())).is_file())
    };
    if complete(ModelFormat::Bin) {
        Ok(ModelFormat::Bin)
    } else if complete(ModelFormat::Txt) {
        Ok(ModelFormat::Txt)
    } else if !dir.is_dir() {
        Err(ColmapError::NoModel {
            dir: dir.to_path_buf(),
            reason: "not a folder".into(),
        })
    } else {
        Err(ColmapError::NoModel {
            dir: dir.to_path_buf(),
            reason: "needs cameras, images and points3D, all .bin or all .txt".into(),
        })
    }
}

/// The model folder a user means by `dir`: `dir` itself when it holds a model, else `dir/sparse`,
/// else the numbered model `dir/sparse/N` (or `dir/N`, for a `sparse` folder) with the most
/// images, as COLMAP's mapper leaves them (`TOUR/colmap/original` -> `.../sparse/0`). Falls
/// back to `dir`, so that reading it gives the usual "no COLMAP model" error.
pub fn find_model_dir(dir: &Path) -> Result<PathBuf, ColmapError> {
    for candidate in [dir.to_path_buf(), dir.join("sparse")] {
        if detect_format(&candidate).is_ok() {
            return Ok(candidate);
        }
    }
    let mut best: Option<(usize, PathBuf)> = None;
    for parent in [dir.join("sparse"), dir.to_path_buf()] {
        let Ok(entries) = std::fs::read_dir(&parent) else {
            continue;
        };
        let mut numbered: Vec<(u64, PathBuf)> = entries
            .flatten()
            .filter_map(|e| {
                let n = e.file_name().to_str()?.parse::<u64>().ok()?;
                Some((n, e.path()))
            })
            .filter(|(_, p)| detect_format(p).is_ok())
            .collect();
        numbered.sort();
        for (_, path) in numbered {
            let images = match detect_format(&path)? {
                ModelFormat::Bin => read_images_file(&path.join(format!("{IMAGES}.bin")))?,
                ModelFormat::Txt => read_images_file(&path.join(format!("{IMAGES}.txt")))?,
            };
            if best.as_ref().is_none_or(|(n, _)| images.len() > *n) {
                best = Some((images.len(), path));
            }
        }
        if best.is_some() {
            break;
        }
    }
    Ok(best.map_or_else(|| dir.to_path_buf(), |(_, p)| p))
}

/// Reads the model in `dir` (binary or text, detected), failing only on unreadable or corrupt
/// files. Track inconsistencies are logged as warnings; use [`read_model_checked`] to get them.
pub fn read_model(dir: &Path) -> Result<Reconstruction, ColmapError> {
    let (model, report) = read_model_checked(dir)?;
    for issue in &report.issues {
        log::warn!("{}: {issue}", dir.display());
    }
    Ok(model)
}

/// Reads the model in `dir` (binary or text, detected) and cross-checks it: the report lists
/// every track element that does not point back at its keypoint, and the reverse.
pub fn read_model_checked(dir: &Path) -> Result<(Reconstruction, ModelReport), ColmapError> {
    let format = detect_format(dir)?;
    let model = read_model_as(dir, format)?;
    let issues = consistency_issues(&model);
    Ok((model, ModelReport { format, issues }))
}

/// Reads the model in `dir` in the given format.
pub fn read_model_as(dir: &Path, format: ModelFormat) -> Result<Reconstruction, ColmapError> {
    let path = |stem: &str| dir.join(format!("{stem}.{}", format.extension()));
    let cameras = read_cameras_file(&path(CAMERAS))?;
    let images_path = path(IMAGES);
    let images = read_images_file(&images_path)?;
    let points3d = read_points3d_file(&path(POINTS3D))?;
    for (index, image) in images.values().enumerate() {
        if !cameras.contains_key(&image.camera_id) {
            return Err(ColmapError::UnknownCamera {
                path: images_path,
                record: format!("image record {index} (id {})", image.id.0),
                camera_id: image.camera_id.0,
            });
        }
    }
    Ok(Reconstruction {
        cameras,
        images,
        points3d,
    })
}

/// Writes the model as cameras.bin, images.bin and points3D.bin in `dir` (created if missing),
/// each file atomically.
pub fn write_model_bin(dir: &Path, model: &Reconstruction) -> Result<(), ColmapError> {
    write_model(dir, model, ModelFormat::Bin)
}

/// Writes the model as cameras.txt, images.txt and points3D.txt in `dir` (created if missing),
/// each file atomically, in COLMAP's text layout with exact (shortest round-trip) floats.
pub fn write_model_txt(dir: &Path, model: &Reconstruction) -> Result<(), ColmapError> {
    write_model(dir, model, ModelFormat::Txt)
}

/// Writes the model in `dir` in the given format.
pub fn write_model(
    dir: &Path,
    model: &Reconstruction,
    format: ModelFormat,
) -> Result<(), ColmapError> {
    fs::create_dir_all(dir).map_err(|source| AtomicWriteError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let path = |stem: &str| dir.join(format!("{stem}.{}", format.extension()));
    let (cams, imgs, pts) = (path(CAMERAS), path(IMAGES), path(POINTS3D));
    check_writable(model, &cams, &imgs, format)?;
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source: io::Error| ColmapError::Write(AtomicWriteError::Io { path, source })
    };
    match format {
        ModelFormat::Bin => {
            write_atomic(&cams, |w| {
                write_cameras_bin(w, &model.cameras).map_err(io_err(&cams))
            })?;
            write_atomic(&imgs, |w| {
                write_images_bin(w, &model.images).map_err(io_err(&imgs))
            })?;
            write_atomic(&pts, |w| {
                write_points3d_bin(w, &model.points3d).map_err(io_err(&pts))
            })?;
        }
        ModelFormat::Txt => {
            write_atomic(&cams, |w| {
                write_cameras_txt(w, &model.cameras).map_err(io_err(&cams))
            })?;
            write_atomic(&imgs, |w| {
                write_images_txt(w, &model.images).map_err(io_err(&imgs))
            })?;
            write_atomic(&pts, |w| {
                write_points3d_txt(w, &model.points3d).map_err(io_err(&pts))
            })?;
        }
    }
    Ok(())
}

/// Refuses, before anything is written, records the format cannot hold: a camera whose
/// parameters do not fit its model, an image name that is empty, has a NUL (bin), a line
/// break or surrounding white space (txt).
fn check_writable(
    model: &Reconstruction,
    cams: &Path,
    imgs: &Path,
    format: ModelFormat,
) -> Result<(), ColmapError> {
    for (index, camera) in model.cameras.values().enumerate() {
        camera.validate().map_err(|e| ColmapError::Unwritable {
            path: cams.to_path_buf(),
            record: format!("camera record {index} (id {})", camera.id.0),
            reason: e.to_string(),
        })?;
    }
    for (index, image) in model.images.values().enumerate() {
        let bad = if image.name.is_empty() {
            Some("the image name is empty")
        } else if image.name.contains('\0') {
            Some("the image name contains a NUL")
        } else if format == ModelFormat::Txt && image.name.contains(['\n', '\r']) {
            Some("the image name contains a line break")
        } else if format == ModelFormat::Txt && image.name.trim() != image.name {
            Some("the image name starts or ends with white space")
        } else {
            None
        };
        if let Some(reason) = bad {
            return Err(ColmapError::Unwritable {
                path: imgs.to_path_buf(),
                record: format!(
                    "image record {index} (id {}, name {:?})",
                    image.id.0, image.name
                ),
                reason: reason.into(),
            });
        }
    }
    Ok(())
}

/// Track/keypoint cross-check. Lists (up to 100 in detail, then one line counting the rest):
/// track elements whose image is missing, whose keypoint index is out of range or whose keypoint
/// points at another (or no) 3D point; keypoints that name a missing 3D point or one whose track
/// does not list them. Empty for a consistent model.
pub fn consistency_issues(model: &Reconstruction) -> Vec<String> {
    let mut issues = Vec::new();
    let mut total = 0usize;
    let mut note = |issues: &mut Vec<String>, message: String| {
        total += 1;
        if issues.len() < MAX_LISTED_ISSUES {
            issues.push(message);
        }
    };
    let mut claimed: HashSet<(ImageId, u32)> = HashSet::new();
    for point in model.points3d.values() {
        for element in &point.track {
            claimed.insert((element.image_id, element.point2d_idx));
            let Some(image) = model.images.get(&element.image_id) else {
                note(
                    &mut issues,
                    format!(
                        "point3D {} lists image {}, which is not in the model",
                        point.id.0, element.image_id.0
                    ),
                );
                continue;
            };
            match image.keypoints.get(element.point2d_idx as usize) {
                None => note(
                    &mut issues,
                    format!(
                        "point3D {} lists keypoint {} of image {}, which has only {} keypoints",
                        point.id.0,
                        element.point2d_idx,
                        image.id.0,
                        image.keypoints.len()
                    ),
                ),
                Some(kp) if kp.point3d_id != Some(point.id) => note(
                    &mut issues,
                    format!(
                        "point3D {} lists keypoint {} of image {}, which points at {}",
                        point.id.0,
                        element.point2d_idx,
                        image.id.0,
                        kp.point3d_id
                            .map_or("no point3D".to_string(), |p| format!("point3D {}", p.0))
                    ),
                ),
                Some(_) => {}
            }
        }
    }
    for image in model.images.values() {
        for (idx, kp) in image.keypoints.iter().enumerate() {
            let Some(pid) = kp.point3d_id else { continue };
            let idx = idx as u32;
            if !model.points3d.contains_key(&pid) {
                note(
                    &mut issues,
                    format!(
                        "image {} keypoint {idx} points at point3D {}, which is not in the model",
                        image.id.0, pid.0
                    ),
                );
            } else if !claimed.contains(&(image.id, idx)) {
                note(&mut issues, format!("image {} keypoint {idx} points at point3D {}, whose track does not list it", image.id.0, pid.0));
            }
        }
    }
    if total > issues.len() {
        let more = total - issues.len();
        issues.push(format!("... and {more} more inconsistencies"));
    }
    issues
}

// ---------------------------------------------------------------------------------------------
// Single files by path

fn read_path(path: &Path) -> Result<Vec<u8>, ColmapError> {
    fs::read(path).map_err(|source| ColmapError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn kind_of(path: &Path) -> Result<ModelFormat, ColmapError> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("bin") => Ok(ModelFormat::Bin),
        Some("txt") => Ok(ModelFormat::Txt),
        _ => Err(ColmapError::UnknownFileKind {
            path: path.to_path_buf(),
        }),
    }
}

/// Reads a cameras.bin or cameras.txt (chosen by the extension).
pub fn read_cameras_file(path: &Path) -> Result<IndexMap<CameraId, Camera>, ColmapError> {
    let format = kind_of(path)?;
    let bytes = read_path(path)?;
    match format {
        ModelFormat::Bin => parse_cameras_bin(&bytes, path),
        ModelFormat::Txt => parse_cameras_txt(&text(bytes, path)?, path),
    }
}

/// Reads an images.bin or images.txt (chosen by the extension).
pub fn read_images_file(path: &Path) -> Result<IndexMap<ImageId, Image>, ColmapError> {
    let format = kind_of(path)?;
    let bytes = read_path(path)?;
    match format {
        ModelFormat::Bin => parse_images_bin(&bytes, path),
        ModelFormat::Txt => parse_images_txt(&text(bytes, path)?, path),
    }
}

/// Reads a points3D.bin or points3D.txt (chosen by the extension).
pub fn read_points3d_file(path: &Path) -> Result<IndexMap<Point3DId, Point3D>, ColmapError> {
    let format = kind_of(path)?;
    let bytes = read_path(path)?;
    match format {
        ModelFormat::Bin => parse_points3d_bin(&bytes, path),
        ModelFormat::Txt => parse_points3d_txt(&text(bytes, path)?, path),
    }
}

// ---------------------------------------------------------------------------------------------
// Readers over any `Read` (`name` is what errors call the source)

fn read_all(mut r: impl Read, name: &Path) -> Result<Vec<u8>, ColmapError> {
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes)
        .map_err(|source| ColmapError::Io {
            path: name.to_path_buf(),
            source,
        })?;
    Ok(bytes)
}

/// Reads cameras.bin content.
pub fn read_cameras_bin(
    r: impl Read,
    name: &Path,
) -> Result<IndexMap<CameraId, Camera>, ColmapError> {
    parse_cameras_bin(&read_all(r, name)?, name)
}

/// Reads images.bin content.
pub fn read_images_bin(r: impl Read, name: &Path) -> Result<IndexMap<ImageId, Image>, ColmapError> {
    parse_images_bin(&read_all(r, name)?, name)
}

/// Reads points3D.bin content.
pub fn read_points3d_bin(
    r: impl Read,
    name: &Path,
) -> Result<IndexMap<Point3DId, Point3D>, ColmapError> {
    parse_points3d_bin(&read_all(r, name)?, name)
}

/// Reads cameras.txt content.
pub fn read_cameras_txt(
    r: impl Read,
    name: &Path,
) -> Result<IndexMap<CameraId, Camera>, ColmapError> {
    parse_cameras_txt(&text(read_all(r, name)?, name)?, name)
}

/// Reads images.txt content.
pub fn read_images_txt(r: impl Read, name: &Path) -> Result<IndexMap<ImageId, Image>, ColmapError> {
    parse_images_txt(&text(read_all(r, name)?, name)?, name)
}

/// Reads points3D.txt content.
pub fn read_points3d_txt(
    r: impl Read,
    name: &Path,
) -> Result<IndexMap<Point3DId, Point3D>, ColmapError> {
    parse_points3d_txt(&text(read_all(r, name)?, name)?, name)
}

// ---------------------------------------------------------------------------------------------
// Binary parsing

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

// ---------------------------------------------------------------------------------------------
// Text parsing

fn text(bytes: Vec<u8>, path: &Path) -> Result<String, ColmapError> {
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

// ---------------------------------------------------------------------------------------------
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
