//! GPU errors on a real adapter (lavapipe in CI): a cloud larger than a device's lowered
//! buffer limits renders in chunks exactly like on a default device (painting across chunks
//! too), a validation error reaches our handler instead of wgpu's panicking default, and a
//! destroyed device is recorded as lost and recreated by `OffscreenRenderer::recover`.
#![cfg(feature = "render")]

use tourlabel::labels::LabelTable;
use tourlabel::render::pack_labels;
use tourlabel::render::OffscreenRenderer;
use tourlabel::render::{check_buffer_size, Binding};
use tourlabel::render::{
    Bounds, CameraView, ColorMode, DrawSettings, GpuEventKind, OrbitCamera, PackedCloud, Palette,
    RenderError, UpAxis,
};
use tourlabel::scene::PointCloud;

const BACKGROUND: [f32; 4] = [0.0, 0.0, 0.0, 1.0];
/// The lowered limits: 2 MiB per bound storage buffer, 4 MiB per buffer.
const STORAGE_LIMIT: u64 = 2 << 20;
const BUFFER_LIMIT: u64 = 4 << 20;
/// 2.5 million points: 30 MB of positions, 15 times the storage limit.
const POINTS: usize = 2_500_000;

fn lowered(adapter: wgpu::Limits) -> wgpu::Limits {
    wgpu::Limits {
        max_buffer_size: BUFFER_LIMIT,
        max_storage_buffer_binding_size: STORAGE_LIMIT,
        ..adapter
    }
}

fn offscreen(limits: tourlabel::render::LimitsFn) -> OffscreenRenderer {
    OffscreenRenderer::with_limits(limits)
        .expect("a wgpu adapter is required (install mesa-vulkan-drivers, set WGPU_BACKEND=vulkan)")
}

/// `n` points on a jittered grid filling a 2 x 1.5 plane with some depth, distinct colours.
fn big_cloud(n: usize) -> PointCloud {
    let mut cloud = PointCloud::with_capacity(n);
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    for i in 0..n {
        let (x, y, z) = (next() * 2.0 - 1.0, next() * 1.5 - 0.75, next() * 0.5);
        cloud.positions.push([x, y, z]);
        cloud
            .colors
            .push([(i % 251) as u8, (i / 251 % 253) as u8, (i % 7 * 30) as u8]);
    }
    cloud.labels = Some((0..n).map(|i| 1 + (i % 5) as u32).collect());
    cloud
}

fn camera(cloud: &PointCloud, width: u32, height: u32) -> CameraView {
    let bounds = Bounds::from_points(&cloud.positions);
    let mut cam = OrbitCamera {
        up: UpAxis::PosY,
        yaw: 0.0,
        pitch: 0.0,
        ..OrbitCamera::default()
    };
    cam.fit(bounds.expect("bounds"), width as f32 / height as f32);
    cam.view(width, height, bounds)
}

/// Render `cloud` in `mode` on `off`, after overwriting the labels of `paint` (first point,
/// count) with label 9.
fn render(
    off: &OffscreenRenderer,
    cloud: &PointCloud,
    view: &CameraView,
    paint: Option<(usize, usize)>,
) -> (Vec<u8>, usize) {
    let draw = PackedCloud::build(cloud, None, 0, 1);
    let gpu = off
        .renderer
        .upload_cloud(&off.gpu.device, &off.gpu.queue, cloud, &draw)
        .expect("a cloud above the limits uploads in chunks");
    let mode = match paint {
        Some((first, count)) => {
            gpu.write_labels(&off.gpu.queue, first, &vec![pack_labels(9, 0); count]);
            ColorMode::Label
        }
        None => ColorMode::Rgb,
    };
    let palette = Palette::from_table(&LabelTable::builtin(), &[]);
    let mut target = off.renderer.create_view(
        &off.gpu.device,
        view.intrinsics.width,
        view.intrinsics.height,
        &palette,
    );
    let settings = DrawSettings {
        color_mode: mode,
        point_size: 1.0,
        ..DrawSettings::default()
    };
    let rgba = off
        .render_rgba(&mut target, view, &[(&gpu, settings)], &[], BACKGROUND)
        .expect("render without GPU errors");
    (rgba, gpu.chunk_count())
}

