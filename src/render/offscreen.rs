//! One-call offscreen rendering on a headless device: render a frame into a view's own target
//! and read it back, or time N frames. GPU errors during a frame become a `RenderError`, and a
//! lost device is recreated by `recover`. Used by `tourlabel render`, benchmarks and tests.

use std::time::Instant;

use super::camera::CameraView;
use super::headless::{HeadlessGpu, LimitsFn};
use super::renderer::{
    CloudGpu, DrawSettings, Frame, LineSetGpu, PointCloudRenderer, ViewResources,
};
use super::RenderError;

/// A headless device with a renderer on it.
pub struct OffscreenRenderer {
    pub gpu: HeadlessGpu,
    pub renderer: PointCloudRenderer,
    limits: LimitsFn,
}

impl OffscreenRenderer {
    /// On a device with every limit the adapter offers.
    pub fn new() -> Result<OffscreenRenderer, RenderError> {
        OffscreenRenderer::with_limits(|adapter| adapter)
    }

    /// On a device whose limits `limits` makes of the adapter's (see `HeadlessGpu`).
    pub fn with_limits(limits: LimitsFn) -> Result<OffscreenRenderer, RenderError> {
        let gpu = HeadlessGpu::with_limits(limits)?;
        let renderer = PointCloudRenderer::with_error_sink(&gpu.device, gpu.errors.clone());
        Ok(OffscreenRenderer {
            gpu,
            renderer,
            limits,
        })
    }

    /// After a device loss, a new device (same limits) and renderer: returns true when it
    /// recreated them, and then every cloud, line set and view must be created again (the
    /// old ones are refused with `StaleCloud` / skipped rather than drawn on a dead device).
    pub fn recover(&mut self) -> Result<bool, RenderError> {
        let Some(why) = self.gpu.errors.lost() else {
            return Ok(false);
        };
        log::warn!("recreating the GPU device after it was lost: {why}");
        *self = OffscreenRenderer::with_limits(self.limits)?;
        Ok(true)
    }

    /// Fail when the device is lost or a cloud is not this renderer's.
    fn check_ready(&self, items: &[(&CloudGpu, DrawSettings)]) -> Result<(), RenderError> {
        if let Some(why) = self.gpu.errors.lost() {
            return Err(RenderError::DeviceLost(why));
        }
        if items.iter().any(|(c, _)| !self.renderer.owns(c)) {
            return Err(RenderError::StaleCloud);
        }
        Ok(())
    }

    /// `Err` when GPU errors were recorded since the count was `before`.
    fn check_errors(&self, before: usize) -> Result<(), RenderError> {
        let errors = &self.gpu.errors;
        if let Some(why) = errors.lost() {
            return Err(RenderError::DeviceLost(why));
        }
        match errors.total() - before {
            0 => Ok(()),
            count => Err(RenderError::Gpu {
                count,
                latest: errors.latest().unwrap_or_default(),
            }),
        }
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
            &Frame {
                view_proj: camera.view_proj(),
                items,
                lines,
                background,
            },
        );
        self.gpu.queue.submit([encoder.finish()]);
    }

    /// Render one frame (the view's target must have the camera's size) and return its RGBA
    /// pixels, rows top to bottom. A GPU error or loss during the frame is an `Err`.
    pub fn render_rgba(
        &self,
        view: &mut ViewResources,
        camera: &CameraView,
        items: &[(&CloudGpu, DrawSettings)],
        lines: &[&LineSetGpu],
        background: [f32; 4],
    ) -> Result<Vec<u8>, RenderError> {
        self.check_ready(items)?;
        let before = self.gpu.errors.total();
        self.renderer.resize_view(
            &self.gpu.device,
            view,
            camera.intrinsics.width,
            camera.intrinsics.height,
        );
        self.submit(view, camera, items, lines, background);
        let rgba = self.gpu.read_rgba(&view.target);
        self.check_errors(before)?;
        rgba
    }

    /// Mean milliseconds per frame over `frames` frames (each waited for), after one warm-up.
    pub fn time_frames(
        &self,
        view: &mut ViewResources,
        camera: &CameraView,
        items: &[(&CloudGpu, DrawSettings)],
        frames: usize,
    ) -> Result<f64, RenderError> {
        self.check_ready(items)?;
        let before = self.gpu.errors.total();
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
        let ms = start.elapsed().as_secs_f64() * 1000.0 / frames.max(1) as f64;
        self.check_errors(before)?;
        Ok(ms)
    }
}
