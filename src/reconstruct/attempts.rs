//! Which of a mapping's models is kept, judged by the model checks, and how the attempts read
//! in messages and summaries. No COLMAP runs here (that is `run`).

use std::path::{Path, PathBuf};

use super::checks::{check_model, registered_sentence, registered_warning, ModelChecks};
use super::{
    model_counts, MapperChoice, MappingAttempt, MatcherChoice, ReconstructError, ReconstructOutput,
};

/// The model a mapping offers: the largest that passed its checks, else the largest.
#[derive(Debug, Clone)]
pub(super) struct Candidate {
    pub dir: PathBuf,
    pub images: u64,
    pub points: u64,
    pub checks: ModelChecks,
}

impl Candidate {
    /// Order of preference: passing first, then more images, then more points.
    pub fn key(&self) -> (bool, u64, u64) {
        (self.checks.passed(), self.images, self.points)
    }
}

/// The candidate among `models` (folders of one mapping) for the input `frames` (file names):
/// every model is read whole (headers alone may look fine) and checked with the others as its
/// sub-models; the largest that passes wins, else the largest. `None` for no models.
pub(super) fn pick(
    models: &[PathBuf],
    frames: &[String],
) -> Result<Option<Candidate>, ReconstructError> {
    let mut read = Vec::with_capacity(models.len());
    for dir in models {
        let (images, points) = model_counts(dir)?;
        let rec = crate::io::colmap::read_model(dir).map_err(|e| ReconstructError::BadModel {
            path: dir.clone(),
            reason: e.to_string(),
        })?;
        read.push((dir, images, points, rec));
    }
    // Largest first; equal sizes keep COLMAP's order.
    read.sort_by_key(|r| std::cmp::Reverse((r.1, r.2)));
    let all: Vec<&crate::scene::Reconstruction> = read.iter().map(|r| &r.3).collect();
    let mut largest: Option<Candidate> = None;
    for (dir, images, points, rec) in &read {
        let candidate = Candidate {
            dir: dir.to_path_buf(),
            images: *images,
            points: *points,
            checks: check_model(rec, &all, frames),
        };
        if candidate.checks.passed() {
            return Ok(Some(candidate));
        }
        if largest.is_none() {
            largest = Some(candidate);
        }
    }
    Ok(largest)
}

/// The record of one mapping whose offer is `best`.
pub(super) fn attempt(
    matcher: MatcherChoice,
    mapper: MapperChoice,
    models: usize,
    best: Option<&Candidate>,
) -> MappingAttempt {
    MappingAttempt {
        matcher,
        mapper,
        registered_images: best.map_or(0, |b| b.images),
        models,
        points: best.map_or(0, |b| b.points),
        checks: best.map(|b| b.checks.clone()),
    }
}

fn matcher_word(m: MatcherChoice) -> &'static str {
    match m {
        MatcherChoice::Auto => "auto",
        MatcherChoice::Sequential => "sequential",
        MatcherChoice::Exhaustive => "exhaustive",
    }
}

fn mapper_word(m: MapperChoice) -> &'static str {
    match m {
        MapperChoice::Incremental => "incremental",
        MapperChoice::Global => "global",
    }
}

/// "exhaustive matching + global mapper".
pub fn strategy_name(matcher: MatcherChoice, mapper: MapperChoice) -> String {
    format!(
        "{} matching + {} mapper",
        matcher_word(matcher),
        mapper_word(mapper)
    )
}

impl MappingAttempt {
    pub fn strategy(&self) -> String {
        strategy_name(self.matcher, self.mapper)
    }

    /// "sequential matching + incremental mapper: 14 of 75 frames registered in 5 models,
    /// 1200 points; failed: registered share (14 of 75 frames (19%), ...)".
    pub fn describe(&self, frames: usize) -> String {
        match &self.checks {
            None => format!("{}: no model", self.strategy()),
            Some(c) => format!(
                "{}: {}, {} points; {}",
                self.strategy(),
                registered_sentence(self.registered_images, frames, self.models),
                self.points,
                c.verdict()
            ),
        }
    }
}

/// One "  - ..." line per attempt, for [`ReconstructError::NoModelPassed`].
pub(super) fn tried_text(attempts: &[MappingAttempt], frames: usize) -> String {
    attempts
        .iter()
        .map(|a| format!("  - {}", a.describe(frames)))
        .collect::<Vec<_>>()
        .join("\n")
}

impl ReconstructOutput {
    /// "51 of 75 frames registered in 2 models".
    pub fn sentence(&self) -> String {
        registered_sentence(self.registered_images, self.input_images, self.models)
    }

    /// The warning when the model holds less than 90% of the frames, with what to try.
    pub fn warning(&self) -> Option<String> {
        registered_warning(self.registered_images, self.input_images)
    }

