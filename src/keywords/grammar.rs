//! English morphology and word lists for the noun finder: verb bases (singular forms are in
//! `crate::text`, below `io`, which needs them too), the
//! words that start or end an object phrase, and the tokenizer that splits a cue into segments.

use super::MappedBy;
pub(crate) use crate::text::singular;
use crate::text::NOT_PLURAL;

/// Words after which a noun/verb-ambiguous word ("stand", "light", "cover") is a verb.
pub(super) const VERB_CONTEXT: &[&str] = &[
    "i", "you", "we", "they", "he", "she", "it", "to", "can", "could", "will", "would", "should",
    "may", "might", "must", "just", "also", "really", "please", "let", "lets", "don't", "we'll",
    "you'll", "i'll", "gonna", "wanna",
];

/// Base forms a word could have as a verb (works, worked, working, placed, placing, sitting).
pub(super) fn verb_bases(w: &str) -> Vec<String> {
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
pub(super) fn third_person_base(w: &str) -> Option<String> {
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
pub(super) const OBJECT_STARTERS: &[&str] = &[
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
pub(super) const POSITION_VERBS: &[&str] = &[
    "stand", "sit", "hang", "lie", "rest", "run", "back", "face", "lean", "perch", "tuck",
    "nestle", "float", "stretch", "live", "stay", "go", "come", "fit", "slide", "open", "look",
    "overlook", "sink", "tower", "loom", "dangle", "drape", "wrap", "span", "stack", "pile",
    "line", "mount",
];

/// Prepositions that start a place after a verb of position.
pub(super) const PLACE_PREPOSITIONS: &[&str] = &[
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
pub(super) const NON_NOUN_ENDINGS: &[&str] = &[
    "ly", "ous", "ful", "ive", "able", "ible", "less", "ic", "ical", "ish", "ing", "ed", "est",
    "al", "ary", "ent", "ant",
];

/// One token of a cue.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Token {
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
pub(super) fn tokenize(text: &str) -> Vec<Token> {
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
pub(super) struct Segment {
    pub(super) lemma: String,
    pub(super) said: String,
    pub(super) kind: SegmentKind,
    /// The last word was possessive ("the kid's"): the compound ends here.
    pub(super) possessive: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub(super) enum SegmentKind {
    Table(Vec<u32>, MappedBy),
    Modifier,
    Noun,
    Guess,
    Other,
    Break,
}
