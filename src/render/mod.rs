//! The wgpu point-cloud renderer: cameras (pure glam), the CPU packing of a cloud
//! (`PackedCloud`), GPU pipelines and buffers (`CloudGpu` per cloud, `ViewResources` per view),
//! one frame's inputs as data (`Frame`), offscreen rendering and read-back, and compositing into
//! another pass. No egui here: the GUI reaches it through one bridge file in `ui`.

mod camera;
mod composite;
mod errors;
mod gpu;
mod headless;
mod offscreen;
mod packed;
mod picking;
mod renderer;
mod scene_lines;
mod target;

pub use camera::{Bounds, CameraView, Intrinsics, NavigationMode, OrbitCamera, UpAxis};
pub use composite::Compositor;
pub use errors::{check_buffer_size, Binding, GpuErrors, GpuEvent, GpuEventKind};
pub use gpu::{
    pack_color, pack_labels, ColorMode, Palette, ERROR_CORRECT, ERROR_DIMMED, ERROR_UNLABELLED,
    ERROR_WRONG,
};
pub use headless::{HeadlessGpu, LimitsFn};
pub use offscreen::OffscreenRenderer;
pub use packed::{PackedCloud, DEFAULT_LOD_POINTS};
pub use picking::{pick_point, Pick};
pub use renderer::{CloudGpu, DrawSettings, Frame, LineSetGpu, PointCloudRenderer, ViewResources};
pub use scene_lines::{camera_frustums, camera_path};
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
    #[error("the packed cloud does not match the cloud: {points} points but {colors} colours and {labels} labels")]
    PackedCloudMismatch {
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
