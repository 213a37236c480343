//! Running a segmenter over a tour's frames with progress, ETA and cancellation, caching the
//! results as `<out>/masks/<segmenter>/<stem>.png` (8-bit final label ids), `<stem>.prob` (label
//! probabilities, from segmenters that give scores), `preview/<stem>.png` and `<stem>.hash`
//! (sha256 of frame bytes, segmenter settings and vocabulary): unchanged frames are skipped.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::labelmap::{read_frame, write_label_map, write_preview};
use super::{sha256_hex, Frame, SegmentError, Segmenter, Vocabulary};
use crate::labels::LabelTable;
use crate::progress::Progress;

/// One frame to segment: its image file and its vocabulary.
#[derive(Debug, Clone)]
pub struct FrameInput {
    pub path: PathBuf,
    pub vocabulary: Vocabulary,
}

/// What a run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunSummary {
    /// Frames segmented now.
    pub segmented: usize,
    /// Frames whose cached mask was still valid.
    pub skipped: usize,
    /// The label map of every frame, in input order.
    pub masks: Vec<PathBuf>,
}

/// Folder of a segmenter's label maps under a tour (or output) folder.
pub fn masks_dir(out: &Path, segmenter: &str) -> PathBuf {
    out.join("masks").join(segmenter)
}

/// The label map path of a frame.
pub fn mask_path(out: &Path, segmenter: &str, frame: &Path) -> PathBuf {
    masks_dir(out, segmenter).join(format!("{}.png", stem_of(frame)))
}

fn stem_of(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn format_eta(seconds: f64) -> String {
    let s = seconds.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// Segment every frame (skipping cached ones), writing masks and previews under `out`.
/// Progress stage text carries "frame i/n (stem), ETA ..."; cancelling stops between frames and
/// leaves only complete masks behind (each file is written atomically, its hash last).
pub fn segment_frames(
    segmenter: &mut dyn Segmenter,
    frames: &[FrameInput],
    out: &Path,
    table: &LabelTable,
    progress: &Progress,
) -> Result<RunSummary, SegmentError> {
    let name = segmenter.name().to_string();
    let dir = masks_dir(out, &name);
    let preview_dir = dir.join("preview");
    let settings = segmenter.settings_hash();
    let mut summary = RunSummary::default();
    let started = Instant::now();
    progress.stage(format!("segmenting {} frames with {name}", frames.len()));
    for (i, f) in frames.iter().enumerate() {
        progress.check()?;
        let stem = stem_of(&f.path);
        let mask = dir.join(format!("{stem}.png"));
        let hash_path = dir.join(format!("{stem}.hash"));
        let bytes = std::fs::read(&f.path).map_err(|source| SegmentError::Read {
            path: f.path.clone(),
            source,
        })?;
        let vocab_json = serde_json::to_string(&f.vocabulary).unwrap_or_default();
        let hash =
            sha256_hex(format!("{}\n{settings}\n{vocab_json}", sha256_hex(&bytes)).as_bytes());
        let cached =
            mask.exists() && std::fs::read_to_string(&hash_path).is_ok_and(|h| h.trim() == hash);
        if cached {
            summary.skipped += 1;
        } else {
            let image = image::load_from_memory(&bytes)
                .map(|i| i.to_rgb8())
                .or_else(|_| read_frame(&f.path))?;
            let seg = segmenter.segment(
                &Frame {
                    stem: stem.clone(),
                    image,
                },
                &f.vocabulary,
            )?;
            write_label_map(&mask, &seg.final_labels)?;
            let prob = super::probmap::prob_path_for_mask(&mask);
            match &seg.probabilities {
                Some(p) => p.write(&prob).map_err(|e| SegmentError::Write {
                    path: prob.clone(),
                    reason: e.to_string(),
                })?,
                // A stale map of an earlier segmenter must not be read with this mask.
                None => {
                    let _ = std::fs::remove_file(&prob);
                }
            }
            write_preview(
                &preview_dir.join(format!("{stem}.png")),
                &seg.final_labels,
                table,
            )?;
            crate::io::atomic::write_bytes_atomic(&hash_path, hash.as_bytes()).map_err(|e| {
                SegmentError::Write {
                    path: hash_path.clone(),
                    reason: e.to_string(),
                }
            })?;
            summary.segmented += 1;
        }
        summary.masks.push(mask);
        let elapsed = started.elapsed().as_secs_f64();
        let done_new = summary.segmented.max(1) as f64;
        let remaining = (frames.len() - i - 1) as f64 * elapsed / done_new;
        // stage() resets the fraction, so set it after the text.
        progress.stage(format!(
            "frame {}/{} ({stem}), ETA {}",
            i + 1,
            frames.len(),
            format_eta(remaining)
        ));
        progress.set_done(i + 1, frames.len());
    }
    Ok(summary)
}

/// Frames of a folder: `*.jpg`, `*.jpeg`, `*.png` sorted by name (16-bit grey depth maps left out).
pub fn list_frames(dir: &Path) -> Result<Vec<PathBuf>, SegmentError> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| SegmentError::Read {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
        })
        // An RGB-D folder's depth maps share the frames' stems: they are not frames.
        .filter(|p| !crate::video::is_depth_map(p))
        .collect();
    v.sort();
    Ok(v)
}

