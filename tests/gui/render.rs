//! Offscreen render tests on a real wgpu adapter (lavapipe in CI: WGPU_BACKEND=vulkan with
//! mesa-vulkan-drivers). They fail, never skip, when no adapter exists. Expected pixels come
//! from projecting with the same camera maths, and the COLMAP test from the pinhole formula.
#![cfg(feature = "render")]

use glam::{DQuat, DVec3, Vec2, Vec3};
use tourlabel::labels::LabelTable;
use tourlabel::render::OffscreenRenderer;
use tourlabel::render::{
    Bounds, CameraView, ColorMode, DrawSettings, OrbitCamera, PackedCloud, Palette, UpAxis,
};
use tourlabel::scene::{Camera, CameraId, Image, ImageId, PointCloud};

const BACKGROUND: [f32; 4] = [0.0, 0.0, 0.0, 1.0];

fn offscreen() -> OffscreenRenderer {
    OffscreenRenderer::new()
        .expect("a wgpu adapter is required (install mesa-vulkan-drivers, set WGPU_BACKEND=vulkan)")
}

fn pixel(rgba: &[u8], width: u32, p: Vec2) -> [u8; 3] {
    let (x, y) = (p.x.floor() as usize, p.y.floor() as usize);
    let i = (y * width as usize + x) * 4;
    [rgba[i], rgba[i + 1], rgba[i + 2]]
}

/// Centroid of the pixels with exactly this colour, and how many there are.
fn centroid(rgba: &[u8], width: u32, color: [u8; 3]) -> (Vec2, usize) {
    let mut sum = Vec2::ZERO;
    let mut n = 0;
    for (i, px) in rgba.chunks_exact(4).enumerate() {
        if px[..3] == color {
            let (x, y) = ((i % width as usize) as f32, (i / width as usize) as f32);
            sum += Vec2::new(x + 0.5, y + 0.5);
            n += 1;
        }
    }
    (sum / n.max(1) as f32, n)
}

/// Six clusters of 50 points (radius 2 cm) at known positions, labels 1..=6 (prediction),
/// ground truth equal except cluster 6 (labelled 7) and cluster 5 (unlabelled).
fn cluster_scene() -> (PointCloud, Vec<u32>, Vec<Vec3>) {
    let centres = vec![
        Vec3::new(-1.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, -1.0, 0.5),
        Vec3::new(0.5, 0.5, -1.0),
        Vec3::new(-0.6, -0.6, 0.8),
    ];
    let mut cloud = PointCloud::with_capacity(300);
    let mut pred = Vec::new();
    let mut gt = Vec::new();
    for (c, centre) in centres.iter().enumerate() {
        for k in 0..50 {
            let a = k as f32 * 0.7;
            let offset = Vec3::new(a.cos(), a.sin(), (k as f32 / 50.0) - 0.5) * 0.02;
            cloud.positions.push((*centre + offset).to_array());
            cloud.colors.push([10 * c as u8 + 5, 100, 200]);
            let label = c as u32 + 1;
            pred.push(label);
            gt.push(match label {
                5 => 0,
                6 => 7,
                l => l,
            });
        }
    }
    cloud.labels = Some(pred);
    (cloud, gt, centres)
}

