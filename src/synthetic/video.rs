//! Writing `tourlabel synth --video`: the walk's rendered frames and exact label maps, the
//! narration, the true cameras as a COLMAP model, a labelled ground-truth cloud, synth.json, and
//! tour.mp4 (H.264 with the narration as a mov_text subtitle track) through the system ffmpeg.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use glam::{DMat3, DVec2, DVec3, Vec3A};
use image::ImageEncoder;
use indexmap::IndexMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::shade::{Caster, Hit, Rays, VideoScene, View};
use super::walk::{label_pixel_counts, narration_cues, walk_poses};
use crate::scene::{
    Camera, CameraId, Image, ImageId, Keypoint, Point3D, Point3DId, PointCloud, Reconstruction,
    TrackElement,
};
use crate::video::{file_url, image2_pattern_in, last_lines, Ffmpeg, VideoError};

/// What `tourlabel synth --video` renders.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoConfig {
    pub seed: u64,
    pub frames: usize,
    pub fps: f64,
    /// Frame size in pixels; both even (H.264 in yuv420p needs it).
    pub width: u32,
    pub height: u32,
    /// Points of ground_truth.ply (sampled on surfaces some frame sees).
    pub cloud_points: usize,
    /// At most this many of them become the true model's points3D, with tracks.
    pub model_points: usize,
    pub jpeg_quality: u8,
}

