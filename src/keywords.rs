//! Keywords: the object nouns said in each subtitle cue, mapped to ADE20K classes and final
//! labels, per cue, per frame (through the cue window) and for the whole video. A lexicon-based
//! noun finder (assets/lexicon.txt + English morphology), not a statistical POS tagger; it
//! knows nothing about images or segmentation.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use serde::{Deserialize, Serialize};

use crate::labels::{LabelId, LabelTable, UNLABELED};
use crate::progress::{Cancelled, Progress};
use crate::subtitles::{frame_cue_map, Cue};
use crate::video::FramesIndex;

/// The built-in lexicon text (assets/lexicon.txt).
pub const LEXICON_TEXT: &str = include_str!("../assets/lexicon.txt");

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

/// Words after which a noun/verb-ambiguous word ("stand", "light", "cover") is a verb.
const VERB_CONTEXT: &[&str] = &[
    "i", "you", "we", "they", "he", "she", "it", "to", "can", "could", "will", "would", "should",
    "may", "might", "must", "just", "also", "really", "please", "let", "lets", "don't", "we'll",
    "you'll", "i'll", "gonna", "wanna",
];

/// Nouns whose plural is not made with -s / -es.
const IRREGULAR_PLURALS: &[(&str, &str)] = &[
    ("people", "person"),
    ("children", "child"),
    ("men", "man"),
    ("women", "woman"),
    ("feet", "foot"),
    ("teeth", "tooth"),
    ("mice", "mouse"),
    ("knives", "knife"),
    ("wives", "wife"),
    ("lives", "life"),
    ("leaves", "leaf"),
    ("shoes", "shoe"),
    ("toes", "toe"),
    ("canvases", "canvas"),
    ("buses", "bus"),
    ("cacti", "cactus"),
    ("pouffes", "pouffe"),
    ("lenses", "lens"),
];

/// Words ending in -s that are not plurals (or whose plural is the same).
const NOT_PLURAL: &[&str] = &[
    "bus",
    "gas",
    "canvas",
    "lens",
    "chassis",
    "dais",
    "series",
    "species",
    "news",
    "clothes",
    "scissors",
    "trousers",
    "pants",
    "jeans",
    "shorts",
    "pajamas",
    "pyjamas",
    "this",
    "his",
    "hers",
    "its",
    "was",
    "is",
    "has",
    "does",
    "yes",
    "us",
    "as",
    "always",
    "perhaps",
    "towards",
    "upstairs",
    "downstairs",
    "indoors",
    "outdoors",
    "atlas",
    "cactus",
    "iris",
    "analysis",
    "basis",
    "thus",
    "plus",
    "bonus",
    "campus",
    "octopus",
    "virus",
    "status",
    "focus",
    "whereas",
    "besides",
    "across",
    "less",
    "unless",
    "sometimes",
    "lots",
];

/// Singular of an English noun (plurals ending in -s/-es/-ies/-ves and a list of irregular ones).
/// Words that are not plurals come back unchanged.
pub fn singular(word: &str) -> String {
    let w = word;
    if let Some((_, s)) = IRREGULAR_PLURALS.iter().find(|(p, _)| *p == w) {
        return s.to_string();
    }
    if NOT_PLURAL.contains(&w)
        || w.len() < 3
        || !w.ends_with('s')
        || w.ends_with("ss")
        || w.ends_with("us")
    {
        return w.to_string();
    }
    if let Some(stem) = w.strip_suffix("ies") {
        if stem.len() >= 2 {
            return format!("{stem}y");
        }
    }
    if let Some(stem) = w.strip_suffix("lves") {
        return format!("{stem}lf"); // shelves, halves
    }
    for suffix in ["sses", "shes", "ches", "xes", "zzes", "oes"] {
        if w.ends_with(suffix) {
            return w[..w.len() - 2].to_string(); // glasses->glass, benches->bench, boxes->box
        }
    }
    w[..w.len() - 1].to_string()
}

