//! GPU errors that must not end the session: an uncaptured-error handler and a device-lost
//! callback that log each event and record it in a shared sink (the UI takes and shows them),
//! and the buffer-size checks against the device's limits that keep a large cloud valid.

use std::sync::{Arc, Mutex, MutexGuard};

use super::RenderError;

/// At most this many distinct events wait in the sink; later ones are only counted.
const MAX_PENDING: usize = 64;
/// A shown event's detail is cut after this many characters.
const MAX_DETAIL_CHARS: usize = 400;

/// What went wrong on the GPU.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GpuEventKind {
    /// A wgpu validation error (a bug or a limit we did not check): the call did nothing.
    Validation,
    /// The GPU ran out of memory for a resource.
    OutOfMemory,
    /// An internal error of wgpu or the driver.
    Internal,
    /// The device is gone (driver reset, `destroy`): nothing on it works any more.
    DeviceLost,
}

/// One recorded GPU error.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GpuEvent {
    pub kind: GpuEventKind,
    pub message: String,
    /// How often this same event happened since it was last taken (an error repeated every
    /// frame is one event).
    pub repeats: usize,
}

impl std::fmt::Display for GpuEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.kind {
            GpuEventKind::Validation => "GPU validation error",
            GpuEventKind::OutOfMemory => "GPU out of memory",
            GpuEventKind::Internal => "GPU internal error",
            GpuEventKind::DeviceLost => "GPU device lost",
        };
        // wgpu's descriptions are an indented tree of causes: one line, causes joined by ": ".
        let detail: Vec<&str> = self
            .message
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        let detail = detail.join(": ");
        let detail = match detail.char_indices().nth(MAX_DETAIL_CHARS) {
            Some((cut, _)) => format!("{}...", &detail[..cut]),
            None if detail.is_empty() => "(no detail)".to_string(),
            None => detail,
        };
        write!(f, "{what}: {detail}")?;
        if self.repeats > 1 {
            write!(f, " (x{})", self.repeats)?;
        }
        Ok(())
    }
}

#[derive(Default)]
struct State {
    pending: Vec<GpuEvent>,
    dropped: usize,
    total: usize,
    lost: Option<String>,
    latest: Option<String>,
}

/// The errors of one device, shared between wgpu's callbacks (any thread) and the code that
/// shows them. Never panics and never calls wgpu, so it is safe inside wgpu's callbacks.
#[derive(Default)]
pub struct GpuErrors {
    state: Mutex<State>,
}

impl GpuErrors {
    /// A new sink, installed on `device` as its uncaptured-error handler (replacing wgpu's
    /// default, which panics) and device-lost callback.
    pub fn install(device: &wgpu::Device) -> Arc<GpuErrors> {
        let sink = Arc::new(GpuErrors::default());
        let on_error = sink.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let (kind, message) = match &e {
                wgpu::Error::Validation { description, .. } => {
                    (GpuEventKind::Validation, description.clone())
                }
                wgpu::Error::OutOfMemory { .. } => (GpuEventKind::OutOfMemory, e.to_string()),
                wgpu::Error::Internal { description, .. } => {
                    (GpuEventKind::Internal, description.clone())
                }
            };
            on_error.record(kind, message);
        }));
        let on_lost = sink.clone();
        device.set_device_lost_callback(move |reason, message| {
            let message = match reason {
                wgpu::DeviceLostReason::Destroyed => format!("the device was destroyed {message}"),
                wgpu::DeviceLostReason::Unknown => format!("driver reset or failure: {message}"),
            };
            on_lost.record(GpuEventKind::DeviceLost, message.trim().to_string());
        });
        sink
    }

    fn state(&self) -> MutexGuard<'_, State> {
        // A poisoned lock only means a panic elsewhere while recording: the data is still fine.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Log and keep an event (what the handlers call; tests may call it too).
    pub fn record(&self, kind: GpuEventKind, message: String) {
        match kind {
            GpuEventKind::DeviceLost => log::error!("GPU device lost: {message}"),
            _ => log::error!("uncaptured GPU error ({kind:?}): {message}"),
        }
        let shown = GpuEvent {
            kind: kind.clone(),
            message: message.clone(),
            repeats: 1,
        }
        .to_string();
        let mut s = self.state();
        s.total += 1;
        s.latest = Some(shown);
        if kind == GpuEventKind::DeviceLost {
            s.lost = Some(message.clone());
        }
        if let Some(e) = s
            .pending
            .iter_mut()
            .find(|e| e.kind == kind && e.message == message)
        {
            e.repeats += 1;
        } else if s.pending.len() < MAX_PENDING {
            s.pending.push(GpuEvent {
                kind,
                message,
                repeats: 1,
            });
        } else {
            s.dropped += 1;
        }
    }

    /// The events since the last call (oldest first), and how many more were only counted.
    pub fn take(&self) -> (Vec<GpuEvent>, usize) {
        let mut s = self.state();
        (
            std::mem::take(&mut s.pending),
            std::mem::take(&mut s.dropped),
        )
    }

    /// Every event ever recorded (not reset by `take`): compare before and after some work.
    pub fn total(&self) -> usize {
        self.state().total
    }

    /// The most recent event as shown to a person (kept by `take`).
    pub fn latest(&self) -> Option<String> {
        self.state().latest.clone()
    }

    /// Why the device was lost, once it is.
    pub fn lost(&self) -> Option<String> {
        self.state().lost.clone()
    }

    pub fn is_lost(&self) -> bool {
        self.state().lost.is_some()
    }
}

