//! GPU-side plain-old-data structs and the packing of per-point colours and labels, exactly as
//! the shaders read them. Keep in sync with shaders/points.wgsl and shaders/lines.wgsl.

use bytemuck::{Pod, Zeroable};

/// Entries in the label palette uniform (label ids at or above it use the last entry).
pub const PALETTE_SIZE: usize = 256;

/// How a layer colours its points. Keep the numbers in sync with `color_mode` in points.wgsl.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
pub enum ColorMode {
    /// The cloud's own RGB.
    #[default]
    Rgb,
    /// The (predicted) label's colour from the label table.
    Label,
    /// The ground-truth label's colour.
    GroundTruth,
    /// Error view: correct (background predicted unlabeled too) / wrong / missed (predicted
    /// unlabeled) / ground truth unlabelled;
    /// with a highlighted class: its TP / FP / FN / ignored points, everything else dimmed.
    Error,
    /// Ground-truth label colour where a point has one, its RGB where it has none (painting).
    Overlay,
}

impl ColorMode {
    pub const ALL: [ColorMode; 5] = [
        ColorMode::Rgb,
        ColorMode::Label,
        ColorMode::GroundTruth,
        ColorMode::Error,
        ColorMode::Overlay,
    ];

    pub fn shader_value(self) -> u32 {
        match self {
            ColorMode::Rgb => 0,
            ColorMode::Label => 1,
            ColorMode::GroundTruth => 2,
            ColorMode::Error => 3,
            ColorMode::Overlay => 4,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ColorMode::Rgb => "RGB",
            ColorMode::Label => "label",
            ColorMode::GroundTruth => "ground truth",
            ColorMode::Error => "error view",
            ColorMode::Overlay => "ground truth over RGB",
        }
    }
}

/// Per-draw uniforms. Keep in sync with `DrawUniforms` in shaders/points.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct DrawUniforms {
    pub view_proj: [[f32; 4]; 4],
    pub viewport: [f32; 2],
    pub point_size: f32,
    pub color_mode: u32,
    pub use_order: u32,
    /// Error view: the class whose TP / FP / FN are shown (0: all classes, correct / wrong).
    pub highlight: u32,
    pub _pad: [u32; 2],
}

/// Label colours and error-view colours. Keep in sync with `Palette` in shaders/points.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Palette {
    pub colors: [[f32; 4]; PALETTE_SIZE],
    /// See the `ERROR_*` constants: correct, wrong, unlabelled, missed, dimmed.
    pub error_colors: [[f32; 4]; 8],
    /// x: the background label id (0: the table has none). The error view shows a background
    /// point predicted unlabeled as correct, as the IoU counts it. y, z, w: padding.
    pub background: [u32; 4],
}

/// Error view: correct prediction.
pub const ERROR_CORRECT: [u8; 3] = [40, 200, 70];
/// Error view: wrong prediction.
pub const ERROR_WRONG: [u8; 3] = [230, 40, 40];
/// Error view: no ground truth for the point (ignored by the IoU).
pub const ERROR_UNLABELLED: [u8; 3] = [110, 110, 110];
/// Error view: a labelled point predicted unlabeled (a false negative only).
pub const ERROR_MISSED: [u8; 3] = [240, 160, 30];
/// Error view with a highlighted class: points that are none of its TP / FP / FN.
pub const ERROR_DIMMED: [u8; 3] = [45, 45, 52];

fn unorm(c: [u8; 3], visible: bool) -> [f32; 4] {
    [
        c[0] as f32 / 255.0,
        c[1] as f32 / 255.0,
        c[2] as f32 / 255.0,
        if visible { 1.0 } else { 0.0 },
    ]
}

impl Palette {
    /// A palette from label colours (index = label id); `hidden` label ids get alpha 0 and are
    /// not drawn in the label, ground-truth modes.
    pub fn from_colors(colors: &[[u8; 3]], hidden: &[u32]) -> Palette {
        let mut p = Palette {
            colors: [[0.5, 0.5, 0.5, 1.0]; PALETTE_SIZE],
            error_colors: [[0.0; 4]; 8],
            background: [0; 4],
        };
        for (i, c) in colors.iter().take(PALETTE_SIZE).enumerate() {
            p.colors[i] = unorm(*c, !hidden.contains(&(i as u32)));
        }
        p.error_colors[0] = unorm(ERROR_CORRECT, true);
        p.error_colors[1] = unorm(ERROR_WRONG, true);
        p.error_colors[2] = unorm(ERROR_UNLABELLED, true);
        p.error_colors[3] = unorm(ERROR_MISSED, true);
        p.error_colors[4] = unorm(ERROR_DIMMED, true);
        p
    }

    /// The palette of a label table in a colour scheme (the viewer's; unlabelled is grey).
    pub fn from_scheme(
        table: &crate::labels::LabelTable,
        scheme: crate::labels::ColourScheme,
        hidden: &[u32],
    ) -> Palette {
        let mut p = Palette::from_colors(&scheme.colors(table), hidden);
        p.background[0] = table.background().unwrap_or(0);
        p
    }

    /// The palette of a label table (colour of every id up to its largest).
    pub fn from_table(table: &crate::labels::LabelTable, hidden: &[u32]) -> Palette {
        let colors: Vec<[u8; 3]> = (0..=table.max_id()).map(|id| table.color(id)).collect();
        let mut p = Palette::from_colors(&colors, hidden);
        p.background[0] = table.background().unwrap_or(0);
        p
    }
}

/// Line-pass uniforms. Keep in sync with `LineUniforms` in shaders/lines.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct LineUniforms {
    pub view_proj: [[f32; 4]; 4],
}

/// One line vertex. Keep in sync with the vertex inputs of shaders/lines.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct LineVertex {
    pub position: [f32; 3],
    /// rgba8
    pub color: [u8; 4],
}

/// A point colour as the shader unpacks it (`unpack4x8unorm`: r in the low byte).
pub fn pack_color(c: [u8; 3]) -> u32 {
    u32::from_le_bytes([c[0], c[1], c[2], 255])
}

/// Prediction and ground-truth labels of a point as the shader reads them (16 bits each; larger
/// ids saturate).
pub fn pack_labels(prediction: u32, ground_truth: u32) -> u32 {
    prediction.min(0xffff) | (ground_truth.min(0xffff) << 16)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn struct_sizes_match_the_wgsl_layouts() {
        assert_eq!(std::mem::size_of::<DrawUniforms>(), 96);
        assert_eq!(std::mem::size_of::<Palette>(), (PALETTE_SIZE + 8 + 1) * 16);
        assert_eq!(std::mem::size_of::<LineVertex>(), 16);
    }

    #[test]
    fn packing() {
        assert_eq!(pack_color([1, 2, 3]), 0xff03_0201);
        assert_eq!(pack_labels(3, 7), 3 | (7 << 16));
        assert_eq!(pack_labels(70000, 1), 0xffff | (1 << 16));
    }
}
