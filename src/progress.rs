//! Progress and cancellation for long work: a cheap, cloneable handle that core functions
//! update (fraction + stage text) and poll for a cancel request. The CLI shows it as a
//! progress bar, the GUI as a progress panel; neither is known here.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

#[derive(Debug, Default)]
struct Shared {
    cancelled: AtomicBool,
    /// fraction 0..=1 stored as f64 bits
    fraction_bits: AtomicU64,
    stage: Mutex<String>,
}

/// Handle shared between the worker and whoever watches it.
#[derive(Debug, Clone, Default)]
pub struct Progress {
    shared: Arc<Shared>,
}

/// Returned by [`Progress::check`] once cancellation was requested.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("cancelled by the user")]
pub struct Cancelled;

impl Progress {
    /// A fresh handle: no stage, fraction 0, not cancelled.
    pub fn new() -> Self {
        Self::default()
    }

    /// Set the current stage (e.g. "feature extraction") and reset the fraction to 0.
    pub fn stage(&self, stage: impl Into<String>) {
        if let Ok(mut s) = self.shared.stage.lock() {
            *s = stage.into();
        }
        self.set_fraction(0.0);
    }

    /// Set the fraction done (0..=1) of the current stage.
    pub fn set_fraction(&self, fraction: f64) {
        let f = fraction.clamp(0.0, 1.0);
        self.shared
            .fraction_bits
            .store(f.to_bits(), Ordering::Relaxed);
    }

    /// Fraction done `done / total` of the current stage.
    pub fn set_done(&self, done: usize, total: usize) {
        self.set_fraction(if total == 0 {
            1.0
        } else {
            done as f64 / total as f64
        });
    }

    /// The fraction done of the current stage, 0..=1.
    pub fn fraction(&self) -> f64 {
        f64::from_bits(self.shared.fraction_bits.load(Ordering::Relaxed))
    }

    /// The current stage's text.
    pub fn stage_text(&self) -> String {
        self.shared
            .stage
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }

    /// Ask the worker to stop: its next [`Progress::check`] returns [`Cancelled`].
    pub fn cancel(&self) {
        self.shared.cancelled.store(true, Ordering::Relaxed);
    }

    /// Whether cancellation was requested.
    pub fn is_cancelled(&self) -> bool {
        self.shared.cancelled.load(Ordering::Relaxed)
    }

    /// `Err(Cancelled)` once cancellation was requested; call it between units of work.
    pub fn check(&self) -> Result<(), Cancelled> {
        if self.is_cancelled() {
            Err(Cancelled)
        } else {
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fraction_stage_and_cancel() {
        let p = Progress::new();
        let q = p.clone();
        q.stage("matching");
        q.set_done(1, 4);
        assert_eq!(p.stage_text(), "matching");
        assert!((p.fraction() - 0.25).abs() < 1e-12);
        assert!(p.check().is_ok());
        p.cancel();
        assert_eq!(q.check(), Err(Cancelled));
    }
}
