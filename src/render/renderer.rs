//! The long-lived point renderer (pipelines, bind group layouts), per-cloud GPU data (positions,
//! colours, labels, LOD order: uploaded once, in chunks), per-view GPU resources
//! (`ViewResources`: uniform slots, palette, own colour + depth target), line sets for camera
//! frustums and paths, and the `Frame` a render call draws.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use glam::Mat4;
use wgpu::util::DeviceExt;

use super::errors::{check_buffer_size, max_storage_bytes, Binding, GpuErrors, GpuEvent};
use super::gpu::{ColorMode, DrawUniforms, LineUniforms, LineVertex, Palette};
use super::packed::PackedCloud;
use super::target::{RenderTarget, COLOR_FORMAT, DEPTH_FORMAT};
use super::RenderError;
use crate::scene::PointCloud;

/// Bytes between two uniform slots (wgpu's minimum uniform offset alignment is at most 256).
const UNIFORM_SLOT: u64 = 256;
/// Upload in pieces of this many bytes so no single staging allocation is huge.
const UPLOAD_CHUNK_BYTES: usize = 16 << 20;
/// Bytes per point of the largest per-point buffer (positions, 3 x f32).
const POSITION_BYTES: u64 = 12;
/// Tells renderers apart, so a cloud uploaded by one is never drawn by another (whose device
/// may be a new one after a loss).
static NEXT_GENERATION: AtomicU64 = AtomicU64::new(1);

pub const POINTS_WGSL: &str = include_str!("../../shaders/points.wgsl");
pub const LINES_WGSL: &str = include_str!("../../shaders/lines.wgsl");

/// One frame's inputs as data (rerun's `DrawInstruction`s): the camera, the clouds with their
/// settings, the line sets and the clear colour. The app's paint callback and the offscreen
/// renderer build one and hand it to [`PointCloudRenderer::render`].
#[derive(Clone, Copy)]
pub struct Frame<'a> {
    /// World to clip space.
    pub view_proj: Mat4,
    /// The clouds to draw, each with its settings, in order (one uniform slot each).
    pub items: &'a [(&'a CloudGpu, DrawSettings)],
    /// The line sets drawn after the clouds.
    pub lines: &'a [&'a LineSetGpu],
    /// The clear colour (linear RGBA).
    pub background: [f32; 4],
}

/// Pipelines and layouts; create once per device and colour format.
pub struct PointCloudRenderer {
    points_pipeline: wgpu::RenderPipeline,
    lines_pipeline: wgpu::RenderPipeline,
    view_layout: wgpu::BindGroupLayout,
    cloud_layout: wgpu::BindGroupLayout,
    line_layout: wgpu::BindGroupLayout,
    /// Points per GPU chunk (bounded by the device's storage binding and buffer sizes).
    chunk_points: usize,
    /// The device's limits, checked before every buffer is created.
    limits: wgpu::Limits,
    /// Where the device's uncaptured errors and its loss are recorded.
    errors: Arc<GpuErrors>,
    /// This renderer's id; its clouds and line sets carry it.
    generation: u64,
}

struct CloudChunk {
    len: u32,
    /// LOD order entries that fall in this chunk, as chunk-local indices.
    lod_len: u32,
    labels: wgpu::Buffer,
    colors: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// One cloud on the GPU: uploaded once; colour modes switch in the uniforms, labels can be
/// rewritten in place (painting) without touching positions.
pub struct CloudGpu {
    generation: u64,
    chunks: Vec<CloudChunk>,
    /// First point index of each chunk.
    chunk_starts: Vec<usize>,
    len: usize,
    lod_len: usize,
}

impl CloudGpu {
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Points available to motion (LOD) frames.
    pub fn lod_len(&self) -> usize {
        self.lod_len
    }

    /// How many GPU chunks (buffers per attribute, draws per frame) hold the cloud.
    pub fn chunk_count(&self) -> usize {
        self.chunks.len()
    }

    /// Overwrite the packed labels of points `first..first + labels.len()` (see `pack_labels`).
    pub fn write_labels(&self, queue: &wgpu::Queue, first: usize, labels: &[u32]) {
        self.write_per_point(queue, first, labels, |c| &c.labels);
    }

