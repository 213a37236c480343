//! The command line end to end: synth -> info -> convert round trips, and clear errors.

use std::process::Command;

/// The columns of label_time.csv as `label-time` writes them (one row per step, costs by part).
const LABEL_TIME_CSV_HEADER: &str = "toolset,action,view,label,seen_gain,gain,action_s,label_pick_s,brush_resize_s,camera_s,hide_s,seconds,accuracy";

fn tourlabel(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_tourlabel"))
        .args(args)
        .output()
        .expect("run tourlabel");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn help_lists_the_subcommands() {
    let (ok, stdout, _) = tourlabel(&["--help"]);
    assert!(ok);
    for cmd in ["info", "convert", "synth"] {
        assert!(stdout.contains(cmd), "--help lacks {cmd}:\n{stdout}");
    }
}

#[test]
fn synth_info_and_convert_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let d = |p: &str| dir.path().join(p).to_string_lossy().into_owned();
    let (ok, stdout, stderr) = tourlabel(&[
        "synth",
        "--out",
        &d("room"),
        "--images",
        "8",
        "--width",
        "160",
    ]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("8 images"), "{stdout}");

    let (ok, stdout, stderr) = tourlabel(&["info", &d("room/ground_truth.ply")]);
    assert!(ok, "{stderr}");
    for name in [
        "bed", "shelf", "table", "chair", "cabinet", "lamp", "screen", "cloth", "painting",
        "clock", "rug",
    ] {
        assert!(stdout.contains(name), "info lacks label {name}:\n{stdout}");
    }
    let (ok, stdout, _) = tourlabel(&["info", &d("room/sparse")]);
    assert!(ok && stdout.contains("images:       8"), "{stdout}");
    // A folder above the model (as TOUR/colmap/original above sparse/0) finds it.
    let (ok, stdout, stderr) = tourlabel(&["info", &d("room")]);
    assert!(ok && stdout.contains("images:       8"), "{stdout}{stderr}");

    // bin -> txt -> bin is byte-identical.
    assert!(tourlabel(&["convert", &d("room/sparse"), &d("txt")]).0);
    assert!(std::path::Path::new(&d("txt/points3D.txt")).exists());
    assert!(tourlabel(&["convert", &d("txt"), &d("bin")]).0);
    for f in ["cameras.bin", "images.bin", "points3D.bin"] {
        assert_eq!(
            std::fs::read(dir.path().join("room/sparse").join(f)).unwrap(),
            std::fs::read(dir.path().join("bin").join(f)).unwrap(),
            "{f} differs after bin -> txt -> bin"
        );
    }
    // COLMAP -> PLY keeps point order; PLY binary -> ascii -> binary is identical.
    assert!(tourlabel(&["convert", &d("room/sparse"), &d("model.ply")]).0);
    assert!(
        tourlabel(&[
            "convert",
            &d("room/ground_truth.ply"),
            &d("gt_ascii.ply"),
            "--to",
            "ply-ascii"
        ])
        .0
    );
    assert!(tourlabel(&["convert", &d("gt_ascii.ply"), &d("gt_bin.ply")]).0);
    assert_eq!(
        std::fs::read(d("room/ground_truth.ply")).unwrap(),
        std::fs::read(d("gt_bin.ply")).unwrap()
    );
    let model = tourlabel::io::ply::read_ply_path(std::path::Path::new(&d("model.ply"))).unwrap();
    let gt = tourlabel::io::ply::read_ply_path(std::path::Path::new(&d("room/ground_truth.ply")))
        .unwrap();
    assert_eq!(model.positions, gt.positions);
}

#[test]
fn bad_input_gives_one_clear_line_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.ply");
    std::fs::write(&bad, b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\nend_header\n\x00\x01").unwrap();
    let (ok, _, stderr) = tourlabel(&["info", &bad.to_string_lossy()]);
    assert!(!ok);
    assert!(
        stderr.starts_with("error: ") && stderr.contains("broken.ply"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let empty_model = dir.path().join("model");
    std::fs::create_dir(&empty_model).unwrap();
    let (ok, _, stderr) = tourlabel(&["info", &empty_model.to_string_lossy()]);
    assert!(!ok && stderr.contains("model"), "{stderr}");
}

#[test]
fn superpoints_and_label_time_run_on_a_synthetic_surface_cloud() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("room");
    let (ok, _, err) = tourlabel(&[
        "synth",
        "--surface-points",
        "4000",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(ok, "{err}");
    let cloud = out.join("surface.ply");
    let cloud = cloud.to_str().expect("utf-8 path");
    let (ok, stdout, err) = tourlabel(&["superpoints", cloud, "--planes"]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("level 0:") && stdout.contains("plane 1:"),
        "{stdout}"
    );
    assert!(
        out.join("surface.ply.superpoints").is_file(),
        "cached beside the cloud"
    );
    let (ok, stdout, _) = tourlabel(&["superpoints", cloud]);
    assert!(ok && stdout.contains("reused the cache"), "{stdout}");
    let result = dir.path().join("lt");
    let (ok, stdout, err) = tourlabel(&[
        "label-time",
        cloud,
        "--toolsets",
        "shapes,all",
        "--out",
        result.to_str().expect("utf-8 path"),
    ]);
    assert!(ok, "{err}");
    assert!(
        stdout.contains("| all tools, from the prediction |"),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(result.join("label_time.csv")).expect("csv");
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some(LABEL_TIME_CSV_HEADER),
        "one row per step, costs by part"
    );
    let mut seconds = 0.0;
    for line in lines {
        // two quoted names (they hold commas), then 11 numbers
        let fields: Vec<&str> = line.rsplitn(12, ',').collect();
        assert_eq!(fields.len(), 12, "{line}");
        assert!(
            fields[..11].iter().all(|f| f.parse::<f64>().is_ok()),
            "{line}"
        );
        assert!(
            fields[11].starts_with('"') && fields[11].ends_with('"'),
            "{line}"
        );
        seconds = fields[1].parse::<f64>().expect("seconds");
    }
    assert!(seconds > 0.0);
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(result.join("label_time.json")).expect("json"),
    )
    .expect("label_time.json parses");
    assert_eq!(summary["runs"].as_array().map(Vec::len), Some(2));
}
