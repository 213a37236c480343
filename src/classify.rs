//! Colour classification of points reconstructed from overlay frames (the paper's "COLMAP on
//! overlays" methods): each point's RGB -> a final label. Two classifiers: the paper's cosine
//! similarity to the label colours, and nearest expected overlay colour in CIELAB with a chroma
//! threshold. Not segmentation and not back-projection.

use crate::labels::{LabelId, LabelTable, UNLABELED};

/// Which colour classifier to use.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum ColorClassifier {
    /// The paper: highest cosine similarity between the point's RGB and the 12 label colours
    /// (11 labels + black for unlabeled). Black and near-black points (every channel at most
    /// [`crate::eval::NEAR_BLACK_MAX_CHANNEL`]) have no reliable hue and are unlabeled;
    /// ties go to the smallest label id. The default, as in the CLI and GUI.
    Cosine,
    /// Nearest (CIE76 distance in CIELAB, D65) to each label's *expected overlay colour*, i.e.
    /// the label colour blended at `alpha` over mid grey (the mean of an unknown background).
    /// Points whose chroma C*ab is below `min_chroma` are unlabeled: grey-ish points carry no
    /// label colour (unlabeled pixels of an overlay show the original frame).
    Lab { alpha: f64, min_chroma: f64 },
}

impl Default for ColorClassifier {
    /// The paper's cosine classifier (the CLI's and GUI's default).
    fn default() -> Self {
        ColorClassifier::Cosine
    }
}

impl ColorClassifier {
    /// The CIELAB classifier with its tested settings (overlay alpha 0.5, chroma threshold 12).
    pub fn lab() -> Self {
        ColorClassifier::Lab {
            alpha: 0.5,
            min_chroma: 12.0,
        }
    }

    /// "cosine" or "lab".
    pub fn name(&self) -> &'static str {
        match self {
            ColorClassifier::Cosine => "cosine",
            ColorClassifier::Lab { .. } => "lab",
        }
    }
}

/// The paper's classifier: the label whose colour has the highest cosine similarity with `rgb`;
/// black and near-black colours are unlabeled. One implementation,
/// [`crate::eval::CosineClassifier`], shared with the evaluation.
pub fn classify_cosine(rgb: [u8; 3], table: &LabelTable) -> LabelId {
    crate::eval::classify_cosine(rgb, table)
}