#[test]
fn every_wgsl_shader_validates_with_naga() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).expect("shaders/ exists") {
        let path = entry.expect("dir entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("wgsl") {
            continue;
        }
        let source = std::fs::read_to_string(&path).expect("read shader");
        let module = naga::front::wgsl::parse_str(&source)
            .unwrap_or_else(|e| panic!("{}: {}", path.display(), e.emit_to_string(&source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {e:?}", path.display()));
        count += 1;
    }
    assert!(
        count >= 3,
        "expected points, lines and composite shaders, found {count}"
    );
}

#[test]
fn label_colours_land_where_the_camera_projects_the_clusters() {
    let off = offscreen();
    let table = LabelTable::builtin();
    let (cloud, gt, centres) = cluster_scene();
    let draw = PackedCloud::build(&cloud, Some(&gt), 1000, 1);
    let gpu_cloud = off
        .renderer
        .upload_cloud(&off.gpu.device, &off.gpu.queue, &cloud, &draw)
        .expect("upload");
    let bounds = Bounds::from_points(&cloud.positions);
    let mut cam = OrbitCamera {
        up: UpAxis::PosY,
        yaw: 0.4,
        pitch: 0.3,
        ..OrbitCamera::default()
    };
    cam.fit(bounds.expect("bounds"), 200.0 / 160.0);
    let view = cam.view(200, 160, bounds);
    let mut target =
        off.renderer
            .create_view(&off.gpu.device, 200, 160, &Palette::from_table(&table, &[]));
    let settings = |color_mode| DrawSettings {
        color_mode,
        point_size: 4.0,
        max_points: None,
        highlight: 0,
    };

    let label = off
        .render_rgba(
            &mut target,
            &view,
            &[(&gpu_cloud, settings(ColorMode::Label))],
            &[],
            BACKGROUND,
        )
        .expect("render");
    let gt_img = off
        .render_rgba(
            &mut target,
            &view,
            &[(&gpu_cloud, settings(ColorMode::GroundTruth))],
            &[],
            BACKGROUND,
        )
        .expect("render");
    let err = off
        .render_rgba(
            &mut target,
            &view,
            &[(&gpu_cloud, settings(ColorMode::Error))],
            &[],
            BACKGROUND,
        )
        .expect("render");
    let rgb = off
        .render_rgba(
            &mut target,
            &view,
            &[(&gpu_cloud, settings(ColorMode::Rgb))],
            &[],
            BACKGROUND,
        )
        .expect("render");
    for (c, centre) in centres.iter().enumerate() {
        let p = view.project(*centre).expect("cluster visible").pixel;
        let id = c as u32 + 1;
        assert_eq!(
            pixel(&label, 200, p),
            table.color(id),
            "cluster {id} at {p} in label mode"
        );
        let gt_id = gt[c * 50];
        assert_eq!(
            pixel(&gt_img, 200, p),
            table.color(gt_id),
            "cluster {id} at {p} in ground-truth mode"
        );
        let expected_err = match gt_id {
            0 => tourlabel::render::ERROR_UNLABELLED,
            g if g == id => tourlabel::render::ERROR_CORRECT,
            _ => tourlabel::render::ERROR_WRONG,
        };
        assert_eq!(
            pixel(&err, 200, p),
            expected_err,
            "cluster {id} in error view"
        );
        assert_eq!(
            pixel(&rgb, 200, p),
            [10 * c as u8 + 5, 100, 200],
            "cluster {id} in rgb mode"
        );
    }
    // far from every cluster: background
    assert_eq!(pixel(&label, 200, Vec2::new(1.0, 1.0)), [0, 0, 0]);
}

/// Background ground truth in the error view: predicted unlabeled (or background) is correct, as
/// the IoU counts it; predicted as an object label it is wrong (a false positive).
#[test]
fn error_view_shows_background_left_alone_as_correct() {
    let off = offscreen();
    let table = LabelTable::builtin();
    let bg = tourlabel::labels::BACKGROUND;
    let (mut cloud, _, centres) = cluster_scene();
    // clusters: pred 0, pred background, pred bed, ... all on background ground truth
    let preds = [0, bg, 1, 0, bg, 1];
    cloud.labels = Some((0..300).map(|i| preds[i / 50]).collect());
    let gt = vec![bg; 300];
    let draw = PackedCloud::build(&cloud, Some(&gt), 1000, 1);
    let gpu_cloud = off
        .renderer
        .upload_cloud(&off.gpu.device, &off.gpu.queue, &cloud, &draw)
        .expect("upload");
    let bounds = Bounds::from_points(&cloud.positions);
    let mut cam = OrbitCamera {
        up: UpAxis::PosY,
        yaw: 0.4,
        pitch: 0.3,
        ..OrbitCamera::default()
    };
    cam.fit(bounds.expect("bounds"), 200.0 / 160.0);
    let view = cam.view(200, 160, bounds);
    let mut target =
        off.renderer
            .create_view(&off.gpu.device, 200, 160, &Palette::from_table(&table, &[]));
    let settings = DrawSettings {
        color_mode: ColorMode::Error,
        point_size: 4.0,
        max_points: None,
        highlight: 0,
    };
    let err = off
        .render_rgba(
            &mut target,
            &view,
            &[(&gpu_cloud, settings)],
            &[],
            BACKGROUND,
        )
        .expect("render");
    for (c, centre) in centres.iter().enumerate() {
        let p = view.project(*centre).expect("cluster visible").pixel;
        let expected = if preds[c] == 1 {
            tourlabel::render::ERROR_WRONG
        } else {
            tourlabel::render::ERROR_CORRECT
        };
        assert_eq!(
            pixel(&err, 200, p),
            expected,
            "cluster {c} (pred {})",
            preds[c]
        );
    }
}

#[test]
fn colmap_camera_render_puts_points_where_the_pinhole_model_says() {
    let off = offscreen();
    let camera = Camera::pinhole(CameraId(1), 160, 120, 150.0, 140.0, 70.0, 65.0);
    let image = Image {
        id: ImageId(1),
        rotation: DQuat::from_euler(glam::EulerRot::YXZ, 0.4, -0.2, 0.1),
        translation: DVec3::new(0.1, -0.2, 3.0),
        camera_id: camera.id,
        name: "frame_0001.jpg".into(),
        keypoints: vec![],
    };
    let world = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(0.4, 0.3, -0.2),
        DVec3::new(-0.5, -0.2, 0.3),
        DVec3::new(0.3, -0.4, 0.5),
    ];
    let colors = [[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 0]];
    let mut cloud = PointCloud::with_capacity(4);
    for (p, c) in world.iter().zip(colors) {
        cloud.positions.push(p.as_vec3().to_array());
        cloud.colors.push(c);
    }
    let draw = PackedCloud::build(&cloud, None, 10, 1);
    let gpu_cloud = off
        .renderer
        .upload_cloud(&off.gpu.device, &off.gpu.queue, &cloud, &draw)
        .expect("upload");
    let view = CameraView::from_colmap(
        &image,
        &camera,
        160,
        120,
        Bounds::from_points(&cloud.positions),
    );
    let mut target = off.renderer.create_view(
        &off.gpu.device,
        160,
        120,
        &Palette::from_table(&LabelTable::builtin(), &[]),
    );
    let settings = DrawSettings {
        color_mode: ColorMode::Rgb,
        point_size: 3.0,
        max_points: None,
        highlight: 0,
    };
    let rgba = off
        .render_rgba(
            &mut target,
            &view,
            &[(&gpu_cloud, settings)],
            &[],
            BACKGROUND,
        )
        .expect("render");
    for (p, c) in world.iter().zip(colors) {
        let cam = image.world_to_camera(*p);
        let expected = camera
            .project(cam)
            .expect("in front of the camera")
            .as_vec2();
        let by_hand = Vec2::new(
            (150.0 * cam.x / cam.z + 70.0) as f32,
            (140.0 * cam.y / cam.z + 65.0) as f32,
        );
        assert!(
            (expected - by_hand).length() < 1e-3,
            "Camera::project is the pinhole formula"
        );
        let (found, n) = centroid(&rgba, 160, c);
        assert_eq!(
            n, 9,
            "a 3 px point covers 3x3 pixels, colour {c:?} at {expected}"
        );
        assert!(
            (found - expected).length() <= 1.0,
            "colour {c:?}: rendered at {found}, pinhole model says {expected}"
        );
    }
}

#[test]
fn a_near_point_hides_a_far_one_whatever_the_draw_order() {
    let off = offscreen();
    let cam = OrbitCamera {
        up: UpAxis::PosY,
        target: Vec3::ZERO,
        distance: 4.0,
        yaw: 0.0,
        pitch: 0.0,
        ..OrbitCamera::default()
    };
    let eye = cam.eye();
    let near_p = eye + (Vec3::ZERO - eye) * 0.5;
    let make = |p: Vec3, c: [u8; 3]| {
        let mut cloud = PointCloud::with_capacity(1);
        cloud.positions.push(p.to_array());
        cloud.colors.push(c);
        cloud
    };
    let near = make(near_p, [255, 0, 0]);
    let far = make(Vec3::ZERO, [0, 0, 255]);
    let upload = |c: &PointCloud| {
        off.renderer
            .upload_cloud(
                &off.gpu.device,
                &off.gpu.queue,
                c,
                &PackedCloud::build(c, None, 1, 1),
            )
            .expect("upload")
    };
    let (near_gpu, far_gpu) = (upload(&near), upload(&far));
    let bounds = Bounds::from_points(&[near_p.to_array(), [0.0; 3]]);
    let view = cam.view(64, 64, bounds);
    let mut target = off.renderer.create_view(
        &off.gpu.device,
        64,
        64,
        &Palette::from_table(&LabelTable::builtin(), &[]),
    );
    let big = DrawSettings {
        point_size: 12.0,
        ..DrawSettings::default()
    };
    let small = DrawSettings {
        point_size: 4.0,
        ..DrawSettings::default()
    };
    let centre = view.project(Vec3::ZERO).expect("visible").pixel;
    for order in [
        [(&near_gpu, small), (&far_gpu, big)],
        [(&far_gpu, big), (&near_gpu, small)],
    ] {
        let rgba = off
            .render_rgba(&mut target, &view, &order, &[], BACKGROUND)
            .expect("render");
        assert_eq!(pixel(&rgba, 64, centre), [255, 0, 0], "near point on top");
        assert_eq!(
            pixel(&rgba, 64, centre + Vec2::new(4.0, 0.0)),
            [0, 0, 255],
            "far point around it"
        );
    }
}

#[test]
fn lod_draws_a_subsample_and_chunked_clouds_render_like_whole_ones() {
    let off = offscreen();
    // a 40 x 40 grid of points, one pixel apart on screen
    let mut cloud = PointCloud::with_capacity(1600);
    for y in 0..40 {
        for x in 0..40 {
            cloud.positions.push([x as f32 * 0.1, y as f32 * 0.1, 0.0]);
            cloud.colors.push([255, 255, 255]);
        }
    }
    cloud.labels = Some((0..1600).map(|i| 1 + (i % 3)).collect());
    let draw = PackedCloud::build(&cloud, None, 1600, 5);
    let whole = off
        .renderer
        .upload_cloud(&off.gpu.device, &off.gpu.queue, &cloud, &draw)
        .expect("upload");
    let small_chunks = tourlabel::render::PointCloudRenderer::with_error_sink(
        &off.gpu.device,
        off.gpu.errors.clone(),
    )
    .with_chunk_points(300);
    let chunked = small_chunks
        .upload_cloud(&off.gpu.device, &off.gpu.queue, &cloud, &draw)
        .expect("upload");
    let bounds = Bounds::from_points(&cloud.positions);
    let mut cam = OrbitCamera {
        up: UpAxis::PosY,
        yaw: 0.0,
        pitch: 0.0,
        ..OrbitCamera::default()
    };
    cam.fit(bounds.expect("bounds"), 1.0);
    let view = cam.view(120, 120, bounds);
    let mut target = off.renderer.create_view(
        &off.gpu.device,
        120,
        120,
        &Palette::from_table(&LabelTable::builtin(), &[]),
    );
    let lit = |rgba: &[u8]| rgba.chunks_exact(4).filter(|p| p[0] > 0).count();
    let all = DrawSettings {
        point_size: 1.0,
        ..DrawSettings::default()
    };
    let full = off
        .render_rgba(&mut target, &view, &[(&whole, all)], &[], BACKGROUND)
        .expect("render");
    assert_eq!(lit(&full), 1600, "every grid point lights its own pixel");
    let lod = DrawSettings {
        max_points: Some(400),
        ..all
    };
    let sub = off
        .render_rgba(&mut target, &view, &[(&whole, lod)], &[], BACKGROUND)
        .expect("render");
    assert_eq!(lit(&sub), 400);
    // chunks: same pixels, with the small-chunk renderer drawing through its own pipeline
    let mut target2 = small_chunks.create_view(
        &off.gpu.device,
        120,
        120,
        &Palette::from_table(&LabelTable::builtin(), &[]),
    );
    let mut encoder = off.gpu.device.create_command_encoder(&Default::default());
    small_chunks.render(
        &off.gpu.device,
        &off.gpu.queue,
        &mut encoder,
        &mut target2,
        &tourlabel::render::Frame {
            view_proj: view.view_proj(),
            items: &[(&chunked, all)],
            lines: &[],
            background: BACKGROUND,
        },
    );
    off.gpu.queue.submit([encoder.finish()]);
    let chunked_img = off.gpu.read_rgba(&target2.target).expect("read");
    assert_eq!(chunked_img, full);
    // rewriting labels across chunk boundaries recolours exactly those points
    let label_mode = DrawSettings {
        color_mode: ColorMode::Label,
        ..all
    };
    let new_labels = vec![tourlabel::render::pack_labels(9, 0); 700];
    chunked.write_labels(&off.gpu.queue, 250, &new_labels);
    let mut encoder = off.gpu.device.create_command_encoder(&Default::default());
    small_chunks.render(
        &off.gpu.device,
        &off.gpu.queue,
        &mut encoder,
        &mut target2,
        &tourlabel::render::Frame {
            view_proj: view.view_proj(),
            items: &[(&chunked, label_mode)],
            lines: &[],
            background: BACKGROUND,
        },
    );
    off.gpu.queue.submit([encoder.finish()]);
    let img = off.gpu.read_rgba(&target2.target).expect("read");
    let painting = LabelTable::builtin().color(9);
    let n = img.chunks_exact(4).filter(|p| p[..3] == painting).count();
    assert_eq!(n, 700);
}

#[test]
fn cli_render_from_a_synthetic_image_matches_its_exact_label_map() {
    let demo = tourlabel::demo::demo_scene();
    let (image_id, image) = demo
        .scene
        .reconstruction
        .images
        .get_index(3)
        .expect("the demo has images");
    let labels = &demo.scene.label_images[image_id];
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("gt.png");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args(["render", "demo", "--color", "gt", "--point-size", "6"])
        .args(["--width", &labels.width.to_string()])
        .args(["--height", &labels.height.to_string()])
        .args(["--camera", &image.name])
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run tourlabel render");
    assert!(
        output.status.success(),
        "render: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let png = image::open(&out).expect("PNG written").to_rgba8();
    if let Ok(d) = std::env::var("RENDER_TEST_KEEP") {
        png.save(std::path::Path::new(&d).join("gt.png")).ok();
    }
    assert_eq!((png.width(), png.height()), (labels.width, labels.height));
    let table = &demo.scene.table;
    let (mut agree, mut drawn) = (0, 0);
    for (x, y, px) in png.enumerate_pixels() {
        let Some(label) = table
            .labels()
            .iter()
            .find(|l| l.color == [px[0], px[1], px[2]])
        else {
            continue;
        };
        if label.id == 0 {
            continue;
        }
        drawn += 1;
        // a 6 px point reaches 3 px beyond the object's silhouette
        let near = |dx: i64, dy: i64| {
            labels.get((x as i64 + dx).max(0) as u32, (y as i64 + dy).max(0) as u32)
        };
        let hit = (-3..=3).any(|dy| (-3..=3).any(|dx| near(dx, dy) == Some(label.id as u8)));
        agree += hit as usize;
    }
    assert!(drawn > 2000, "only {drawn} labelled pixels drawn");
    assert!(
        agree as f64 > 0.95 * drawn as f64,
        "{agree} of {drawn} drawn pixels match the exact label map"
    );
}
