//! Mapping stability probes: the same matches mapped again from other start frames (the
//! incremental mapper's first image) or seeds (the global mapper). A weakly linked real walk can
//! come out folded from one start and right from another (measured: ScanNet scene0000_00 frames
//! 0-74 at 2 fps, colmap 3.8, 73 of 75 frames from either start, 31-34 cm off from the middle,
//! 4 cm from the end), and the model checks of one model cannot see it.

use std::path::Path;

use super::checks::{stability_check, CheckKind, CheckResult};
use super::known_poses::DbImage;
use super::process::StageRunner;
use super::{io_err, list_models, Backend, MapperChoice, ReconstructError};
use crate::scene::Reconstruction;

/// Walks shorter than this get no probes (a few frames have nothing to fold).
pub const MIN_FRAMES_FOR_PROBES: usize = 10;

/// The probes' start frames: `probes` of the model's registered frames, evenly spread through
/// them in name order (at 1/8, 3/8, 5/8 and 7/8 for four), with their database image ids.
pub fn probe_starts(model: &Reconstruction, db: &[DbImage], probes: usize) -> Vec<(String, u32)> {
    let mut names: Vec<&str> = model.images.values().map(|im| im.name.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    if names.is_empty() || probes == 0 {
        return Vec::new();
    }
    let mut starts: Vec<(String, u32)> = Vec::new();
    for k in 0..probes {
        let at = ((2 * k + 1) * names.len()) / (2 * probes);
        let name = names[at.min(names.len() - 1)];
        if let Some(row) = db.iter().find(|r| r.name == name) {
            if !starts.iter().any(|s| s.1 == row.id) {
                starts.push((name.to_string(), row.id));
            }
        }
    }
    starts
}

/// What a probe run needs: the backend, the mapping's program and files.
pub(super) struct ProbeJob<'a> {
    pub backend: &'a Backend,
    pub map_program: &'a super::process::Program,
    pub db: &'a Path,
    pub images: &'a Path,
    pub work: &'a Path,
    pub frames: usize,
    pub probes: usize,
}

/// Map again from each probe start (or seed, for the global mapper) into `work/sparse-probe`
/// and check `model` against the probes' largest models. Probes that give no model are left out.
pub(super) fn probe_mapping(
    runner: &mut StageRunner<'_>,
    job: &ProbeJob<'_>,
    model: &Reconstruction,
    mapper: MapperChoice,
) -> Result<CheckResult, ReconstructError> {
    let skip = |why: String| CheckResult {
        check: CheckKind::Stability,
        figure: None,
        min: None,
        max: None,
        passed: true,
        detail: why,
    };
    if job.probes == 0 {
        return Ok(skip("no probes asked for (stability_probes = 0)".into()));
    }
    if job.frames < MIN_FRAMES_FOR_PROBES {
        return Ok(skip(format!(
            "{} frames: probes start at {MIN_FRAMES_FOR_PROBES}",
            job.frames
        )));
    }
    let starts: Vec<(String, Vec<String>)> = match (job.backend, mapper) {
        (Backend::Binary(_), MapperChoice::Global) => {
            return Ok(skip(
                "the binary's global mapper takes no seed: not probed".into(),
            ))
        }
        (_, MapperChoice::Global) => (1..=job.probes)
            .map(|seed| {
                (
                    format!("seed {seed}"),
                    vec!["--seed".to_string(), seed.to_string()],
                )
            })
            .collect(),
        (backend, MapperChoice::Incremental) => {
            let (db_images, _) = super::known_poses::read_database(job.db)?;
            let flag = match backend {
                Backend::Binary(_) => "--Mapper.init_image_id1",
                Backend::Pycolmap(_) => "--init-image-id",
            };
            probe_starts(model, &db_images, job.probes)
                .into_iter()
                .map(|(name, id)| (name, vec![flag.to_string(), id.to_string()]))
                .collect()
        }
    };
    let dir = job.work.join("sparse-probe");
    let mut probes = Vec::new();
    for (k, (start, extra)) in starts.iter().enumerate() {
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(io_err(&dir))?;
        }
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        let (program, mut args) = match job.backend {
            Backend::Binary(b) => b.map_command(job.db, job.images, &dir, mapper)?,
            Backend::Pycolmap(p) => (
                job.map_program.clone(),
                p.map_args(job.db, job.images, &dir, mapper, job.frames),
            ),
        };
        args.extend(extra.iter().cloned());
        runner.program = program;
        runner.progress.stage(format!(
            "mapping stability: probe {} of {}",
            k + 1,
            starts.len()
        ));
        runner.tail.clear();
        let status = runner.run("mapping (stability probe)", &args, |_, _| {})?;
        if !status.success() {
            continue;
        }
        let mut largest: Option<Reconstruction> = None;
        for m in list_models(&dir)? {
            if let Ok(rec) = crate::io::colmap::read_model(&m) {
                if largest
                    .as_ref()
                    .is_none_or(|l| rec.images.len() > l.images.len())
                {
                    largest = Some(rec);
                }
            }
        }
        if let Some(rec) = largest {
            probes.push((start.clone(), rec));
        }
    }
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(io_err(&dir))?;
    }
    Ok(stability_check(model, &probes))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{CameraId, Image, ImageId};

    fn model_of(names: &[&str]) -> Reconstruction {
        let mut rec = Reconstruction::default();
        for (i, name) in names.iter().enumerate() {
            let id = ImageId(i as u32 + 1);
            rec.images.insert(
                id,
                Image {
                    id,
                    rotation: glam::DQuat::IDENTITY,
                    translation: glam::DVec3::new(i as f64, 0.0, 0.0),
                    camera_id: CameraId(1),
                    name: name.to_string(),
                    keypoints: Vec::new(),
                },
            );
        }
        rec
    }

    #[test]
    fn probes_start_spread_through_the_registered_frames() {
        let names: Vec<String> = (1..=40).map(|k| format!("{k:06}.jpg")).collect();
        let refs: Vec<&str> = names.iter().map(String::as_str).collect();
        let model = model_of(&refs);
        let db: Vec<DbImage> = names
            .iter()
            .enumerate()
            .map(|(i, n)| DbImage {
                id: 100 + i as u32,
                name: n.clone(),
                camera_id: 1,
            })
            .collect();
        let starts = probe_starts(&model, &db, 4);
        let picked: Vec<&str> = starts.iter().map(|s| s.0.as_str()).collect();
        assert_eq!(
            picked,
            ["000006.jpg", "000016.jpg", "000026.jpg", "000036.jpg"]
        );
        assert_eq!(starts[0].1, 105);
        assert!(probe_starts(&model, &db, 0).is_empty());
        // Frames the database lacks are not probed.
        assert!(probe_starts(&model, &[], 4).is_empty());
    }
}