/// sRGB (8 bit) -> CIELAB (D65 white).
pub fn srgb_to_lab(rgb: [u8; 3]) -> [f64; 3] {
    let lin = rgb.map(|c| {
        let c = f64::from(c) / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    });
    let x = 0.4124564 * lin[0] + 0.3575761 * lin[1] + 0.1804375 * lin[2];
    let y = 0.2126729 * lin[0] + 0.7151522 * lin[1] + 0.0721750 * lin[2];
    let z = 0.0193339 * lin[0] + 0.1191920 * lin[1] + 0.9503041 * lin[2];
    let f = |t: f64| {
        if t > 216.0 / 24389.0 {
            t.cbrt()
        } else {
            (24389.0 / 27.0 * t + 16.0) / 116.0
        }
    };
    let (fx, fy, fz) = (f(x / 0.95047), f(y / 1.0), f(z / 1.08883));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// How far (in 8-bit units) an implied overlay background may leave 0..=255 (colour noise of
/// JPEG frames and of COLMAP's averaged point colours).
const FEASIBLE_TOLERANCE: f64 = 12.0;

/// A classifier prepared for one label table (palette in Lab precomputed).
#[derive(Debug, Clone)]
pub struct PreparedClassifier {
    kind: ColorClassifier,
    cosine: crate::eval::CosineClassifier,
    /// (label id, label colour, expected overlay colour in Lab) of the object labels (not
    /// unlabeled, not background: colours never classify to background).
    lab_palette: Vec<(LabelId, [f64; 3], [f64; 3])>,
}

impl PreparedClassifier {
    pub fn new(kind: ColorClassifier, table: &LabelTable) -> Self {
        let lab_palette = match kind {
            ColorClassifier::Cosine => Vec::new(),
            ColorClassifier::Lab { alpha, .. } => table
                .scored_labels()
                .map(|l| {
                    let blended = l.color.map(|c| {
                        (alpha * f64::from(c) + (1.0 - alpha) * 128.0)
                            .round()
                            .clamp(0.0, 255.0) as u8
                    });
                    (l.id, l.color.map(f64::from), srgb_to_lab(blended))
                })
                .collect(),
        };
        Self {
            kind,
            cosine: crate::eval::CosineClassifier::new(table),
            lab_palette,
        }
    }

    pub fn classify(&self, rgb: [u8; 3]) -> LabelId {
        match self.kind {
            ColorClassifier::Cosine => self.cosine.classify(rgb),
            ColorClassifier::Lab { alpha, min_chroma } => {
                let lab = srgb_to_lab(rgb);
                if lab[1].hypot(lab[2]) < min_chroma {
                    return UNLABELED;
                }
                // Prefer labels that could have produced this colour: the implied background
                // (rgb - alpha * colour) / (1 - alpha) must be a colour (within a tolerance).
                let feasible = |c: &[f64; 3]| {
                    alpha >= 1.0
                        || (0..3).all(|k| {
                            let bg = (f64::from(rgb[k]) - alpha * c[k]) / (1.0 - alpha);
                            (-FEASIBLE_TOLERANCE..=255.0 + FEASIBLE_TOLERANCE).contains(&bg)
                        })
                };
                let mut best = (UNLABELED, false, f64::INFINITY);
                for (id, color, c) in &self.lab_palette {
                    let ok = feasible(color);
                    let d =
                        (lab[0] - c[0]).powi(2) + (lab[1] - c[1]).powi(2) + (lab[2] - c[2]).powi(2);
                    if (ok && !best.1) || (ok == best.1 && d < best.2) {
                        best = (*id, ok, d);
                    }
                }
                best.0
            }
        }
    }

    /// Classify every colour (e.g. a model's point colours in points3D order).
    pub fn classify_all(&self, colors: &[[u8; 3]]) -> Vec<LabelId> {
        use rayon::prelude::*;
        colors
            .par_iter()
            .with_min_len(4096)
            .map(|&c| self.classify(c))
            .collect()
    }
}

/// Backgrounds for [`blend_recovery_share`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Backgrounds {
    /// Uniform random RGB.
    UniformRgb,
    /// Grey levels with a small random tint (+-16 per channel): walls, floors, furniture.
    Greyish,
}