/// Base forms a word could have as a verb (works, worked, working, placed, placing, sitting).
fn verb_bases(w: &str) -> Vec<String> {
    let mut out = vec![w.to_string()];
    let mut push = |s: &str| {
        if s.len() >= 2 {
            out.push(s.to_string());
        }
    };
    if let Some(s) = w.strip_suffix("ies") {
        push(&format!("{s}y"));
    }
    if let Some(s) = w.strip_suffix("es") {
        push(s);
    }
    if let Some(s) = w.strip_suffix('s') {
        push(s);
    }
    if let Some(s) = w.strip_suffix("ied") {
        push(&format!("{s}y"));
    }
    for suffix in ["ed", "ing"] {
        if let Some(s) = w.strip_suffix(suffix) {
            push(s);
            push(&format!("{s}e"));
            let b = s.as_bytes();
            if b.len() >= 2 && b[b.len() - 1] == b[b.len() - 2] {
                push(&s[..s.len() - 1]); // stepped, sitting
            }
        }
    }
    if let Some(s) = w.strip_suffix('d') {
        push(s);
    }
    out
}

/// The base of a 3rd-person singular verb form ("seats" -> "seat", "lies" -> "lie",
/// "touches" -> "touch"), or None when the word does not end in -s.
fn third_person_base(w: &str) -> Option<String> {
    if w.len() < 3 || !w.ends_with('s') || w.ends_with("ss") || NOT_PLURAL.contains(&w) {
        return None;
    }
    for suffix in ["ches", "shes", "sses", "xes", "zes"] {
        if w.ends_with(suffix) {
            return Some(w[..w.len() - 2].to_string());
        }
    }
    if let Some(stem) = w.strip_suffix("ies") {
        if stem.len() >= 2 {
            return Some(format!("{stem}y"));
        }
    }
    Some(w[..w.len() - 1].to_string())
}

/// Words that start the object of a verb (or its particle): after "table seats", "posters
/// cover", "lamp lights" they make the word a verb.
const OBJECT_STARTERS: &[&str] = &[
    "the",
    "a",
    "an",
    "this",
    "that",
    "these",
    "those",
    "my",
    "our",
    "your",
    "his",
    "her",
    "their",
    "its",
    "every",
    "each",
    "all",
    "both",
    "some",
    "any",
    "most",
    "it",
    "them",
    "us",
    "you",
    "me",
    "him",
    "up",
    "out",
    "two",
    "three",
    "four",
    "five",
    "six",
    "seven",
    "eight",
    "nine",
    "ten",
    "twelve",
    "one",
    "nicely",
    "perfectly",
    "beautifully",
    "right",
    "straight",
    "directly",
    "neatly",
];

/// Verbs of position: a preposition after them is a place ("stands in the corner").
const POSITION_VERBS: &[&str] = &[
    "stand", "sit", "hang", "lie", "rest", "run", "back", "face", "lean", "perch", "tuck",
    "nestle", "float", "stretch", "live", "stay", "go", "come", "fit", "slide", "open", "look",
    "overlook", "sink", "tower", "loom", "dangle", "drape", "wrap", "span", "stack", "pile",
    "line", "mount",
];

/// Prepositions that start a place after a verb of position.
const PLACE_PREPOSITIONS: &[&str] = &[
    "in",
    "on",
    "at",
    "under",
    "above",
    "over",
    "by",
    "near",
    "beside",
    "behind",
    "against",
    "onto",
    "into",
    "across",
    "along",
    "around",
    "between",
    "below",
    "next",
    "underneath",
    "beneath",
    "atop",
    "inside",
    "outside",
    "off",
    "from",
    "through",
    "toward",
    "towards",
    "down",
    "alongside",
    "opposite",
];

/// Endings that mark an unknown word as an adjective, adverb or verb form, not a noun.
const NON_NOUN_ENDINGS: &[&str] = &[
    "ly", "ous", "ful", "ive", "able", "ible", "less", "ic", "ical", "ish", "ing", "ed", "est",
    "al", "ary", "ent", "ant",
];

/// One token of a cue.
#[derive(Debug, Clone, PartialEq)]
enum Token {
    Word {
        text: String,
        said: String,
        possessive: bool,
        contraction: bool,
    },
    /// Punctuation or a number: ends a compound.
    Break,
}

