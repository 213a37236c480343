//! `tourlabel render`: draw a cloud offscreen through the viewer's renderer and write a PNG
//! (from a fitted view or from a COLMAP image's pose and intrinsics), or time frames of
//! generated 1M / 10M point clouds with `--bench-frames`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use tourlabel::demo::generated_cloud;
use tourlabel::labels::{LabelId, LabelTable};
use tourlabel::render::OffscreenRenderer;
use tourlabel::render::{
    Bounds, CameraView, ColorMode, DrawSettings, OrbitCamera, PackedCloud, Palette, UpAxis,
};
use tourlabel::scene::{PointCloud, Reconstruction};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ColorArg {
    Rgb,
    Label,
    Gt,
    Error,
}

impl ColorArg {
    fn mode(self) -> ColorMode {
        match self {
            ColorArg::Rgb => ColorMode::Rgb,
            ColorArg::Label => ColorMode::Label,
            ColorArg::Gt => ColorMode::GroundTruth,
            ColorArg::Error => ColorMode::Error,
        }
    }
}

/// Render a point cloud offscreen to a PNG.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// A PLY file, a COLMAP model folder, or `demo` for the built-in synthetic room (ground truth + a corrupted
    /// prediction). Not needed with --bench-frames.
    pub path: Option<PathBuf>,
    /// Output PNG.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long, default_value_t = 1280)]
    pub width: u32,
    #[arg(long, default_value_t = 960)]
    pub height: u32,
    /// Colours: the cloud's RGB, its labels, the ground truth, or the error view.
    #[arg(long, value_enum, default_value_t = ColorArg::Rgb)]
    pub color: ColorArg,
    /// `fit` (whole scene) or the name of a registered COLMAP image to render from.
    #[arg(long, default_value = "fit")]
    pub camera: String,
    /// Point size in pixels.
    #[arg(long, default_value_t = 3.0)]
    pub point_size: f32,
    /// Up axis for `--camera fit`: x, -x, y, -y, z, -z (default: z for the demo, -y otherwise).
    #[arg(long, allow_hyphen_values = true)]
    pub up: Option<String>,
    /// Instead of writing a PNG, render N frames of generated 1M and 10M point clouds and print
    /// ms/frame (full cloud and the 100k-point motion subsample).
    #[arg(long)]
    pub bench_frames: Option<usize>,
}

/// What a PATH loads to.
struct Source {
    cloud: PointCloud,
    ground_truth: Option<Vec<LabelId>>,
    reconstruction: Option<Reconstruction>,
    up: UpAxis,
}

fn load(path: &Path) -> anyhow::Result<Source> {
    if path.as_os_str() == "demo" {
        let demo = tourlabel::demo::demo_scene();
        return Ok(Source {
            cloud: demo.cloud,
            ground_truth: Some(demo.ground_truth),
            reconstruction: Some(demo.scene.reconstruction),
            up: UpAxis::PosZ,
        });
    }
    if path.is_dir() {
        let rec = tourlabel::io::colmap::read_model(&tourlabel::io::colmap::find_model_dir(path)?)?;
        let cloud = rec.to_point_cloud();
        return Ok(Source {
            cloud,
            ground_truth: None,
            reconstruction: Some(rec),
            up: UpAxis::NegY,
        });
    }
    let cloud = tourlabel::io::ply::read_ply_path(path)?;
    // a PLY's label property is both what is shown as "label" and as "ground truth"
    let ground_truth = cloud.labels.clone();
    Ok(Source {
        cloud,
        ground_truth,
        reconstruction: None,
        up: UpAxis::NegY,
    })
}

fn parse_up(s: &str) -> anyhow::Result<UpAxis> {
    Ok(match s.to_ascii_lowercase().as_str() {
        "x" | "+x" => UpAxis::PosX,
        "-x" => UpAxis::NegX,
        "y" | "+y" => UpAxis::PosY,
        "-y" => UpAxis::NegY,
        "z" | "+z" => UpAxis::PosZ,
        "-z" => UpAxis::NegZ,
        other => bail!("unknown up axis {other:?} (use x, -x, y, -y, z or -z)"),
    })
}

pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    if let Some(frames) = args.bench_frames {
        return bench(args, frames);
    }
    let Some(path) = &args.path else {
        bail!("give a PLY file, a COLMAP model folder (or `demo`) to render, or --bench-frames N")
    };
    let Some(out) = &args.out else {
        bail!("--out image.png is required")
    };
    let source = load(path)?;
    let up = match &args.up {
        Some(s) => parse_up(s)?,
        None => source.up,
    };
    let bounds = Bounds::from_points(&source.cloud.positions)
        .with_context(|| format!("{}: the cloud has no finite points", path.display()))?;
    let view = if args.camera == "fit" {
        let mut cam = OrbitCamera {
            up,
            ..OrbitCamera::default()
        };
        cam.fit(bounds, args.width as f32 / args.height.max(1) as f32);
        cam.view(args.width, args.height, Some(bounds))
    } else {
        let rec = source.reconstruction.as_ref().with_context(|| {
            format!(
                "--camera {}: {} has no COLMAP images (use --camera fit)",
                args.camera,
                path.display()
            )
        })?;
        let image = rec.image_by_name(&args.camera).with_context(|| {
            format!(
                "no registered image named {:?} in {}",
                args.camera,
                path.display()
            )
        })?;
        let camera = rec.cameras.get(&image.camera_id).with_context(|| {
            format!(
                "image {:?} refers to a missing camera {:?}",
                image.name, image.camera_id
            )
        })?;
        CameraView::from_colmap(image, camera, args.width, args.height, Some(bounds))
    };
    let rgba = render_to_rgba(&source, &view, args.color.mode(), args.point_size)?;
    write_png(out, args.width.max(1), args.height.max(1), rgba)?;
    println!(
        "wrote {} ({}x{}, {} points, {} colours)",
        out.display(),
        args.width,
        args.height,
        source.cloud.len(),
        args.color.mode().name()
    );
    Ok(())
}