    /// Overwrite the packed colours of points `first..` (see `pack_color`).
    pub fn write_colors(&self, queue: &wgpu::Queue, first: usize, colors: &[u32]) {
        self.write_per_point(queue, first, colors, |c| &c.colors);
    }

    fn write_per_point(
        &self,
        queue: &wgpu::Queue,
        first: usize,
        values: &[u32],
        buffer: impl Fn(&CloudChunk) -> &wgpu::Buffer,
    ) {
        let end = (first + values.len()).min(self.len);
        let mut i = first;
        while i < end {
            let c = self
                .chunk_starts
                .partition_point(|&s| s <= i)
                .saturating_sub(1);
            let (start, chunk) = (self.chunk_starts[c], &self.chunks[c]);
            let chunk_end = (start + chunk.len as usize).min(end);
            let slice = &values[i - first..chunk_end - first];
            queue.write_buffer(
                buffer(chunk),
                ((i - start) * 4) as u64,
                bytemuck::cast_slice(slice),
            );
            i = chunk_end;
        }
    }
}

/// Line segments (pairs of vertices), e.g. camera frustums and the camera path, in vertex
/// buffers no larger than the device allows.
pub struct LineSetGpu {
    generation: u64,
    /// (vertex buffer, vertex count): counts are even, so no segment is split.
    chunks: Vec<(wgpu::Buffer, u32)>,
}

/// How one layer is drawn this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrawSettings {
    pub color_mode: ColorMode,
    /// Point side length in pixels.
    pub point_size: f32,
    /// Draw only this many points of the LOD order (camera moving); `None`: every point.
    pub max_points: Option<usize>,
    /// Error view: show this class's TP / FP / FN (0: every class, correct / wrong).
    pub highlight: u32,
}

impl Default for DrawSettings {
    fn default() -> Self {
        DrawSettings {
            color_mode: ColorMode::Rgb,
            point_size: 3.0,
            max_points: None,
            highlight: 0,
        }
    }
}

/// Per-view GPU resources: the view's own target, its uniform slots (one per layer drawn) and its
/// label palette. One per viewport, so several viewports can render in one submission.
pub struct ViewResources {
    pub target: RenderTarget,
    uniforms: wgpu::Buffer,
    slots: usize,
    palette: wgpu::Buffer,
    view_group: wgpu::BindGroup,
    line_uniforms: wgpu::Buffer,
    line_group: wgpu::BindGroup,
}

impl ViewResources {
    pub fn set_palette(&self, queue: &wgpu::Queue, palette: &Palette) {
        queue.write_buffer(&self.palette, 0, bytemuck::bytes_of(palette));
    }
}

impl PointCloudRenderer {
    /// The renderer for `device`, installing a new error sink on it (see `GpuErrors`): use
    /// `with_error_sink` for a second renderer on a device that has one.
    pub fn new(device: &wgpu::Device) -> PointCloudRenderer {
        PointCloudRenderer::with_error_sink(device, GpuErrors::install(device))
    }

