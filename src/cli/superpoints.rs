//! `tourlabel superpoints CLOUD.ply`: compute (or reuse from the cache beside the cloud) the
//! superpoint hierarchy and the large planes, print their sizes and timings, and optionally write
//! a PLY coloured by segment for a look in any viewer.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;

use tourlabel::annotate::planes::{detect_planes, PlaneSettings};
use tourlabel::annotate::superpoints::{cache, compute, segment_color, SuperpointSettings};
use tourlabel::progress::Progress;

#[derive(Debug, clap::Args)]
pub struct SuperpointsArgs {
    /// A .ply file.
    pub cloud: PathBuf,
    /// Compute again even when the cache beside the cloud matches (and do not write it).
    #[arg(long)]
    pub no_cache: bool,
    /// Also find the large planes (RANSAC), with +Z as up unless --up says otherwise.
    #[arg(long)]
    pub planes: bool,
    /// The scene's up direction for the planes' orientation: x, y, z, -x, -y or -z.
    #[arg(long, default_value = "z")]
    pub up: String,
    /// Write the cloud coloured by segment of --level to this PLY.
    #[arg(long)]
    pub colored: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    pub level: usize,
}

pub fn run(args: &SuperpointsArgs) -> anyhow::Result<()> {
    let t = Instant::now();
    let cloud = tourlabel::io::ply::read_ply_path(&args.cloud)?;
    println!(
        "read {} points in {:.2} s",
        cloud.len(),
        t.elapsed().as_secs_f64()
    );
    let colors: &[[u8; 3]] = if cloud.colors.len() == cloud.len() {
        &cloud.colors
    } else {
        println!("the cloud has no colours: segments follow geometry only");
        &[]
    };
    let settings = SuperpointSettings::default();
    let progress = Progress::new();
    let t = Instant::now();
    let (sp, how) = if args.no_cache {
        (
            compute(&cloud.positions, colors, &settings, &progress)?,
            "computed",
        )
    } else {
        match cache::load_or_compute(&args.cloud, &cloud.positions, colors, &settings, &progress)? {
            (sp, cache::CacheUse::Reused) => (sp, "reused the cache"),
            (sp, cache::CacheUse::Computed) => (sp, "computed and cached"),
            (sp, cache::CacheUse::ScanNet) => (sp, "read from ScanNet's segs.json"),
        }
    };
    let cache_note = if args.no_cache || how.contains("ScanNet") {
        String::new()
    } else {
        format!(" ({})", cache::cache_path(&args.cloud).display())
    };
    println!(
        "superpoints {how} in {:.2} s{cache_note}",
        t.elapsed().as_secs_f64()
    );
    for level in 0..sp.levels() {
        let count = sp.segment_count(level);
        println!(
            "  level {level}: {count} segments, {:.1} points each",
            cloud.len() as f64 / count.max(1) as f64
        );
    }
    if args.planes {
        let up = match args.up.as_str() {
            "x" => [1.0, 0.0, 0.0],
            "y" => [0.0, 1.0, 0.0],
            "z" => [0.0, 0.0, 1.0],
            "-x" => [-1.0, 0.0, 0.0],
            "-y" => [0.0, -1.0, 0.0],
            "-z" => [0.0, 0.0, -1.0],
            other => anyhow::bail!("--up {other}: use x, y, z, -x, -y or -z"),
        };
        let t = Instant::now();
        let planes = detect_planes(&cloud.positions, up, &PlaneSettings::default(), &progress)?;
        println!(
            "{} planes in {:.2} s",
            planes.len(),
            t.elapsed().as_secs_f64()
        );
        for (k, p) in planes.iter().enumerate() {
            println!(
                "  plane {}: {} points, {}, normal [{:.3}, {:.3}, {:.3}], offset {:.3}",
                k + 1,
                p.points.len(),
                p.orientation.name(),
                p.normal[0],
                p.normal[1],
                p.normal[2],
                p.offset
            );
        }
    }
    if let Some(out) = &args.colored {
        let mut colored = cloud.clone();
        colored.colors = sp
            .segments_at(args.level)
            .iter()
            .map(|&s| segment_color(s))
            .collect();
        tourlabel::io::ply::write_ply_path(out, &colored)
            .with_context(|| format!("writing {}", out.display()))?;
        println!("wrote {}", out.display());
    }
    Ok(())
}