#[test]
fn a_cloud_above_the_buffer_limits_renders_in_chunks_like_on_a_default_device() {
    let limited = offscreen(lowered);
    let limits = limited.gpu.device.limits();
    assert_eq!(
        limits.max_buffer_size, BUFFER_LIMIT,
        "the device took the lowered limits"
    );
    let cloud = big_cloud(POINTS);
    // the cloud's positions in one buffer would be refused on this device
    assert!(check_buffer_size(&limits, "positions", POINTS as u64 * 12, Binding::Storage).is_err());
    // 1200 x 900 RGBA is 4.3 MB, above max_buffer_size too: read back in two bands
    let view = camera(&cloud, 1200, 900);
    let (img, chunks) = render(&limited, &cloud, &view, None);
    assert_eq!(
        chunks,
        (POINTS * 12).div_ceil(STORAGE_LIMIT as usize / 12 * 12)
    );
    assert!(chunks >= 15, "{chunks} chunks");
    let default = offscreen(|adapter| adapter);
    let (reference, reference_chunks) = render(&default, &cloud, &view, None);
    assert!(reference_chunks < chunks);
    let lit = img.chunks_exact(4).filter(|p| p[..3] != [0, 0, 0]).count();
    assert!(
        lit > 250_000,
        "the cloud covers much of the view ({lit} pixels lit)"
    );
    assert!(img == reference, "chunked and whole renders differ");

    // painting a range that spans several chunk boundaries recolours the same pixels
    let paint = Some((100_000, 600_000));
    let (painted, _) = render(&limited, &cloud, &view, paint);
    let (painted_reference, _) = render(&default, &cloud, &view, paint);
    let nine = LabelTable::builtin().color(9);
    let n = painted.chunks_exact(4).filter(|p| p[..3] == nine).count();
    assert!(n > 50_000, "painted points show ({n} pixels)");
    assert!(painted == painted_reference, "painted renders differ");

    for off in [&limited, &default] {
        let (events, dropped) = off.renderer.take_gpu_errors();
        assert!(events.is_empty() && dropped == 0, "GPU errors: {events:?}");
    }
}

#[test]
fn a_validation_error_goes_to_the_handler_instead_of_panicking() {
    let off = offscreen(lowered);
    // MAP_READ may only go with COPY_DST: wgpu's default handler would panic here
    let _bad = off.gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("deliberately bad"),
        size: 256,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    // and a buffer above max_buffer_size
    let _huge = off.gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("deliberately huge"),
        size: BUFFER_LIMIT * 2,
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let (events, _) = off.renderer.take_gpu_errors();
    assert_eq!(events.len(), 2, "{events:?}");
    assert!(events.iter().all(|e| e.kind == GpuEventKind::Validation));
    let shown = events[0].to_string();
    assert!(
        shown.starts_with("GPU validation error") && shown.contains("deliberately bad"),
        "{shown}"
    );
    assert!(
        events[1].to_string().contains("deliberately huge"),
        "{}",
        events[1]
    );
    assert!(off.renderer.device_lost().is_none());
    // the device still works
    let cloud = big_cloud(1000);
    let view = camera(&cloud, 64, 48);
    let (img, _) = render(&off, &cloud, &view, None);
    assert!(img.chunks_exact(4).any(|p| p[..3] != [0, 0, 0]));
}

#[test]
fn a_destroyed_device_is_recorded_as_lost_and_recreated() {
    let mut off = offscreen(lowered);
    let cloud = big_cloud(300_000);
    let view = camera(&cloud, 160, 120);
    let (before, chunks) = render(&off, &cloud, &view, None);
    assert!(chunks > 1);
    let draw = PackedCloud::build(&cloud, None, 0, 1);
    let old_cloud = off
        .renderer
        .upload_cloud(&off.gpu.device, &off.gpu.queue, &cloud, &draw)
        .expect("upload");
    let palette = Palette::from_table(&LabelTable::builtin(), &[]);
    let mut old_view = off
        .renderer
        .create_view(&off.gpu.device, 160, 120, &palette);

    off.gpu.device.destroy();
    // the loss is reported once the queue is idle, from a poll
    let _ = off.gpu.wait();
    let lost = off.renderer.device_lost().expect("the loss is recorded");
    assert!(lost.contains("destroyed"), "{lost}");
    let (events, _) = off.renderer.take_gpu_errors();
    assert!(events.iter().any(|e| e.kind == GpuEventKind::DeviceLost));
    let s = DrawSettings::default();
    match off.render_rgba(&mut old_view, &view, &[(&old_cloud, s)], &[], BACKGROUND) {
        Err(RenderError::DeviceLost(_)) => {}
        other => panic!("expected DeviceLost, got {:?}", other.map(|v| v.len())),
    }

    assert!(off.recover().expect("a new device"), "recreated");
    assert!(!off.recover().expect("no-op"), "only once per loss");
    // a cloud of the old device is refused, not drawn on the new one
    let mut new_view = off
        .renderer
        .create_view(&off.gpu.device, 160, 120, &palette);
    match off.render_rgba(&mut new_view, &view, &[(&old_cloud, s)], &[], BACKGROUND) {
        Err(RenderError::StaleCloud) => {}
        other => panic!("expected StaleCloud, got {:?}", other.map(|v| v.len())),
    }
    let (after, _) = render(&off, &cloud, &view, None);
    assert!(
        after == before,
        "the recreated device renders the same image"
    );
    assert!(off.renderer.take_gpu_errors().0.is_empty());
}
