//! A wgpu device without a window or surface (its errors go to a `GpuErrors` sink), and
//! read-back of a render target as RGBA pixels, in bands that fit the device's buffer limit.

use std::sync::Arc;

use super::errors::{check_buffer_size, poll_wait, Binding, GpuErrors};
use super::target::RenderTarget;
use super::RenderError;

/// How the device's limits are chosen from the adapter's (tests lower them).
pub type LimitsFn = fn(wgpu::Limits) -> wgpu::Limits;

/// Device and queue on the first adapter wgpu finds (honours `WGPU_BACKEND`, e.g. `vulkan`
/// for Mesa's lavapipe).
pub struct HeadlessGpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub adapter_info: wgpu::AdapterInfo,
    /// The device's uncaptured errors and its loss (installed at creation).
    pub errors: Arc<GpuErrors>,
}

impl HeadlessGpu {
    /// A device with every limit the adapter offers.
    pub fn new() -> Result<HeadlessGpu, RenderError> {
        HeadlessGpu::with_limits(|adapter| adapter)
    }

    /// A device with the limits `limits` makes of the adapter's (e.g. a lowered
    /// `max_buffer_size`, so tests reach the limits with a modest cloud).
    pub fn with_limits(limits: LimitsFn) -> Result<HeadlessGpu, RenderError> {
        pollster::block_on(Self::new_async(limits))
    }

    async fn new_async(limits: LimitsFn) -> Result<HeadlessGpu, RenderError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = instance
            .request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                apply_limit_buckets: false,
            })
            .await
            .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let adapter_info = adapter.get_info();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("tourlabel headless"),
                required_features: wgpu::Features::empty(),
                required_limits: limits(adapter.limits()),
                ..Default::default()
            })
            .await
            .map_err(|e| RenderError::RequestDevice(e.to_string()))?;
        let errors = GpuErrors::install(&device);
        Ok(HeadlessGpu {
            device,
            queue,
            adapter_info,
            errors,
        })
    }

    /// Copy `target`'s colour to the CPU: `width * height * 4` bytes, rows top to bottom.
    pub fn read_rgba(&self, target: &RenderTarget) -> Result<Vec<u8>, RenderError> {
        read_rgba(&self.device, &self.queue, target)
    }

    /// Block until all submitted work has finished.
    pub fn wait(&self) -> Result<(), RenderError> {
        poll_wait(&self.device)
    }
}

/// Copy a target's colour texture into CPU memory (RGBA8, tightly packed rows), in bands of
/// rows whose staging buffer fits the device's `max_buffer_size`.
pub fn read_rgba(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    target: &RenderTarget,
) -> Result<Vec<u8>, RenderError> {
    let (w, h) = (target.width, target.height);
    let row = w * 4;
    let padded = row.next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
    let limits = device.limits();
    check_buffer_size(&limits, "readback row", padded as u64, Binding::None)?;
    let band_rows = (limits.max_buffer_size / padded as u64).clamp(1, h.max(1) as u64) as u32;
    let mut out = Vec::with_capacity((row * h) as usize);
    let mut y0 = 0;
    while y0 < h {
        let rows = band_rows.min(h - y0);
        read_band(device, queue, target, y0, rows, padded, &mut out)?;
        y0 += rows;
    }
    Ok(out)
}

/// Append rows `y0..y0 + rows` of `target` to `out`.
fn read_band(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    target: &RenderTarget,
    y0: u32,
    rows: u32,
    padded: u32,
    out: &mut Vec<u8>,
) -> Result<(), RenderError> {
    let row = target.width * 4;
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: padded as u64 * rows as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("readback"),
    });
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture: &target.color,
            mip_level: 0,
            origin: wgpu::Origin3d { x: 0, y: y0, z: 0 },
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer: &buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded),
                rows_per_image: Some(rows),
            },
        },
        wgpu::Extent3d {
            width: target.width,
            height: rows,
            depth_or_array_layers: 1,
        },
    );
    queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    poll_wait(device)?;
    rx.try_recv()
        .map_err(|_| RenderError::Readback("the GPU never finished the copy".into()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    {
        let view = buffer
            .slice(..)
            .get_mapped_range()
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        for y in 0..rows as usize {
            let start = y * padded as usize;
            out.extend_from_slice(&view[start..start + row as usize]);
        }
    }
    buffer.unmap();
    Ok(())
}