fn words_of(v: &serde_json::Value) -> Vocabulary {
    let mut words = Vec::new();
    if let Some(items) = v.as_array() {
        for it in items {
            match it {
                serde_json::Value::String(s) => words.push(super::VocabularyWord {
                    keyword: s.trim().to_lowercase(),
                    final_label: None,
                }),
                serde_json::Value::Object(o) => {
                    let k = o
                        .get("keyword")
                        .or_else(|| o.get("text"))
                        .and_then(|k| k.as_str());
                    if let Some(k) = k {
                        let label = o
                            .get("label")
                            .or_else(|| o.get("final_label"))
                            .and_then(|l| l.as_u64())
                            .map(|l| l as u32);
                        words.push(super::VocabularyWord {
                            keyword: k.trim().to_lowercase(),
                            final_label: label,
                        });
                    }
                }
                _ => {}
            }
        }
    }
    Vocabulary { words }
}

/// Per-frame keywords from a keywords.json, keyed by frame stem. Accepted shapes:
/// `{ "<frame>": ["bed", ...] }`, `{ "frames": { "<frame>": [...] } }` or
/// `[ { "frame": "<frame>", "keywords": [...] } ]`, or the keywords step's own file
/// ([`KeywordsFile`](crate::keywords::KeywordsFile): frames[].file + keywords[].text/label.id);
/// a keyword is a string or
/// `{ "keyword": "bed", "label": 1 }`. Frame keys may be file names or stems.
pub fn load_keywords(path: &Path) -> Result<BTreeMap<String, Vocabulary>, SegmentError> {
    let text = std::fs::read_to_string(path).map_err(|source| SegmentError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| SegmentError::Frame {
        frame: path.display().to_string(),
        reason: format!("not valid JSON: {e}"),
    })?;
    // The keywords step's own file (crate::keywords::KeywordsFile).
    if let Ok(file) = serde_json::from_str::<crate::keywords::KeywordsFile>(&text) {
        let mut out = BTreeMap::new();
        for f in &file.frames {
            let mut words: Vec<super::VocabularyWord> = Vec::new();
            for k in &f.keywords {
                if !words.iter().any(|w| w.keyword == k.text) {
                    words.push(super::VocabularyWord {
                        keyword: k.text.clone(),
                        final_label: Some(
                            k.label
                                .as_ref()
                                .map(|l| l.id)
                                .unwrap_or(crate::labels::UNLABELED),
                        ),
                    });
                }
            }
            let stem = Path::new(&f.file)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            out.insert(stem, Vocabulary { words });
        }
        return Ok(out);
    }
    let stem = |k: &str| {
        Path::new(k)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    let mut out = BTreeMap::new();
    let obj = v.get("frames").unwrap_or(&v);
    match obj {
        serde_json::Value::Object(map) => {
            for (k, words) in map {
                let w = if words.is_object() {
                    words.get("keywords").unwrap_or(words)
                } else {
                    words
                };
                out.insert(stem(k), words_of(w));
            }
        }
        serde_json::Value::Array(items) => {
            for it in items {
                let frame = it
                    .get("frame")
                    .or_else(|| it.get("file"))
                    .or_else(|| it.get("name"))
                    .and_then(|f| f.as_str());
                if let (Some(f), Some(w)) = (frame, it.get("keywords")) {
                    out.insert(stem(f), words_of(w));
                }
            }
        }
        _ => {
            return Err(SegmentError::Frame {
                frame: path.display().to_string(),
                reason: "expected an object of frame -> keywords or a list of {frame, keywords}"
                    .into(),
            })
        }
    }
    Ok(out)
}

/// Segment every frame of `frames_dir` (keywords from an optional keywords.json, matched by
/// stem; frames without an entry get an empty vocabulary) into `out/masks/<segmenter>/`; with
/// `overlays`, also write `out/overlays/<segmenter>/<stem>.png` at [`PAPER_ALPHA`](super::overlay::PAPER_ALPHA).
pub fn segment_folder(
    segmenter: &mut dyn Segmenter,
    frames_dir: &Path,
    keywords: Option<&Path>,
    out: &Path,
    table: &LabelTable,
    progress: &Progress,
    overlays: bool,
) -> Result<RunSummary, SegmentError> {
    let inputs = FolderInputs {
        frames_dir,
        only: None,
        keywords,
    };
    segment_folder_only(segmenter, &inputs, out, table, progress, overlays)
}

/// The frames [`segment_folder_only`] segments: a folder, optionally only some of its files,
/// and the keywords.json whose per-frame keywords become each frame's vocabulary.
#[derive(Debug, Clone, Copy)]
pub struct FolderInputs<'a> {
    pub frames_dir: &'a Path,
    /// File names to segment; `None`: every frame of the folder.
    pub only: Option<&'a std::collections::BTreeSet<String>>,
    pub keywords: Option<&'a Path>,
}

