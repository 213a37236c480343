//! Loading clouds off the UI thread: read the file (or generate the demo), prepare draw data,
//! upload to the GPU, and hand the result back through a channel, with progress and cancel.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, TryRecvError};
use std::sync::{Arc, OnceLock};

use egui_wgpu::wgpu;

use crate::io::cloud::read_cloud_path;

use crate::io::label_files::{read_sidecar, sidecar_path};
use crate::io::label_meaning::{guess_meaning, has_names, MeaningGuess};
use crate::io::label_meaning::{LabelMapper, LabelMapping};
use crate::labels::{LabelId, LabelTable};
use crate::progress::Progress;
use crate::render::LineSetGpu;
use crate::render::{camera_frustums, camera_path};
use crate::render::{Bounds, CloudGpu, PointCloudRenderer, UpAxis};
use crate::render::{PackedCloud, DEFAULT_LOD_POINTS};
use crate::scene::{PointCloud, Reconstruction};
use crate::session::SaveTarget;

/// What to load.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadSource {
    /// The built-in synthetic room with ground truth and a corrupted prediction.
    Demo,
    /// A PLY, LAS/LAZ or PCD file, or a COLMAP model folder.
    Path(PathBuf),
}

impl LoadSource {
    pub fn name(&self) -> String {
        match self {
            LoadSource::Demo => "demo room (synthetic)".into(),
            LoadSource::Path(p) => p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string()),
        }
    }
}

/// A loaded layer, ready to show.
pub struct Loaded {
    pub source: LoadSource,
    pub cloud: Arc<PointCloud>,
    /// Ground truth: the demo's, or the labels saved in the cloud's sidecar.
    pub ground_truth: Option<Vec<LabelId>>,
    /// Where the ground truth is saved (the sidecar beside the file; none for the demo).
    pub save: SaveTarget,
    /// Something the user should know about the load (e.g. a sidecar that did not fit).
    pub note: Option<String>,
    pub reconstruction: Option<Arc<Reconstruction>>,
    pub bounds: Option<Bounds>,
    pub up: UpAxis,
    pub gpu: CloudGpu,
    pub lines: Option<LineSetGpu>,
}

/// A load in progress.
pub struct LoadJob {
    pub source: LoadSource,
    pub progress: Progress,
    rx: Receiver<Result<LoadOutcome, String>>,
}

/// What a load job ends with: a layer, or a question about the file's labels.
enum LoadOutcome {
    Loaded(Box<Loaded>),
    Ask(Box<LabelQuestion>),
}

/// How one file's own labels are read: what the ids mean and which layer they open as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FileLabelChoice {
    pub mapping: LabelMapping,
    pub layer: FileLabelsAs,
}

/// A file whose label ids could mean several things: the app asks before showing them. Holds the
/// cloud already read, so answering does not read the file again.
pub struct LabelQuestion {
    pub source: LoadSource,
    pub path: PathBuf,
    /// The likeliest meaning and why the file leaves doubt.
    pub suggested: LabelMapping,
    pub reason: String,
    /// Largest id and how many distinct ids the file holds.
    pub max_id: u32,
    pub distinct_ids: usize,
    /// A classes.txt beside the file offers its names.
    pub has_names: bool,
    read: ReadResult,
}

/// A source read from disk: cloud, ground truth, COLMAP model, up axis.
type ReadResult = (
    PointCloud,
    Option<Vec<LabelId>>,
    Option<Reconstruction>,
    UpAxis,
);

/// What polling a job gives.
pub enum JobPoll {
    Running,
    Done(Box<Loaded>),
    /// The file's labels need the user's word (see [`LabelQuestion`]).
    Ask(Box<LabelQuestion>),
    Failed(String),
}

impl LoadJob {
    /// Start loading on a new thread; `repaint` is called when the job finishes. `remembered` is
    /// the user's earlier answer for this file's labels, if any.
    pub fn start(
        source: LoadSource,
        remembered: Option<FileLabelChoice>,
        gpu: GpuTarget,
        repaint: impl Fn() + Send + 'static,
    ) -> LoadJob {
        let s = source.clone();
        Self::spawn(source, repaint, move |p| {
            read_source(&s, remembered, p).and_then(|read| match read {
                Decided::Read(read) => {
                    finish(&s, *read, &gpu, p).map(|l| LoadOutcome::Loaded(Box::new(l)))
                }
                Decided::Ask(q) => Ok(LoadOutcome::Ask(q)),
            })
        })
    }

