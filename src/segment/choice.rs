//! Which segmenter to run, as the CLI's `--segmenter closed-set|open-vocab|import:DIR` and the
//! GUI's Segmentation tab both name it: parse the choice, build the segmenter, and give it the
//! masks folder name `tourlabel run` reads (`csail` / `ovseg` for the paper's two roles).

use std::path::PathBuf;

use super::import::MaskImporter;
use super::{Frame, SegmentError, Segmentation, Segmenter, Vocabulary};
use crate::labels::LabelTable;

/// The kind of segmenter and the files it needs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SegmenterKind {
    /// ADE20K-style ONNX model: a description .toml or an .onnx file.
    ClosedSet {
        model: Option<PathBuf>,
        keep_only_keyword_labels: bool,
        /// Flip test-time augmentation (logits of the frame and its mirror averaged).
        flip: bool,
    },
    /// Dense CLIP: the folder made by scripts/export_clip.py.
    OpenVocab { clip_model: Option<PathBuf> },
    /// PNG masks made elsewhere, matched to frames by stem.
    Import(PathBuf),
}

/// A segmenter choice with its run settings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmenterChoice {
    pub kind: SegmenterKind,
    /// ONNX Runtime threads (0 = all cores).
    pub threads: usize,
    /// Folder name under masks/ and overlays/; `None`: [`SegmenterChoice::folder_name`]'s default.
    pub name: Option<String>,
}

impl SegmenterChoice {
    /// From the CLI words: `closed-set`, `open-vocab` or `import:DIR`.
    pub fn parse(
        segmenter: &str,
        model: Option<PathBuf>,
        clip_model: Option<PathBuf>,
    ) -> Result<Self, SegmentError> {
        let kind = if let Some(dir) = segmenter.strip_prefix("import:") {
            SegmenterKind::Import(PathBuf::from(dir))
        } else {
            match segmenter {
                "closed-set" => SegmenterKind::ClosedSet {
                    model,
                    keep_only_keyword_labels: false,
                    flip: false,
                },
                "open-vocab" => SegmenterKind::OpenVocab { clip_model },
                other => {
                    return Err(SegmentError::Choice(format!(
                        "unknown segmenter {other:?}: use closed-set, open-vocab or import:DIR"
                    )))
                }
            }
        };
        Ok(SegmenterChoice {
            kind,
            threads: 0,
            name: None,
        })
    }

    /// The masks folder name: the explicit name, else the paper's role (`csail` for closed-set,
    /// `ovseg` for open-vocab, what `tourlabel run` reads); `None` for import (its own name).
    pub fn folder_name(&self) -> Option<String> {
        self.name.clone().or_else(|| match self.kind {
            SegmenterKind::ClosedSet { .. } => Some("csail".to_string()),
            SegmenterKind::OpenVocab { .. } => Some("ovseg".to_string()),
            SegmenterKind::Import(_) => None,
        })
    }

    /// Build the segmenter (loads the model), named after [`SegmenterChoice::folder_name`].
    pub fn build(&self, table: &LabelTable) -> Result<Box<dyn Segmenter>, SegmentError> {
        let inner = self.build_unnamed(table)?;
        Ok(match self.folder_name() {
            Some(name) => Box::new(Renamed { inner, name }),
            None => inner,
        })
    }

    fn build_unnamed(&self, table: &LabelTable) -> Result<Box<dyn Segmenter>, SegmentError> {
        match &self.kind {
            SegmenterKind::Import(dir) => Ok(Box::new(MaskImporter::open(dir, table)?)),
            #[cfg(feature = "onnx")]
            SegmenterKind::ClosedSet {
                model,
                keep_only_keyword_labels,
                flip,
            } => {
                let Some(model) = model else {
                    return Err(SegmentError::Choice(
                        "the closed-set segmenter needs a model: a description .toml or an .onnx file (--model PATH)"
                            .into(),
                    ));
                };
                let mut s =
                    super::closed_set::ClosedSetSegmenter::load(model, table, self.threads)?;
                s.set_keep_only_keyword_labels(*keep_only_keyword_labels);
                s.set_flip(*flip);
                Ok(Box::new(s))
            }
            #[cfg(feature = "onnx")]
            SegmenterKind::OpenVocab { clip_model } => {
                let Some(dir) = clip_model else {
                    return Err(SegmentError::Choice(format!(
                        "the open-vocab segmenter needs a CLIP model folder (--clip-model DIR); {}",
                        super::open_vocab::HOW_TO_GET_CLIP
                    )));
                };
                Ok(Box::new(super::open_vocab::OpenVocabSegmenter::load(
                    dir,
                    table,
                    self.threads,
                )?))
            }
            #[cfg(not(feature = "onnx"))]
            SegmenterKind::ClosedSet { .. } | SegmenterKind::OpenVocab { .. } => {
                Err(SegmentError::Choice(
                    "this tourlabel was built without feature `onnx`; rebuild with --features onnx"
                        .into(),
                ))
            }
        }
    }
}

/// A segmenter under another name (the cache folder), delegating everything else.
struct Renamed {
    inner: Box<dyn Segmenter>,
    name: String,
}

impl Segmenter for Renamed {
    fn name(&self) -> &str {
        &self.name
    }

    fn settings_hash(&self) -> String {
        self.inner.settings_hash()
    }

    fn segment(
        &mut self,
        frame: &Frame,
        vocabulary: &Vocabulary,
    ) -> Result<Segmentation, SegmentError> {
        self.inner.segment(frame, vocabulary)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn parse_names_the_paper_roles() {
        let c = SegmenterChoice::parse("closed-set", None, None).unwrap();
        assert_eq!(c.folder_name().as_deref(), Some("csail"));
        let o = SegmenterChoice::parse("open-vocab", None, None).unwrap();
        assert_eq!(o.folder_name().as_deref(), Some("ovseg"));
        let i = SegmenterChoice::parse("import:/x/y", None, None).unwrap();
        assert_eq!(i.kind, SegmenterKind::Import(PathBuf::from("/x/y")));
        assert_eq!(i.folder_name(), None);
        assert!(SegmenterChoice::parse("magic", None, None).is_err());
    }

    #[test]
    fn closed_set_without_a_model_or_onnx_says_what_it_needs() {
        let c = SegmenterChoice::parse("closed-set", None, None).unwrap();
        let err = c.build(&LabelTable::builtin()).err().unwrap().to_string();
        let needed = if cfg!(feature = "onnx") {
            "--model PATH"
        } else {
            "feature `onnx`"
        };
        assert!(err.contains(needed), "{err}");
    }
}
