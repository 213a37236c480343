//! The Tour tab: run the frames / subtitles / keywords steps, a timeline of cues with the
//! keywords found in each (final labels as colour chips), frame thumbnails (click: the frame
//! large, with its keywords), and the keyword -> ADE20K -> final label table, editable and saved
//! to the tour's own labels.toml.

use egui::{vec2, Color32, RichText, Sense, Stroke, UiBuilder};

use super::{chip, JobDone, PipelinePanel};
use crate::keywords::Keyword;
use crate::labels::{LabelTable, UNLABELED};
use crate::tour::StepOutcome;

/// Thumbnail size (longest side, pixels).
const THUMB: u32 = 96;
/// Size of the selected frame (longest side, pixels).
const LARGE: u32 = 720;

/// State of the Tour tab.
#[derive(Default)]
pub struct TourTab {
    /// Index into the frame list of the frame shown large.
    pub selected_frame: Option<usize>,
    /// Timeline zoom: pixels per second (0: fit the width).
    pub pixels_per_second: f32,
    /// The label table being edited (a copy of the tour's), until saved or discarded.
    pub table_edit: Option<LabelTable>,
}

fn step_word(o: StepOutcome) -> &'static str {
    match o {
        StepOutcome::Ran => "done",
        StepOutcome::Skipped => "up to date",
    }
}

/// Which tour steps a button runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Steps {
    Frames,
    Subtitles,
    Keywords,
    All,
    /// Speech to subtitles (Whisper), then the subtitles and keywords steps on the transcript.
    #[cfg_attr(not(feature = "speech"), allow(dead_code))]
    Transcribe,
}

fn start_steps(panel: &mut PipelinePanel, ctx: &egui::Context, steps: Steps) {
    let Some(data) = &panel.data else {
        return;
    };
    let tour = data.tour.clone();
    let what = match steps {
        Steps::Frames => "Frames",
        Steps::Subtitles => "Subtitles",
        Steps::Keywords => "Keywords",
        Steps::All => "All tour steps",
        Steps::Transcribe => "Transcribe",
    };
    panel.start_job(ctx, what, move |p, tx| {
        #[cfg(feature = "speech")]
        if steps == Steps::Transcribe {
            // The keywords step maps cues to frames, so the frames come first (cached).
            let o = tour.run_frames(p)?;
            let _ = tx.send(Ok(JobDone::TourStep(format!("frames: {}", step_word(o)))));
            let t = crate::speech::transcribe_tour(
                &tour,
                &crate::speech::TranscribeOptions::default(),
                p,
            )?;
            let _ = tx.send(Ok(JobDone::TourStep(format!(
                "transcribe: {} segments of speech in {:.0} s of audio",
                t.segments.len(),
                t.audio_seconds
            ))));
            let o = tour.run_subtitles(None, p)?;
            let _ = tx.send(Ok(JobDone::TourStep(format!(
                "subtitles: {}",
                step_word(o)
            ))));
            let (o, _) = tour.run_keywords(p)?;
            let _ = tx.send(Ok(JobDone::TourStep(format!("keywords: {}", step_word(o)))));
            return Ok(());
        }
        if matches!(steps, Steps::Frames | Steps::All) {
            let o = tour.run_frames(p)?;
            let _ = tx.send(Ok(JobDone::TourStep(format!("frames: {}", step_word(o)))));
        }
        if matches!(steps, Steps::Subtitles | Steps::All) {
            p.check()?;
            let o = tour.run_subtitles(None, p)?;
            let _ = tx.send(Ok(JobDone::TourStep(format!(
                "subtitles: {}",
                step_word(o)
            ))));
        }
        if matches!(steps, Steps::Keywords | Steps::All) {
            p.check()?;
            let (o, _) = tour.run_keywords(p)?;
            let _ = tx.send(Ok(JobDone::TourStep(format!("keywords: {}", step_word(o)))));
        }
        Ok(())
    });
}

/// The chip of one keyword: "text -> label" in the label's colour, grey when unmapped.
pub fn keyword_chip(ui: &mut egui::Ui, table: &LabelTable, k: &Keyword) -> egui::Response {
    let r = match &k.label {
        Some(l) => chip(
            ui,
            format!("{} -> {}", k.text, l.name),
            PipelinePanel::label_color(table, l.id),
        ),
        None => chip(ui, format!("{} (unmapped)", k.text), Color32::from_gray(90)),
    };
    let ade: Vec<&str> = k.ade20k.iter().map(|a| a.name.as_str()).collect();
    r.on_hover_text(format!(
        "said: {:?}; ADE20K: {}",
        k.said,
        if ade.is_empty() {
            "-".into()
        } else {
            ade.join(", ")
        }
    ))
}

