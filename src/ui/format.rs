//! Small text and colour helpers the panels and the view share (digit groups, egui colours);
//! a leaf module, so no panel needs the app for them.

use egui::Color32;

/// An egui colour from RGB bytes.
pub fn color32(c: [u8; 3]) -> Color32 {
    Color32::from_rgb(c[0], c[1], c[2])
}

/// `n` with its digits in groups of three: `1 234 567`.
pub fn thousands(n: usize) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push(' ');
        }
        out.push(ch);
    }
    out
}

/// "1 edit", "2 edits".
pub fn edits_text(n: usize) -> String {
    if n == 1 {
        "1 edit".into()
    } else {
        format!("{n} edits")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thousands_groups_digits() {
        assert_eq!(thousands(0), "0");
        assert_eq!(thousands(1234567), "1 234 567");
        assert_eq!(thousands(100), "100");
    }
}
