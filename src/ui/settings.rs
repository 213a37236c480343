//! The viewer settings that survive restarts (eframe storage): recent files, point size,
//! navigation, the tools' settings and the label-id meanings answered per file; brought into
//! the ranges the controls allow when loaded.

use std::path::PathBuf;

use super::loader::FileLabelChoice;
use super::paint::ToolSettings;
use crate::render::NavigationMode;

/// Key under which settings are kept in eframe storage.
pub(crate) const SETTINGS_KEY: &str = "tourlabel-viewer";
pub(crate) const MAX_RECENT: usize = 10;

/// Settings that survive restarts (eframe storage; egui keeps panel sizes, eframe the window).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ViewerSettings {
    pub recent: Vec<PathBuf>,
    pub point_size: f32,
    pub show_cameras: bool,
    pub navigation: NavigationMode,
    /// Points drawn per layer while the camera moves.
    pub motion_points: usize,
    pub tools: ToolSettings,
    /// What each file's own label ids mean and which layer they open as, as the user answered
    /// when the file left doubt (key: the canonical path).
    pub label_meanings: std::collections::BTreeMap<String, FileLabelChoice>,
    /// How labels are coloured in the views and legends (View > Label colours).
    pub label_colours: crate::labels::ColourScheme,
}

impl Default for ViewerSettings {
    fn default() -> Self {
        ViewerSettings {
            recent: Vec::new(),
            point_size: 3.0,
            show_cameras: true,
            navigation: NavigationMode::Orbit,
            motion_points: 150_000,
            tools: ToolSettings::default(),
            label_meanings: Default::default(),
            label_colours: Default::default(),
        }
    }
}

impl ViewerSettings {
    /// The settings saved in eframe storage, brought into the ranges the controls allow (a
    /// hand-edited or damaged file can hold a NaN or a negative size); `None` when nothing is
    /// stored or it does not parse.
    pub fn load(storage: &dyn eframe::Storage) -> Option<ViewerSettings> {
        let mut s = eframe::get_value::<ViewerSettings>(storage, SETTINGS_KEY)?;
        let clamp = |v: f32, lo: f32, hi: f32, default: f32| {
            if v.is_finite() {
                v.clamp(lo, hi)
            } else {
                default
            }
        };
        let tools = ToolSettings::default();
        s.point_size = clamp(s.point_size, 1.0, 12.0, 3.0);
        s.motion_points = s.motion_points.clamp(10_000, 2_000_000);
        s.recent.truncate(MAX_RECENT);
        let t = &mut s.tools;
        t.brush_radius = clamp(t.brush_radius, 2.0, 400.0, tools.brush_radius);
        t.grow_radius_relative = clamp(
            t.grow_radius_relative,
            0.001,
            0.1,
            tools.grow_radius_relative,
        );
        t.grow_max_color_distance = clamp(
            t.grow_max_color_distance,
            0.0,
            200.0,
            tools.grow_max_color_distance,
        );
        t.grow_max_count = t.grow_max_count.clamp(100, 10_000_000);
        Some(s)
    }

    /// Every value within the range its control allows (what [`ViewerSettings::load`] returns).
    pub fn is_usable(&self) -> bool {
        let t = &self.tools;
        (1.0..=12.0).contains(&self.point_size)
            && (10_000..=2_000_000).contains(&self.motion_points)
            && self.recent.len() <= MAX_RECENT
            && (2.0..=400.0).contains(&t.brush_radius)
            && (0.001..=0.1).contains(&t.grow_radius_relative)
            && (0.0..=200.0).contains(&t.grow_max_color_distance)
            && (100..=10_000_000).contains(&t.grow_max_count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn old_settings_without_tools_still_load() {
        let old = r#"{"recent":[],"point_size":4.0,"show_cameras":false,"navigation":"Orbit","motion_points":1000}"#;
        let s: ViewerSettings = serde_json::from_str(old).unwrap_or_default();
        assert_eq!(s.point_size, 4.0);
        assert_eq!(s.tools, ToolSettings::default());
    }
}