pub(super) fn show(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let ctx = ui.ctx().clone();
    let busy = panel.is_busy();
    ui.horizontal_wrapped(|ui| {
        ui.label("Steps:");
        let mut run = None;
        ui.add_enabled_ui(!busy, |ui| {
            if ui
                .button("Frames")
                .on_hover_text("extract (video) or import (folder) the frames")
                .clicked()
            {
                run = Some(Steps::Frames);
            }
            if ui
                .button("Subtitles")
                .on_hover_text("find the subtitles (file, sidecar, embedded stream, transcript)")
                .clicked()
            {
                run = Some(Steps::Subtitles);
            }
            if ui
                .button("Keywords")
                .on_hover_text("nouns of every cue, mapped to labels")
                .clicked()
            {
                run = Some(Steps::Keywords);
            }
            if ui.button("Run all steps").clicked() {
                run = Some(Steps::All);
            }
        });
        // Speech to subtitles: Whisper base from the per-user cache writes TOUR/transcript.srt,
        // which the subtitles step then reads (tour.toml's `prefer` decides when others exist).
        #[cfg(feature = "speech")]
        if ui
            .add_enabled(!busy, egui::Button::new("Transcribe"))
            .on_hover_text(
                "speech to subtitles with Whisper base (install it once: tourlabel setup whisper)",
            )
            .clicked()
        {
            run = Some(Steps::Transcribe);
        }
        #[cfg(not(feature = "speech"))]
        ui.add_enabled(false, egui::Button::new("Transcribe"))
            .on_disabled_hover_text("this build has no speech support (feature `speech`)");
        if let Some(s) = run {
            start_steps(panel, &ctx, s);
        }
    });
    let Some(data) = &panel.data else {
        return;
    };
    let n_frames = data.frames.as_ref().map_or(0, |f| f.frames.len());
    let n_keywords = data
        .keywords
        .as_ref()
        .map_or(0, |k| k.vocabulary.keywords.len());
    ui.label(format!(
        "{n_frames} frames, {} cues, {n_keywords} keywords",
        data.cues.len()
    ));
    ui.separator();
    timeline(panel, ui);
    ui.separator();
    thumbnails(panel, ui);
    selected_frame(panel, ui);
    ui.separator();
    mapping_table(panel, ui);
}

