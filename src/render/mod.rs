//! The wgpu point-cloud renderer: cameras (pure glam), CPU draw data, GPU pipelines and buffers,
//! offscreen rendering and read-back, and compositing into another pass. No egui here: the
//! GUI reaches it through one bridge file in `ui`.

pub mod camera;
pub mod composite;
pub mod draw_data;
pub mod errors;
pub mod gpu;
pub mod headless;
pub mod offscreen;
pub mod picking;
pub mod renderer;
pub mod scene_lines;
pub mod target;

pub use camera::{Bounds, CameraView, Intrinsics, NavigationMode, OrbitCamera, UpAxis};
pub use draw_data::CloudDrawData;
pub use errors::{GpuErrors, GpuEvent, GpuEventKind};
pub use gpu::{ColorMode, Palette};
pub use headless::HeadlessGpu;
pub use renderer::{CloudGpu, DrawSettings, PointCloudRenderer, ViewResources};
pub use target::RenderTarget;

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("no GPU adapter found (install a Vulkan driver, e.g. mesa-vulkan-drivers, and set WGPU_BACKEND=vulkan): {0}")]
    NoAdapter(String),
    #[error("the GPU adapter refused to create a device: {0}")]
    RequestDevice(String),
    #[error("reading the rendered image back failed: {0}")]
    Readback(String),
    #[error("draw data does not match the cloud: {points} points but {colors} colours and {labels} labels")]
    DrawDataMismatch {
        points: usize,
        colors: usize,
        labels: usize,
    },
    #[error("the {what} buffer needs {bytes} bytes but this GPU allows {limit} ({name})")]
    BufferTooLarge {
        what: &'static str,
        bytes: u64,
        limit: u64,
        name: &'static str,
    },
    #[error("the GPU device was lost ({0}); the renderer must be recreated")]
    DeviceLost(String),
    #[error("{count} GPU error(s) while rendering; the latest: {latest}")]
    Gpu { count: usize, latest: String },
    #[error("a cloud drawn was uploaded by another renderer (before the device was recreated); upload it again")]
    StaleCloud,
}