/// Share of correctly recovered labels (1..=max) on `samples` label colours blended at `alpha`
/// over random backgrounds (seeded): the figure the README quotes for each classifier.
pub fn blend_recovery_share(
    classifier: ColorClassifier,
    table: &LabelTable,
    alpha: f64,
    backgrounds: Backgrounds,
    samples: usize,
    seed: u64,
) -> f64 {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let prepared = PreparedClassifier::new(classifier, table);
    let labels: Vec<_> = table.scored_labels().collect();
    if labels.is_empty() || samples == 0 {
        return 0.0;
    }
    let mut correct = 0usize;
    for i in 0..samples {
        let label = labels[i % labels.len()];
        let bg: [u8; 3] = match backgrounds {
            Backgrounds::UniformRgb => [rng.random(), rng.random(), rng.random()],
            Backgrounds::Greyish => {
                let g: i32 = rng.random_range(16..=239);
                [0; 3].map(|_| (g + rng.random_range(-16..=16)) as u8)
            }
        };
        let mut px = [0u8; 3];
        for k in 0..3 {
            px[k] = (alpha * f64::from(label.color[k]) + (1.0 - alpha) * f64::from(bg[k])).round()
                as u8;
        }
        if prepared.classify(px) == label.id {
            correct += 1;
        }
    }
    correct as f64 / samples as f64
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn cosine_is_exact_on_pure_label_colours() {
        let table = LabelTable::builtin();
        for l in table.labels().iter().filter(|l| !l.background) {
            assert_eq!(classify_cosine(l.color, &table), l.id, "label {}", l.name);
        }
        // the background colour is never classified as background (its hue is nearest screen's)
        let bg = table.color(crate::labels::BACKGROUND);
        assert_ne!(classify_cosine(bg, &table), crate::labels::BACKGROUND);
    }

    #[test]
    fn one_cosine_classifier_unlabels_near_black() {
        let table = LabelTable::builtin();
        let prepared = PreparedClassifier::new(ColorClassifier::default(), &table);
        let shared = crate::eval::CosineClassifier::new(&table);
        // Dim label hues (the paper-literal rule gave each its hue's label) and noise.
        for rgb in [
            [0u8, 0, 0],
            [20, 0, 0],
            [0, 24, 3],
            [24, 24, 24],
            [10, 20, 5],
            [1, 0, 2],
        ] {
            assert_eq!(classify_cosine(rgb, &table), UNLABELED, "{rgb:?}");
            assert_eq!(prepared.classify(rgb), UNLABELED, "{rgb:?}");
            assert_eq!(crate::eval::classify_cosine(rgb, &table), UNLABELED);
        }
        // Every colour agrees between the methods' classifier and the evaluation's.
        for r in (0..=255u8).step_by(15) {
            for g in (0..=255u8).step_by(15) {
                for b in (0..=255u8).step_by(15) {
                    assert_eq!(prepared.classify([r, g, b]), shared.classify([r, g, b]));
                }
            }
        }
        assert_eq!(ColorClassifier::default(), ColorClassifier::Cosine);
        assert_eq!(ColorClassifier::lab().name(), "lab");
    }

    #[test]
    fn lab_is_exact_on_expected_overlay_colours_and_unlabels_grey() {
        let table = LabelTable::builtin();
        let c = PreparedClassifier::new(ColorClassifier::lab(), &table);
        for l in table.scored_labels() {
            let px = l.color.map(|v| (0.5 * f64::from(v) + 64.0).round() as u8);
            assert_eq!(c.classify(px), l.id, "label {}", l.name);
        }
        // the background colour, pure or as an overlay, is no label colour
        let bg = table.color(crate::labels::BACKGROUND);
        for px in [bg, bg.map(|v| (0.5 * f64::from(v) + 64.0).round() as u8)] {
            assert_ne!(c.classify(px), crate::labels::BACKGROUND, "{px:?}");
        }
        for grey in [0u8, 40, 128, 200, 255] {
            assert_eq!(c.classify([grey, grey, grey]), UNLABELED);
        }
    }

    #[test]
    fn lab_of_known_colours() {
        let white = srgb_to_lab([255, 255, 255]);
        assert!((white[0] - 100.0).abs() < 0.01 && white[1].abs() < 0.01 && white[2].abs() < 0.01);
        let red = srgb_to_lab([255, 0, 0]);
        assert!(
            (red[0] - 53.24).abs() < 0.05
                && (red[1] - 80.09).abs() < 0.05
                && (red[2] - 67.20).abs() < 0.05
        );
    }

    /// The shares quoted in the README (alpha 0.5, 110,000 samples, seed 1).
    #[test]
    fn blended_colours_recovery_shares() {
        let table = LabelTable::builtin();
        let share = |c, b| blend_recovery_share(c, &table, 0.5, b, 110_000, 1);
        let cos = share(ColorClassifier::Cosine, Backgrounds::UniformRgb);
        let lab = share(ColorClassifier::lab(), Backgrounds::UniformRgb);
        let cos_grey = share(ColorClassifier::Cosine, Backgrounds::Greyish);
        let lab_grey = share(ColorClassifier::lab(), Backgrounds::Greyish);
        println!(
            "alpha-0.5 blends: uniform RGB backgrounds cosine {:.1}% lab {:.1}%; greyish backgrounds cosine {:.1}% lab {:.1}%",
            cos * 100.0,
            lab * 100.0,
            cos_grey * 100.0,
            lab_grey * 100.0
        );
        // 11 labels: chance is 9%; many label boxes overlap under uniform backgrounds.
        assert!((0.40..0.60).contains(&cos), "cosine {cos}");
        assert!(lab > cos + 0.01, "lab {lab} vs cosine {cos}");
        assert!(
            lab_grey > 0.9 && lab_grey >= cos_grey,
            "greyish: lab {lab_grey} cosine {cos_grey}"
        );
        // Unblended grey-ish pixels (unlabeled parts of an overlay): lab says unlabeled, cosine cannot.
        let c = PreparedClassifier::new(ColorClassifier::lab(), &table);
        let unlabeled = (0..=255u8)
            .step_by(5)
            .filter(|&g| c.classify([g, g.saturating_add(6), g]) == UNLABELED)
            .count();
        assert_eq!(unlabeled, 52);
    }
}