fn timeline(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let Some(data) = &panel.data else {
        return;
    };
    ui.horizontal(|ui| {
        ui.label(RichText::new("Timeline").strong());
        ui.add(
            egui::Slider::new(&mut panel.tour_tab.pixels_per_second, 0.0..=400.0)
                .text("px / s (0 = fit)"),
        );
    });
    if data.cues.is_empty() {
        ui.label("No cues yet: run Subtitles.");
        return;
    }
    let timestamps: Vec<f64> = data
        .frames
        .as_ref()
        .map(|f| f.timestamps())
        .unwrap_or_default();
    let end = data
        .cues
        .iter()
        .map(|c| c.end)
        .chain(timestamps.iter().copied())
        .fold(0.0f64, f64::max)
        + 0.5;
    // Keywords per cue come from keywords.json when it was written for these cues.
    let cue_keywords: Vec<&[Keyword]> = data
        .cues
        .iter()
        .enumerate()
        .map(|(i, c)| {
            data.keywords
                .as_ref()
                .and_then(|k| k.cues.get(i))
                .filter(|k| k.index == c.index)
                .map_or(&[][..], |k| &k.keywords[..])
        })
        .collect();
    let rows = cue_keywords.iter().map(|k| k.len()).max().unwrap_or(0);
    let available = ui.available_width().max(200.0);
    let pps = if panel.tour_tab.pixels_per_second > 0.0 {
        panel.tour_tab.pixels_per_second
    } else {
        available / end as f32
    };
    let width = (end as f32 * pps).max(available);
    let selected_ts = panel
        .tour_tab
        .selected_frame
        .and_then(|i| timestamps.get(i).copied());
    let table = &data.table;
    let mut clicked_frame = None;
    egui::ScrollArea::horizontal()
        .id_salt("cue timeline")
        .show(ui, |ui| {
            let axis_h = 16.0;
            let cue_h = 22.0;
            let chip_h = 18.0;
            let ticks_h = 14.0;
            let height = axis_h + cue_h + rows as f32 * chip_h + ticks_h + 6.0;
            let (rect, _) = ui.allocate_exact_size(vec2(width, height), Sense::hover());
            let painter = ui.painter_at(rect);
            painter.rect_filled(rect, 2.0, ui.visuals().extreme_bg_color);
            let x_of = |t: f64| rect.left() + t as f32 * pps;
            let step = if pps > 60.0 {
                1.0
            } else if pps > 12.0 {
                5.0
            } else {
                30.0
            };
            let mut t = 0.0;
            while t <= end {
                let x = x_of(t);
                painter.line_segment(
                    [egui::pos2(x, rect.top()), egui::pos2(x, rect.top() + 5.0)],
                    Stroke::new(1.0, Color32::GRAY),
                );
                painter.text(
                    egui::pos2(x + 2.0, rect.top()),
                    egui::Align2::LEFT_TOP,
                    format!("{t:.0} s"),
                    egui::FontId::proportional(10.0),
                    Color32::GRAY,
                );
                t += step;
            }
            let cue_top = rect.top() + axis_h;
            for (i, cue) in data.cues.iter().enumerate() {
                let x0 = x_of(cue.start);
                let x1 = x_of(cue.end).max(x0 + 36.0);
                let r = egui::Rect::from_min_max(
                    egui::pos2(x0, cue_top),
                    egui::pos2(x1 - 1.0, cue_top + cue_h - 2.0),
                );
                ui.put(
                    r,
                    egui::Button::new(RichText::new(format!("cue {}", cue.index)).small())
                        .fill(Color32::from_rgb(60, 80, 110)),
                )
                .on_hover_text(format!("{:.2} - {:.2} s\n{}", cue.start, cue.end, cue.text));
                for (row, k) in cue_keywords[i].iter().enumerate() {
                    let top = cue_top + cue_h + row as f32 * chip_h;
                    let r = egui::Rect::from_min_size(
                        egui::pos2(x0, top),
                        vec2((x1 - x0).max(140.0), chip_h),
                    );
                    ui.scope_builder(UiBuilder::new().max_rect(r), |ui| {
                        keyword_chip(ui, table, k);
                    });
                }
            }
            let tick_top = rect.bottom() - ticks_h;
            for (i, &ts) in timestamps.iter().enumerate() {
                let x = x_of(ts);
                let selected = selected_ts == Some(ts);
                let r = egui::Rect::from_center_size(
                    egui::pos2(x, tick_top + ticks_h / 2.0),
                    vec2(6.0, ticks_h - 2.0),
                );
                let resp = ui.interact(r, ui.make_persistent_id(("frame tick", i)), Sense::click());
                painter.rect_filled(
                    r,
                    1.0,
                    if selected {
                        Color32::YELLOW
                    } else if resp.hovered() {
                        Color32::WHITE
                    } else {
                        Color32::from_gray(150)
                    },
                );
                if resp.on_hover_text(format!("frame at {ts:.2} s")).clicked() {
                    clicked_frame = Some(i);
                }
            }
        });
    if clicked_frame.is_some() {
        panel.tour_tab.selected_frame = clicked_frame;
    }
}

fn thumbnails(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let Some(data) = &panel.data else {
        return;
    };
    let Some(frames) = &data.frames else {
        ui.label("No frames yet: run Frames.");
        return;
    };
    let ctx = ui.ctx().clone();
    let paths = data.frame_paths();
    let mut clicked = None;
    let size = vec2(THUMB as f32, THUMB as f32 * 0.75);
    egui::ScrollArea::horizontal()
        .id_salt("frame thumbnails")
        .show(ui, |ui| {
            ui.horizontal(|ui| {
                for (i, (f, path)) in frames.frames.iter().zip(&paths).enumerate() {
                    let text = format!("frame {} ({:.1} s)", f.number, f.timestamp);
                    // lazily: only frames near the visible strip are decoded
                    let near = ui
                        .clip_rect()
                        .expand(2.0 * size.x)
                        .contains(ui.next_widget_position());
                    let tex = if near {
                        panel.images.get(&ctx, path, THUMB)
                    } else {
                        None
                    };
                    let selected = panel.tour_tab.selected_frame == Some(i);
                    let button = match &tex {
                        Some(t) => egui::Button::image_and_text(
                            egui::Image::from_texture(t).fit_to_exact_size(size),
                            RichText::new(text).small(),
                        ),
                        None => egui::Button::new(RichText::new(text).small())
                            .min_size(vec2(size.x, size.y + 14.0)),
                    };
                    if ui.add(button.selected(selected)).clicked() {
                        clicked = Some(i);
                    }
                }
            });
        });
    if clicked.is_some() {
        panel.tour_tab.selected_frame = clicked;
    }
}

