//! The one bridge between egui and the renderer: GPU resources live in egui_wgpu's
//! `callback_resources`; a paint callback renders the layers into the view's own colour + depth
//! target in `prepare` and composites that target into egui's pass in `paint`.

use std::collections::HashMap;
use std::sync::Arc;

use egui_wgpu::wgpu;
use glam::Mat4;

use crate::render::Compositor;
use crate::render::LineSetGpu;
use crate::render::{
    CloudGpu, DrawSettings, GpuErrors, Palette, PointCloudRenderer, ViewResources,
};

pub use crate::session::LayerId;

/// Identifies a viewport (side-by-side views each have their own target).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ViewId(pub u32);

struct ViewSlot {
    view: ViewResources,
    composite_group: wgpu::BindGroup,
}

/// Everything on the GPU the viewer owns, stored in egui_wgpu's callback resources.
pub struct ViewerGpu {
    pub renderer: Arc<PointCloudRenderer>,
    compositor: Compositor,
    views: HashMap<ViewId, ViewSlot>,
    clouds: HashMap<LayerId, CloudGpu>,
    lines: HashMap<LayerId, LineSetGpu>,
}

impl ViewerGpu {
    /// Create the renderer for `render_state`'s device and put it into its callback resources;
    /// the returned handle uploads clouds (from any thread) with matching layouts. Installs the
    /// error sink on eframe's device, so a GPU error is shown instead of wgpu's default panic.
    pub fn install(render_state: &egui_wgpu::RenderState) -> Arc<PointCloudRenderer> {
        let errors = GpuErrors::install(&render_state.device);
        let renderer = Arc::new(PointCloudRenderer::with_error_sink(
            &render_state.device,
            errors,
        ));
        let compositor = Compositor::new(&render_state.device, render_state.target_format);
        let gpu = ViewerGpu {
            renderer: renderer.clone(),
            compositor,
            views: HashMap::new(),
            clouds: HashMap::new(),
            lines: HashMap::new(),
        };
        render_state.renderer.write().callback_resources.insert(gpu);
        renderer
    }

    /// Register an uploaded cloud (and its camera lines) for a layer.
    pub fn insert_layer(
        render_state: &egui_wgpu::RenderState,
        id: LayerId,
        cloud: CloudGpu,
        lines: Option<LineSetGpu>,
    ) {
        if let Some(gpu) = render_state
            .renderer
            .write()
            .callback_resources
            .get_mut::<ViewerGpu>()
        {
            gpu.clouds.insert(id, cloud);
            if let Some(l) = lines {
                gpu.lines.insert(id, l);
            }
        }
    }

    /// Rewrite the packed labels of points `first..` of a layer (after painting).
    pub fn write_labels(
        render_state: &egui_wgpu::RenderState,
        id: LayerId,
        first: usize,
        packed: &[u32],
    ) {
        Self::with_cloud(render_state, id, |cloud, queue| {
            cloud.write_labels(queue, first, packed)
        });
    }

    /// Rewrite the packed colours of points `first..` of a layer (superpoint colours on / off).
    pub fn write_colors(
        render_state: &egui_wgpu::RenderState,
        id: LayerId,
        first: usize,
        packed: &[u32],
    ) {
        Self::with_cloud(render_state, id, |cloud, queue| {
            cloud.write_colors(queue, first, packed)
        });
    }

    /// Run `f` on a layer's uploaded cloud, if the viewer has it.
    fn with_cloud(
        render_state: &egui_wgpu::RenderState,
        id: LayerId,
        f: impl FnOnce(&CloudGpu, &wgpu::Queue),
    ) {
        if let Some(gpu) = render_state
            .renderer
            .read()
            .callback_resources
            .get::<ViewerGpu>()
        {
            if let Some(cloud) = gpu.clouds.get(&id) {
                f(cloud, &render_state.queue);
            }
        }
    }

    /// Free a layer's GPU data.
    pub fn remove_layer(render_state: &egui_wgpu::RenderState, id: LayerId) {
        if let Some(gpu) = render_state
            .renderer
            .write()
            .callback_resources
            .get_mut::<ViewerGpu>()
        {
            gpu.clouds.remove(&id);
            gpu.lines.remove(&id);
        }
    }
}

/// One frame of one viewport, handed to egui as a paint callback.
pub struct ViewCallback {
    pub view_id: ViewId,
    pub view_proj: Mat4,
    /// Target size in physical pixels.
    pub size_px: [u32; 2],
    pub layers: Vec<(LayerId, DrawSettings)>,
    pub line_layers: Vec<LayerId>,
    pub palette: Palette,
    pub background: [f32; 4],
}

impl egui_wgpu::CallbackTrait for ViewCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &egui_wgpu::ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut egui_wgpu::CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(gpu) = resources.get_mut::<ViewerGpu>() else {
            return Vec::new();
        };
        let [w, h] = self.size_px;
        let ViewerGpu {
            renderer,
            compositor,
            views,
            clouds,
            lines,
        } = gpu;
        let slot = views.entry(self.view_id).or_insert_with(|| {
            let view = renderer.create_view(device, w, h, &self.palette);
            let composite_group = compositor.bind_target(device, &view.target);
            ViewSlot {
                view,
                composite_group,
            }
        });
        if !slot.view.target.fits(device, w, h) {
            renderer.resize_view(device, &mut slot.view, w, h);
            slot.composite_group = compositor.bind_target(device, &slot.view.target);
        }
        slot.view.set_palette(queue, &self.palette);
        let items: Vec<(&CloudGpu, DrawSettings)> = self
            .layers
            .iter()
            .filter_map(|(id, s)| clouds.get(id).map(|c| (c, *s)))
            .collect();
        let line_sets: Vec<&LineSetGpu> = self
            .line_layers
            .iter()
            .filter_map(|id| lines.get(id))
            .collect();
        renderer.render(
            device,
            queue,
            encoder,
            &mut slot.view,
            &crate::render::Frame {
                view_proj: self.view_proj,
                items: &items,
                lines: &line_sets,
                background: self.background,
            },
        );
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &egui_wgpu::CallbackResources,
    ) {
        let Some(gpu) = resources.get::<ViewerGpu>() else {
            return;
        };
        if let Some(slot) = gpu.views.get(&self.view_id) {
            gpu.compositor.paint(pass, &slot.composite_group);
        }
    }
}
