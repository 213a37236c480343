//! Keyboard shortcuts that work anywhere in the app (tools, labels, undo and redo, save).

use super::{TourlabelApp, BACKGROUND_KEY};
use crate::labels::LabelId;
use crate::ui::paint::Tool;

impl TourlabelApp {
    /// Keyboard shortcuts that work anywhere (unless a text field has focus). Only a text field
    /// blocks them: a click in the view or on a button gives that widget focus, and Ctrl+Z or a
    /// number key must still work right after it.
    pub(super) fn shortcuts(&mut self, ctx: &egui::Context) {
        if ctx.text_edit_focused() {
            return;
        }
        use egui::{Key, KeyboardShortcut, Modifiers};
        let redo_keys = [
            KeyboardShortcut::new(Modifiers::COMMAND | Modifiers::SHIFT, Key::Z),
            KeyboardShortcut::new(Modifiers::COMMAND, Key::Y),
        ];
        if redo_keys
            .iter()
            .any(|k| ctx.input_mut(|i| i.consume_shortcut(k)))
        {
            self.redo();
        }
        if ctx.input_mut(|i| i.consume_shortcut(&KeyboardShortcut::new(Modifiers::COMMAND, Key::Z)))
        {
            self.undo();
        }
        if ctx.input_mut(|i| i.consume_shortcut(&KeyboardShortcut::new(Modifiers::COMMAND, Key::S)))
        {
            self.save_selected();
        }
        let (plain, keys) = ctx.input(|i| {
            let plain = i.modifiers.is_none();
            let digits = [
                Key::Num1,
                Key::Num2,
                Key::Num3,
                Key::Num4,
                Key::Num5,
                Key::Num6,
                Key::Num7,
                Key::Num8,
                Key::Num9,
                Key::Num0,
            ];
            let digit = digits.iter().position(|k| i.key_pressed(*k));
            let tool = Tool::ALL.iter().copied().find(|t| i.key_pressed(t.key()));
            let radius = (i.key_pressed(Key::OpenBracket) as i32)
                - (i.key_pressed(Key::CloseBracket) as i32);
            let background = i.key_pressed(BACKGROUND_KEY);
            (plain, (digit, tool, radius, background))
        });
        if !plain {
            return;
        }
        let (digit, tool, radius, background) = keys;
        if let Some(d) = digit {
            let objects: Vec<LabelId> = self.session.table.scored_labels().map(|l| l.id).collect();
            if let Some(&id) = objects.get(d) {
                self.tools.label = id;
            }
        }
        if let Some(b) = self.session.table.background().filter(|_| background) {
            self.tools.label = b;
        }
        if let Some(t) = tool {
            self.set_tool(t);
        }
        if radius != 0 {
            let r = &mut self.tools.settings.brush_radius;
            *r = (*r * if radius < 0 { 1.0 / 1.2 } else { 1.2 }).clamp(2.0, 400.0);
        }
    }
}
