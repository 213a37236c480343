//! Unsaved work (issue 26, item 2): the window title and the layer show a `*` and an edit count
//! that returns to zero when undo reaches the saved labels; File > Quit, the window's close
//! button and a layer's close button ask save / discard / cancel while edits are unsaved.
//! `UI_TEST_KEEP=DIR` keeps a screenshot of the question (ui_unsaved_question.png).
#![cfg(feature = "gui")]

use crate::common;

use std::time::Duration;

use egui::{ViewportCommand, ViewportEvent, ViewportId};
use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use tourlabel::ui::loader::LoadSource;
use tourlabel::ui::paint::PaintCommand;
use tourlabel::ui::{DialogPurpose, TourlabelApp};

fn loaded(sources: Vec<LoadSource>) -> Harness<'static, TourlabelApp> {
    let mut h = common::ui::app_harness(sources, egui::vec2(900.0, 560.0));
    common::ui::step_until(&mut h, "loading", Duration::from_secs(60), |a| {
        !a.is_loading()
    });
    h
}

/// One rectangle-like edit of the selected layer: every `step`-th point gets `label`.
fn paint(h: &mut Harness<'static, TourlabelApp>, label: u32, step: usize) {
    let n = h.state().session.layers[0].cloud.len() as u32;
    let indices: Vec<u32> = (0..n).step_by(step).collect();
    h.state_mut().tools.label = label;
    h.state_mut().apply_paint_commands(
        vec![PaintCommand::Shape {
            indices,
            name: "rectangle",
        }],
        false,
    );
    h.run_steps(2);
}

/// The viewport commands of the last frame.
fn commands(h: &Harness<'static, TourlabelApp>) -> Vec<ViewportCommand> {
    h.output()
        .viewport_output
        .get(&ViewportId::ROOT)
        .map(|v| v.commands.clone())
        .unwrap_or_default()
}

fn sent(h: &Harness<'static, TourlabelApp>, c: &ViewportCommand) -> bool {
    commands(h).contains(c)
}

/// The window's close button: the close-requested event of the next frame.
fn click_window_close(h: &mut Harness<'static, TourlabelApp>) {
    h.input_mut()
        .viewports
        .entry(ViewportId::ROOT)
        .or_default()
        .events
        .push(ViewportEvent::Close);
    h.step();
}

fn shows(h: &Harness<'static, TourlabelApp>, text: &str) -> bool {
    h.query_all_by_label_contains(text).count() > 0
}

fn keep_screenshot(h: &mut Harness<'static, TourlabelApp>, name: &str) {
    if let Ok(dir) = std::env::var("UI_TEST_KEEP") {
        std::fs::create_dir_all(&dir).ok();
        h.render()
            .expect("render")
            .save(std::path::Path::new(&dir).join(name))
            .ok();
    }
}

#[test]
fn the_title_and_the_layer_count_edits_and_undo_back_to_the_start_is_saved() {
    let mut h = loaded(Vec::new());
    let title = h.state().window_title();
    assert_eq!(title, "tourlabel - demo room (synthetic)");
    assert!(!shows(&h, "unsaved;"), "nothing is unsaved yet");

    paint(&mut h, 3, 7);
    assert_eq!(h.state().session.layers[0].labels.unsaved_edits(), 1);
    assert!(shows(&h, "1 edit unsaved"), "singular: 1 edit");
    assert!(!shows(&h, "1 edits"));
    paint(&mut h, 4, 11);
    assert!(shows(&h, "2 edits unsaved"));
    assert!(
        h.query_all_by_label("*").count() >= 1,
        "the layer shows a *"
    );
    assert_eq!(
        h.state().window_title(),
        "* tourlabel - demo room (synthetic)"
    );

    h.state_mut().undo();
    h.step();
    assert!(shows(&h, "1 edit unsaved"), "undo counts down");
    h.state_mut().undo();
    h.step();
    assert!(
        sent(
            &h,
            &ViewportCommand::Title("tourlabel - demo room (synthetic)".into())
        ),
        "the title loses its * the frame the last edit is undone: {:?}",
        commands(&h)
    );
    h.run_steps(1);
    assert_eq!(h.state().session.layers[0].labels.unsaved_edits(), 0);
    assert!(!shows(&h, "unsaved;"), "undone back to the start: 0");
    assert_eq!(h.query_all_by_label("*").count(), 0, "and no *");
    // With nothing unsaved, Quit does not ask.
    click_window_close(&mut h);
    assert!(h.state().panels.close_question.is_none());
    assert!(!sent(&h, &ViewportCommand::CancelClose));

    // Redo counts again.
    let mut h = loaded(Vec::new());
    paint(&mut h, 3, 7);
    h.state_mut().undo();
    h.state_mut().redo();
    h.run_steps(2);
    assert!(shows(&h, "1 edit unsaved"));
    assert!(h.state().window_title().starts_with("* "));
}