fn selected_frame(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let (Some(data), Some(i)) = (&panel.data, panel.tour_tab.selected_frame) else {
        return;
    };
    let Some(f) = data.frames.as_ref().and_then(|f| f.frames.get(i)) else {
        return;
    };
    let path = data.tour.frames_dir().join(&f.file);
    ui.separator();
    ui.horizontal(|ui| {
        ui.label(
            RichText::new(format!(
                "Frame {} at {:.2} s ({})",
                f.number, f.timestamp, f.file
            ))
            .strong(),
        );
        if ui.small_button("close").clicked() {
            panel.tour_tab.selected_frame = None;
        }
    });
    let table = &data.table;
    match data.keywords.as_ref().and_then(|k| k.frame(f.number)) {
        Some(fk) => {
            ui.horizontal_wrapped(|ui| {
                ui.label("Keywords:");
                if fk.keywords.is_empty() {
                    ui.label("(none near this frame)");
                }
                for k in &fk.keywords {
                    keyword_chip(ui, table, k);
                }
            });
            ui.horizontal_wrapped(|ui| {
                ui.label("Labels:");
                for l in &fk.labels {
                    chip(ui, &l.name, PipelinePanel::label_color(table, l.id));
                }
            });
        }
        None => {
            ui.label("No keywords for this frame (run Keywords).");
        }
    }
    let ctx = ui.ctx().clone();
    match panel.images.get(&ctx, &path, LARGE) {
        Some(t) => {
            // as large as fits (small frames are scaled up), at most 420 points high
            let [tw, th] = t.size().map(|v| v.max(1) as f32);
            let scale = (ui.available_width().min(LARGE as f32) / tw).min(420.0 / th);
            ui.add(egui::Image::from_texture(&t).fit_to_exact_size(vec2(tw, th) * scale))
                .on_hover_text(path.display().to_string());
        }
        None => match panel.images.error(&path, LARGE) {
            Some(e) => {
                ui.colored_label(Color32::from_rgb(230, 90, 80), e);
            }
            None => {
                ui.spinner();
            }
        },
    }
}