/// Lower-case words; punctuation and numbers become breaks; "kid's" -> "kid" (possessive),
/// "don't"/"we're" -> a function word.
fn tokenize(text: &str) -> Vec<Token> {
    let text = text.replace(['\u{2019}', '\u{2018}', '`'], "'");
    let mut out = Vec::new();
    let mut cur = String::new();
    let flush = |cur: &mut String, out: &mut Vec<Token>| {
        if cur.is_empty() {
            return;
        }
        let raw = std::mem::take(cur);
        let word = raw.trim_matches(|c| c == '\'' || c == '-').to_lowercase();
        if word.is_empty() {
            return;
        }
        if word.chars().any(|c| c.is_ascii_digit()) {
            out.push(Token::Break);
            return;
        }
        let trailing_apostrophe = raw.ends_with('\'') && word.ends_with('s');
        let (text, possessive, contraction) = if let Some(base) = word.strip_suffix("'s") {
            (base.to_string(), true, false)
        } else if ["n't", "'re", "'ve", "'ll", "'d", "'m"]
            .iter()
            .any(|s| word.ends_with(s))
        {
            (word.clone(), false, true)
        } else {
            (word.clone(), trailing_apostrophe, false)
        };
        out.push(Token::Word {
            text,
            said: word,
            possessive,
            contraction,
        });
    };
    for c in text.chars() {
        if c.is_alphanumeric() || c == '\'' || c == '-' {
            cur.push(c);
        } else {
            flush(&mut cur, &mut out);
            if !c.is_whitespace() {
                out.push(Token::Break);
            }
        }
    }
    flush(&mut cur, &mut out);
    out
}

/// A piece of a cue after phrase matching: one word or one multi-word name.
#[derive(Debug, Clone)]
struct Segment {
    lemma: String,
    said: String,
    kind: SegmentKind,
    /// The last word was possessive ("the kid's"): the compound ends here.
    possessive: bool,
}

#[derive(Debug, Clone, PartialEq)]
enum SegmentKind {
    Table(Vec<u32>, MappedBy),
    Modifier,
    Noun,
    Guess,
    Other,
    Break,
}

/// Finds keywords in text. Build once per label table; cheap to reuse.
#[derive(Debug, Clone)]
pub struct KeywordExtractor {
    /// Lemmatised phrase (1..=max_words words) -> entry.
    phrases: HashMap<String, Entry>,
    max_words: usize,
    lexicon: Lexicon,
    ade_names: BTreeMap<u32, String>,
    ade_to_final: BTreeMap<u32, LabelRef>,
}

impl KeywordExtractor {
    /// An extractor for the label table's ADE20K names, synonyms and `[keywords]`, with the
    /// built-in lexicon.
    pub fn new(table: &LabelTable) -> Self {
        Self::with_lexicon(table, LEXICON_TEXT)
    }

    /// Like [`KeywordExtractor::new`] with another lexicon text (same format as
    /// assets/lexicon.txt).
    pub fn with_lexicon(table: &LabelTable, lexicon_text: &str) -> Self {
        let lexicon = Lexicon::parse(lexicon_text);
        let mut phrases: HashMap<String, Entry> = HashMap::new();
        let key = |name: &str| {
            name.split_whitespace()
                .map(|w| singular(&w.to_lowercase()))
                .collect::<Vec<_>>()
                .join(" ")
        };
        // Synonyms first, then first names, so that a class's own name wins ("screen" is the
        // projection screen, not "screen door").
        let add =
            |k: String, classes: (Vec<u32>, MappedBy), phrases: &mut HashMap<String, Entry>| {
                if k.is_empty() {
                    return;
                }
                phrases.insert(k, Entry::Table(classes.0, classes.1));
            };
        for c in table.ade20k().iter().rev() {
            for n in c.names.iter().skip(1) {
                add(key(n), (vec![c.index], MappedBy::Table), &mut phrases);
            }
        }
        for c in table.ade20k().iter().rev() {
            add(
                key(c.name()),
                (vec![c.index], MappedBy::Table),
                &mut phrases,
            );
        }
        for (word, classes) in table.keyword_synonyms() {
            let idx: Vec<u32> = classes
                .iter()
                .filter_map(|n| table.ade_class_by_name(n).map(|c| c.index))
                .collect();
            add(key(word), (idx, MappedBy::Synonym), &mut phrases);
        }
        // Place/abstract phrases of the lexicon ("living room") override table words in them.
        for s in lexicon.scene.iter().chain(&lexicon.modifier) {
            if s.contains(' ') {
                phrases.insert(key(s), Entry::Modifier);
            }
        }
        // Single words that the lexicon says are never object names win over the table
        // ("can" the modal, not the toilet; "lounge" the room, not the sofa).
        for w in lexicon.function.iter().chain(&lexicon.scene) {
            if !w.contains(' ') {
                let entry = if lexicon.function.contains(w) {
                    Entry::Other
                } else {
                    Entry::Modifier
                };
                phrases.insert(w.clone(), entry);
            }
        }
        let max_words = phrases
            .keys()
            .map(|k| k.split(' ').count())
            .max()
            .unwrap_or(1);
        let ade_names = table
            .ade20k()
            .iter()
            .map(|c| (c.index, c.name().to_string()))
            .collect();
        let ade_to_final = table
            .ade20k()
            .iter()
            .filter_map(|c| {
                let id = table.ade_to_final(c.index);
                (id != UNLABELED).then(|| {
                    (
                        c.index,
                        LabelRef {
                            id,
                            name: table.name(id),
                        },
                    )
                })
            })
            .collect();
        KeywordExtractor {
            phrases,
            max_words,
            lexicon,
            ade_names,
            ade_to_final,
        }
    }