    /// Go on with a file whose labels were asked about: `choice` is the answer (`None`: open
    /// the cloud without its labels).
    pub fn resume(
        question: LabelQuestion,
        choice: Option<FileLabelChoice>,
        gpu: GpuTarget,
        repaint: impl Fn() + Send + 'static,
    ) -> LoadJob {
        let source = question.source.clone();
        Self::spawn(source, repaint, move |p| {
            let LabelQuestion {
                source, path, read, ..
            } = question;
            apply_choice(read, choice, &path)
                .and_then(|read| finish(&source, read, &gpu, p))
                .map(|l| LoadOutcome::Loaded(Box::new(l)))
        })
    }

    /// Run `work` on a new thread with a fresh progress; its result comes back through `poll`.
    fn spawn(
        source: LoadSource,
        repaint: impl Fn() + Send + 'static,
        work: impl FnOnce(&Progress) -> Result<LoadOutcome, String> + Send + 'static,
    ) -> LoadJob {
        let progress = Progress::new();
        let (tx, rx) = channel();
        let p = progress.clone();
        std::thread::spawn(move || {
            let _ = tx.send(work(&p));
            repaint();
        });
        LoadJob {
            source,
            progress,
            rx,
        }
    }

    pub fn poll(&self) -> JobPoll {
        match self.rx.try_recv() {
            Ok(Ok(LoadOutcome::Loaded(loaded))) => JobPoll::Done(loaded),
            Ok(Ok(LoadOutcome::Ask(q))) => JobPoll::Ask(q),
            Ok(Err(e)) => JobPoll::Failed(e),
            Err(TryRecvError::Empty) => JobPoll::Running,
            Err(TryRecvError::Disconnected) => JobPoll::Failed(format!(
                "loading {} stopped unexpectedly",
                self.source.name()
            )),
        }
    }
}

impl LabelQuestion {
    /// Whether `mapping` can read every id of the file (the error says which ids it cannot).
    pub fn check(&self, mapping: LabelMapping) -> Result<(), String> {
        let Some(labels) = &self.read.0.labels else {
            return Ok(());
        };
        let asprs = FILE_LABELS.get().and_then(|f| f.asprs_table.clone());
        LabelMapper::new(mapping, LabelTable::builtin(), asprs.as_deref())
            .and_then(|m| m.for_file(&self.path))
            .and_then(|m| m.to_final(labels, &self.path))
            .map(|_| ())
            .map_err(|e| e.to_string())
    }
}

/// Where a finished load uploads its draw data.
#[derive(Clone)]
pub struct GpuTarget {
    pub renderer: Arc<PointCloudRenderer>,
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
}

/// A source read, its labels decided or waiting for the user.
enum Decided {
    Read(Box<ReadResult>),
    Ask(Box<LabelQuestion>),
}

fn read_source(
    source: &LoadSource,
    remembered: Option<FileLabelChoice>,
    progress: &Progress,
) -> Result<Decided, String> {
    match source {
        LoadSource::Demo => {
            progress.stage("generating the demo room");
            let demo = crate::demo::demo_scene();
            Ok(Decided::Read(Box::new((
                demo.cloud,
                Some(demo.ground_truth),
                Some(demo.scene.reconstruction),
                UpAxis::PosZ,
            ))))
        }
        LoadSource::Path(path) => read_path(source, path, remembered, progress),
    }
}

/// Which layer a cloud file's own labels (PLY/PCD `label`, LAS classification) open as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum FileLabelsAs {
    /// The prediction layer (a method's result, or labels made elsewhere to correct).
    #[default]
    Prediction,
    /// The ground truth (until a painting sidecar beside the file replaces it).
    GroundTruth,
}

