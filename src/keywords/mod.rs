//! Keywords: the object nouns said in each subtitle cue, mapped to ADE20K classes and final
//! labels, per cue, per frame (through the cue window) and for the whole video. A lexicon-based
//! noun finder (assets/lexicon.txt + English morphology), not a statistical POS tagger; it
//! knows nothing about images or segmentation.

use std::collections::{BTreeSet, HashMap};

use serde::{Deserialize, Serialize};

use crate::labels::LabelId;
use crate::progress::{Cancelled, Progress};
use crate::subtitles::{frame_cue_map, Cue};
use crate::video::FramesIndex;

mod extractor;
mod grammar;

pub use crate::text::singular;
pub use extractor::KeywordExtractor;

/// The built-in lexicon text (assets/lexicon.txt).
pub const LEXICON_TEXT: &str = include_str!("../../assets/lexicon.txt");

/// Version of the keywords.json layout.
pub const KEYWORDS_FILE_VERSION: u32 = 2;

/// Cosine below which an embedding-mapped keyword stays unmapped (chosen on 40 house-tour
/// words the label table lacks: tests/embed.rs and README "Keywords").
pub const DEFAULT_EMBEDDING_THRESHOLD: f32 = 0.50;

/// `[settings.keywords]` of tour.toml.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct KeywordSettings {
    /// Map keywords the label table lacks with the sentence-embedding model when installed.
    pub embedding: bool,
    /// Cosine similarity an embedding match needs.
    pub embedding_threshold: f32,
}

impl Default for KeywordSettings {
    fn default() -> Self {
        KeywordSettings {
            embedding: true,
            embedding_threshold: DEFAULT_EMBEDDING_THRESHOLD,
        }
    }
}

/// Errors of the keyword step.
#[derive(Debug, thiserror::Error)]
pub enum KeywordError {
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
    #[error("loading the embedding model for keywords: {reason}")]
    EmbeddingModel { reason: String },
    #[error("mapping keyword {keyword:?} by embedding: {reason}")]
    OpenVocabulary { keyword: String, reason: String },
}

/// How a keyword got its ADE20K class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MappedBy {
    /// Its head is an ADE20K name of the label table.
    Table,
    /// Its head is a `[keywords]` synonym of the label table.
    Synonym,
    /// The sentence-embedding model chose the closest ADE20K class (see `embedding`).
    Embedding,
}

/// An ADE20K class chosen by embedding similarity, with its cosine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClassMatch {
    pub index: u32,
    pub score: f32,
}

/// The embedding mapping recorded in keywords.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EmbeddingMatch {
    pub class: AdeRef,
    /// Cosine similarity of the keyword and the class names.
    pub score: f32,
    /// Threshold it was compared with.
    pub threshold: f32,
}

/// Maps a keyword the label table does not know to an ADE20K class (open vocabulary); the
/// embedding mapper of `crate::embed` is one.
pub trait OpenVocabulary {
    /// The closest ADE20K class of `text`, or None when nothing is close enough.
    fn closest_class(
        &self,
        text: &str,
    ) -> Result<Option<ClassMatch>, Box<dyn std::error::Error + Send + Sync>>;

    /// The threshold the mapper uses (recorded in keywords.json).
    fn threshold(&self) -> f32;
}

/// An ADE20K class a keyword maps to.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct AdeRef {
    pub index: u32,
    pub name: String,
}

/// A final label (id and name).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct LabelRef {
    pub id: LabelId,
    pub name: String,
}

/// How a keyword was recognised as a noun.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FoundBy {
    /// Its head is an ADE20K name or synonym, or a `[keywords]` entry of the label table.
    LabelTable,
    /// Its head is in the lexicon's `[noun]` list.
    Lexicon,
    /// Its head is an unknown word whose ending does not look like an adjective, adverb or verb.
    Guess,
}

/// One keyword found in a cue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Keyword {
    /// Normalised text: lower case, singular ("bedside lamp", "chest of drawers").
    pub text: String,
    /// The words as said ("bedside lamps").
    pub said: String,
    /// ADE20K classes of the head noun (empty when the label table does not know it).
    pub ade20k: Vec<AdeRef>,
    /// Final label (the first of `ade20k` that has one), or None: an "unmapped keyword".
    pub label: Option<LabelRef>,
    pub found_by: FoundBy,
    /// How `ade20k` was chosen; None when it is empty.
    #[serde(default)]
    pub mapped_by: Option<MappedBy>,
    /// For `mapped_by: embedding`: the class and its score.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub embedding: Option<EmbeddingMatch>,
}