/// [`segment_folder`] over only the frames whose file names are in `only` (e.g. the images of
/// a COLMAP model that uses a subset of the folder); `None`: every frame.
pub fn segment_folder_only(
    segmenter: &mut dyn Segmenter,
    inputs: &FolderInputs,
    out: &Path,
    table: &LabelTable,
    progress: &Progress,
    overlays: bool,
) -> Result<RunSummary, SegmentError> {
    let FolderInputs {
        frames_dir,
        only,
        keywords,
    } = *inputs;
    let vocab = match keywords {
        Some(k) => load_keywords(k)?,
        None => BTreeMap::new(),
    };
    let frames: Vec<FrameInput> = list_frames(frames_dir)?
        .into_iter()
        .filter(|path| {
            only.is_none_or(|names| {
                path.file_name()
                    .is_some_and(|n| names.contains(n.to_string_lossy().as_ref()))
            })
        })
        .map(|path| {
            let vocabulary = vocab.get(&stem_of(&path)).cloned().unwrap_or_default();
            FrameInput { path, vocabulary }
        })
        .collect();
    if frames.is_empty() {
        return Err(SegmentError::Frame {
            frame: frames_dir.display().to_string(),
            reason: "no .jpg/.jpeg/.png frames in this folder".into(),
        });
    }
    let summary = segment_frames(segmenter, &frames, out, table, progress)?;
    if overlays {
        let dir = out.join("overlays").join(segmenter.name());
        progress.stage(format!("writing {} overlays", frames.len()));
        for (i, (f, m)) in frames.iter().zip(&summary.masks).enumerate() {
            progress.check()?;
            let frame = read_frame(&f.path)?;
            let labels = super::labelmap::read_label_map(m)?;
            let o = super::overlay::overlay(&frame, &labels, table, super::overlay::PAPER_ALPHA)?;
            super::labelmap::write_rgb(&dir.join(format!("{}.png", stem_of(&f.path))), &o)?;
            progress.set_done(i + 1, frames.len());
        }
    }
    Ok(summary)
}

/// The frames of a tour that have a mask from one segmenter, in frame order: what a GUI panel
/// pages through (frame + label map, overlay via [`overlay`](super::overlay::overlay), histogram
/// via [`label_histogram`](super::labelmap::label_histogram)).
#[derive(Debug, Clone, PartialEq)]
pub struct MaskSet {
    pub segmenter: String,
    /// (frame image, label map) pairs.
    pub entries: Vec<(PathBuf, PathBuf)>,
}

