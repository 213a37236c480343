//! `tourlabel synth --out DIR`: a synthetic furnished room with exact ground truth, written as
//! a COLMAP model (sparse/), a labelled PLY (ground_truth.ply) and per-image label maps; with
//! `--video`, a rendered, narrated walk through it (frames, tour.mp4) with its ground truth.

use std::path::PathBuf;

use anyhow::Context;

use tourlabel::synthetic::{generate, SyntheticConfig};

#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    #[arg(long, default_value_t = 24, conflicts_with = "video")]
    pub images: usize,
    /// Image width in pixels (height is 3/4 of it): default 320, with --video 1000 (rounded
    /// down to even sizes for H.264).
    #[arg(long)]
    pub width: Option<u32>,
    /// Instead of the COLMAP scene: about N points sampled on the room's surfaces with their
    /// labels, written to DIR/surface.ply (a large labelled cloud for benchmarks).
    #[arg(long, conflicts_with = "video")]
    pub surface_points: Option<usize>,
    /// Render a textured, narrated walk through the room: DIR/frames/, DIR/tour.mp4 (with the
    /// narration as a subtitle track), DIR/narration.srt, exact DIR/label_maps/, the true
    /// cameras in DIR/true_model/, DIR/ground_truth.ply and DIR/synth.json.
    #[arg(long)]
    pub video: bool,
    /// With --video: frames of the walk (one loop round the room).
    #[arg(long, default_value_t = 300, requires = "video")]
    pub frames: usize,
    /// With --video: frame rate of tour.mp4 and of the narration's timing.
    #[arg(long, default_value_t = 1.0, requires = "video")]
    pub fps: f64,
}

fn run_video(args: &SynthArgs) -> anyhow::Result<()> {
    use tourlabel::synthetic::video::{write_mp4, write_video_scene, VideoConfig};
    let width = args.width.unwrap_or(1000) & !1;
    let config = VideoConfig {
        seed: args.seed,
        frames: args.frames,
        fps: args.fps,
        width,
        height: (width * 3 / 4) & !1,
        ..VideoConfig::default()
    };
    let s = write_video_scene(&config, &args.out)?;
    let mp4 = write_mp4(&args.out, config.fps);
    println!(
        "wrote {}: {} frames {}x{} rendered in {:.1} s ({:.2} s a frame), {} narration cues, \
         ground truth {} points ({} in true_model, {:.1} s), tour.mp4 {}",
        args.out.display(),
        s.frames,
        s.width,
        s.height,
        s.render_seconds,
        s.render_seconds / s.frames as f64,
        s.cues,
        s.cloud_points,
        s.model_points,
        s.truth_seconds,
        if mp4.is_ok() {
            "written"
        } else {
            "NOT written"
        }
    );
    mp4.with_context(|| {
        format!(
            "frames, label maps and ground truth are in {}, but tour.mp4 was not written",
            args.out.display()
        )
    })?;
    Ok(())
}

pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    if args.video {
        return run_video(args);
    }
    let width = args.width.unwrap_or(320);
    if let Some(n) = args.surface_points {
        let (mut cloud, labels) = tourlabel::synthetic::surface_cloud(n, args.seed);
        cloud.labels = Some(labels);
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("creating {}", args.out.display()))?;
        let path = args.out.join("surface.ply");
        tourlabel::io::ply::write_ply_path(&path, &cloud)?;
        println!("wrote {}: {} labelled points", path.display(), cloud.len());
        return Ok(());
    }
    let config = SyntheticConfig {
        seed: args.seed,
        num_images: args.images,
        width,
        height: width * 3 / 4,
        ..SyntheticConfig::default()
    };
    let scene = generate(&config);
    let sparse = args.out.join("sparse");
    std::fs::create_dir_all(&sparse).with_context(|| format!("creating {}", sparse.display()))?;
    tourlabel::io::colmap::write_model_bin(&sparse, &scene.reconstruction)?;
    let mut cloud = scene.reconstruction.to_point_cloud();
    cloud.labels = Some(scene.point_labels.clone());
    let gt = args.out.join("ground_truth.ply");
    tourlabel::io::ply::write_ply_path(&gt, &cloud)?;
    let maps = args.out.join("label_maps");
    std::fs::create_dir_all(&maps).with_context(|| format!("creating {}", maps.display()))?;
    for (id, map) in &scene.label_images {
        let name = &scene.reconstruction.images[id].name;
        let stem = std::path::Path::new(name)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let path = maps.join(format!("{stem}.png"));
        let img = image::GrayImage::from_raw(map.width, map.height, map.labels.clone())
            .context("label map size mismatch")?;
        img.save(&path)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let s = scene.reconstruction.stats();
    println!(
        "wrote {}: {} images, {} points (mean track {:.2}), ground_truth.ply, {} label maps",
        args.out.display(),
        s.images,
        s.points,
        s.mean_track_length,
        scene.label_images.len()
    );
    Ok(())
}
