//! Labels from colours: exact label-colour lookup (back-projection output) and the paper's
//! cosine-similarity classifier (COLMAP run on overlay images, whose point colours are blends).
//! Reusable by the methods step; knows colours and the label table only.

use crate::labels::{LabelId, LabelTable, UNLABELED};

/// Colours whose brightest channel is at most this are "black": unlabeled. Cosine similarity is
/// undefined for pure black and meaningless for near-black (noise decides the hue).
pub const NEAR_BLACK_MAX_CHANNEL: u8 = 24;

/// Cosine similarity of two RGB colours as 3-vectors; 0 when either is black.
pub fn cosine_similarity(a: [u8; 3], b: [u8; 3]) -> f32 {
    let fa = a.map(f32::from);
    let fb = b.map(f32::from);
    let dot = fa[0] * fb[0] + fa[1] * fb[1] + fa[2] * fb[2];
    let na = (fa[0] * fa[0] + fa[1] * fa[1] + fa[2] * fa[2]).sqrt();
    let nb = (fb[0] * fb[0] + fb[1] * fb[1] + fb[2] * fb[2]).sqrt();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot / (na * nb)
    }
}

/// The object label whose colour is exactly `rgb`, else unlabeled (never background: a point
/// coloured like the background label is a photo pixel, not a prediction).
pub fn classify_exact(rgb: [u8; 3], table: &LabelTable) -> LabelId {
    table
        .scored_labels()
        .find(|l| l.color == rgb)
        .map(|l| l.id)
        .unwrap_or(UNLABELED)
}

/// The label with the highest cosine similarity to `rgb` among the table's colours (the paper's
/// rule for COLMAP-on-overlay points); black and near-black colours are unlabeled.
pub fn classify_cosine(rgb: [u8; 3], table: &LabelTable) -> LabelId {
    CosineClassifier::new(table).classify(rgb)
}

/// [`classify_cosine`] with the label directions computed once, for classifying many points.
#[derive(Debug, Clone)]
pub struct CosineClassifier {
    /// (label id, unit colour direction) of every object label with a non-black colour
    /// (background is never an output).
    directions: Vec<(LabelId, [f32; 3])>,
}

impl CosineClassifier {
    pub fn new(table: &LabelTable) -> Self {
        let directions = table
            .scored_labels()
            .filter(|l| l.color != [0, 0, 0])
            .map(|l| {
                let v = l.color.map(f32::from);
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                (l.id, v.map(|x| x / n))
            })
            .collect();
        Self { directions }
    }

    /// Label of one colour. Ties go to the smaller label id.
    pub fn classify(&self, rgb: [u8; 3]) -> LabelId {
        if rgb.iter().all(|&c| c <= NEAR_BLACK_MAX_CHANNEL) {
            return UNLABELED;
        }
        let v = rgb.map(f32::from);
        let mut best = (UNLABELED, f32::NEG_INFINITY);
        for &(id, d) in &self.directions {
            let s = v[0] * d[0] + v[1] * d[1] + v[2] * d[2];
            if s > best.1 {
                best = (id, s);
            }
        }
        best.0
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn label_colours_classify_to_themselves() {
        let t = LabelTable::builtin();
        let bg = t.color(crate::labels::BACKGROUND);
        assert_eq!(classify_exact(bg, &t), UNLABELED);
        assert_ne!(classify_cosine(bg, &t), crate::labels::BACKGROUND);
        for l in t.labels().iter().filter(|l| !l.background) {
            assert_eq!(classify_cosine(l.color, &t), l.id, "{}", l.name);
            assert_eq!(classify_exact(l.color, &t), l.id, "{}", l.name);
            // darker and brighter shades keep their hue
            let dim = l.color.map(|c| c / 2);
            if dim.iter().any(|&c| c > NEAR_BLACK_MAX_CHANNEL) {
                assert_eq!(classify_cosine(dim, &t), l.id, "{} dimmed", l.name);
            }
        }
        assert_eq!(classify_cosine([10, 20, 5], &t), UNLABELED);
        assert_eq!(classify_exact([1, 2, 3], &t), UNLABELED);
        assert_eq!(cosine_similarity([0, 0, 0], [1, 1, 1]), 0.0);
        assert!((cosine_similarity([10, 0, 0], [200, 0, 0]) - 1.0).abs() < 1e-6);
        assert!(cosine_similarity([255, 0, 0], [0, 255, 0]).abs() < 1e-6);
    }
}