impl MaskSet {
    /// Pair each frame of `frames_dir` with `out/masks/<segmenter>/<stem>.png` where it exists.
    pub fn open(out: &Path, segmenter: &str, frames_dir: &Path) -> Result<Self, SegmentError> {
        let entries = list_frames(frames_dir)?
            .into_iter()
            .filter_map(|f| {
                let m = mask_path(out, segmenter, &f);
                m.exists().then_some((f, m))
            })
            .collect();
        Ok(Self {
            segmenter: segmenter.to_string(),
            entries,
        })
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Frame pixels and label map of entry `i`.
    pub fn load(
        &self,
        i: usize,
    ) -> Result<(image::RgbImage, crate::scene::LabelImage), SegmentError> {
        let (f, m) = self.entries.get(i).ok_or_else(|| SegmentError::Frame {
            frame: format!("#{i}"),
            reason: format!(
                "only {} frames have {} masks",
                self.entries.len(),
                self.segmenter
            ),
        })?;
        Ok((read_frame(f)?, super::labelmap::read_label_map(m)?))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::scene::LabelImage;

    struct Counting {
        calls: usize,
    }

    impl Segmenter for Counting {
        fn name(&self) -> &str {
            "counting"
        }
        fn settings_hash(&self) -> String {
            "v1".into()
        }
        fn segment(
            &mut self,
            frame: &Frame,
            vocabulary: &Vocabulary,
        ) -> Result<super::super::Segmentation, SegmentError> {
            self.calls += 1;
            let (w, h) = frame.image.dimensions();
            let mut l = LabelImage::new(w, h);
            l.set(0, 0, vocabulary.words.len() as u8);
            Ok(super::super::Segmentation {
                width: w,
                height: h,
                final_labels: l,
                source_class: vec![0; (w * h) as usize],
                confidence: vec![1.0; (w * h) as usize],
                source_names: vec!["x".into()],
                probabilities: None,
            })
        }
    }

    #[test]
    fn caches_by_input_hash_and_cancels() {
        let dir = tempfile::tempdir().unwrap();
        let frames_dir = dir.path().join("frames");
        std::fs::create_dir_all(&frames_dir).unwrap();
        for i in 0..3 {
            image::RgbImage::from_pixel(4, 3, image::Rgb([i * 50, 0, 0]))
                .save(frames_dir.join(format!("{i:05}.png")))
                .unwrap();
        }
        let paths = list_frames(&frames_dir).unwrap();
        let mut frames: Vec<FrameInput> = paths
            .iter()
            .map(|p| FrameInput {
                path: p.clone(),
                vocabulary: Vocabulary::default(),
            })
            .collect();
        let t = LabelTable::builtin();
        let mut s = Counting { calls: 0 };
        let p = Progress::new();
        let r = segment_frames(&mut s, &frames, dir.path(), &t, &p).unwrap();
        assert_eq!((r.segmented, r.skipped, s.calls), (3, 0, 3));
        assert!(dir.path().join("masks/counting/00001.png").exists());
        assert!(dir.path().join("masks/counting/preview/00001.png").exists());
        assert!(p.stage_text().contains("3/3"));
        let r = segment_frames(&mut s, &frames, dir.path(), &t, &p).unwrap();
        assert_eq!((r.segmented, r.skipped, s.calls), (0, 3, 3));
        frames[1].vocabulary = Vocabulary::from_keywords(&["bed"]);
        let r = segment_frames(&mut s, &frames, dir.path(), &t, &p).unwrap();
        assert_eq!((r.segmented, r.skipped), (1, 2));
        let m = super::super::labelmap::read_label_map(&r.masks[1]).unwrap();
        assert_eq!(m.get(0, 0), Some(1));
        let set = MaskSet::open(dir.path(), "counting", &frames_dir).unwrap();
        assert_eq!(set.len(), 3);
        let (img, labels) = set.load(1).unwrap();
        assert_eq!((img.width(), labels.get(0, 0)), (4, Some(1)));
        assert!(set.load(3).is_err());
        p.cancel();
        frames[0].vocabulary = Vocabulary::from_keywords(&["rug"]);
        assert!(matches!(
            segment_frames(&mut s, &frames, dir.path(), &t, &p),
            Err(SegmentError::Cancelled(_))
        ));
    }

    #[test]
    fn keyword_files_in_several_shapes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.json");
        std::fs::write(
            &p,
            r#"{"frames": {"00001.jpg": ["Bed", {"keyword": "sofa", "label": 4}]}}"#,
        )
        .unwrap();
        let k = load_keywords(&p).unwrap();
        assert_eq!(k["00001"].words.len(), 2);
        assert_eq!(k["00001"].words[0].keyword, "bed");
        assert_eq!(k["00001"].words[1].final_label, Some(4));
        std::fs::write(&p, r#"[{"frame": "a.jpg", "keywords": ["rug"]}]"#).unwrap();
        assert_eq!(load_keywords(&p).unwrap()["a"].words[0].keyword, "rug");
        let real = r#"{"version":1,"cue_window_s":2.0,"cues":[],"frames":[{"number":1,"file":"000001.jpg",
            "timestamp":0.0,"cues":[],"keywords":[{"text":"bed","said":"beds","ade20k":[{"index":8,"name":"bed"}],
            "label":{"id":1,"name":"bed"},"found_by":"label_table"},{"text":"vase","said":"vase","ade20k":[],
            "label":null,"found_by":"lexicon"}],"labels":[],"unmapped":[]}],
            "vocabulary":{"keywords":[],"labels":[],"unmapped":[]}}"#;
        std::fs::write(&p, real).unwrap();
        let k = load_keywords(&p).unwrap();
        let w = &k["000001"].words;
        assert_eq!((w[0].keyword.as_str(), w[0].final_label), ("bed", Some(1)));
        assert_eq!((w[1].keyword.as_str(), w[1].final_label), ("vase", Some(0)));
        std::fs::write(&p, "nope").unwrap();
        assert!(load_keywords(&p)
            .unwrap_err()
            .to_string()
            .contains("k.json"));
    }
}
