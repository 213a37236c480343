//! Loading clouds off the UI thread: read the file (or generate the demo), prepare draw data,
//! upload to the GPU, and hand the result back through a channel, with progress and cancel.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, TryRecvError};
use std::sync::{Arc, OnceLock};

use egui_wgpu::wgpu;

use crate::io::cloud::{read_cloud_path, LabelMapper};
use crate::io::label_files::{read_sidecar, sidecar_path};
use crate::labels::LabelId;
use crate::progress::Progress;
use crate::render::draw_data::{CloudDrawData, DEFAULT_LOD_POINTS};
use crate::render::renderer::LineSetGpu;
use crate::render::scene_lines::{camera_frustums, camera_path};
use crate::render::{Bounds, CloudGpu, PointCloudRenderer, UpAxis};
use crate::scene::{PointCloud, Reconstruction};
use crate::ui::labelling::SaveTarget;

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
    rx: Receiver<Result<Loaded, String>>,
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
    Failed(String),
}

impl LoadJob {
    /// Start loading on a new thread; `repaint` is called when the job finishes.
    pub fn start(
        source: LoadSource,
        renderer: Arc<PointCloudRenderer>,
        device: wgpu::Device,
        queue: wgpu::Queue,
        repaint: impl Fn() + Send + 'static,
    ) -> LoadJob {
        let progress = Progress::new();
        let (tx, rx) = channel();
        let (p, s) = (progress.clone(), source.clone());
        std::thread::spawn(move || {
            let result = load(&s, &renderer, &device, &queue, &p);
            let _ = tx.send(result);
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
            Ok(Ok(loaded)) => JobPoll::Done(Box::new(loaded)),
            Ok(Err(e)) => JobPoll::Failed(e),
            Err(TryRecvError::Empty) => JobPoll::Running,
            Err(TryRecvError::Disconnected) => JobPoll::Failed(format!(
                "loading {} stopped unexpectedly",
                self.source.name()
            )),
        }
    }
}

fn read_source(source: &LoadSource, progress: &Progress) -> Result<ReadResult, String> {
    match source {
        LoadSource::Demo => {
            progress.stage("generating the demo room");
            let demo = crate::demo::demo_scene();
            Ok((
                demo.cloud,
                Some(demo.ground_truth),
                Some(demo.scene.reconstruction),
                UpAxis::PosZ,
            ))
        }
        LoadSource::Path(path) => read_path(path, progress),
    }
}

/// Which layer a cloud file's own labels (PLY/PCD `label`, LAS classification) open as.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FileLabelsAs {
    /// The prediction layer (a method's result, or labels made elsewhere to correct).
    #[default]
    Prediction,
    /// The ground truth (until a painting sidecar beside the file replaces it).
    GroundTruth,
}

/// How files opened in this session read their labels: the layer and what the ids mean.
#[derive(Debug, Clone)]
pub struct FileLabels {
    pub layer: FileLabelsAs,
    pub mapper: LabelMapper,
}

static FILE_LABELS: OnceLock<FileLabels> = OnceLock::new();

/// Set once, before the app opens files (`tourlabel view --labels-as/--label-mapping`);
/// without it labels are final ids on the prediction layer.
pub fn set_file_labels(labels: FileLabels) {
    let _ = FILE_LABELS.set(labels);
}

fn read_path(path: &Path, progress: &Progress) -> Result<ReadResult, String> {
    if path.is_dir() {
        progress.stage(format!("reading COLMAP model {}", path.display()));
        // A tour's `colmap/original` keeps its model in `sparse/0`: look there too.
        let model = crate::io::colmap::find_model_dir(path).map_err(|e| e.to_string())?;
        let rec = crate::io::colmap::read_model(&model).map_err(|e| e.to_string())?;
        return Ok((rec.to_point_cloud(), None, Some(rec), UpAxis::NegY));
    }
    progress.stage(format!("reading {}", path.display()));
    // PLY, LAS/LAZ or PCD by extension; survey coordinates come re-centred (see io::cloud).
    let mut cloud = read_cloud_path(path, progress)
        .map_err(|e| e.to_string())?
        .cloud;
    let mut ground_truth = None;
    if let (Some(settings), Some(labels)) = (FILE_LABELS.get(), &cloud.labels) {
        let mapped = settings
            .mapper
            .to_final(labels, path)
            .map_err(|e| e.to_string())?;
        match settings.layer {
            FileLabelsAs::Prediction => cloud.labels = Some(mapped),
            FileLabelsAs::GroundTruth => {
                cloud.labels = None;
                ground_truth = Some(mapped);
            }
        }
    }
    // The ground truth comes from the sidecar when there is one (where painting saves).
    Ok((cloud, ground_truth, None, UpAxis::NegY))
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

fn load(
    source: &LoadSource,
    renderer: &PointCloudRenderer,
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    progress: &Progress,
) -> Result<Loaded, String> {
    let (cloud, mut ground_truth, reconstruction, up) = read_source(source, progress)?;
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
    let draw = CloudDrawData::build(&cloud, ground_truth.as_deref(), DEFAULT_LOD_POINTS, 7);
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
