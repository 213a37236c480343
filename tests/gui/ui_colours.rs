//! Label colours through egui_kittest on the demo room: the default colour-blind-safe scheme
//! draws in the view (unlabelled points in a visible grey, not black), View > Label colours
//! switches to the label table's colours, and the Evaluation window names every class.
#![cfg(feature = "gui")]

use crate::common;

use std::time::Duration;

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use tourlabel::labels::{ColourScheme, LabelTable, UNLABELLED_GREY};
use tourlabel::render::ColorMode;
use tourlabel::ui::TourlabelApp;

fn demo() -> Harness<'static, TourlabelApp> {
    let mut harness = common::ui::app_harness(Vec::new(), egui::vec2(1100.0, 800.0));
    common::ui::step_until(
        &mut harness,
        "the demo loads",
        Duration::from_secs(60),
        |app| !app.is_loading(),
    );
    harness.run_steps(3);
    harness
}

fn pixels_of(img: &image::RgbaImage, colour: [u8; 3]) -> usize {
    img.pixels().filter(|p| p.0[..3] == colour).count()
}

fn keep(harness: &mut Harness<'static, TourlabelApp>, name: &str) -> image::RgbaImage {
    let img = harness.render().expect("render");
    if let Some(dir) = std::env::var_os("UI_TEST_KEEP") {
        let _ = img.save(std::path::Path::new(&dir).join(name));
    }
    img
}

#[test]
fn the_view_draws_the_colour_blind_safe_scheme_and_the_menu_switches_to_the_table() {
    let mut harness = demo();
    let table = LabelTable::builtin();
    let chair = 4;
    harness.state_mut().session.layers[0].view.color_mode = ColorMode::Label;
    harness.run_steps(3);
    assert_eq!(
        harness.state().settings.label_colours,
        ColourScheme::ColourBlindSafe,
        "the default scheme"
    );
    let img = keep(&mut harness, "colours-safe.png");
    let safe_chair = ColourScheme::ColourBlindSafe.color(&table, chair);
    assert!(
        pixels_of(&img, safe_chair) > 200,
        "chairs draw in the colour-blind-safe blue"
    );
    assert!(
        pixels_of(&img, UNLABELLED_GREY) > 2000,
        "unpredicted points draw grey ({} pixels)",
        pixels_of(&img, UNLABELLED_GREY)
    );
    assert_eq!(pixels_of(&img, table.color(chair)), 0);

    harness.get_by_label("View").click();
    harness.run_steps(2);
    harness.get_by_label("Label colours").hover();
    harness.run_steps(2);
    harness
        .get_by_label(ColourScheme::LabelTable.name())
        .click();
    harness.run_steps(3);
    assert_eq!(
        harness.state().settings.label_colours,
        ColourScheme::LabelTable
    );
    let img = keep(&mut harness, "colours-table.png");
    assert!(
        pixels_of(&img, table.color(chair)) > 200,
        "chairs draw in the table's blue"
    );
    assert_eq!(pixels_of(&img, safe_chair), 0);
    assert!(pixels_of(&img, UNLABELLED_GREY) > 2000, "still grey");
}

#[test]
fn the_evaluation_window_draws_every_class_bar_and_matrix_column() {
    let mut harness = demo();
    harness.state_mut().panels.evaluation.open = true;
    harness.run_steps(4);
    assert!(harness.query_by_label("Evaluation").is_some());
    let img = keep(&mut harness, "colours-evaluation.png");
    // every class's bar and its confusion-matrix column chip are drawn in its colour
    let table = LabelTable::builtin();
    for l in table.labels().iter().filter(|l| table.is_scored(l.id)) {
        let colour = ColourScheme::ColourBlindSafe.color(&table, l.id);
        assert!(
            pixels_of(&img, colour) > 0,
            "{} has no bar or chip in the Evaluation window",
            l.name
        );
    }
}
