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
pub const KEYWORDS_FILE_VERSION: u32 = 1;

/// Errors of the keyword step.
#[derive(Debug, thiserror::Error)]
pub enum KeywordError {
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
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
}

/// What a word or phrase is to the noun finder.
#[derive(Debug, Clone, PartialEq)]
enum Entry {
    /// An object name in the label table: ADE20K class indices.
    Table(Vec<u32>),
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
    Table(Vec<u32>),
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
        let add = |k: String, classes: Vec<u32>, phrases: &mut HashMap<String, Entry>| {
            if k.is_empty() {
                return;
            }
            phrases.insert(k, Entry::Table(classes));
        };
        for c in table.ade20k().iter().rev() {
            for n in c.names.iter().skip(1) {
                add(key(n), vec![c.index], &mut phrases);
            }
        }
        for c in table.ade20k().iter().rev() {
            add(key(c.name()), vec![c.index], &mut phrases);
        }
        for (word, classes) in table.keyword_synonyms() {
            let idx: Vec<u32> = classes
                .iter()
                .filter_map(|n| table.ade_class_by_name(n).map(|c| c.index))
                .collect();
            add(key(word), idx, &mut phrases);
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
                Some((1, key, Entry::Table(classes))) => {
                    // A noun/verb word after a pronoun or modal is a verb ("we light", "you can stand").
                    let lex = &self.lexicon;
                    let is_verb = verb_bases(text).iter().any(|b| lex.verb.contains(b));
                    let verb_context = prev_word
                        .as_deref()
                        .is_some_and(|p| VERB_CONTEXT.contains(&p));
                    if is_verb && verb_context {
                        (1, key, SegmentKind::Other)
                    } else {
                        (1, key, SegmentKind::Table(classes))
                    }
                }
                Some((n, key, Entry::Table(classes))) => (n, key, SegmentKind::Table(classes)),
                Some((n, key, Entry::Modifier)) => (n, key, SegmentKind::Modifier),
                Some((n, key, Entry::Other)) => (n, key, SegmentKind::Other),
                None => (
                    1,
                    singular(text),
                    self.classify_word(text, prev_word.as_deref()),
                ),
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

    fn keyword(&self, text: String, said: String, classes: &[u32], found_by: FoundBy) -> Keyword {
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
        }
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
                SegmentKind::Table(_)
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
                SegmentKind::Table(classes) => {
                    self.keyword(text, said, classes, FoundBy::LabelTable)
                }
                SegmentKind::Noun => self.keyword(text, said, &[], FoundBy::Lexicon),
                _ => self.keyword(text, said, &[], FoundBy::Guess),
            };
            out.push(kw);
        }
        for g in trailing_guesses.into_iter().rev() {
            out.push(self.keyword(g.lemma.clone(), g.said.clone(), &[], FoundBy::Guess));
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

/// Keywords per cue, per frame (cues within +/- `window` s of the frame's timestamp) and for
/// the whole video.
pub fn build_keywords_file(
    extractor: &KeywordExtractor,
    cues: &[Cue],
    frames: &FramesIndex,
    window: f64,
    progress: &Progress,
) -> Result<KeywordsFile, KeywordError> {
    let mut cue_keywords = Vec::with_capacity(cues.len());
    for (k, c) in cues.iter().enumerate() {
        progress.check()?;
        cue_keywords.push(CueKeywords {
            index: c.index,
            start: c.start,
            end: c.end,
            text: c.text.clone(),
            keywords: extractor.extract(&c.text),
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