/// What a word or phrase is to the noun finder.
#[derive(Debug, Clone, PartialEq)]
enum Entry {
    /// An object name in the label table: ADE20K class indices, and whether it is a class
    /// name or a `[keywords]` synonym.
    Table(Vec<u32>, MappedBy),
    /// A place or abstract noun, or a modifier: joins a compound but is never a keyword alone.
    Modifier,
    /// Function word, verb, adverb, adjective: ends a compound.
    Other,
}

/// The lexicon sections (see assets/lexicon.txt).
#[derive(Debug, Clone, Default)]
struct Lexicon {
    function: BTreeSet<String>,
    verb: BTreeSet<String>,
    adverb: BTreeSet<String>,
    adjective: BTreeSet<String>,
    scene: BTreeSet<String>,
    modifier: BTreeSet<String>,
    noun: BTreeSet<String>,
}

impl Lexicon {
    fn parse(text: &str) -> Self {
        let mut lex = Lexicon::default();
        let mut section = String::new();
        for line in text.lines() {
            let line = line.split('#').next().unwrap_or("").trim();
            if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = name.to_string();
                continue;
            }
            let set = match section.as_str() {
                "function" => &mut lex.function,
                "verb" => &mut lex.verb,
                "adverb" => &mut lex.adverb,
                "adjective" => &mut lex.adjective,
                "scene" => &mut lex.scene,
                "modifier" => &mut lex.modifier,
                "noun" => &mut lex.noun,
                _ => continue,
            };
            for w in line.split_whitespace() {
                set.insert(w.to_lowercase().replace('_', " "));
            }
        }
        lex
    }
}

/// Keywords of one cue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CueKeywords {
    pub index: u32,
    pub start: f64,
    pub end: f64,
    pub text: String,
    pub keywords: Vec<Keyword>,
}

/// Keywords of one frame: those of every cue active within the window around it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameKeywords {
    /// Frame number (frames/NNNNNN.jpg).
    pub number: u32,
    pub file: String,
    pub timestamp: f64,
    /// Positions (0-based) into `KeywordsFile::cues` of the cues counted for this frame.
    pub cues: Vec<usize>,
    pub keywords: Vec<Keyword>,
    /// Distinct final labels of the keywords, by id.
    pub labels: Vec<LabelRef>,
    /// Texts of the keywords without a final label.
    pub unmapped: Vec<String>,
}

/// A keyword of the whole video with the number of cues that said it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VocabularyEntry {
    pub keyword: Keyword,
    pub cue_count: usize,
}

/// Keywords of the whole video.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vocabulary {
    pub keywords: Vec<VocabularyEntry>,
    pub labels: Vec<LabelRef>,
    pub unmapped: Vec<String>,
}

/// keywords.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeywordsFile {
    pub version: u32,
    pub cue_window_s: f64,
    pub cues: Vec<CueKeywords>,
    pub frames: Vec<FrameKeywords>,
    pub vocabulary: Vocabulary,
    /// Whether unknown keywords were mapped by embedding (missing in version 1 files).
    #[serde(default)]
    pub embedding: EmbeddingUse,
}

/// Whether the keywords step mapped unknown keywords with the embedding model.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EmbeddingUse {
    /// Mapped, with this threshold.
    Used { threshold: f32 },
    /// Switched off in tour.toml (`[settings.keywords] embedding = false`).
    Disabled,
    /// The model is not installed (`tourlabel setup minilm`).
    NotInstalled,
    /// This build has no embedding model (cargo feature `embed`), or the file predates it.
    #[default]
    Unavailable,
}

impl KeywordsFile {
    /// The keywords of frame `number`, if it is in the file.
    pub fn frame(&self, number: u32) -> Option<&FrameKeywords> {
        self.frames.iter().find(|f| f.number == number)
    }
}

