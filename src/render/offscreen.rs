//! One-call offscreen rendering on a headless device: render a frame into a view's own target
//! and read it back, or time N frames. Used by `tourlabel render`, benchmarks and tests.

use std::time::Instant;

use super::camera::CameraView;
use super::headless::HeadlessGpu;
use super::renderer::{CloudGpu, DrawSettings, LineSetGpu, PointCloudRenderer, ViewResources};
use super::RenderError;

/// A headless device with a renderer on it.
pub struct OffscreenRenderer {
    pub gpu: HeadlessGpu,
    pub renderer: PointCloudRenderer,
}

impl OffscreenRenderer {
    pub fn new() -> Result<OffscreenRenderer, RenderError> {
        let gpu = HeadlessGpu::new()?;
        let renderer = PointCloudRenderer::new(&gpu.device);
        Ok(OffscreenRenderer { gpu, renderer })
    }

    fn submit(
        &self,
        view: &mut ViewResources,
        camera: &CameraView,
        items: &[(&CloudGpu, DrawSettings)],
        lines: &[&LineSetGpu],
        background: [f32; 4],
    ) {
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("offscreen frame"),
            });
        self.renderer.render(
            &self.gpu.device,
            &self.gpu.queue,
            &mut encoder,
            view,
            camera.view_proj(),
            items,
            lines,
            background,
        );
        self.gpu.queue.submit([encoder.finish()]);
    }

    /// Render one frame (the view's target must have the camera's size) and return its RGBA
    /// pixels, rows top to bottom.
    pub fn render_rgba(
        &self,
        view: &mut ViewResources,
        camera: &CameraView,
        items: &[(&CloudGpu, DrawSettings)],
        lines: &[&LineSetGpu],
        background: [f32; 4],
    ) -> Result<Vec<u8>, RenderError> {
        self.renderer.resize_view(
            &self.gpu.device,
            view,
            camera.intrinsics.width,
            camera.intrinsics.height,
        );
        self.submit(view, camera, items, lines, background);
        self.gpu.read_rgba(&view.target)
    }

    /// Mean milliseconds per frame over `frames` frames (each waited for), after one warm-up.
    pub fn time_frames(
        &self,
        view: &mut ViewResources,
        camera: &CameraView,
        items: &[(&CloudGpu, DrawSettings)],
        frames: usize,
    ) -> Result<f64, RenderError> {
        self.renderer.resize_view(
            &self.gpu.device,
            view,
            camera.intrinsics.width,
            camera.intrinsics.height,
        );
        self.submit(view, camera, items, &[], [0.0, 0.0, 0.0, 1.0]);
        self.gpu.wait()?;
        let start = Instant::now();
        for _ in 0..frames.max(1) {
            self.submit(view, camera, items, &[], [0.0, 0.0, 0.0, 1.0]);
            self.gpu.wait()?;
        }
        Ok(start.elapsed().as_secs_f64() * 1000.0 / frames.max(1) as f64)
    }
}
