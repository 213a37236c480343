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

mod binary;
mod text;

pub use binary::{
    parse_cameras_bin, parse_images_bin, parse_points3d_bin, write_cameras_bin, write_images_bin,
    write_points3d_bin,
};
use text::text;
pub use text::{
    parse_cameras_txt, parse_images_txt, parse_points3d_txt, write_cameras_txt, write_images_txt,
    write_points3d_txt,
};

use std::collections::HashSet;
use std::fs;
use std::io::{self, Read};
use std::path::{Path, PathBuf};

use indexmap::IndexMap;

use crate::io::atomic::{write_atomic, AtomicWriteError};
use crate::scene::CameraError;
use crate::scene::{Camera, CameraId, Image, ImageId, Point3D, Point3DId, Reconstruction};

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
                ModelFormat::Bin => read_images_path(&path.join(format!("{IMAGES}.bin")))?,
                ModelFormat::Txt => read_images_path(&path.join(format!("{IMAGES}.txt")))?,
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
    let cameras = read_cameras_path(&path(CAMERAS))?;
    let images_path = path(IMAGES);
    let images = read_images_path(&images_path)?;
    let points3d = read_points3d_path(&path(POINTS3D))?;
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
pub fn read_cameras_path(path: &Path) -> Result<IndexMap<CameraId, Camera>, ColmapError> {
    let format = kind_of(path)?;
    let bytes = read_path(path)?;
    match format {
        ModelFormat::Bin => parse_cameras_bin(&bytes, path),
        ModelFormat::Txt => parse_cameras_txt(&text(bytes, path)?, path),
    }
}

/// Reads an images.bin or images.txt (chosen by the extension).
pub fn read_images_path(path: &Path) -> Result<IndexMap<ImageId, Image>, ColmapError> {
    let format = kind_of(path)?;
    let bytes = read_path(path)?;
    match format {
        ModelFormat::Bin => parse_images_bin(&bytes, path),
        ModelFormat::Txt => parse_images_txt(&text(bytes, path)?, path),
    }
}

/// Reads a points3D.bin or points3D.txt (chosen by the extension).
pub fn read_points3d_path(path: &Path) -> Result<IndexMap<Point3DId, Point3D>, ColmapError> {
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
///
/// # Examples
///
/// ```
/// use std::path::Path;
/// use tourlabel::io::colmap::{read_cameras_bin, read_cameras_txt, write_cameras_bin};
/// use tourlabel::scene::{CameraId, CameraModel};
///
/// let text = "# Camera list with one line of data per camera:\n\
///             1 PINHOLE 640 480 500 500 320 240\n";
/// let cameras = read_cameras_txt(text.as_bytes(), Path::new("cameras.txt"))?;
/// let camera = &cameras[&CameraId(1)];
/// assert_eq!(camera.model, CameraModel::Pinhole);
/// assert_eq!((camera.width, camera.height), (640, 480));
///
/// // The binary encoding round-trips through any `Write` and `Read`.
/// let mut bin = Vec::new();
/// write_cameras_bin(&mut bin, &cameras)?;
/// assert_eq!(read_cameras_bin(&bin[..], Path::new("cameras.bin"))?, cameras);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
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