/// Wait for all submitted work on `device`. A real device loss makes wgpu 30's `poll` panic
/// (its error is not a `PollError`); that panic is caught here and becomes `DeviceLost`.
pub fn poll_wait(device: &wgpu::Device) -> Result<(), RenderError> {
    let polled = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        device.poll(wgpu::PollType::wait_indefinitely())
    }));
    match polled {
        Ok(Ok(_)) => Ok(()),
        Ok(Err(e)) => Err(RenderError::Readback(e.to_string())),
        Err(panic) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "Device::poll failed".to_string());
            Err(RenderError::DeviceLost(message))
        }
    }
}

/// Fail unless a buffer of `bytes` may be created on a device with `limits` (and, for
/// `binding`, bound whole as a storage buffer).
pub fn check_buffer_size(
    limits: &wgpu::Limits,
    what: &'static str,
    bytes: u64,
    binding: Binding,
) -> Result<(), RenderError> {
    let (limit, name) = match binding {
        Binding::None => (limits.max_buffer_size, "max_buffer_size"),
        Binding::Storage => {
            let storage = limits.max_storage_buffer_binding_size;
            if storage < limits.max_buffer_size {
                (storage, "max_storage_buffer_binding_size")
            } else {
                (limits.max_buffer_size, "max_buffer_size")
            }
        }
    };
    if bytes > limit {
        return Err(RenderError::BufferTooLarge {
            what,
            bytes,
            limit,
            name,
        });
    }
    Ok(())
}

/// How a buffer is bound (which limits apply besides `max_buffer_size`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// Vertex, copy or map buffers: only `max_buffer_size`.
    None,
    /// Bound whole as a storage buffer: also `max_storage_buffer_binding_size`.
    Storage,
}

/// The largest storage buffer a device lets us bind whole, in bytes.
pub fn max_storage_bytes(limits: &wgpu::Limits) -> u64 {
    limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_events_are_counted_once_and_the_queue_is_bounded() {
        let sink = GpuErrors::default();
        for _ in 0..3 {
            sink.record(GpuEventKind::Validation, "bad buffer\n  detail".into());
        }
        for i in 0..MAX_PENDING + 5 {
            sink.record(GpuEventKind::Internal, format!("e{i}"));
        }
        let (events, dropped) = sink.take();
        assert_eq!(events.len(), MAX_PENDING);
        assert_eq!(events[0].repeats, 3);
        assert_eq!(
            events[0].to_string(),
            "GPU validation error: bad buffer: detail (x3)"
        );
        assert_eq!(dropped, 6);
        assert_eq!(sink.total(), 3 + MAX_PENDING + 5);
        assert!(!sink.is_lost());
        sink.record(GpuEventKind::DeviceLost, "reset".into());
        assert_eq!(sink.lost().as_deref(), Some("reset"));
        assert_eq!(sink.take().0.len(), 1);
    }

    #[test]
    fn buffer_checks_use_the_tighter_limit() {
        let limits = wgpu::Limits {
            max_buffer_size: 1000,
            max_storage_buffer_binding_size: 400,
            ..wgpu::Limits::downlevel_defaults()
        };
        assert!(check_buffer_size(&limits, "x", 1000, Binding::None).is_ok());
        assert!(check_buffer_size(&limits, "x", 1001, Binding::None).is_err());
        assert!(check_buffer_size(&limits, "x", 400, Binding::Storage).is_ok());
        let e =
            check_buffer_size(&limits, "positions", 401, Binding::Storage).expect_err("too large");
        assert!(
            e.to_string().contains("max_storage_buffer_binding_size"),
            "{e}"
        );
        assert_eq!(max_storage_bytes(&limits), 400);
    }
}