fn labels_and_unmapped<'a>(
    keywords: impl Iterator<Item = &'a Keyword>,
) -> (Vec<LabelRef>, Vec<String>) {
    let mut labels = BTreeSet::new();
    let mut unmapped = Vec::new();
    for k in keywords {
        match &k.label {
            Some(l) => {
                labels.insert(l.clone());
            }
            None => {
                if !unmapped.contains(&k.text) {
                    unmapped.push(k.text.clone());
                }
            }
        }
    }
    let mut labels: Vec<LabelRef> = labels.into_iter().collect();
    labels.sort_by_key(|l| l.id);
    (labels, unmapped)
}

/// The keywords of `text`, with those the label table lacks mapped by `open_vocabulary`
/// (each distinct text asked once, remembered in `memo`).
pub fn extract_mapped(
    extractor: &KeywordExtractor,
    open_vocabulary: Option<&dyn OpenVocabulary>,
    text: &str,
    memo: &mut HashMap<String, Option<ClassMatch>>,
) -> Result<Vec<Keyword>, KeywordError> {
    let mut keywords = extractor.extract(text);
    let Some(ov) = open_vocabulary else {
        return Ok(keywords);
    };
    for k in keywords.iter_mut().filter(|k| k.ade20k.is_empty()) {
        let m = match memo.get(&k.text) {
            Some(m) => *m,
            None => {
                let m = ov
                    .closest_class(&k.text)
                    .map_err(|e| KeywordError::OpenVocabulary {
                        keyword: k.text.clone(),
                        reason: e.to_string(),
                    })?;
                memo.insert(k.text.clone(), m);
                m
            }
        };
        if let Some(m) = m {
            extractor.apply_embedding(k, m, ov.threshold());
        }
    }
    Ok(keywords)
}