    /// The renderer for `device`, whose errors already go to `errors`.
    pub fn with_error_sink(device: &wgpu::Device, errors: Arc<GpuErrors>) -> PointCloudRenderer {
        let storage = |binding| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only: true },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let uniform = |binding, dynamic| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::VERTEX,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: dynamic,
                min_binding_size: None,
            },
            count: None,
        };
        let view_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("points view layout"),
            entries: &[uniform(0, true), uniform(1, false)],
        });
        let cloud_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("points cloud layout"),
            entries: &[storage(2), storage(3), storage(4), storage(5)],
        });
        let line_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("lines layout"),
            entries: &[uniform(0, false)],
        });
        let points_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("points.wgsl"),
            source: wgpu::ShaderSource::Wgsl(POINTS_WGSL.into()),
        });
        let lines_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("lines.wgsl"),
            source: wgpu::ShaderSource::Wgsl(LINES_WGSL.into()),
        });
        let points_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("points pipeline layout"),
            bind_group_layouts: &[Some(&view_layout), Some(&cloud_layout)],
            immediate_size: 0,
        });
        let lines_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("lines pipeline layout"),
            bind_group_layouts: &[Some(&line_layout)],
            immediate_size: 0,
        });
        let depth = wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: wgpu::StencilState::default(),
            bias: wgpu::DepthBiasState::default(),
        };
        let targets = [Some(wgpu::ColorTargetState {
            format: COLOR_FORMAT,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let points_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("points pipeline"),
            layout: Some(&points_layout),
            vertex: wgpu::VertexState {
                module: &points_module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(depth.clone()),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &points_module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &targets,
            }),
            multiview_mask: None,
            cache: None,
        });
        let line_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Unorm8x4];
        let line_buffers = [Some(wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<LineVertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &line_attributes,
        })];
        let lines_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("lines pipeline"),
            layout: Some(&lines_layout),
            vertex: wgpu::VertexState {
                module: &lines_module,
                entry_point: Some("vs_main"),
                compilation_options: Default::default(),
                buffers: &line_buffers,
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::LineList,
                ..Default::default()
            },
            depth_stencil: Some(depth),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &lines_module,
                entry_point: Some("fs_main"),
                compilation_options: Default::default(),
                targets: &targets,
            }),
            multiview_mask: None,
            cache: None,
        });
        let limits = device.limits();
        let chunk_points = (max_storage_bytes(&limits) / POSITION_BYTES).clamp(1, 1 << 24) as usize;
        PointCloudRenderer {
            points_pipeline,
            lines_pipeline,
            view_layout,
            cloud_layout,
            line_layout,
            chunk_points,
            limits,
            errors,
            generation: NEXT_GENERATION.fetch_add(1, Ordering::Relaxed),
        }
    }

    /// The sink of this renderer's device errors (shared with whoever installed it).
    pub fn gpu_errors(&self) -> &Arc<GpuErrors> {
        &self.errors
    }

    /// The GPU errors recorded since the last call, and how many more were only counted.
    pub fn take_gpu_errors(&self) -> (Vec<GpuEvent>, usize) {
        self.errors.take()
    }

    /// Why the device was lost, once it is (nothing drawn on it will show any more).
    pub fn device_lost(&self) -> Option<String> {
        self.errors.lost()
    }

    /// The device limits this renderer checks buffers against.
    pub fn limits(&self) -> &wgpu::Limits {
        &self.limits
    }

    /// Use smaller chunks than the device allows (tests exercise multi-chunk clouds with it).
    pub fn with_chunk_points(mut self, points: usize) -> PointCloudRenderer {
        self.chunk_points = points.clamp(1, self.chunk_points);
        self
    }

    /// Points per GPU chunk on this device.
    pub fn chunk_points(&self) -> usize {
        self.chunk_points
    }

    /// Per-view GPU resources with a target of `width` x `height` pixels.
    pub fn create_view(
        &self,
        device: &wgpu::Device,
        width: u32,
        height: u32,
        palette: &Palette,
    ) -> ViewResources {
        let target = RenderTarget::new(device, width, height);
        let slots = 4;
        let uniforms = self.uniform_slots(device, slots);
        let palette = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("label palette"),
            contents: bytemuck::bytes_of(palette),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let view_group = self.view_group(device, &uniforms, &palette);
        let line_uniforms = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("line uniforms"),
            size: std::mem::size_of::<LineUniforms>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let line_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("line group"),
            layout: &self.line_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: line_uniforms.as_entire_binding(),
            }],
        });
        ViewResources {
            target,
            uniforms,
            slots,
            palette,
            view_group,
            line_uniforms,
            line_group,
        }
    }

    /// Resize a view's target (no-op when the size is unchanged).
    pub fn resize_view(
        &self,
        device: &wgpu::Device,
        view: &mut ViewResources,
        width: u32,
        height: u32,
    ) {
        if !view.target.fits(device, width, height) {
            view.target = RenderTarget::new(device, width, height);
        }
    }

    fn uniform_slots(&self, device: &wgpu::Device, slots: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw uniforms"),
            size: UNIFORM_SLOT * slots as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn view_group(
        &self,
        device: &wgpu::Device,
        uniforms: &wgpu::Buffer,
        palette: &wgpu::Buffer,
    ) -> wgpu::BindGroup {
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("points view group"),
            layout: &self.view_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: uniforms,
                        offset: 0,
                        size: wgpu::BufferSize::new(std::mem::size_of::<DrawUniforms>() as u64),
                    }),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: palette.as_entire_binding(),
                },
            ],
        })
    }

    /// Upload a cloud once: positions straight from `cloud`, colours, labels and LOD order from
    /// `draw`, split into chunks the device can bind, each written in pieces.
    pub fn upload_cloud(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        cloud: &PointCloud,
        draw: &PackedCloud,
    ) -> Result<CloudGpu, RenderError> {
        let n = cloud.len();
        if draw.colors.len() != n || draw.labels.len() != n {
            return Err(RenderError::PackedCloudMismatch {
                points: n,
                colors: draw.colors.len(),
                labels: draw.labels.len(),
            });
        }
        let mut chunks = Vec::new();
        let mut chunk_starts = Vec::new();
        let mut start = 0;
        while start < n || (n == 0 && chunks.is_empty()) {
            let end = (start + self.chunk_points).min(n);
            let local_order: Vec<u32> = draw
                .lod_order
                .iter()
                .filter(|&&i| (start..end).contains(&(i as usize)))
                .map(|&i| i - start as u32)
                .collect();
            let upload =
                |what, bytes: &[u8]| upload_buffer(device, queue, &self.limits, what, bytes);
            let positions = upload(
                "positions",
                bytemuck::cast_slice(&cloud.positions[start..end]),
            )?;
            let colors = upload("colours", bytemuck::cast_slice(&draw.colors[start..end]))?;
            let labels = upload("labels", bytemuck::cast_slice(&draw.labels[start..end]))?;
            let order = upload("lod order", bytemuck::cast_slice(&local_order))?;
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("points cloud group"),
                layout: &self.cloud_layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: positions.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 3,
                        resource: colors.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 4,
                        resource: labels.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 5,
                        resource: order.as_entire_binding(),
                    },
                ],
            });
            chunks.push(CloudChunk {
                len: (end - start) as u32,
                lod_len: local_order.len() as u32,
                labels,
                colors,
                bind_group,
            });
            chunk_starts.push(start);
            if n == 0 {
                break;
            }
            start = end;
        }
        Ok(CloudGpu {
            generation: self.generation,
            chunks,
            chunk_starts,
            len: n,
            lod_len: draw.lod_order.len(),
        })
    }

    /// Upload line segments (consecutive vertex pairs; an odd last vertex is dropped), in as
    /// many vertex buffers as the device's `max_buffer_size` needs.
    pub fn upload_lines(&self, device: &wgpu::Device, vertices: &[LineVertex]) -> LineSetGpu {
        let vertex_bytes = std::mem::size_of::<LineVertex>() as u64;
        let per_buffer = ((self.limits.max_buffer_size / vertex_bytes) / 2 * 2).clamp(2, 1 << 24);
        let segments = &vertices[..vertices.len() / 2 * 2];
        let chunks = segments
            .chunks(per_buffer as usize)
            .map(|part| {
                let buffer = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("lines"),
                    contents: bytemuck::cast_slice(part),
                    usage: wgpu::BufferUsages::VERTEX,
                });
                (buffer, part.len() as u32)
            })
            .collect();
        LineSetGpu {
            generation: self.generation,
            chunks,
        }
    }

    /// True when `cloud` was uploaded by this renderer (else it lives on another, possibly
    /// lost, device and is not drawn).
    pub fn owns(&self, cloud: &CloudGpu) -> bool {
        cloud.generation == self.generation
    }

    /// Record `frame` into `encoder`: clear `view`'s target to the frame's background, draw
    /// each (cloud, settings) with its `view_proj`, then the line sets, all depth-tested.
    pub fn render(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        view: &mut ViewResources,
        frame: &Frame,
    ) {
        let Frame {
            view_proj,
            items,
            lines,
            background,
        } = *frame;
        // Clouds of another renderer (a lost device's) would be a validation error: skip them.
        let stale = items.iter().filter(|(c, _)| !self.owns(c)).count();
        if stale > 0 {
            log::warn!("skipping {stale} cloud(s) uploaded by another renderer");
        }
        let items: Vec<(&CloudGpu, DrawSettings)> = items
            .iter()
            .filter(|(c, _)| self.owns(c))
            .copied()
            .collect();
        let max_slots = (self.limits.max_buffer_size / UNIFORM_SLOT).max(1) as usize;
        let items = &items[..items.len().min(max_slots)];
        if items.len() > view.slots {
            view.slots = items.len().next_power_of_two().min(max_slots);
            view.uniforms = self.uniform_slots(device, view.slots);
            view.view_group = self.view_group(device, &view.uniforms, &view.palette);
        }
        let viewport = [view.target.width as f32, view.target.height as f32];
        let mut counts = Vec::with_capacity(items.len());
        for (slot, (cloud, s)) in items.iter().enumerate() {
            let lod = s.max_points.filter(|&k| k < cloud.len && cloud.lod_len > 0);
            let u = DrawUniforms {
                view_proj: view_proj.to_cols_array_2d(),
                viewport,
                point_size: s.point_size.max(1.0),
                color_mode: s.color_mode.shader_value(),
                use_order: lod.is_some() as u32,
                highlight: s.highlight,
                _pad: [0; 2],
            };
            queue.write_buffer(
                &view.uniforms,
                slot as u64 * UNIFORM_SLOT,
                bytemuck::bytes_of(&u),
            );
            counts.push(lod);
        }
        queue.write_buffer(
            &view.line_uniforms,
            0,
            bytemuck::bytes_of(&LineUniforms {
                view_proj: view_proj.to_cols_array_2d(),
            }),
        );
        let [r, g, b, a] = background.map(f64::from);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("points pass"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &view.target.color_view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color { r, g, b, a }),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &view.target.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.points_pipeline);
        for (slot, ((cloud, _), lod)) in items.iter().zip(&counts).enumerate() {
            pass.set_bind_group(0, &view.view_group, &[(slot as u64 * UNIFORM_SLOT) as u32]);
            for chunk in &cloud.chunks {
                let count = match lod {
                    // each chunk draws its share of the k sample points
                    Some(k) => ((*k as u64 * chunk.len as u64).div_ceil(cloud.len.max(1) as u64)
                        as u32)
                        .min(chunk.lod_len),
                    None => chunk.len,
                };
                if count > 0 {
                    pass.set_bind_group(1, &chunk.bind_group, &[]);
                    pass.draw(0..6, 0..count);
                }
            }
        }
        let lines: Vec<_> = lines
            .iter()
            .filter(|l| l.generation == self.generation && !l.chunks.is_empty())
            .collect();
        if !lines.is_empty() {
            pass.set_pipeline(&self.lines_pipeline);
            pass.set_bind_group(0, &view.line_group, &[]);
            for (buffer, count) in lines.iter().flat_map(|l| &l.chunks) {
                pass.set_vertex_buffer(0, buffer.slice(..));
                pass.draw(0..*count, 0..1);
            }
        }
    }
}

/// A storage buffer filled in pieces of `UPLOAD_CHUNK_BYTES` (never empty: wgpu bindings need
/// a non-zero size), after checking its size against the device's limits.
fn upload_buffer(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    limits: &wgpu::Limits,
    label: &'static str,
    bytes: &[u8],
) -> Result<wgpu::Buffer, RenderError> {
    let size = (bytes.len().max(4) as u64).next_multiple_of(4);
    check_buffer_size(limits, label, size, Binding::Storage)?;
    let buffer = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    for (i, piece) in bytes.chunks(UPLOAD_CHUNK_BYTES).enumerate() {
        queue.write_buffer(&buffer, (i * UPLOAD_CHUNK_BYTES) as u64, piece);
    }
    Ok(buffer)
}