#[test]
fn quit_with_unsaved_edits_asks_cancel_keeps_them_and_discard_quits() {
    let mut h = loaded(Vec::new());
    paint(&mut h, 3, 7);
    paint(&mut h, 4, 11);
    h.get_by_label("File").click();
    h.run_steps(2);
    h.get_by_label("Quit").click();
    h.step();
    assert!(!sent(&h, &ViewportCommand::Close), "Quit does not close");
    h.run_steps(2);
    assert!(!h.state().is_quitting());
    assert!(
        shows(&h, "Quit with unsaved edits?"),
        "the question is asked"
    );
    assert!(
        shows(&h, "demo room (synthetic) *  (2 edits unsaved)"),
        "listing the layer and its count"
    );
    assert!(
        shows(&h, "Export labelled PLY..."),
        "the demo can be exported"
    );
    keep_screenshot(&mut h, "ui_unsaved_question.png");

    h.get_by_label("Cancel").click();
    h.run_steps(2);
    assert!(
        h.state().panels.close_question.is_none(),
        "Cancel closes the question"
    );
    assert!(!h.state().is_quitting(), "and keeps the app");
    assert_eq!(
        h.state().session.layers[0].labels.unsaved_edits(),
        2,
        "and the edits"
    );

    let ctx = h.ctx.clone();
    h.state_mut().request_quit(&ctx);
    h.run_steps(2);
    assert!(shows(&h, "Quit with unsaved edits?"));
    // The demo has no file: Save says so in the question and does not quit.
    h.get_by_label("Save").click();
    h.step();
    assert!(!sent(&h, &ViewportCommand::Close));
    h.run_steps(2);
    assert!(!h.state().is_quitting(), "a failed save does not quit");
    assert!(shows(&h, "has no file to save its labels beside"));
    keep_screenshot(&mut h, "ui_unsaved_save_failed.png");

    h.get_by_label("Discard").click();
    h.step();
    assert!(
        sent(&h, &ViewportCommand::Close),
        "Discard closes the window"
    );
    assert!(h.state().is_quitting());
    assert!(h.state().panels.close_question.is_none());
}