/// Keywords per cue, per frame (cues within +/- `window` s of the frame's timestamp) and for
/// the whole video; keywords the label table lacks go through `open_vocabulary` when given
/// (`embedding` records what was done).
pub fn build_keywords_file(
    extractor: &KeywordExtractor,
    open_vocabulary: Option<&dyn OpenVocabulary>,
    embedding: EmbeddingUse,
    cues: &[Cue],
    frames: &FramesIndex,
    window: f64,
    progress: &Progress,
) -> Result<KeywordsFile, KeywordError> {
    let mut cue_keywords = Vec::with_capacity(cues.len());
    let mut memo = HashMap::new();
    for (k, c) in cues.iter().enumerate() {
        progress.check()?;
        cue_keywords.push(CueKeywords {
            index: c.index,
            start: c.start,
            end: c.end,
            text: c.text.clone(),
            keywords: extract_mapped(extractor, open_vocabulary, &c.text, &mut memo)?,
        });
        progress.set_done(k + 1, cues.len());
    }
    let map = frame_cue_map(cues, &frames.timestamps(), window);
    let mut frame_keywords = Vec::with_capacity(frames.frames.len());
    for (f, positions) in frames.frames.iter().zip(map) {
        let mut keywords: Vec<Keyword> = Vec::new();
        for &p in &positions {
            for k in &cue_keywords[p].keywords {
                if !keywords.iter().any(|e| e.text == k.text) {
                    keywords.push(k.clone());
                }
            }
        }
        let (labels, unmapped) = labels_and_unmapped(keywords.iter());
        frame_keywords.push(FrameKeywords {
            number: f.number,
            file: f.file.clone(),
            timestamp: f.timestamp,
            cues: positions,
            keywords,
            labels,
            unmapped,
        });
    }
    let mut vocab: Vec<VocabularyEntry> = Vec::new();
    for c in &cue_keywords {
        for k in &c.keywords {
            match vocab.iter_mut().find(|e| e.keyword.text == k.text) {
                Some(e) => e.cue_count += 1,
                None => vocab.push(VocabularyEntry {
                    keyword: k.clone(),
                    cue_count: 1,
                }),
            }
        }
    }
    let (labels, unmapped) = labels_and_unmapped(vocab.iter().map(|e| &e.keyword));
    Ok(KeywordsFile {
        version: KEYWORDS_FILE_VERSION,
        cue_window_s: window,
        cues: cue_keywords,
        frames: frame_keywords,
        vocabulary: Vocabulary {
            keywords: vocab,
            labels,
            unmapped,
        },
        embedding,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::grammar::{tokenize, Token};
    use super::*;
    use crate::labels::LabelTable;

    #[test]
    fn singulars() {
        for (p, s) in [
            ("bedrooms", "bedroom"),
            ("lamps", "lamp"),
            ("shelves", "shelf"),
            ("benches", "bench"),
            ("glasses", "glass"),
            ("boxes", "box"),
            ("libraries", "library"),
            ("dresses", "dress"),
            ("mattress", "mattress"),
            ("bus", "bus"),
            ("vases", "vase"),
            ("sofas", "sofa"),
            ("tvs", "tv"),
            ("people", "person"),
        ] {
            assert_eq!(singular(p), s, "{p}");
        }
    }

    /// Maps "credenza" to buffet (100) with 0.7; everything else is too far.
    struct FakeMapper;
    impl OpenVocabulary for FakeMapper {
        fn closest_class(
            &self,
            text: &str,
        ) -> Result<Option<ClassMatch>, Box<dyn std::error::Error + Send + Sync>> {
            Ok((text == "credenza").then_some(ClassMatch {
                index: 100,
                score: 0.7,
            }))
        }
        fn threshold(&self) -> f32 {
            0.5
        }
    }

    #[test]
    fn embedding_mapping_is_recorded_and_round_trips() {
        let mut table = LabelTable::builtin();
        // A table without "credenza", so that only the open vocabulary can map it.
        table.set_keyword_classes("credenza", vec![]).unwrap();
        let ex = KeywordExtractor::new(&table);
        let cues = [Cue {
            index: 1,
            start: 0.0,
            end: 2.0,
            text: "A walnut credenza and a couch, with a zorbleflute".into(),
        }];
        let frames = FramesIndex {
            source: crate::video::FramesSource::Images {
                dir: "photos".into(),
                fps: 1.0,
            },
            settings: Default::default(),
            frames: vec![crate::video::FrameInfo {
                number: 1,
                file: "000001.jpg".into(),
                timestamp: 1.0,
                pts_time: None,
                source: None,
                width: 4,
                height: 4,
            }],
        };
        let file = build_keywords_file(
            &ex,
            Some(&FakeMapper),
            EmbeddingUse::Used { threshold: 0.5 },
            &cues,
            &frames,
            2.0,
            &Progress::new(),
        )
        .unwrap();
        let kws = &file.cues[0].keywords;
        let credenza = kws.iter().find(|k| k.text == "credenza").unwrap();
        assert_eq!(credenza.mapped_by, Some(MappedBy::Embedding));
        assert_eq!(
            credenza.label.as_ref().map(|l| l.name.as_str()),
            Some("cabinet")
        );
        let e = credenza.embedding.as_ref().unwrap();
        assert_eq!((e.class.index, e.class.name.as_str()), (100, "buffet"));
        assert_eq!((e.score, e.threshold), (0.7, 0.5));
        let couch = kws.iter().find(|k| k.text == "couch").unwrap();
        assert_eq!(couch.mapped_by, Some(MappedBy::Synonym));
        assert!(couch.embedding.is_none());
        let flute = kws.iter().find(|k| k.text == "zorbleflute").unwrap();
        assert_eq!((flute.mapped_by, flute.label.as_ref()), (None, None));
        assert_eq!(file.frames[0].unmapped, ["zorbleflute"]);
        let json = serde_json::to_string_pretty(&file).unwrap();
        assert!(json.contains("\"mapped_by\": \"embedding\""), "{json}");
        let back: KeywordsFile = serde_json::from_str(&json).unwrap();
        assert_eq!(back, file);
        // A version-1 keyword (no mapped_by, no embedding) still reads.
        let old = r#"{"text":"bed","said":"bed","ade20k":[],"label":null,"found_by":"lexicon"}"#;
        let k: Keyword = serde_json::from_str(old).unwrap();
        assert_eq!((k.mapped_by, k.embedding), (None, None));
    }

    #[test]
    fn tokens() {
        let t = tokenize("The kid's rug, don't 2 chairs");
        assert!(matches!(&t[1], Token::Word { text, possessive: true, .. } if text == "kid"));
        assert_eq!(t[3], Token::Break);
        assert!(matches!(
            &t[4],
            Token::Word {
                contraction: true,
                ..
            }
        ));
        assert_eq!(t[5], Token::Break);
    }
}
