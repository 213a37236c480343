//! One COLMAP run from images to a finished output folder: features, matching, then mapping
//! (with the exhaustive and global retries of a split walk) or triangulation from known poses,
//! in a hidden work folder moved into place only when the chosen model reads back.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::attempts::{self, Candidate};
use super::checks::ModelChecks;
use super::process::{
    describe_status, parse_bracket_count, parse_registering, parse_triangulating, StageRunner,
};
use super::stability;
use super::{
    check_images, io_err, known_poses, list_models, pycolmap, Backend, ColmapSettings,
    MapperChoice, MappingAttempt, MatcherChoice, ReconstructError, ReconstructOutput, StageTiming,
};
use crate::progress::Progress;

/// What one mapper run left.
struct MapResult {
    models: Vec<PathBuf>,
    gave_up: bool,
    status: std::process::ExitStatus,
    tail: String,
}

/// Run one matching (`name` shows in the progress bar and the timings), with progress from
/// COLMAP's "Matching image [i/n]" (sequential) or "Matching/Processing block [i/n]" lines.
fn match_stage(
    runner: &mut StageRunner<'_>,
    name: &str,
    args: &[String],
) -> Result<StageTiming, ReconstructError> {
    runner.progress.stage(name);
    let t = Instant::now();
    let status = runner.run("matching", args, |line, p| {
        if let Some((i, total)) = parse_bracket_count(line, "Matching image [") {
            p.stage(format!("{name} {i}/{total}"));
            p.set_done(i, total);
        } else if let Some((i, total)) = parse_bracket_count(line, "Matching block [")
            .or_else(|| parse_bracket_count(line, "Processing block ["))
        {
            p.stage(format!("{name} block {i}/{total}"));
            p.set_done(i, total);
        }
    })?;
    runner.check_status("matching", status)?;
    Ok(StageTiming {
        stage: name.into(),
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// Run the mapper into `sparse`; its models (none when it gave up).
fn map_stage(
    runner: &mut StageRunner<'_>,
    mapper_name: &'static str,
    args: &[String],
    sparse: &Path,
    n: usize,
) -> Result<MapResult, ReconstructError> {
    runner.progress.stage(mapper_name);
    runner.tail.clear();
    let mut gave_up = false;
    let status = runner.run("mapping", args, |line, p| {
        if line.contains("No good initial image pair found") {
            gave_up = true;
        }
        if let Some(k) = parse_registering(line) {
            p.stage(format!("{mapper_name}: registered {k} images"));
            p.set_done(k, n);
        }
    })?;
    Ok(MapResult {
        models: list_models(sparse)?,
        gave_up,
        status,
        tail: runner.tail_text(),
    })
}

/// Run COLMAP on `images_dir` and put the result in `out_dir` (replaced only when the run
/// succeeds). Blocks; cancel through `progress` (checked several times a second).
pub fn reconstruct(
    images_dir: &Path,
    out_dir: &Path,
    settings: &ColmapSettings,
    progress: &Progress,
) -> Result<ReconstructOutput, ReconstructError> {
    reconstruct_in(images_dir, out_dir, settings, None, progress)
}

/// [`reconstruct`] with the camera poses (and intrinsics) of the model in `poses_dir`, matched
/// to the images by file stem: features and matching as usual, then COLMAP's point triangulator
/// instead of a mapper. Images without a pose there stay unregistered.
pub fn reconstruct_from_poses(
    images_dir: &Path,
    poses_dir: &Path,
    out_dir: &Path,
    settings: &ColmapSettings,
    progress: &Progress,
) -> Result<ReconstructOutput, ReconstructError> {
    reconstruct_in(images_dir, out_dir, settings, Some(poses_dir), progress)
}

fn reconstruct_in(
    images_dir: &Path,
    out_dir: &Path,
    settings: &ColmapSettings,
    known_poses: Option<&Path>,
    progress: &Progress,
) -> Result<ReconstructOutput, ReconstructError> {
    progress.stage("checking images");
    let images = check_images(images_dir)?;
    let frames: Vec<String> = images
        .iter()
        .filter_map(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .collect();
    // Poses that fit none of the images are refused before minutes of feature extraction.
    if let Some(poses_dir) = known_poses {
        known_poses::check_names(poses_dir, &images)?;
    }
    let images_dir = std::path::absolute(images_dir).map_err(io_err(images_dir))?;
    let out_name = out_dir
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "colmap".into());
    let parent = match out_dir.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(io_err(&parent))?;
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let work = parent.join(format!(
        ".{out_name}.partial-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(work.join("sparse")).map_err(io_err(&work))?;
    let failed_log = parent.join(format!("{out_name}.failed.log"));
    let dest = Destination {
        work: &work,
        out_dir,
    };
    let result = run_in(&images_dir, &frames, dest, settings, known_poses, progress);
    match &result {
        Ok(_) => {
            let _ = std::fs::remove_file(&failed_log);
        }
        Err(e) => {
            // A run refused before COLMAP started has no log worth keeping.
            let refused = matches!(
                e,
                ReconstructError::Cancelled
                    | ReconstructError::ColmapMissing { .. }
                    | ReconstructError::NoGlobalMapper { .. }
                    | ReconstructError::PycolmapMissing { .. }
            );
            if !refused {
                let _ = std::fs::copy(work.join("colmap.log"), &failed_log);
            }
            let _ = std::fs::remove_dir_all(&work);
        }
    }
    result
}

fn run_in(
    images_dir: &Path,
    frames: &[String],
    dest: Destination,
    settings: &ColmapSettings,
    known_poses: Option<&Path>,
    progress: &Progress,
) -> Result<ReconstructOutput, ReconstructError> {
    let work = dest.work;
    let n = frames.len();
    let log_path = work.join("colmap.log");
    let mut log = std::fs::File::create(&log_path).map_err(io_err(&log_path))?;
    let db = work.join("database.db");
    let sparse = work.join("sparse");
    let matcher = settings.effective_matcher(n);
    progress.stage("finding COLMAP");
    let backend = Backend::resolve(settings)?;
    let mapper_used = match known_poses {
        Some(_) => MapperChoice::Incremental,
        None => settings.mapper,
    };
    {
        use std::io::Write;
        let _ = writeln!(log, "backend: {}", backend.describe());
    }
    // Each stage: (program, arguments); the global mapper of a binary without one fails here,
    // before any work.
    let (program, extract, matching, (map_program, mapping)) = match &backend {
        Backend::Binary(b) => (
            b.program(),
            b.extract_args(&db, images_dir, settings),
            b.match_args(&db, matcher, settings),
            // With known poses no mapper runs (the triangulator is the same program).
            b.map_command(&db, images_dir, &sparse, mapper_used)?,
        ),
        Backend::Pycolmap(p) => {
            let script = work.join(pycolmap::DRIVER_NAME);
            std::fs::write(&script, pycolmap::DRIVER_SCRIPT).map_err(io_err(&script))?;
            let program = p.program(&script);
            (
                program.clone(),
                p.extract_args(&db, images_dir, settings),
                p.match_args(&db, matcher, settings),
                (
                    program,
                    p.map_args(&db, images_dir, &sparse, settings.mapper, n),
                ),
            )
        }
    };
    let mut timings = Vec::new();
    let mut runner = StageRunner {
        program,
        progress,
        log: &mut log,
        tail: Vec::new(),
    };

    // 1. features
    progress.stage(format!("feature extraction 0/{n}"));
    let t = Instant::now();
    let status = runner.run("feature extraction", &extract, |line, p| {
        if let Some((i, total)) = parse_bracket_count(line, "Processed file [") {
            p.stage(format!("feature extraction {i}/{total}"));
            p.set_done(i, total);
        }
    })?;
    runner.check_status("feature extraction", status)?;
    timings.push(StageTiming {
        stage: "feature extraction".into(),
        seconds: t.elapsed().as_secs_f64(),
    });

    // 2. matching
    timings.push(match_stage(&mut runner, "matching", &matching)?);

    // 3. known poses: triangulation instead of mapping
    if let Some(poses_dir) = known_poses {
        let t = Instant::now();
        let stage = "triangulation (known poses)";
        progress.stage(stage);
        let start = work.join("known-poses");
        let posed = known_poses::write_posed_start(&db, poses_dir, &start)?;
        let model = sparse.join("0");
        std::fs::create_dir_all(&model).map_err(io_err(&model))?;
        runner.program = map_program;
        let args = match &backend {
            Backend::Binary(b) => b.triangulate_args(&db, images_dir, &start, &model),
            Backend::Pycolmap(p) => p.triangulate_args(&db, images_dir, &start, &model),
        };
        let status = runner.run("triangulation", &args, |line, p| {
            if let Some(k) = parse_triangulating(line) {
                p.stage(format!("{stage}: image {k}/{posed}"));
                p.set_done(k, posed);
            }
        })?;
        runner.check_status("triangulation", status)?;
        timings.push(StageTiming {
            stage: stage.into(),
            seconds: t.elapsed().as_secs_f64(),
        });
        let Some(best) = attempts::pick(std::slice::from_ref(&model), frames)? else {
            return Err(ReconstructError::BadModel {
                path: model,
                reason: "the point triangulator wrote no model".into(),
            });
        };
        if best.points == 0 {
            return Err(ReconstructError::MapperGaveUp {
                dir: images_dir.to_path_buf(),
                images: n,
                max_image_size: settings.max_image_size,
                reason: format!(
                    "the point triangulator found no point seen by two of the {posed} images \
                     posed from {}",
                    poses_dir.display()
                ),
                log_tail: runner.tail_text(),
            });
        }
        if !best.checks.passed() {
            return Err(ReconstructError::NoModelPassed {
                dir: images_dir.to_path_buf(),
                images: n,
                tried: format!(
                    "  - triangulation from the poses of {}: {}, {} points; {}",
                    poses_dir.display(),
                    best.checks.sentence(),
                    best.points,
                    best.checks.verdict()
                ),
                advice: "check the model the poses come from (`tourlabel info`), or \
                         reconstruct the overlay frames on their own (`--overlay-poses own`)"
                    .into(),
            });
        }
        let done = Finished {
            model_dir: model,
            registered_images: best.images,
            points: best.points,
            models: 1,
            matcher,
            attempts: Vec::new(),
            mapper: settings.mapper,
            known_poses: Some(std::path::absolute(poses_dir).map_err(io_err(poses_dir))?),
            strategy: "triangulation from known poses".into(),
            kept_attempt: None,
            checks: best.checks,
            timings,
        };
        drop(runner);
        return finish(dest, n, &backend, settings, done, log, progress);
    }

    // 3. mapping; a walk that splits (or finds no start) is matched exhaustively and mapped again
    let match_program = runner.program.clone();
    runner.program = map_program.clone();
    let mapper_name = settings.mapper.stage_name();
    let t = Instant::now();
    let first = map_stage(&mut runner, mapper_name, &mapping, &sparse, n)?;
    timings.push(StageTiming {
        stage: mapper_name.into(),
        seconds: t.elapsed().as_secs_f64(),
    });
    // A model that passes its checks is mapped again from other starts (stability probes).
    let probe_job = stability::ProbeJob {
        backend: &backend,
        map_program: &map_program,
        db: &db,
        images: images_dir,
        work,
        frames: n,
        probes: settings.stability_probes,
    };
    let stabilise = |runner: &mut StageRunner<'_>,
                     best: &mut Option<Candidate>,
                     mapper: MapperChoice,
                     timings: &mut Vec<StageTiming>|
     -> Result<(), ReconstructError> {
        let Some(b) = best.as_mut().filter(|b| b.checks.passed()) else {
            return Ok(());
        };
        let rec =
            crate::io::colmap::read_model(&b.dir).map_err(|e| ReconstructError::BadModel {
                path: b.dir.clone(),
                reason: e.to_string(),
            })?;
        let t = Instant::now();
        let check = stability::probe_mapping(runner, &probe_job, &rec, mapper)?;
        if t.elapsed().as_secs_f64() > 0.5 {
            timings.push(StageTiming {
                stage: "mapping stability probes".into(),
                seconds: t.elapsed().as_secs_f64(),
            });
        }
        b.checks.set(check);
        Ok(())
    };
    let mut first_best = attempts::pick(&first.models, frames)?;
    stabilise(&mut runner, &mut first_best, settings.mapper, &mut timings)?;
    let mut attempts = vec![attempts::attempt(
        matcher,
        settings.mapper,
        first.models.len(),
        first_best.as_ref(),
    )];
    let mut kept_attempt = 0;
    let mut outcome = (first, first_best);
    // (images of the offered model, whether it passed its checks)
    let offered = |o: &(MapResult, Option<Candidate>)| {
        o.1.as_ref()
            .map_or((0, false), |b| (b.images, b.checks.passed()))
    };
    // A second mapping into `sparse-retry`, kept in `sparse` when its model is better: one that
    // passes its checks over one that fails, then more images, then more points.
    let map_again = |runner: &mut StageRunner<'_>,
                     outcome: &mut (MapResult, Option<Candidate>),
                     record: (&mut Vec<StageTiming>, &mut Vec<MappingAttempt>),
                     attempt: (MatcherChoice, MapperChoice),
                     stage: String|
     -> Result<bool, ReconstructError> {
        let (timings, attempts) = record;
        let retry_sparse = work.join("sparse-retry");
        std::fs::create_dir_all(&retry_sparse).map_err(io_err(&retry_sparse))?;
        let (program, args) = match &backend {
            Backend::Binary(b) => b.map_command(&db, images_dir, &retry_sparse, attempt.1)?,
            Backend::Pycolmap(p) => (
                map_program.clone(),
                p.map_args(&db, images_dir, &retry_sparse, attempt.1, n),
            ),
        };
        runner.program = program;
        let t = Instant::now();
        let name = attempt.1.stage_name();
        let again = map_stage(runner, name, &args, &retry_sparse, n)?;
        timings.push(StageTiming {
            stage,
            seconds: t.elapsed().as_secs_f64(),
        });
        let mut again_best = attempts::pick(&again.models, frames)?;
        stabilise(runner, &mut again_best, attempt.1, timings)?;
        attempts.push(attempts::attempt(
            attempt.0,
            attempt.1,
            again.models.len(),
            again_best.as_ref(),
        ));
        let key = |x: &Option<Candidate>| x.as_ref().map(Candidate::key);
        if key(&again_best) > key(&outcome.1) {
            std::fs::remove_dir_all(&sparse).map_err(io_err(&sparse))?;
            std::fs::rename(&retry_sparse, &sparse).map_err(io_err(&sparse))?;
            let models = list_models(&sparse)?;
            let best = again_best.map(|b| Candidate {
                dir: attempts::moved(&b.dir, &retry_sparse, &sparse),
                ..b
            });
            *outcome = (MapResult { models, ..again }, best);
            Ok(true)
        } else {
            std::fs::remove_dir_all(&retry_sparse).map_err(io_err(&retry_sparse))?;
            Ok(false)
        }
    };
    let mut matched = matcher;
    let (registered, passed) = offered(&outcome);
    let exhaustive_retry = settings.should_retry(n, matcher, registered, passed);
    if exhaustive_retry {
        runner.program = match_program;
        let retry_matching = match &backend {
            Backend::Binary(b) => b.match_args(&db, MatcherChoice::Exhaustive, settings),
            Backend::Pycolmap(p) => p.match_args(&db, MatcherChoice::Exhaustive, settings),
        };
        timings.push(match_stage(
            &mut runner,
            "matching (exhaustive retry)",
            &retry_matching,
        )?);
        matched = MatcherChoice::Exhaustive;
        if map_again(
            &mut runner,
            &mut outcome,
            (&mut timings, &mut attempts),
            (matched, settings.mapper),
            format!("{mapper_name} (retry)"),
        )? {
            kept_attempt = attempts.len() - 1;
        }
    }
    // Still split, or a model that failed its checks: the global mapper, where the backend has
    // one, solves all cameras at once and rarely leaves a weakly linked stretch out (on 75 real
    // frames: 75 of 75 where the incremental mapper kept 51 even after exhaustive matching).
    let (registered, passed) = offered(&outcome);
    if settings.should_try_global(n, settings.mapper, registered, passed)
        && backend.has_global_mapper()
        && map_again(
            &mut runner,
            &mut outcome,
            (&mut timings, &mut attempts),
            (matched, MapperChoice::Global),
            "global mapping (retry)".into(),
        )?
    {
        kept_attempt = attempts.len() - 1;
    }
    let (result, best) = outcome;
    let models = result.models;
    let Some(best) = best else {
        let reason = if result.gave_up {
            "\"No good initial image pair found\": no two images share enough well-spread matches"
                .to_string()
        } else if result.status.success() {
            "it finished without writing a model".to_string()
        } else {
            format!(
                "it stopped with {} without writing a model",
                describe_status(result.status)
            )
        };
        return Err(ReconstructError::MapperGaveUp {
            dir: images_dir.to_path_buf(),
            images: n,
            max_image_size: settings.max_image_size,
            reason,
            log_tail: result.tail,
        });
    };
    if !result.status.success() {
        return Err(ReconstructError::Failed {
            stage: "mapping",
            status: describe_status(result.status),
            log_tail: result.tail,
        });
    }
    // No strategy gave a model that passes: none is used.
    if !best.checks.passed() {
        let exhaustive_tried = matcher == MatcherChoice::Exhaustive || exhaustive_retry;
        return Err(ReconstructError::NoModelPassed {
            dir: images_dir.to_path_buf(),
            images: n,
            tried: attempts::tried_text(&attempts, n),
            advice: attempts::advice(
                exhaustive_tried,
                backend.has_global_mapper(),
                settings.retry_below_share <= 0.0,
            ),
        });
    }
    let kept = attempts.get(kept_attempt);
    let done = Finished {
        model_dir: best.dir,
        registered_images: best.images,
        points: best.points,
        models: models.len(),
        matcher,
        strategy: kept.map(MappingAttempt::strategy).unwrap_or_default(),
        mapper: kept.map_or(settings.mapper, |a| a.mapper),
        kept_attempt: Some(kept_attempt),
        checks: best.checks,
        attempts,
        known_poses: None,
        timings,
    };
    drop(runner);
    finish(dest, n, &backend, settings, done, log, progress)
}

/// What a run's mapping (or triangulation) left, before it is moved into place.
struct Finished {
    model_dir: PathBuf,
    registered_images: u64,
    points: u64,
    models: usize,
    matcher: MatcherChoice,
    attempts: Vec<MappingAttempt>,
    mapper: MapperChoice,
    known_poses: Option<PathBuf>,
    strategy: String,
    kept_attempt: Option<usize>,
    checks: ModelChecks,
    timings: Vec<StageTiming>,
}

/// Check the chosen model reads back, write reconstruct.json and move `work` to `out_dir`.
/// Where a run stages its files (`work`) and the folder they move to when it succeeds.
#[derive(Debug, Clone, Copy)]
struct Destination<'a> {
    work: &'a Path,
    out_dir: &'a Path,
}

fn finish(
    dest: Destination,
    n: usize,
    backend: &Backend,
    settings: &ColmapSettings,
    done: Finished,
    log: std::fs::File,
    progress: &Progress,
) -> Result<ReconstructOutput, ReconstructError> {
    let Destination { work, out_dir } = dest;
    // The model was read whole and checked when it was picked.
    let best_dir = done.model_dir;
    let (registered_images, points) = (done.registered_images, done.points);
    let rel = best_dir
        .strip_prefix(work)
        .map(Path::to_path_buf)
        .unwrap_or_else(|_| best_dir.clone());
    progress.check().map_err(|_| ReconstructError::Cancelled)?;

    let output = ReconstructOutput {
        dir: out_dir.to_path_buf(),
        model_dir: out_dir.join(rel),
        input_images: n,
        registered_images,
        points,
        models: done.models,
        matcher: done.matcher,
        attempts: done.attempts,
        backend: backend.describe(),
        mapper: done.mapper,
        known_poses: done.known_poses,
        strategy: done.strategy,
        kept_attempt: done.kept_attempt,
        checks: Some(done.checks),
        timings: done.timings,
        settings: settings.clone(),
    };
    let summary = work.join("reconstruct.json");
    let text = serde_json::to_string_pretty(&output).map_err(|e| ReconstructError::Io {
        path: summary.clone(),
        source: std::io::Error::other(e),
    })?;
    std::fs::write(&summary, text).map_err(io_err(&summary))?;
    drop(log);
    if out_dir.exists() {
        std::fs::remove_dir_all(out_dir).map_err(io_err(out_dir))?;
    }
    std::fs::rename(work, out_dir).map_err(io_err(out_dir))?;
    progress.stage(format!(
        "done: {registered_images}/{n} images, {points} points ({})",
        output.sentence()
    ));
    progress.set_fraction(1.0);
    Ok(output)
}