    /// What the CLI prints under its first line: the warning, the kept model's check figures
    /// and every attempt with its figures.
    pub fn summary_lines(&self) -> Vec<String> {
        let mut lines = Vec::new();
        lines.extend(self.warning());
        if let Some(c) = &self.checks {
            let figures: Vec<String> = c
                .checks
                .iter()
                .filter(|r| r.figure.is_some())
                .map(|r| format!("{}: {}", r.check.describe(), r.detail))
                .collect();
            lines.push(format!("checks: {}", c.verdict()));
            lines.extend(figures.into_iter().map(|f| format!("  {f}")));
        }
        if self.attempts.len() > 1 {
            lines.push("attempts:".into());
            for (i, a) in self.attempts.iter().enumerate() {
                let kept = if self.kept_attempt == Some(i) {
                    " (kept)"
                } else {
                    ""
                };
                lines.push(format!("  {}{kept}", a.describe(self.input_images)));
            }
        }
        lines
    }
}

/// What to try when no strategy gave a model that passes, given what was not tried.
pub(super) fn advice(exhaustive_tried: bool, global_available: bool, retries_off: bool) -> String {
    let mut items = vec![
        "a higher frame rate (`tourlabel new VIDEO --fps 2`, or tour.toml [settings.frames] fps), \
         so that neighbouring frames overlap more"
            .to_string(),
    ];
    if retries_off {
        items.push(
            "turn the retries back on (tour.toml [settings.colmap] retry_below_share = 0.9)".into(),
        );
    }
    if !global_available {
        items.push(
            "`tourlabel setup pycolmap`, then `--backend pycolmap`: its global mapper is the last \
             retry (this colmap has none)"
                .into(),
        );
    }
    items.push(
        "more features (`--max-image-size 1600`, `--max-features 8192`, `--first-octave -1`)"
            .into(),
    );
    if !exhaustive_tried {
        items.push("`--matcher exhaustive`".into());
    }
    items.join("; ")
}

/// The path of `dir` below `from` moved below `to` (a candidate of `sparse-retry` once that is
/// renamed to `sparse`).
pub(super) fn moved(dir: &Path, from: &Path, to: &Path) -> PathBuf {
    dir.strip_prefix(from)
        .map(|rel| to.join(rel))
        .unwrap_or_else(|_| dir.to_path_buf())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::reconstruct::checks::tests::walk;
    use glam::DVec3;

    fn frames(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("{i:04}.jpg")).collect()
    }

    #[test]
    fn the_error_of_a_run_where_every_strategy_failed_names_what_was_tried() {
        let names = frames(75);
        let few = walk(
            &(0..14).collect::<Vec<_>>(),
            |i| DVec3::new(0.1 * i as f64, 1.0, 0.0),
            300,
        );
        let torn = walk(
            &(0..60).collect::<Vec<_>>(),
            |i| DVec3::new(0.05 * i as f64, 1.0, if i >= 30 { 4.0 } else { 0.0 }),
            300,
        );
        let candidate = |rec: &crate::scene::Reconstruction| Candidate {
            dir: PathBuf::from("sparse/0"),
            images: rec.images.len() as u64,
            points: rec.points3d.len() as u64,
            checks: check_model(rec, &[rec], &names),
        };
        let attempts = vec![
            attempt(
                MatcherChoice::Sequential,
                MapperChoice::Incremental,
                5,
                Some(&candidate(&few)),
            ),
            attempt(
                MatcherChoice::Exhaustive,
                MapperChoice::Incremental,
                1,
                None,
            ),
            attempt(
                MatcherChoice::Exhaustive,
                MapperChoice::Global,
                1,
                Some(&candidate(&torn)),
            ),
        ];
        let err = ReconstructError::NoModelPassed {
            dir: PathBuf::from("tour/frames"),
            images: 75,
            tried: tried_text(&attempts, 75),
            advice: advice(true, false, false),
        };
        let text = err.to_string();
        for words in [
            "no usable model of the 75 frames in tour/frames",
            "  - sequential matching + incremental mapper: 14 of 75 frames registered in 5 models, 300 points; failed: registered share (14 of 75 frames (19%), at least 50% needed)",
            "  - exhaustive matching + incremental mapper: no model",
            "  - exhaustive matching + global mapper: 60 of 75 frames registered in 1 model, 300 points; failed: camera path continuity (1 jumps in 59 steps",
            "a higher frame rate (`tourlabel new VIDEO --fps 2`",
            "`tourlabel setup pycolmap`",
            "more features",
        ] {
            assert!(text.contains(words), "{words:?} missing in:\n{text}");
        }
        // Exhaustive matching was tried: not advised again.
        assert!(!text.contains("`--matcher exhaustive`"), "{text}");
        assert!(advice(false, true, true).contains("retry_below_share"));
    }

    #[test]
    fn a_passing_model_is_preferred_over_a_larger_failing_one() {
        let names = frames(30);
        let line = |i: usize| DVec3::new(0.1 * i as f64, 1.0, 0.0);
        let good = walk(&(0..20).collect::<Vec<_>>(), line, 300);
        let collapsed = walk(&(0..30).collect::<Vec<_>>(), |_| DVec3::ONE, 300);
        let c = |rec: &crate::scene::Reconstruction| Candidate {
            dir: PathBuf::new(),
            images: rec.images.len() as u64,
            points: rec.points3d.len() as u64,
            checks: check_model(rec, &[rec], &names),
        };
        assert!(c(&good).key() > c(&collapsed).key());
        assert!(c(&collapsed).key() < (true, 0, 0));
    }
}
