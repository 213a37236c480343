//! A layer's superpoints and planes in the app: computed on a helper thread with progress and
//! cancel (cached beside the cloud file), the level the slider picks, the members of each segment
//! for the segment tool, and the planes list with its hover preview.

use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, TryRecvError};
use std::sync::Arc;

use crate::annotate::planes::{detect_planes, Plane, PlaneSettings};
use crate::annotate::superpoints::{
    cache, segment_color, SegmentMembers, SuperpointSettings, Superpoints,
};
use crate::progress::Progress;
use crate::scene::PointCloud;

/// A background computation with its progress and result channel.
struct Job<T> {
    progress: Progress,
    rx: Receiver<Result<T, String>>,
}

impl<T: Send + 'static> Job<T> {
    fn spawn(work: impl FnOnce(&Progress) -> Result<T, String> + Send + 'static) -> Self {
        let progress = Progress::new();
        let (tx, rx) = channel();
        let p = progress.clone();
        std::thread::spawn(move || {
            let _ = tx.send(work(&p));
        });
        Job { progress, rx }
    }

    /// `Some` once finished.
    fn poll(&self) -> Option<Result<T, String>> {
        match self.rx.try_recv() {
            Ok(r) => Some(r),
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => {
                Some(Err("the computation stopped unexpectedly".into()))
            }
        }
    }
}

/// What the superpoint job hands back.
type Computed = (Superpoints, cache::CacheUse, Vec<Arc<SegmentMembers>>);

/// The superpoints and planes of one layer.
#[derive(Default)]
pub struct LayerSegments {
    pub superpoints: Option<Arc<Superpoints>>,
    job: Option<Job<Computed>>,
    /// The level the slider shows (0 = finest).
    pub level: usize,
    /// The members of every segment, per level (grouped on the helper thread, so a level change
    /// is instant).
    members: Vec<Arc<SegmentMembers>>,
    /// Whether the layer is drawn in superpoint colours.
    pub show_colors: bool,
    /// The colours on the GPU need rewriting (superpoint colours switched or level changed).
    pub colors_dirty: bool,
    pub planes: Option<Vec<Plane>>,
    planes_job: Option<Job<Vec<Plane>>>,
    /// The plane under the mouse in the planes list (previewed in the view).
    pub hovered_plane: Option<usize>,
    /// The last problem (shown in the panel).
    pub problem: Option<String>,
    /// How the last computation ended ("computed" / "reused the cache").
    pub status: Option<String>,
}

impl LayerSegments {
    pub fn computing(&self) -> Option<&Progress> {
        self.job.as_ref().map(|j| &j.progress)
    }

    pub fn detecting_planes(&self) -> Option<&Progress> {
        self.planes_job.as_ref().map(|j| &j.progress)
    }

    /// Start computing (or loading from the cache beside `file`) unless done or running.
    pub fn ensure(&mut self, cloud: &Arc<PointCloud>, file: Option<PathBuf>) {
        if self.superpoints.is_some() || self.job.is_some() {
            return;
        }
        self.problem = None;
        let cloud = cloud.clone();
        self.job = Some(Job::spawn(move |progress| {
            let settings = SuperpointSettings::default();
            let colors: &[[u8; 3]] = if cloud.colors.len() == cloud.len() {
                &cloud.colors
            } else {
                &[]
            };
            let (sp, used) = match &file {
                Some(f) => cache::load_or_compute(f, &cloud.positions, colors, &settings, progress),
                None => crate::annotate::superpoints::compute(
                    &cloud.positions,
                    colors,
                    &settings,
                    progress,
                )
                .map(|s| (s, cache::CacheUse::Computed)),
            }
            .map_err(|e| e.to_string())?;
            let members = (0..sp.levels()).map(|l| Arc::new(sp.members(l))).collect();
            Ok((sp, used, members))
        }));
    }

    pub fn cancel(&mut self) {
        if let Some(j) = &self.job {
            j.progress.cancel();
        }
        if let Some(j) = &self.planes_job {
            j.progress.cancel();
        }
    }

    /// Start plane detection with `up` as the scene's up direction.
    pub fn detect_planes(&mut self, cloud: &Arc<PointCloud>, up: [f32; 3]) {
        if self.planes_job.is_some() {
            return;
        }
        let cloud = cloud.clone();
        self.planes_job = Some(Job::spawn(move |progress| {
            detect_planes(&cloud.positions, up, &PlaneSettings::default(), progress)
                .map_err(|e| e.to_string())
        }));
    }

    /// Collect finished jobs; true when something changed.
    pub fn poll(&mut self) -> bool {
        let mut changed = false;
        if let Some(result) = self.job.as_ref().and_then(Job::poll) {
            self.job = None;
            changed = true;
            match result {
                Ok((sp, used, members)) => {
                    self.status = Some(format!(
                        "{} segments at the finest level ({})",
                        sp.segment_count(0),
                        match used {
                            cache::CacheUse::Reused => "from the cache beside the cloud",
                            cache::CacheUse::Computed => "computed",
                            cache::CacheUse::ScanNet => "ScanNet's segments and instances",
                        }
                    ));
                    self.level = self.level.min(sp.levels().saturating_sub(1));
                    self.superpoints = Some(Arc::new(sp));
                    self.members = members;
                    self.colors_dirty |= self.show_colors;
                }
                Err(e) => self.problem = Some(format!("superpoints: {e}")),
            }
        }
        if let Some(result) = self.planes_job.as_ref().and_then(Job::poll) {
            self.planes_job = None;
            changed = true;
            match result {
                Ok(planes) => {
                    if planes.is_empty() {
                        self.problem = Some(
                            "planes: no plane holds 2% of the points (the cloud may be a single object or too sparse)"
                                .into(),
                        );
                    }
                    self.planes = Some(planes);
                }
                Err(e) => self.problem = Some(format!("planes: {e}")),
            }
        }
        changed
    }

    /// Pick another level; the members and colours follow on next use.
    pub fn set_level(&mut self, level: usize) {
        if level != self.level {
            self.level = level;
            self.colors_dirty |= self.show_colors;
        }
    }

    /// The members of every segment at the current level.
    pub fn members(&self) -> Option<Arc<SegmentMembers>> {
        self.members.get(self.level).cloned()
    }

    /// The points of the hovered plane or of the segment of `hover_point`, for the preview.
    pub fn preview_points(&self, hover_point: Option<u32>) -> Option<Vec<u32>> {
        if let Some(k) = self.hovered_plane {
            return self.planes.as_ref()?.get(k).map(|p| p.points.clone());
        }
        let s = self.segment_of(hover_point?)?;
        Some(self.members()?.points(s).to_vec())
    }

    /// The segment of `point` at the current level.
    pub fn segment_of(&self, point: u32) -> Option<u32> {
        self.superpoints
            .as_ref()?
            .segment_of(self.level, point as usize)
    }

    /// A random-looking but stable colour per segment of the current level, packed per point.
    pub fn segment_colors(&self) -> Option<Vec<[u8; 3]>> {
        let sp = self.superpoints.as_ref()?;
        Some(
            sp.segments_at(self.level)
                .iter()
                .map(|&s| segment_color(s))
                .collect(),
        )
    }
}
