//! Frame images for the pipeline panel: decoded and downscaled on a background thread, turned
//! into egui textures on the UI thread, cached by (path, size). Requests are lazy: only what is
//! drawn is loaded.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, Sender};

/// (file, longest side in pixels)
type Key = (PathBuf, u32);

/// Decoded image: RGB pixels or why it failed.
type Decoded = (Key, Result<egui::ColorImage, String>);

/// Texture cache with a background decoder.
#[derive(Default)]
pub struct ImageCache {
    textures: HashMap<Key, egui::TextureHandle>,
    failed: HashMap<Key, String>,
    pending: HashSet<Key>,
    worker: Option<(Sender<Key>, Receiver<Decoded>)>,
}

/// Decode `path` and shrink it so its longest side is at most `max_side`.
pub fn decode_scaled(path: &Path, max_side: u32) -> Result<egui::ColorImage, String> {
    let img = crate::segment::labelmap::read_frame(path).map_err(|e| e.to_string())?;
    let (w, h) = img.dimensions();
    let img = if w.max(h) > max_side {
        let s = max_side as f64 / w.max(h) as f64;
        let (nw, nh) = (
            ((w as f64 * s).round() as u32).max(1),
            ((h as f64 * s).round() as u32).max(1),
        );
        image::imageops::resize(&img, nw, nh, image::imageops::FilterType::Triangle)
    } else {
        img
    };
    Ok(egui::ColorImage::from_rgb(
        [img.width() as usize, img.height() as usize],
        img.as_raw(),
    ))
}

impl ImageCache {
    /// The texture of `path` at `max_side`, or `None` while it loads (or when it failed).
    pub fn get(
        &mut self,
        ctx: &egui::Context,
        path: &Path,
        max_side: u32,
    ) -> Option<egui::TextureHandle> {
        let key = (path.to_path_buf(), max_side);
        if let Some(t) = self.textures.get(&key) {
            return Some(t.clone());
        }
        if self.failed.contains_key(&key) || self.pending.contains(&key) {
            return None;
        }
        let (tx, _) = self.worker.get_or_insert_with(|| {
            let (req_tx, req_rx) = channel::<Key>();
            let (res_tx, res_rx) = channel::<Decoded>();
            let ctx = ctx.clone();
            std::thread::spawn(move || {
                for key in req_rx {
                    let result = decode_scaled(&key.0, key.1);
                    if res_tx.send((key, result)).is_err() {
                        break;
                    }
                    ctx.request_repaint();
                }
            });
            (req_tx, res_rx)
        });
        if tx.send(key.clone()).is_ok() {
            self.pending.insert(key);
        }
        None
    }

    /// Why `path` at `max_side` could not be loaded, if it could not.
    pub fn error(&self, path: &Path, max_side: u32) -> Option<&str> {
        self.failed
            .get(&(path.to_path_buf(), max_side))
            .map(String::as_str)
    }

    /// Turn finished decodes into textures.
    pub fn poll(&mut self, ctx: &egui::Context) {
        let Some((_, rx)) = &self.worker else {
            return;
        };
        while let Ok((key, result)) = rx.try_recv() {
            self.pending.remove(&key);
            match result {
                Ok(img) => {
                    let name = format!("{}@{}", key.0.display(), key.1);
                    let t = ctx.load_texture(name, img, egui::TextureOptions::LINEAR);
                    self.textures.insert(key, t);
                }
                Err(e) => {
                    self.failed.insert(key, e);
                }
            }
        }
    }

    pub fn is_loading(&self) -> bool {
        !self.pending.is_empty()
    }

    /// Forget everything (another tour, or frames rewritten).
    pub fn clear(&mut self) {
        self.textures.clear();
        self.failed.clear();
        // results of pending requests still arrive and are cached; harmless
    }
}
