//! Triangulating a folder's features from camera poses already known (another model of the same
//! views, e.g. the overlay frames from the original frames' model): the images of COLMAP's
//! database are given those poses by file stem, and COLMAP's point triangulator fills in points.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use indexmap::IndexMap;

use super::ReconstructError;
use crate::scene::{Camera, CameraId, Image, ImageId, Reconstruction};

/// An image row of COLMAP's database.
#[derive(Debug, Clone, PartialEq)]
pub struct DbImage {
    pub id: u32,
    pub name: String,
    pub camera_id: u32,
}

/// A camera row of COLMAP's database (its size; the intrinsics come from the poses' model).
#[derive(Debug, Clone, PartialEq)]
pub struct DbCamera {
    pub id: u32,
    pub width: u64,
    pub height: u64,
}

/// The images and cameras of the database at `path` (read only).
pub fn read_database(path: &Path) -> Result<(Vec<DbImage>, Vec<DbCamera>), ReconstructError> {
    let bad = |e: rusqlite::Error| ReconstructError::Database {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let db =
        rusqlite::Connection::open_with_flags(path, rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY)
            .map_err(bad)?;
    let images = db
        .prepare("SELECT image_id, name, camera_id FROM images ORDER BY image_id")
        .and_then(|mut q| {
            q.query_map([], |r| {
                Ok(DbImage {
                    id: r.get(0)?,
                    name: r.get(1)?,
                    camera_id: r.get(2)?,
                })
            })?
            .collect::<Result<Vec<_>, _>>()
        })
        .map_err(bad)?;
    let cameras = db
        .prepare("SELECT camera_id, width, height FROM cameras ORDER BY camera_id")
        .and_then(|mut q| {
            q.query_map([], |r| {
                let size = |i: usize| r.get::<_, i64>(i).map(|v| v.max(0) as u64);
                Ok(DbCamera {
                    id: r.get(0)?,
                    width: size(1)?,
                    height: size(2)?,
                })
            })?
            .collect::<Result<Vec<_>, _>>()
        })
        .map_err(bad)?;
    Ok((images, cameras))
}

/// A file name without its extension ("000001.png" and "000001.jpg" are the same view).
fn stem(name: &str) -> &str {
    let file = name.rsplit(['/', '\\']).next().unwrap_or(name);
    match file.rfind('.') {
        Some(dot) if dot > 0 => &file[..dot],
        _ => file,
    }
}

/// The model COLMAP's point triangulator starts from: every database image whose file stem has
/// a pose in `poses` gets that pose under the database's image and camera ids (COLMAP looks
/// records up by id), each database camera the intrinsics of its images' camera in `poses`, no
/// keypoints and no points. Database images without a pose stay out (unregistered).
/// `poses_dir` names the poses' model in errors.
pub fn posed_start(
    poses: &Reconstruction,
    poses_dir: &Path,
    images: &[DbImage],
    cameras: &[DbCamera],
) -> Result<Reconstruction, ReconstructError> {
    let mismatch = |reason: String| ReconstructError::PosesMismatch {
        poses: poses_dir.to_path_buf(),
        reason,
    };
    let by_stem: HashMap<&str, &Image> = poses
        .images
        .values()
        .map(|im| (stem(&im.name), im))
        .collect();
    let size_of: HashMap<u32, &DbCamera> = cameras.iter().map(|c| (c.id, c)).collect();
    let mut start = Reconstruction {
        cameras: IndexMap::new(),
        images: IndexMap::new(),
        points3d: IndexMap::new(),
    };
    for db_image in images {
        let Some(posed) = by_stem.get(stem(&db_image.name)) else {
            continue;
        };
        let camera_id = CameraId(db_image.camera_id);
        if !start.cameras.contains_key(&camera_id) {
            let db_camera = size_of.get(&db_image.camera_id).ok_or_else(|| {
                mismatch(format!(
                    "the database's image {} names camera {}, which it does not hold",
                    db_image.name, db_image.camera_id
                ))
            })?;
            let camera = poses.cameras.get(&posed.camera_id).ok_or_else(|| {
                mismatch(format!(
                    "image {} names camera {}, which the model does not hold",
                    posed.name, posed.camera_id.0
                ))
            })?;
            if (camera.width, camera.height) != (db_camera.width, db_camera.height) {
                return Err(mismatch(format!(
                    "image {} is {}x{} there but {} is {}x{}: the poses must come from views of \
                     the same size",
                    posed.name,
                    camera.width,
                    camera.height,
                    db_image.name,
                    db_camera.width,
                    db_camera.height
                )));
            }
            start.cameras.insert(
                camera_id,
                Camera {
                    id: camera_id,
                    ..camera.clone()
                },
            );
        }
        let id = ImageId(db_image.id);
        start.images.insert(
            id,
            Image {
                id,
                rotation: posed.rotation,
                translation: posed.translation,
                camera_id,
                name: db_image.name.clone(),
                keypoints: Vec::new(),
            },
        );
    }
    if start.images.is_empty() {
        let names: Vec<&str> = images.iter().map(|im| im.name.as_str()).collect();
        return Err(no_shared_names(poses, poses_dir, &names));
    }
    Ok(start)
}

/// The error for poses that share no file stem with the images named `names`.
fn no_shared_names(poses: &Reconstruction, poses_dir: &Path, names: &[&str]) -> ReconstructError {
    ReconstructError::PosesMismatch {
        poses: poses_dir.to_path_buf(),
        reason: format!(
            "none of its {} images shares a file name (without extension) with the {} images \
             to triangulate (e.g. {} there, {} here)",
            poses.images.len(),
            names.len(),
            poses
                .images
                .values()
                .next()
                .map_or("(none)", |im| im.name.as_str()),
            names.first().copied().unwrap_or("(none)"),
        ),
    }
}

/// Check before any COLMAP work that the model in `poses_dir` reads and poses at least one of
/// `images` (matched by file stem).
pub fn check_names(poses_dir: &Path, images: &[PathBuf]) -> Result<(), ReconstructError> {
    let poses = read_poses(poses_dir)?;
    let names: Vec<String> = images
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    let stems: std::collections::HashSet<&str> =
        poses.images.values().map(|im| stem(&im.name)).collect();
    if !names.iter().any(|n| stems.contains(stem(n))) {
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        return Err(no_shared_names(&poses, poses_dir, &names));
    }
    Ok(())
}

/// The model in `poses_dir`, or why it cannot be read.
fn read_poses(poses_dir: &Path) -> Result<Reconstruction, ReconstructError> {
    crate::io::colmap::read_model(poses_dir).map_err(|e| ReconstructError::PosesMismatch {
        poses: poses_dir.to_path_buf(),
        reason: format!("the model cannot be read: {e}"),
    })
}

/// Write the start model for the database `db` and the poses' model in `poses_dir` as a text
/// model in `dir`; how many images it poses.
pub fn write_posed_start(
    db: &Path,
    poses_dir: &Path,
    dir: &Path,
) -> Result<usize, ReconstructError> {
    let poses = read_poses(poses_dir)?;
    let (images, cameras) = read_database(db)?;
    let start = posed_start(&poses, poses_dir, &images, &cameras)?;
    crate::io::colmap::write_model_txt(dir, &start).map_err(|e| ReconstructError::BadModel {
        path: PathBuf::from(dir),
        reason: e.to_string(),
    })?;
    Ok(start.images.len())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scene::CameraModel;
    use glam::{DQuat, DVec3};

    fn poses() -> Reconstruction {
        let camera = Camera {
            id: CameraId(7),
            model: CameraModel::SimpleRadial,
            width: 640,
            height: 480,
            params: vec![500.0, 320.0, 240.0, 0.01],
        };
        let image = |id: u32, name: &str, x: f64| Image {
            id: ImageId(id),
            rotation: DQuat::from_rotation_y(x),
            translation: DVec3::new(x, 0.0, 1.0),
            camera_id: CameraId(7),
            name: name.into(),
            keypoints: Vec::new(),
        };
        Reconstruction {
            cameras: [(CameraId(7), camera)].into_iter().collect(),
            images: [
                (ImageId(1), image(1, "000001.jpg", 0.1)),
                (ImageId(2), image(2, "000002.jpg", 0.2)),
            ]
            .into_iter()
            .collect(),
            points3d: IndexMap::new(),
        }
    }

    fn db_image(id: u32, name: &str) -> DbImage {
        DbImage {
            id,
            name: name.into(),
            camera_id: 3,
        }
    }

    #[test]
    fn database_ids_get_the_poses_of_the_same_file_stems() {
        let images = [
            db_image(5, "000002.png"),
            db_image(9, "000001.png"),
            db_image(2, "000003.png"),
        ];
        let cameras = [DbCamera {
            id: 3,
            width: 640,
            height: 480,
        }];
        let start = posed_start(&poses(), Path::new("m"), &images, &cameras).unwrap();
        assert_eq!(start.images.len(), 2, "000003 has no pose and stays out");
        let five = &start.images[&ImageId(5)];
        assert_eq!(five.name, "000002.png");
        assert_eq!(five.camera_id, CameraId(3));
        assert_eq!(five.translation, DVec3::new(0.2, 0.0, 1.0));
        assert_eq!(five.rotation, DQuat::from_rotation_y(0.2));
        assert_eq!(start.images[&ImageId(9)].translation.x, 0.1);
        let camera = &start.cameras[&CameraId(3)];
        assert_eq!(camera.params, vec![500.0, 320.0, 240.0, 0.01]);
        assert_eq!(camera.id, CameraId(3));
        assert!(start.points3d.is_empty());
    }

    #[test]
    fn views_of_another_size_or_other_names_are_refused() {
        let cameras = [DbCamera {
            id: 3,
            width: 1280,
            height: 960,
        }];
        let err = posed_start(
            &poses(),
            Path::new("m"),
            &[db_image(1, "000001.png")],
            &cameras,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("640x480") && err.contains("1280x960") && err.contains("m:"),
            "{err}"
        );
        let err = posed_start(
            &poses(),
            Path::new("m"),
            &[db_image(1, "frame-a.png")],
            &cameras,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("none of its 2 images") && err.contains("frame-a.png"),
            "{err}"
        );
    }

    #[test]
    fn poses_that_fit_no_image_are_refused_before_colmap_runs() {
        let tmp = tempfile::tempdir().unwrap();
        crate::io::colmap::write_model_txt(tmp.path(), &poses()).unwrap();
        let fits = [PathBuf::from("frames/000002.png")];
        check_names(tmp.path(), &fits).unwrap();
        let err = check_names(tmp.path(), &[PathBuf::from("frames/other.png")])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("other.png") && err.contains("000001.jpg"),
            "{err}"
        );
        let missing = tmp.path().join("nothing");
        let err = check_names(&missing, &fits).unwrap_err().to_string();
        assert!(
            err.contains("nothing") && err.contains("cannot be read"),
            "{err}"
        );
    }

    #[test]
    fn stems_ignore_folders_and_extensions() {
        assert_eq!(stem("a/b/000001.png"), "000001");
        assert_eq!(stem("000001"), "000001");
        assert_eq!(stem(".hidden"), ".hidden");
    }
}
