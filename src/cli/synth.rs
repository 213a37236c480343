//! `tourlabel synth --out DIR`: a synthetic furnished room with exact ground truth, written as
//! a COLMAP model (sparse/), a labelled PLY (ground_truth.ply) and per-image label maps.

use std::path::PathBuf;

use anyhow::Context;

use crate::synthetic::{generate, SyntheticConfig};

#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    #[arg(long, default_value_t = 24)]
    pub images: usize,
    /// Image width in pixels (height is 3/4 of it).
    #[arg(long, default_value_t = 320)]
    pub width: u32,
    /// Instead of the COLMAP scene: about N points sampled on the room's surfaces with their
    /// labels, written to DIR/surface.ply (a large labelled cloud for benchmarks).
    #[arg(long)]
    pub surface_points: Option<usize>,
}

pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    if let Some(n) = args.surface_points {
        let (mut cloud, labels) = crate::synthetic::surface_cloud(n, args.seed);
        cloud.labels = Some(labels);
        std::fs::create_dir_all(&args.out)
            .with_context(|| format!("creating {}", args.out.display()))?;
        let path = args.out.join("surface.ply");
        crate::io::ply::write_ply_path(&path, &cloud)?;
        println!("wrote {}: {} labelled points", path.display(), cloud.len());
        return Ok(());
    }
    let config = SyntheticConfig {
        seed: args.seed,
        num_images: args.images,
        width: args.width,
        height: args.width * 3 / 4,
        ..SyntheticConfig::default()
    };
    let scene = generate(&config);
    let sparse = args.out.join("sparse");
    std::fs::create_dir_all(&sparse).with_context(|| format!("creating {}", sparse.display()))?;
    crate::io::colmap::write_model_bin(&sparse, &scene.reconstruction)?;
    let mut cloud = scene.reconstruction.to_point_cloud();
    cloud.labels = Some(scene.point_labels.clone());
    let gt = args.out.join("ground_truth.ply");
    crate::io::ply::write_ply_path(&gt, &cloud)?;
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
