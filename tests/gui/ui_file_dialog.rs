//! A file dialog that cannot open never fails silently (issue 26, item 3): with no system dialog
//! the app's File > Open and the pipeline's New tour from video... show the in-app path field
//! with the reason; Tab completes, a wrong path says why in the window, Enter opens the file.
//! `UI_TEST_KEEP=DIR` keeps a screenshot of the field (ui_file_dialog.png).
#![cfg(feature = "gui")]

use crate::common;

use std::time::Duration;

use egui_kittest::kittest::Queryable;
use tourlabel::ui::loader::LoadSource;

#[test]
fn without_a_system_dialog_the_path_field_opens_with_the_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let s = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig {
        num_images: 4,
        ..Default::default()
    });
    let ply = tmp.path().join("room_scan.ply");
    tourlabel::io::ply::write_ply_path(&ply, &s.reconstruction.to_point_cloud()).unwrap();

    let mut h = common::ui::app_harness(Vec::<LoadSource>::new(), egui::vec2(1100.0, 700.0));
    let why = "no system dialog in this test".to_string();
    h.state_mut().loads.dialogs.system = Err(why.clone());
    h.state_mut().panels.pipeline.dialogs.system = Err(why.clone());
    // No sources: the demo room opens first.
    common::ui::step_until(&mut h, "the demo loads", Duration::from_secs(60), |a| {
        !a.is_loading()
    });
    let before = h.state().session.layers.len();

    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Open cloud, model or tour...").click();
    h.run_steps(3);
    h.get_by_label(&format!("{why}: using this field"));
    // A folder where files are asked for: the window says why, and nothing opens.
    let prompt = h.state_mut().loads.dialogs.prompt_mut().unwrap();
    prompt.text = format!("{}/room", tmp.path().display());
    h.run_steps(1);
    h.get_by_label(&format!("{}/room_scan.ply", tmp.path().display()));
    // Tab completes the one match.
    h.key_press(egui::Key::Tab);
    h.run_steps(2);
    assert_eq!(
        h.state_mut().loads.dialogs.prompt_mut().unwrap().text,
        ply.display().to_string()
    );
    h.state_mut().loads.dialogs.prompt_mut().unwrap().text = tmp.path().display().to_string();
    h.run_steps(1);
    h.get_by_label("Open").click();
    h.run_steps(2);
    h.get_by_label(&format!(
        "{} is a folder: pick a file",
        tmp.path().display()
    ));
    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        let img = h.render().expect("render the UI");
        img.save(std::path::Path::new(&dir).join("ui_file_dialog.png"))
            .unwrap();
    }
    assert_eq!(h.state().session.layers.len(), before);
    h.state_mut().loads.dialogs.prompt_mut().unwrap().text = ply.display().to_string();
    h.run_steps(1);
    h.get_by_label("Open").click();
    common::ui::step_until(
        &mut h,
        "the chosen cloud loads",
        Duration::from_secs(30),
        |a| a.session.layers.len() == before + 1 && !a.is_loading(),
    );
    assert!(!h.state().loads.dialogs.is_open());
    let opened = h.state().session.layers.last().unwrap();
    assert_eq!(opened.cloud.len(), s.reconstruction.points3d.len());

    // The pipeline's dialogs too, and Cancel closes the field.
    h.get_by_label("Tour").click();
    h.run_steps(2);
    h.get_by_label("New tour from video...").click();
    h.run_steps(3);
    h.get_by_label("Pick the tour video");
    h.get_by_label(&format!("{why}: using this field"));
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    assert!(!h.state().panels.pipeline.dialogs.is_open());
}