    fn classify_word(&self, word: &str, prev: Option<&str>) -> SegmentKind {
        let lex = &self.lexicon;
        let lemma = singular(word);
        let verb_context = prev.is_some_and(|p| VERB_CONTEXT.contains(&p));
        let is_verb = verb_bases(word).iter().any(|b| lex.verb.contains(b));
        if lex.function.contains(word) {
            return SegmentKind::Other;
        }
        if lex.scene.contains(word) || lex.scene.contains(&lemma) {
            return SegmentKind::Modifier;
        }
        if lex.noun.contains(word) || lex.noun.contains(&lemma) {
            if is_verb && verb_context {
                return SegmentKind::Other;
            }
            return SegmentKind::Noun;
        }
        if lex.modifier.contains(word) {
            return SegmentKind::Modifier;
        }
        if lex.adverb.contains(word) || lex.adjective.contains(word) || is_verb {
            return SegmentKind::Other;
        }
        let alphabetic = word.chars().all(|c| c.is_alphabetic() || c == '-');
        if word.len() < 3 || !alphabetic || NON_NOUN_ENDINGS.iter().any(|e| word.ends_with(e)) {
            return SegmentKind::Other;
        }
        SegmentKind::Guess
    }

    /// Split tokens into segments: longest known phrase first, else one classified word.
    fn segments(&self, tokens: &[Token]) -> Vec<Segment> {
        let mut out = Vec::new();
        let mut i = 0;
        let mut prev_word: Option<String> = None;
        while i < tokens.len() {
            let Token::Word {
                text,
                said,
                possessive,
                contraction,
            } = &tokens[i]
            else {
                out.push(Segment {
                    lemma: String::new(),
                    said: String::new(),
                    kind: SegmentKind::Break,
                    possessive: false,
                });
                prev_word = None;
                i += 1;
                continue;
            };
            if *contraction {
                out.push(Segment {
                    lemma: text.clone(),
                    said: said.clone(),
                    kind: SegmentKind::Other,
                    possessive: false,
                });
                prev_word = Some(text.clone());
                i += 1;
                continue;
            }
            // Longest phrase of plain words (no break, no possessive inside) starting here.
            let mut matched = None;
            let mut words: Vec<(&str, &str, bool)> = Vec::new();
            for t in tokens[i..].iter().take(self.max_words) {
                match t {
                    Token::Word {
                        text,
                        said,
                        possessive,
                        contraction: false,
                    } => {
                        words.push((text, said, *possessive));
                        if *possessive {
                            break;
                        }
                    }
                    _ => break,
                }
            }
            for n in (1..=words.len()).rev() {
                let key = words[..n]
                    .iter()
                    .map(|(t, _, _)| singular(t))
                    .collect::<Vec<_>>()
                    .join(" ");
                let key_raw = words[..n]
                    .iter()
                    .map(|(t, _, _)| *t)
                    .collect::<Vec<_>>()
                    .join(" ");
                if let Some(e) = self
                    .phrases
                    .get(&key_raw)
                    .or_else(|| self.phrases.get(&key))
                {
                    matched = Some((n, key, e.clone()));
                    break;
                }
            }
            let (n, lemma, kind) = match matched {
                Some((1, key, Entry::Table(classes, by))) => {
                    // A noun/verb word after a pronoun or modal is a verb ("we light", "you can stand").
                    let lex = &self.lexicon;
                    let is_verb = verb_bases(text).iter().any(|b| lex.verb.contains(b));
                    let verb_context = prev_word
                        .as_deref()
                        .is_some_and(|p| VERB_CONTEXT.contains(&p));
                    if is_verb && verb_context {
                        (1, key, SegmentKind::Other)
                    } else {
                        (1, key, SegmentKind::Table(classes, by))
                    }
                }
                Some((n, key, Entry::Table(classes, by))) => {
                    (n, key, SegmentKind::Table(classes, by))
                }
                Some((n, key, Entry::Modifier)) => (n, key, SegmentKind::Modifier),
                Some((n, key, Entry::Other)) => (n, key, SegmentKind::Other),
                None => (
                    1,
                    singular(text),
                    self.classify_word(text, prev_word.as_deref()),
                ),
            };
            // A verb after a noun is not part of it: "the table seats eight", "a lamp stands
            // in the corner", "posters cover the wall".
            let kind = if n == 1
                && matches!(
                    kind,
                    SegmentKind::Table(..) | SegmentKind::Noun | SegmentKind::Guess
                )
                && self.is_verb_after_noun(
                    out.last(),
                    prev_word.as_deref(),
                    text,
                    tokens.get(i + 1),
                ) {
                SegmentKind::Other
            } else {
                kind
            };
            let said_text = words[..n]
                .iter()
                .map(|(_, s, _)| *s)
                .collect::<Vec<_>>()
                .join(" ");
            let last_possessive = words.get(n - 1).is_some_and(|w| w.2) || (n == 1 && *possessive);
            out.push(Segment {
                lemma,
                said: said_text,
                kind,
                possessive: last_possessive,
            });
            prev_word = words.get(n - 1).map(|w| w.0.to_string());
            i += n;
        }
        out
    }

