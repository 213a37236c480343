//! The app's side of the superpoint and plane jobs: started for the selected layer, collected
//! each frame, and the superpoint colours written to the GPU when they were switched.

use super::TourlabelApp;
use crate::ui::bridge::ViewerGpu;

impl TourlabelApp {
    /// Start the selected layer's superpoints if they are neither computed nor running.
    pub(crate) fn ensure_superpoints(&mut self) {
        if let Some(l) = self.selected_layer_mut() {
            let (cloud, file) = (l.cloud.clone(), l.cloud_file());
            l.view.segments.ensure(&cloud, file);
        }
    }

    /// Collect finished superpoint and plane jobs; rewrite colours where the superpoint colours
    /// were switched.
    pub(crate) fn poll_segments(&mut self) {
        for l in &mut self.session.layers {
            l.view.segments.poll();
            if std::mem::take(&mut l.view.segments.colors_dirty) {
                let colors = if l.view.segments.show_colors {
                    l.view.segments.segment_colors()
                } else {
                    None
                };
                let colors = colors.as_deref().unwrap_or(&l.cloud.colors);
                let packed: Vec<u32> = colors
                    .iter()
                    .map(|c| crate::render::pack_color(*c))
                    .collect();
                ViewerGpu::write_colors(&self.gpu.render_state, l.id, 0, &packed);
            }
        }
    }
}
