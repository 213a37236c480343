//! The painting tools panel: the tool, its action and its settings (brush size, region grow, ...).

use egui::RichText;

use super::UiEvent;
use crate::ui::paint::{Tool, ToolAction, ToolSettings};

/// The painting tool and its settings (no state of its own: it edits the settings it is given,
/// and a change of tool, which has consequences, is an event).
#[derive(Debug, Default)]
pub struct ToolsPanel;

impl ToolsPanel {
    pub fn show(&mut self, ui: &mut egui::Ui, s: &mut ToolSettings) -> Vec<UiEvent> {
        let mut events = Vec::new();
        ui.heading("Tools");
        let mut tool = s.tool;
        ui.horizontal_wrapped(|ui| {
            for t in Tool::ALL {
                ui.selectable_value(&mut tool, t, t.name())
                    .on_hover_text(format!("key {}", t.key().name()));
            }
        });
        ui.horizontal(|ui| {
            for a in ToolAction::ALL {
                ui.selectable_value(&mut s.action, a, a.name());
            }
        });
        match s.tool {
            Tool::Navigate => {
                ui.label(RichText::new("Drag rotates, right-drag pans, wheel zooms.").small());
            }
            Tool::Brush => {
                ui.add(
                    egui::Slider::new(&mut s.brush_radius, 2.0..=400.0)
                        .logarithmic(true)
                        .text("radius"),
                );
                ui.label(
                    RichText::new("Wheel or [ ] resize; right-drag rotates; Ctrl+wheel zooms.")
                        .small(),
                );
            }
            Tool::Rect | Tool::Lasso => {
                ui.label(RichText::new("Drag to draw the shape; right-drag rotates.").small());
            }
            Tool::Polygon => {
                ui.label(
                    RichText::new(
                        "Click to add corners; double-click or Enter closes; Esc cancels.",
                    )
                    .small(),
                );
            }
            Tool::Grow => {
                ui.add(
                    egui::Slider::new(&mut s.grow_radius_relative, 0.001..=0.1)
                        .logarithmic(true)
                        .text("radius (x scene)"),
                );
                ui.add(
                    egui::Slider::new(&mut s.grow_max_color_distance, 0.0..=200.0)
                        .text("colour distance"),
                );
                ui.add(
                    egui::Slider::new(&mut s.grow_max_count, 100..=10_000_000)
                        .logarithmic(true)
                        .text("max points"),
                );
                ui.label(RichText::new("Click a point: the region is previewed in cyan.").small());
            }
            Tool::Segment => {
                ui.add(
                    egui::Label::new(
                        RichText::new(
                            "Click paints the highlighted superpoint; drag paints each one it \
                             touches; Shift+click adds similar neighbours.",
                        )
                        .small(),
                    )
                    .wrap(),
                );
            }
        }
        ui.checkbox(&mut s.visible_only, "Visible only")
            .on_hover_text("Only the nearest surface under the shape; off: every point through it");
        ui.checkbox(&mut s.protect_labelled, "Protect labelled")
            .on_hover_text("Do not overwrite points that already have another label");
        // The app switches the tool after this frame (the rows below the buttons follow the
        // new tool from the next frame, which egui draws at once after the click).
        if tool != s.tool {
            events.push(UiEvent::SetTool(tool));
        }
        events
    }
}