fn mapping_table(panel: &mut PipelinePanel, ui: &mut egui::Ui) {
    let ctx = ui.ctx().clone();
    let busy = panel.is_busy();
    let Some(data) = &panel.data else {
        return;
    };
    let mut save = false;
    let mut discard = false;
    egui::CollapsingHeader::new("Keyword -> ADE20K class -> final label")
        .default_open(true)
        .show(ui, |ui| {
            let Some(keywords) = &data.keywords else {
                ui.label("Run Keywords to list the tour's keywords.");
                return;
            };
            ui.label(
                RichText::new(
                    "Edits go to the tour's own labels.toml; the final label belongs to the \
                     ADE20K class (all keywords of that class change).",
                )
                .small(),
            );
            let edit = panel
                .tour_tab
                .table_edit
                .get_or_insert_with(|| data.table.clone());
            let changed = *edit != data.table;
            ui.horizontal(|ui| {
                save = ui
                    .add_enabled(
                        changed && !busy,
                        egui::Button::new("Save mapping and re-run Keywords"),
                    )
                    .clicked();
                discard = ui
                    .add_enabled(changed, egui::Button::new("Discard edits"))
                    .clicked();
            });
            egui::Grid::new("keyword mapping")
                .striped(true)
                .num_columns(5)
                .show(ui, |ui| {
                    ui.label("keyword");
                    ui.label("cues");
                    ui.label("ADE20K class");
                    ui.label("final label");
                    ui.label("mapped");
                    ui.end_row();
                    for (row, entry) in keywords.vocabulary.keywords.iter().enumerate() {
                        let k = &entry.keyword;
                        let current = edit
                            .keyword_synonyms()
                            .get(&k.text)
                            .and_then(|c| c.first())
                            .and_then(|name| edit.ade_class_by_name(name))
                            .or_else(|| k.ade20k.first().and_then(|a| edit.ade_class(a.index)))
                            .map(|c| (c.index, c.name().to_string()));
                        ui.label(&k.text);
                        ui.label(entry.cue_count.to_string());
                        let mut pick_class = None;
                        egui::ComboBox::from_id_salt(("ade class", row))
                            .width(150.0)
                            .selected_text(current.as_ref().map_or("(none)", |c| c.1.as_str()))
                            .show_ui(ui, |ui| {
                                for c in edit.ade20k() {
                                    let on = current.as_ref().is_some_and(|x| x.0 == c.index);
                                    if ui.selectable_label(on, c.name()).clicked() {
                                        pick_class = Some(c.name().to_string());
                                    }
                                }
                            });
                        if let Some(name) = pick_class {
                            if let Err(e) = edit.set_keyword_classes(&k.text, vec![name]) {
                                {
                                    panel.messages.push(e.to_string());
                                    panel.last_message = super::MessageKind::Failed;
                                }
                            }
                        }
                        match &current {
                            Some((index, _)) => {
                                let fin = edit.ade_to_final(*index);
                                let mut pick_label = None;
                                egui::ComboBox::from_id_salt(("final label", row))
                                    .width(110.0)
                                    .selected_text(edit.name(fin))
                                    .show_ui(ui, |ui| {
                                        // background is never predicted: not offered
                                        for l in edit.labels().iter().filter(|l| !l.background) {
                                            if ui.selectable_label(l.id == fin, &l.name).clicked() {
                                                pick_label = Some(l.id);
                                            }
                                        }
                                    });
                                if let Some(id) = pick_label {
                                    let id = (id != UNLABELED).then_some(id);
                                    if let Err(e) = edit.set_ade_final(*index, id) {
                                        {
                                            panel.messages.push(e.to_string());
                                            panel.last_message = super::MessageKind::Failed;
                                        }
                                    }
                                }
                            }
                            None => {
                                ui.label("-");
                            }
                        }
                        let synonym = edit.keyword_synonyms().get(&k.text).cloned();
                        match (&k.embedding, &synonym) {
                            (Some(e), None) => {
                                ui.horizontal(|ui| {
                                    ui.label(format!("by embedding {:.2}", e.score))
                                        .on_hover_text(format!(
                                            "all-MiniLM-L6-v2: cosine {:.3} with \"{}\" \
                                             (threshold {:.2})",
                                            e.score, e.class.name, e.threshold
                                        ));
                                    if ui
                                        .small_button("Accept")
                                        .on_hover_text(
                                            "Keep this class: add the keyword to the tour's \
                                             labels.toml [keywords]",
                                        )
                                        .clicked()
                                    {
                                        let class = vec![e.class.name.clone()];
                                        if let Err(err) = edit.set_keyword_classes(&k.text, class) {
                                            {
                                                panel.messages.push(err.to_string());
                                                panel.last_message = super::MessageKind::Failed;
                                            }
                                        }
                                    }
                                });
                            }
                            (_, Some(_))
                                if !data.table.keyword_synonyms().contains_key(&k.text) =>
                            {
                                ui.label("edited (unsaved)");
                            }
                            _ => {
                                ui.label(mapped_by_text(k));
                            }
                        }
                        ui.end_row();
                    }
                });
        });
    if discard {
        panel.tour_tab.table_edit = None;
    }
    if save {
        save_mapping(panel, &ctx);
    }
}

/// How a keyword of the mapping table got its class.
fn mapped_by_text(k: &crate::keywords::Keyword) -> String {
    use crate::keywords::MappedBy;
    match (k.mapped_by, &k.embedding) {
        (Some(MappedBy::Table), _) => "by table".into(),
        (Some(MappedBy::Synonym), _) => "by synonym".into(),
        (Some(MappedBy::Embedding), Some(e)) => format!("by embedding {:.2}", e.score),
        (Some(MappedBy::Embedding), None) => "by embedding".into(),
        (None, _) => "-".into(),
    }
}

/// Write the edited table to the tour's labels.toml (atomically) and re-run the keywords step.
fn save_mapping(panel: &mut PipelinePanel, ctx: &egui::Context) {
    let (Some(data), Some(edit)) = (&panel.data, &panel.tour_tab.table_edit) else {
        return;
    };
    let path = data.tour.labels_toml();
    let written = edit.to_toml().map_err(|e| e.to_string()).and_then(|text| {
        crate::io::atomic::write_bytes_atomic(&path, text.as_bytes()).map_err(|e| e.to_string())
    });
    match written {
        Ok(()) => {
            panel.done(format!("saved {}", path.display()));
            start_steps(panel, ctx, Steps::Keywords);
        }
        Err(e) => panel.fail(format!("{}: {e}", path.display())),
    }
}