/// How files opened in this session read their labels, as the command line said
/// (`tourlabel view --labels-as/--label-mapping`); what it leaves open is remembered per file or
/// asked.
#[derive(Debug, Clone, Default)]
pub struct FileLabels {
    pub layer: Option<FileLabelsAs>,
    pub mapping: Option<LabelMapping>,
    /// An ASPRS table other than the built-in one.
    pub asprs_table: Option<PathBuf>,
}

static FILE_LABELS: OnceLock<FileLabels> = OnceLock::new();

/// Set once, before the app opens files (`tourlabel view --labels-as/--label-mapping`).
pub fn set_file_labels(labels: FileLabels) {
    let _ = FILE_LABELS.set(labels);
}

/// The key a file's remembered label choice is kept under (its canonical path).
pub fn choice_key(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Map `read`'s file ids to final labels on the chosen layer (`None`: drop them).
fn apply_choice(
    mut read: ReadResult,
    choice: Option<FileLabelChoice>,
    path: &Path,
) -> Result<ReadResult, String> {
    let Some(choice) = choice else {
        read.0.labels = None;
        return Ok(read);
    };
    let Some(labels) = read.0.labels.take() else {
        return Ok(read);
    };
    let asprs = FILE_LABELS.get().and_then(|f| f.asprs_table.clone());
    let mapped = LabelMapper::new(choice.mapping, LabelTable::builtin(), asprs.as_deref())
        .and_then(|m| m.for_file(path))
        .and_then(|m| m.to_final(&labels, path))
        .map_err(|e| e.to_string())?;
    match choice.layer {
        FileLabelsAs::Prediction => read.0.labels = Some(mapped),
        FileLabelsAs::GroundTruth => read.1 = Some(mapped),
    }
    Ok(read)
}

fn read_path(
    source: &LoadSource,
    path: &Path,
    remembered: Option<FileLabelChoice>,
    progress: &Progress,
) -> Result<Decided, String> {
    if path.is_dir() {
        progress.stage(format!("reading COLMAP model {}", path.display()));
        // A tour's `colmap/original` keeps its model in `sparse/0`: look there too.
        let model = crate::io::colmap::find_model_dir(path).map_err(|e| e.to_string())?;
        let rec = crate::io::colmap::read_model(&model).map_err(|e| e.to_string())?;
        return Ok(Decided::Read(Box::new((
            rec.to_point_cloud(),
            None,
            Some(rec),
            UpAxis::NegY,
        ))));
    }
    progress.stage(format!("reading {}", path.display()));
    // PLY, LAS/LAZ or PCD by extension; survey coordinates come re-centred (see io::cloud).
    let mut cloud = read_cloud_path(path, progress)
        .map_err(|e| e.to_string())?
        .cloud;
    // A ScanNet mesh opens with the NYU40 labels of the labels file beside it as ground truth.
    let mut scannet_labels = false;
    if cloud.labels.is_none() {
        if let Some(lp) = crate::io::scannet::scannet_files(path).and_then(|f| f.labels) {
            progress.stage(format!("reading {}", lp.display()));
            let ids = crate::io::scannet::read_scannet_labels(&lp, cloud.len())
                .map_err(|e| e.to_string())?;
            cloud.labels = Some(ids);
            scannet_labels = true;
        }
    }
    // The ground truth comes from the sidecar when there is one (where painting saves).
    let read = (cloud, None, None, UpAxis::NegY);
    let Some(labels) = &read.0.labels else {
        return Ok(Decided::Read(Box::new(read)));
    };
    // What the ids mean: the command line, else the user's earlier answer, else the ids and
    // the file when they leave no doubt; otherwise ask.
    let given = FILE_LABELS.get();
    let layer = given
        .and_then(|f| f.layer)
        .or(remembered.map(|c| c.layer))
        .unwrap_or(if scannet_labels {
            FileLabelsAs::GroundTruth
        } else {
            FileLabelsAs::Prediction
        });
    let table = LabelTable::builtin();
    let mapping = match (given.and_then(|f| f.mapping), remembered) {
        (Some(m), _) => m,
        (None, Some(c)) => c.mapping,
        (None, None) if scannet_labels => LabelMapping::Nyu40,
        (None, None) => match guess_meaning(path, labels, &table) {
            MeaningGuess::Sure(m) => m,
            MeaningGuess::Ask { suggested, reason } => {
                let mut distinct = labels.clone();
                distinct.sort_unstable();
                distinct.dedup();
                return Ok(Decided::Ask(Box::new(LabelQuestion {
                    source: source.clone(),
                    path: path.to_path_buf(),
                    suggested,
                    reason,
                    max_id: distinct.last().copied().unwrap_or(0),
                    distinct_ids: distinct.len(),
                    has_names: has_names(path),
                    read,
                })));
            }
        },
    };
    apply_choice(read, Some(FileLabelChoice { mapping, layer }), path)
        .map(|r| Decided::Read(Box::new(r)))
}

/// The saved ground truth of a cloud file, if its sidecar exists: `(target, labels, note)`.
/// A sidecar that does not fit the cloud is reported and left alone (never overwritten
/// silently: saving goes to the same path only after the user paints and saves).
fn read_saved_labels(
    path: &Path,
    cloud: &PointCloud,
) -> (SaveTarget, Option<Vec<LabelId>>, Option<String>) {
    let sidecar = sidecar_path(path);
    let mut target = SaveTarget {
        sidecar: Some(sidecar.clone()),
        generation: 0,
        point_ids: cloud.point_ids.clone(),
    };
    if !sidecar.exists() {
        return (target, None, None);
    }
    let read = read_sidecar(&sidecar).and_then(|s| {
        let (labels, _) = s.labels_for(&sidecar, cloud.len(), cloud.point_ids.as_deref())?;
        Ok((s.generation, labels))
    });
    match read {
        Ok((generation, labels)) => {
            target.generation = generation;
            (target, Some(labels), None)
        }
        Err(e) => {
            // Keep the user's file: painting this cloud saves elsewhere until they decide.
            let mut other = sidecar.as_os_str().to_owned();
            other.push(".new");
            target.sidecar = Some(PathBuf::from(other));
            (
                target,
                None,
                Some(format!(
                    "the saved labels were not loaded ({e}); new labels save to {}.new",
                    sidecar.display()
                )),
            )
        }
    }
}

/// Read saved labels, build draw data and upload: the rest of a load once the labels are known.
fn finish(
    source: &LoadSource,
    read: ReadResult,
    gpu: &GpuTarget,
    progress: &Progress,
) -> Result<Loaded, String> {
    let (renderer, device, queue) = (&gpu.renderer, &gpu.device, &gpu.queue);
    let (cloud, mut ground_truth, reconstruction, up) = read;
    progress.check().map_err(|e| e.to_string())?;
    let (save, note) = match source {
        LoadSource::Demo => (SaveTarget::default(), None),
        LoadSource::Path(path) => {
            progress.stage("reading saved labels");
            let (save, saved, note) = read_saved_labels(path, &cloud);
            if saved.is_some() {
                ground_truth = saved;
            }
            (save, note)
        }
    };
    progress.stage("preparing draw data");
    progress.set_fraction(0.3);
    let draw = PackedCloud::build(&cloud, ground_truth.as_deref(), DEFAULT_LOD_POINTS, 7);
    progress.check().map_err(|e| e.to_string())?;
    progress.stage("uploading to the GPU");
    progress.set_fraction(0.6);
    let gpu = renderer
        .upload_cloud(device, queue, &cloud, &draw)
        .map_err(|e| e.to_string())?;
    let mut bounds = Bounds::from_points(&cloud.positions);
    let lines = reconstruction.as_ref().map(|rec| {
        let size = bounds.map_or(0.1, |b| b.radius() * 0.04);
        let mut v = camera_frustums(rec, size);
        v.extend(camera_path(rec));
        for im in rec.images.values() {
            bounds = bounds.map(|b| b.include_point(im.centre().as_vec3()));
        }
        renderer.upload_lines(device, &v)
    });
    progress.set_fraction(1.0);
    progress.check().map_err(|e| e.to_string())?;
    Ok(Loaded {
        source: source.clone(),
        cloud: Arc::new(cloud),
        ground_truth,
        save,
        note,
        reconstruction: reconstruction.map(Arc::new),
        bounds,
        up,
        gpu,
        lines,
    })
}
