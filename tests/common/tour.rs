//! Fixtures for the tour/video tests: small videos built once per test run with the real
//! ffmpeg from the first 8 ../shared/data/kitchen photos (scaled to 320 px) plus a subtitle track.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The subtitles muxed into the fixture videos.
pub const SUBS_SRT: &str = "1\n00:00:00,500 --> 00:00:01,500\nHere is the <i>kitchen table</i> with two chairs\n\n2\n00:00:02,600 --> 00:00:03,400\nand a rug under the plant\n";

/// Built fixture files.
#[derive(Debug, Clone)]
pub struct VideoFixture {
    /// The 8 scaled photos, 00.jpg .. 07.jpg.
    pub images: PathBuf,
    /// 4 s at 2 fps, H.264 + mov_text subtitles, start_time 0.
    pub mp4: PathBuf,
    /// The same as MKV with a subrip track, remuxed with a 10 s timestamp offset.
    pub mkv_offset: PathBuf,
    /// The subtitles as a file (not beside the videos: names differ).
    pub srt: PathBuf,
}

fn ffmpeg(args: &[&str], cwd: &Path) {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y"])
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("ffmpeg must be installed (apt-get install ffmpeg)");
    assert!(
        out.status.success(),
        "ffmpeg {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Build the fixture once per test binary run.
pub fn video_fixture() -> &'static VideoFixture {
    static FIXTURE: OnceLock<VideoFixture> = OnceLock::new();
    FIXTURE.get_or_init(|| {
        let dir = super::fixture_dir(&format!("tour-video-{}", std::process::id()));
        let images = dir.join("images");
        std::fs::create_dir_all(&images).unwrap();
        for i in 0..8 {
            let src = super::shared(&format!("data/kitchen/{i:02}.jpg"));
            ffmpeg(
                &[
                    "-i",
                    src.to_str().unwrap(),
                    "-vf",
                    "scale=320:-2",
                    &format!("{i:02}.jpg"),
                ],
                &images,
            );
        }
        std::fs::write(dir.join("subs.srt"), SUBS_SRT).unwrap();
        let pattern = images.join("%02d.jpg");
        ffmpeg(
            &[
                "-framerate",
                "2",
                "-i",
                pattern.to_str().unwrap(),
                "-i",
                "subs.srt",
                "-map",
                "0:v",
                "-map",
                "1:s",
                "-c:v",
                "libx264",
                "-pix_fmt",
                "yuv420p",
                "-c:s",
                "mov_text",
                "tour.mp4",
            ],
            &dir,
        );
        ffmpeg(
            &[
                "-i",
                "tour.mp4",
                "-i",
                "subs.srt",
                "-map",
                "0:v",
                "-map",
                "1:s",
                "-c:v",
                "copy",
                "-c:s",
                "srt",
                "-output_ts_offset",
                "10",
                "tour-offset.mkv",
            ],
            &dir,
        );
        VideoFixture {
            images,
            mp4: dir.join("tour.mp4"),
            mkv_offset: dir.join("tour-offset.mkv"),
            srt: dir.join("subs.srt"),
        }
    })
}
