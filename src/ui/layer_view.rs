//! What the viewer keeps beside each layer of the labelling session (source, visibility, colour
//! mode, bounds, superpoint jobs), and the app's names for the session and its layers.

use std::path::PathBuf;

use super::loader::LoadSource;
use crate::render::{Bounds, ColorMode};

/// What the viewer keeps beside each layer of the session: where it came from, whether and how
/// it is drawn, and its superpoint and plane jobs.
pub struct LayerView {
    pub source: LoadSource,
    pub visible: bool,
    pub color_mode: ColorMode,
    pub bounds: Option<Bounds>,
    /// Superpoints (segment tool) and planes, computed on demand.
    pub segments: super::segment_jobs::LayerSegments,
}

/// One loaded cloud with its labels and its view.
pub type Layer = crate::session::Layer<LayerView>;

/// The labelling session the app draws.
pub type Session = crate::session::Session<LayerView>;

impl Layer {
    /// The cloud's file, when it came from one (the superpoint cache goes beside it).
    pub fn cloud_file(&self) -> Option<PathBuf> {
        match &self.view.source {
            LoadSource::Path(p) if p.is_file() => Some(p.clone()),
            _ => None,
        }
    }

    /// Colour modes this layer can show.
    pub fn color_modes(&self) -> Vec<ColorMode> {
        let mut m = vec![ColorMode::Rgb];
        if self.has_prediction() {
            m.push(ColorMode::Label);
        }
        m.push(ColorMode::GroundTruth);
        m.push(ColorMode::Overlay);
        if self.has_prediction() {
            m.push(ColorMode::Error);
        }
        m
    }
}