#[test]
fn the_window_close_button_asks_too_and_an_export_of_the_demo_lets_it_quit() {
    let mut h = loaded(Vec::new());
    paint(&mut h, 3, 7);
    click_window_close(&mut h);
    assert!(
        sent(&h, &ViewportCommand::CancelClose),
        "the close is cancelled: {:?}",
        commands(&h)
    );
    h.run_steps(2);
    assert!(shows(&h, "Quit with unsaved edits?"));
    assert!(!h.state().is_quitting());
    // Clicking the close button again keeps the one question.
    click_window_close(&mut h);
    assert!(sent(&h, &ViewportCommand::CancelClose));
    h.run_steps(1);
    assert_eq!(h.query_all_by_label("Quit with unsaved edits?").count(), 1);

    // Export... from the question (the file dialog's answer, as the dialog would give it).
    let dir = std::env::temp_dir().join(format!("tl-ui-unsaved-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("demo.ply");
    let ctx = h.ctx.clone();
    h.state_mut()
        .file_chosen(DialogPurpose::ExportPly, out.clone(), &ctx);
    h.step();
    assert!(out.is_file());
    assert!(
        sent(&h, &ViewportCommand::Close),
        "once exported nothing is unsaved, and the quit goes on"
    );
    assert!(h.state().is_quitting());
    // eframe turns the Close into a close request: it now goes through.
    click_window_close(&mut h);
    assert!(!sent(&h, &ViewportCommand::CancelClose));
    std::fs::remove_dir_all(&dir).ok();
}

fn ply_in(dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::create_dir_all(dir).expect("a temporary folder");
    let ply = dir.join("room.ply");
    let scene = tourlabel::synthetic::generate(&tourlabel::synthetic::SyntheticConfig {
        points_per_m2: 300.0,
        ..Default::default()
    });
    tourlabel::io::ply::write_ply_path(&ply, &scene.reconstruction.to_point_cloud())
        .expect("the test cloud is written");
    ply
}

#[test]
fn closing_a_layer_with_unsaved_edits_asks_and_save_saves_its_sidecar() {
    let dir = std::env::temp_dir().join(format!("tl-ui-unsaved-layer-{}", std::process::id()));
    let ply = ply_in(&dir);
    let sidecar = tourlabel::io::label_files::sidecar_path(&ply);
    let mut h = loaded(vec![LoadSource::Path(ply.clone())]);
    paint(&mut h, 3, 7);
    assert!(shows(&h, "1 edit unsaved (autosaved to the journal)"));

    h.get_by_label("close").click();
    h.run_steps(2);
    assert!(shows(&h, "Close a layer with unsaved edits?"));
    assert_eq!(
        h.state().session.layers.len(),
        1,
        "the layer stays while asking"
    );
    h.get_by_label("Cancel").click();
    h.run_steps(2);
    assert_eq!(h.state().session.layers.len(), 1, "Cancel keeps it");
    assert!(!sidecar.exists());

    h.get_by_label("close").click();
    h.run_steps(2);
    h.get_by_label("Save").click();
    h.run_steps(2);
    assert!(sidecar.is_file(), "Save wrote the sidecar");
    assert!(h.state().session.layers.is_empty(), "and closed the layer");
    assert!(!h.state().is_quitting(), "closing a layer is not quitting");

    // The saved labels open again, with nothing unsaved.
    let again = loaded(vec![LoadSource::Path(ply.clone())]);
    let l = &again.state().session.layers[0].labels;
    assert!(l.recovery.is_none(), "nothing left to recover");
    assert!(l.layers.count(3) > 0 && !l.has_unsaved_edits());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn discarding_a_layers_edits_closes_it_and_they_are_not_offered_again() {
    let dir = std::env::temp_dir().join(format!("tl-ui-unsaved-discard-{}", std::process::id()));
    let ply = ply_in(&dir);
    let sidecar = tourlabel::io::label_files::sidecar_path(&ply);
    let mut h = loaded(vec![LoadSource::Path(ply.clone())]);
    paint(&mut h, 3, 7);
    let journal = h.state().session.layers[0]
        .labels
        .journal_file()
        .expect("the edit started the journal")
        .to_path_buf();
    let id = h.state().session.layers[0].id;
    h.state_mut().request_close_layer(id);
    h.run_steps(2);
    assert!(shows(&h, "Close a layer with unsaved edits?"));
    let at = h.get_by_label("Discard").rect();
    h.step();
    assert_eq!(
        h.get_by_label("Discard").rect(),
        at,
        "the question stays put"
    );
    h.get_by_label("Discard").click();
    h.run_steps(2);
    assert!(
        h.state().session.layers.is_empty(),
        "Discard closes the layer"
    );
    assert!(!sidecar.exists(), "nothing saved");
    let mut discarded = journal.as_os_str().to_owned();
    discarded.push(".discarded");
    assert!(
        std::path::Path::new(&discarded).is_file(),
        "the journal is kept beside as .discarded"
    );
    let again = loaded(vec![LoadSource::Path(ply)]);
    assert!(
        again.state().session.layers[0].labels.recovery.is_none(),
        "discarded edits are not offered for recovery"
    );
    std::fs::remove_dir_all(&dir).ok();
}