impl Default for VideoConfig {
    fn default() -> Self {
        VideoConfig {
            seed: 7,
            frames: 300,
            fps: 1.0,
            width: 1000,
            height: 750,
            cloud_points: 200_000,
            model_points: 10_000,
            jpeg_quality: 92,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoSummary {
    pub frames: usize,
    pub width: u32,
    pub height: u32,
    /// Seconds spent rendering and writing frames and label maps.
    pub render_seconds: f64,
    /// Seconds spent on the ground-truth cloud and the true model.
    pub truth_seconds: f64,
    pub cues: usize,
    pub cloud_points: usize,
    pub model_points: usize,
}

/// Errors of writing the synthetic video.
#[derive(Debug, thiserror::Error)]
pub enum SynthVideoError {
    #[error("synthetic video: {reason}")]
    Invalid { reason: String },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot encode {path}: {reason}")]
    Encode { path: PathBuf, reason: String },
    #[error(transparent)]
    Colmap(#[from] crate::io::colmap::ColmapError),
    #[error(transparent)]
    Ply(#[from] crate::io::ply::PlyError),
    #[error(transparent)]
    Tool(#[from] VideoError),
    #[error("ffmpeg failed making {path} ({status}):\n{stderr_tail}")]
    Ffmpeg {
        path: PathBuf,
        status: String,
        stderr_tail: String,
    },
}

/// File name of frame `k` (0-based) in frames/ ("frame_00001.jpg"); its label map in
/// label_maps/ has the same stem with ".png".
pub fn frame_name(k: usize) -> String {
    format!("frame_{:05}.jpg", k + 1)
}

impl VideoConfig {
    fn check(&self) -> Result<(), SynthVideoError> {
        let bad = |reason: String| Err(SynthVideoError::Invalid { reason });
        if !(2..=99_999).contains(&self.frames) {
            return bad(format!("{} frames: give 2 to 99999", self.frames));
        }
        if !(self.fps.is_finite() && self.fps > 0.0 && self.fps <= 1000.0) {
            return bad(format!(
                "{} fps: give a rate above 0 and at most 1000",
                self.fps
            ));
        }
        if self.width < 16 || self.height < 16 || self.width > 8192 || self.height > 8192 {
            return bad(format!(
                "{}x{} pixels: give 16 to 8192 each",
                self.width, self.height
            ));
        }
        if self.width % 2 == 1 || self.height % 2 == 1 {
            return bad(format!(
                "{}x{} pixels: H.264 needs an even width and height",
                self.width, self.height
            ));
        }
        if !(1..=100).contains(&self.jpeg_quality) {
            return bad(format!("JPEG quality {}: give 1 to 100", self.jpeg_quality));
        }
        Ok(())
    }

    /// The views of the walk, frame by frame.
    pub fn views(&self) -> Vec<View> {
        walk_poses(self.frames)
            .into_iter()
            .map(|(rotation, translation)| View {
                rotation,
                translation,
                width: self.width,
                height: self.height,
            })
            .collect()
    }
}

fn create_dir(dir: &Path) -> Result<(), SynthVideoError> {
    std::fs::create_dir_all(dir).map_err(|source| SynthVideoError::Write {
        path: dir.to_path_buf(),
        source,
    })
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), SynthVideoError> {
    std::fs::write(path, bytes).map_err(|source| SynthVideoError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Render frame `k` and write it and its label map; returns its label pixel counts.
fn write_frame(
    scene: &VideoScene,
    view: &View,
    k: usize,
    out: &Path,
    quality: u8,
) -> Result<[usize; 256], SynthVideoError> {
    let frame = scene.render(view);
    let jpg = out.join("frames").join(frame_name(k));
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality)
        .encode_image(&frame.rgb)
        .map_err(|e| SynthVideoError::Encode {
            path: jpg.clone(),
            reason: e.to_string(),
        })?;
    write_file(&jpg, &bytes)?;
    let png = out
        .join("label_maps")
        .join(frame_name(k).replace(".jpg", ".png"));
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new_with_quality(
        &mut bytes,
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Sub,
    )
    .write_image(
        &frame.labels.labels,
        frame.labels.width,
        frame.labels.height,
        image::ExtendedColorType::L8,
    )
    .map_err(|e| SynthVideoError::Encode {
        path: png.clone(),
        reason: e.to_string(),
    })?;
    write_file(&png, &bytes)?;
    Ok(label_pixel_counts(&frame.labels.labels))
}

/// Write the whole synthetic tour into `out` except tour.mp4 (see [`write_mp4`]):
/// frames/, label_maps/, narration.srt, true_model/, ground_truth.ply and synth.json.
pub fn write_video_scene(
    config: &VideoConfig,
    out: &Path,
) -> Result<VideoSummary, SynthVideoError> {
    config.check()?;
    for sub in ["frames", "label_maps", "true_model"] {
        create_dir(&out.join(sub))?;
    }
    let scene = VideoScene::new(config.seed);
    let views = config.views();
    let start = Instant::now();
    let counts = views
        .par_iter()
        .enumerate()
        .map(|(k, view)| write_frame(&scene, view, k, out, config.jpeg_quality))
        .collect::<Result<Vec<_>, _>>()?;
    let render_seconds = start.elapsed().as_secs_f64();

    let cues = narration_cues(&counts, config.fps);
    write_file(
        &out.join("narration.srt"),
        crate::subtitles::to_srt(&cues).as_bytes(),
    )?;

    let start = Instant::now();
    let cams: Vec<Cam> = views.iter().map(|v| Cam::new(&scene, v)).collect();
    let truth = truth_cloud(&scene, &cams, config.cloud_points, config.seed);
    let mut cloud = PointCloud::with_capacity(truth.len());
    for s in &truth {
        cloud.positions.push(s.p.as_vec3().to_array());
        cloud.colors.push(s.rgb);
    }
    cloud.labels = Some(
        truth
            .iter()
            .map(|s| scene.label(s.hit.prim) as u32)
            .collect(),
    );
    crate::io::ply::write_ply_path(&out.join("ground_truth.ply"), &cloud)?;
    let model = true_model(&scene, &views, &cams, &truth, config.model_points);
    crate::io::colmap::write_model_bin(&out.join("true_model"), &model)?;
    let truth_seconds = start.elapsed().as_secs_f64();

    let summary = VideoSummary {
        frames: config.frames,
        width: config.width,
        height: config.height,
        render_seconds,
        truth_seconds,
        cues: cues.len(),
        cloud_points: cloud.len(),
        model_points: model.points3d.len(),
    };
    let json = serde_json::json!({
        "frames": config.frames,
        "fps": config.fps,
        "width": config.width,
        "height": config.height,
        "focal": views[0].focal(),
        "seed": config.seed,
        "render_seconds": (render_seconds * 1000.0).round() / 1000.0,
        "truth_seconds": (truth_seconds * 1000.0).round() / 1000.0,
        "cues": cues.len(),
        "ground_truth_points": cloud.len(),
        "model_points": model.points3d.len(),
        "frame_names": "frames/frame_%05d.jpg, label_maps/frame_%05d.png (final label ids; 12 = background: floor, walls, ceiling)",
        "video": "tour.mp4",
    });
    let text = serde_json::to_string_pretty(&json).unwrap_or_default();
    write_file(&out.join("synth.json"), text.as_bytes())?;
    Ok(summary)
}

/// One frame's camera for visibility tests: world -> camera rotation, centre and caster.
struct Cam {
    rotation: DMat3,
    translation: DVec3,
    centre: DVec3,
    caster: Caster,
    rays: Rays,
    f: f64,
    size: DVec2,
}

impl Cam {
    fn new(scene: &VideoScene, view: &View) -> Self {
        let rays = view.rays();
        Cam {
            rotation: DMat3::from_quat(view.rotation),
            translation: view.translation,
            centre: view.centre(),
            caster: scene.caster(rays.origin),
            rays,
            f: view.focal(),
            size: DVec2::new(view.width as f64, view.height as f64),
        }
    }

    /// The pixel position where this camera sees surface point `p` of face `hit` unoccluded.
    fn sees(&self, p: DVec3, hit: &Hit) -> Option<DVec2> {
        let c = self.rotation * p + self.translation;
        if c.z <= 1e-6 {
            return None;
        }
        let px = DVec2::new(c.x / c.z, c.y / c.z) * self.f + self.size * 0.5;
        if px.x < 0.0 || px.y < 0.0 || px.x >= self.size.x || px.y >= self.size.y {
            return None;
        }
        let h = self.caster.nearest((p - self.centre).as_vec3a())?;
        (h.prim == hit.prim && (h.axis, h.side) == (hit.axis, hit.side) && (h.t - 1.0).abs() < 1e-3)
            .then_some(px)
    }
}

/// A ground-truth surface point: where, which face, its colour.
struct TruthPoint {
    p: DVec3,
    hit: Hit,
    rgb: [u8; 3],
}

/// `n` points sampled uniformly on the boxes' faces among those some frame sees (fewer if the
/// frames see too little), coloured as lit in the frames (without the shadow test); seeded.
fn truth_cloud(scene: &VideoScene, cams: &[Cam], n: usize, seed: u64) -> Vec<TruthPoint> {
    let prims = scene.primitives();
    // Every face with its cumulative area, to draw faces in proportion to their area.
    let mut faces = Vec::new();
    let mut total = 0.0;
    for (k, p) in prims.iter().enumerate() {
        let size = p.max - p.min;
        for axis in 0..3 {
            for side in 0..2 {
                total += size[(axis + 1) % 3] * size[(axis + 2) % 3];
                faces.push((
                    total,
                    Hit {
                        t: 0.0,
                        prim: k,
                        axis,
                        side,
                    },
                ));
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_c10d);
    let mut kept: Vec<(DVec3, Hit)> = Vec::with_capacity(n);
    // Batches sized by the share seen so far (outer faces of walls, floor and ceiling, and
    // faces against other boxes are never seen), at most 8 of them.
    let mut share: f64 = 0.4;
    for _ in 0..8 {
        if kept.len() >= n {
            break;
        }
        let batch = (((n - kept.len()) as f64 / share.max(0.05)) * 1.1).ceil() as usize + 100;
        let candidates: Vec<(DVec3, Hit)> = (0..batch)
            .map(|_| {
                let a = rng.random::<f64>() * total;
                let i = faces.partition_point(|f| f.0 < a).min(faces.len() - 1);
                let hit = faces[i].1;
                let p = &prims[hit.prim];
                let mut x = DVec3::ZERO;
                for k in 0..3 {
                    x[k] = p.min[k] + rng.random::<f64>() * (p.max[k] - p.min[k]);
                }
                x[hit.axis] = if hit.side == 0 {
                    p.min[hit.axis]
                } else {
                    p.max[hit.axis]
                };
                (x, hit)
            })
            .collect();
        let seen: Vec<bool> = candidates
            .par_iter()
            .map(|(x, hit)| cams.iter().any(|c| c.sees(*x, hit).is_some()))
            .collect();
        let before = kept.len();
        kept.extend(
            candidates
                .into_iter()
                .zip(seen)
                .filter(|(_, s)| *s)
                .map(|(c, _)| c)
                .take(n - before),
        );
        share = (kept.len() - before) as f64 / batch as f64;
    }
    kept.into_par_iter()
        .map(|(p, hit)| {
            let (c, _) = scene.shade(&hit, p.as_vec3a(), 0.002);
            let c = (c.clamp(Vec3A::ZERO, Vec3A::ONE) * 255.0).round();
            TruthPoint {
                p,
                hit,
                rgb: [c.x as u8, c.y as u8, c.z as u8],
            }
        })
        .collect()
}

/// The true cameras (one PINHOLE camera, every frame's pose) and, as points3D, up to `max`
/// ground-truth points spread over the cloud, each observed by every frame that sees it where
/// the frame's label map shows its label (at least two frames).
fn true_model(
    scene: &VideoScene,
    views: &[View],
    cams: &[Cam],
    truth: &[TruthPoint],
    max: usize,
) -> Reconstruction {
    let v = &views[0];
    let camera = Camera::pinhole(
        CameraId(1),
        v.width as u64,
        v.height as u64,
        v.focal(),
        v.focal(),
        v.width as f64 / 2.0,
        v.height as f64 / 2.0,
    );
    let mut images: IndexMap<ImageId, Image> = views
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let id = ImageId(k as u32 + 1);
            let image = Image {
                id,
                rotation: v.rotation,
                translation: v.translation,
                camera_id: camera.id,
                name: frame_name(k),
                keypoints: Vec::new(),
            };
            (id, image)
        })
        .collect();
    let stride = truth.len().div_ceil(max.max(1)).max(1);
    let chosen: Vec<&TruthPoint> = if max == 0 {
        Vec::new()
    } else {
        truth.iter().step_by(stride).collect()
    };
    let observations: Vec<Vec<(usize, DVec2)>> = chosen
        .par_iter()
        .map(|t| {
            let label = scene.label(t.hit.prim);
            cams.iter()
                .enumerate()
                .filter_map(|(k, c)| {
                    let px = c.sees(t.p, &t.hit)?;
                    let dir = c
                        .rays
                        .dir(px.x.floor() as f32 + 0.5, px.y.floor() as f32 + 0.5);
                    let h = c.caster.nearest(dir)?;
                    (scene.label(h.prim) == label).then_some((k, px))
                })
                .collect()
        })
        .collect();
    let mut points3d = IndexMap::new();
    for (t, obs) in chosen.iter().zip(observations) {
        if obs.len() < 2 {
            continue;
        }
        let id = Point3DId(points3d.len() as u64 + 1);
        let mut track = Vec::with_capacity(obs.len());
        for (k, xy) in obs {
            let image_id = ImageId(k as u32 + 1);
            if let Some(im) = images.get_mut(&image_id) {
                track.push(TrackElement {
                    image_id,
                    point2d_idx: im.keypoints.len() as u32,
                });
                im.keypoints.push(Keypoint {
                    xy,
                    point3d_id: Some(id),
                });
            }
        }
        points3d.insert(
            id,
            Point3D {
                id,
                xyz: t.p,
                rgb: t.rgb,
                error: 0.0,
                track,
            },
        );
    }
    let mut cameras = IndexMap::new();
    cameras.insert(camera.id, camera);
    Reconstruction {
        cameras,
        images,
        points3d,
    }
}

/// Encode `out`/frames/ at `fps` into `out`/tour.mp4 (H.264, yuv420p) with `out`/narration.srt
/// as its mov_text subtitle track (none when the narration is empty). ffmpeg is found as the
/// tour pipeline finds it (on PATH).
pub fn write_mp4(out: &Path, fps: f64) -> Result<PathBuf, SynthVideoError> {
    let tools = Ffmpeg::locate()?;
    let srt = out.join("narration.srt");
    let has_cues = std::fs::metadata(&srt).is_ok_and(|m| m.len() > 0);
    let mp4 = out.join("tour.mp4");
    let partial = out.join("tour.partial.mp4");
    let rate = format!("{fps}");
    let mut args: Vec<std::ffi::OsString> = vec![
        "-hide_banner".into(),
        "-nostdin".into(),
        "-loglevel".into(),
        "error".into(),
        "-y".into(),
        "-framerate".into(),
        rate.clone().into(),
        "-i".into(),
        image2_pattern_in(&out.join("frames"), "frame_%05d.jpg"),
    ];
    if has_cues {
        args.extend(["-i".into(), file_url(&srt)]);
    }
    args.extend(["-map".into(), "0:v".into()]);
    if has_cues {
        args.extend(["-map".into(), "1:s".into()]);
    }
    for a in [
        "-c:v", "libx264", "-preset", "veryfast", "-crf", "18", "-pix_fmt", "yuv420p", "-r", &rate,
    ] {
        args.push(a.into());
    }
    if has_cues {
        for a in ["-c:s", "mov_text", "-metadata:s:s:0", "language=eng"] {
            args.push(a.into());
        }
    }
    args.extend(["-movflags".into(), "+faststart".into(), file_url(&partial)]);
    let output = Command::new(&tools.ffmpeg)
        .args(&args)
        .stdin(Stdio::null())
        .output()
        .map_err(|source| VideoError::Spawn {
            tool: tools.ffmpeg.clone(),
            source,
        })?;
    if !output.status.success() {
        let _ = std::fs::remove_file(&partial);
        return Err(SynthVideoError::Ffmpeg {
            path: mp4,
            status: output.status.to_string(),
            stderr_tail: last_lines(&String::from_utf8_lossy(&output.stderr), 15),
        });
    }
    std::fs::rename(&partial, &mp4).map_err(|source| SynthVideoError::Write {
        path: mp4.clone(),
        source,
    })?;
    Ok(mp4)
}