    /// Whether `word`, right after a noun, is a verb: a 3rd-person -s form after a singular
    /// noun ("table seats", "lamp stands"), a base form after a plural noun ("posters cover"),
    /// or an -ing/-ed form, followed by what starts an object or a place: a determiner, number
    /// or pronoun ("seats eight", "cover the wall", "lights up"), or, for verbs of position
    /// ("stand", "sit", "hang"), a preposition ("stands in the corner").
    fn is_verb_after_noun(
        &self,
        prev: Option<&Segment>,
        prev_word: Option<&str>,
        word: &str,
        next: Option<&Token>,
    ) -> bool {
        let Some(prev) = prev else {
            return false;
        };
        if !matches!(
            prev.kind,
            SegmentKind::Table(..) | SegmentKind::Noun | SegmentKind::Guess | SegmentKind::Modifier
        ) || prev.possessive
        {
            return false;
        }
        let Some(Token::Word { text: next, .. }) = next else {
            return false;
        };
        let lex = &self.lexicon;
        let prev_plural = prev_word.is_some_and(|w| singular(w) != w);
        let base = if let Some(b) = third_person_base(word).filter(|_| !prev_plural) {
            b
        } else if prev_plural && lex.verb.contains(word) {
            word.to_string()
        } else if word.ends_with("ing") || word.ends_with("ed") {
            match verb_bases(word)
                .into_iter()
                .skip(1)
                .find(|b| lex.verb.contains(b))
            {
                Some(b) => b,
                None => return false,
            }
        } else {
            return false;
        };
        if !lex.verb.contains(&base) {
            return false;
        }
        let next = next.as_str();
        OBJECT_STARTERS.contains(&next)
            || (POSITION_VERBS.contains(&base.as_str()) && PLACE_PREPOSITIONS.contains(&next))
    }

