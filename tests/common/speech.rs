//! The spoken house-tour fixture of the speech tests: espeak-ng says the sentence, and
//! ffmpeg muxes it after 0.5 s of silence into a small grey MP4 (H.264 + AAC).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The sentence of issue 9's end-to-end test.
pub const SENTENCE: &str = "Welcome to this house tour. Here is the bed, a lamp and a large rug.";

fn run(cmd: &mut Command) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `dir/tour.mp4`: `text` spoken by espeak-ng, starting at 0.5 s, in an 8 s grey video.
pub fn espeak_video(dir: &Path, text: &str) -> PathBuf {
    let wav = dir.join("speech.wav");
    run(Command::new("espeak-ng").arg("-w").arg(&wav).arg(text));
    let video = dir.join("tour.mp4");
    run(Command::new("ffmpeg")
        .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y"])
        .args(["-f", "lavfi", "-i", "color=c=gray:s=160x120:d=8", "-i"])
        .arg(&wav)
        .args(["-filter:a", "adelay=500,apad=pad_dur=1", "-shortest"])
        .args(["-c:v", "libx264", "-pix_fmt", "yuv420p"])
        .args(["-c:a", "aac", "-b:a", "128k"])
        .arg(&video));
    video
}