fn render_to_rgba(
    source: &Source,
    view: &CameraView,
    mode: ColorMode,
    point_size: f32,
) -> anyhow::Result<Vec<u8>> {
    let mut off = OffscreenRenderer::new()?;
    match render_once(&off, source, view, mode, point_size) {
        // a device lost mid-frame (driver reset): one more try on a new device
        Err(tourlabel::render::RenderError::DeviceLost(why)) => {
            eprintln!("the GPU device was lost ({why}); rendering again on a new one");
            off.recover()?;
            Ok(render_once(&off, source, view, mode, point_size)?)
        }
        r => Ok(r?),
    }
}

fn render_once(
    off: &OffscreenRenderer,
    source: &Source,
    view: &CameraView,
    mode: ColorMode,
    point_size: f32,
) -> Result<Vec<u8>, tourlabel::render::RenderError> {
    let draw = PackedCloud::build(&source.cloud, source.ground_truth.as_deref(), 0, 0);
    let gpu_cloud =
        off.renderer
            .upload_cloud(&off.gpu.device, &off.gpu.queue, &source.cloud, &draw)?;
    let palette = Palette::from_table(&LabelTable::builtin(), &[]);
    let mut target = off.renderer.create_view(
        &off.gpu.device,
        view.intrinsics.width,
        view.intrinsics.height,
        &palette,
    );
    let settings = DrawSettings {
        color_mode: mode,
        point_size,
        max_points: None,
        highlight: 0,
    };
    off.render_rgba(
        &mut target,
        view,
        &[(&gpu_cloud, settings)],
        &[],
        [0.08, 0.08, 0.1, 1.0],
    )
}

fn write_png(out: &Path, width: u32, height: u32, rgba: Vec<u8>) -> anyhow::Result<()> {
    let img = image::RgbaImage::from_raw(width, height, rgba)
        .context("rendered image has the wrong size")?;
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .context("encoding PNG")?;
    tourlabel::io::atomic::write_bytes_atomic(out, &bytes)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

/// Points drawn per frame while the camera moves.
pub const MOTION_POINTS: usize = 100_000;

fn bench(args: &RenderArgs, frames: usize) -> anyhow::Result<()> {
    let off = OffscreenRenderer::new()?;
    println!(
        "adapter: {} ({:?})",
        off.gpu.adapter_info.name, off.gpu.adapter_info.backend
    );
    let palette = Palette::from_table(&LabelTable::builtin(), &[]);
    let mut target = off
        .renderer
        .create_view(&off.gpu.device, args.width, args.height, &palette);
    for n in [1_000_000usize, 10_000_000] {
        let cloud = generated_cloud(n, 1);
        let t = std::time::Instant::now();
        let draw = PackedCloud::build(&cloud, None, tourlabel::render::DEFAULT_LOD_POINTS, 1);
        let build_ms = t.elapsed().as_secs_f64() * 1000.0;
        let t = std::time::Instant::now();
        let gpu_cloud =
            off.renderer
                .upload_cloud(&off.gpu.device, &off.gpu.queue, &cloud, &draw)?;
        off.gpu.wait()?;
        let upload_ms = t.elapsed().as_secs_f64() * 1000.0;
        let bounds = Bounds::from_points(&cloud.positions);
        let mut cam = OrbitCamera {
            up: UpAxis::PosZ,
            ..OrbitCamera::default()
        };
        if let Some(b) = bounds {
            cam.fit(b, args.width as f32 / args.height.max(1) as f32);
        }
        let view = cam.view(args.width, args.height, bounds);
        let full = DrawSettings {
            color_mode: ColorMode::Label,
            point_size: args.point_size,
            max_points: None,
            highlight: 0,
        };
        let motion = DrawSettings {
            max_points: Some(MOTION_POINTS),
            ..full
        };
        let full_ms = off.time_frames(&mut target, &view, &[(&gpu_cloud, full)], frames)?;
        let motion_ms = off.time_frames(&mut target, &view, &[(&gpu_cloud, motion)], frames)?;
        println!(
            "{n} points, {}x{}: draw data {build_ms:.0} ms, upload {upload_ms:.0} ms, full {full_ms:.1} ms/frame ({:.1} fps), motion ({MOTION_POINTS} points) {motion_ms:.1} ms/frame ({:.1} fps)",
            args.width,
            args.height,
            1000.0 / full_ms,
            1000.0 / motion_ms
        );
    }
    Ok(())
}