    fn keyword(
        &self,
        text: String,
        said: String,
        classes: &[u32],
        found_by: FoundBy,
        mapped_by: Option<MappedBy>,
    ) -> Keyword {
        let ade20k = classes
            .iter()
            .filter_map(|i| {
                self.ade_names.get(i).map(|n| AdeRef {
                    index: *i,
                    name: n.clone(),
                })
            })
            .collect::<Vec<_>>();
        let label = classes
            .iter()
            .find_map(|i| self.ade_to_final.get(i).cloned());
        Keyword {
            text,
            said,
            ade20k,
            label,
            found_by,
            mapped_by: (!classes.is_empty()).then_some(mapped_by).flatten(),
            embedding: None,
        }
    }

    /// Give a keyword without an ADE20K class the class an open-vocabulary mapper chose.
    pub fn apply_embedding(&self, k: &mut Keyword, m: ClassMatch, threshold: f32) {
        let Some(name) = self.ade_names.get(&m.index) else {
            return;
        };
        let class = AdeRef {
            index: m.index,
            name: name.clone(),
        };
        k.ade20k = vec![class.clone()];
        k.label = self.ade_to_final.get(&m.index).cloned();
        k.mapped_by = Some(MappedBy::Embedding);
        k.embedding = Some(EmbeddingMatch {
            class,
            score: m.score,
            threshold,
        });
    }

    /// The keywords of one text, in order of appearance, each once (by `text`).
    ///
    /// Compounds: a run of nouns and modifiers becomes one keyword named by the whole run and
    /// mapped by its last noun, the head ("bedside lamps" -> lamp, "sofa cushion" -> cushion,
    /// "kitchen table" -> table). Place and abstract nouns ("kitchen", "room") only modify.
    pub fn extract(&self, text: &str) -> Vec<Keyword> {
        let segments = self.segments(&tokenize(text));
        let mut out: Vec<Keyword> = Vec::new();
        let mut run: Vec<&Segment> = Vec::new();
        let nominal = |k: &SegmentKind| {
            matches!(
                k,
                SegmentKind::Table(..)
                    | SegmentKind::Modifier
                    | SegmentKind::Noun
                    | SegmentKind::Guess
            )
        };
        for s in &segments {
            if nominal(&s.kind) {
                run.push(s);
                if s.possessive {
                    self.close_run(&mut run, &mut out);
                }
            } else {
                self.close_run(&mut run, &mut out);
            }
        }
        self.close_run(&mut run, &mut out);
        let mut seen = BTreeSet::new();
        out.retain(|k| seen.insert(k.text.clone()));
        out
    }

    fn close_run(&self, run: &mut Vec<&Segment>, out: &mut Vec<Keyword>) {
        let mut segs = std::mem::take(run);
        // A guessed word at the end may be a verb the lexicon lacks: keep it apart, so it does
        // not swallow the real object before it.
        let mut trailing_guesses = Vec::new();
        while segs.len() > 1 && segs.last().is_some_and(|s| s.kind == SegmentKind::Guess) {
            if let Some(s) = segs.pop() {
                trailing_guesses.push(s);
            }
        }
        let head = segs
            .iter()
            .rposition(|s| !matches!(s.kind, SegmentKind::Modifier));
        if let Some(h) = head {
            let text = segs[..=h]
                .iter()
                .map(|s| s.lemma.as_str())
                .collect::<Vec<_>>()
                .join(" ");
            let said = segs[..=h]
                .iter()
                .map(|s| s.said.as_str())
                .collect::<Vec<_>>()
                .join(" ");
            let kw = match &segs[h].kind {
                SegmentKind::Table(classes, by) => {
                    self.keyword(text, said, classes, FoundBy::LabelTable, Some(*by))
                }
                SegmentKind::Noun => self.keyword(text, said, &[], FoundBy::Lexicon, None),
                _ => self.keyword(text, said, &[], FoundBy::Guess, None),
            };
            out.push(kw);
        }
        for g in trailing_guesses.into_iter().rev() {
            out.push(self.keyword(g.lemma.clone(), g.said.clone(), &[], FoundBy::Guess, None));
        }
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
#[allow(clippy::too_many_arguments)]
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
    use super::*;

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
