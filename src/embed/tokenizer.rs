//! BERT's uncased WordPiece tokenizer, read from vocab.txt: lower case, accents stripped,
//! punctuation split off, greedy longest-match word pieces with `##` continuations, wrapped
//! in [CLS] ... [SEP] and cut to the model's maximum length.

use std::collections::HashMap;
use std::path::Path;

use super::EmbedError;

/// Longest input (in word pieces, [CLS] and [SEP] included) the embedder reads.
pub const MAX_TOKENS: usize = 128;

/// Words longer than this (in chars) become [UNK], as in BERT.
const MAX_WORD_CHARS: usize = 100;

/// A WordPiece vocabulary and its special tokens.
#[derive(Debug, Clone)]
pub struct WordPiece {
    ids: HashMap<String, u32>,
    cls: u32,
    sep: u32,
    unk: u32,
}

impl WordPiece {
    /// Read vocab.txt (one token per line; the line number is the id).
    pub fn from_file(path: &Path) -> Result<Self, EmbedError> {
        let text = std::fs::read_to_string(path).map_err(|source| EmbedError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_vocab_text(&text, path)
    }

    /// Parse the text of a vocab.txt (`path` only names it in errors).
    pub fn from_vocab_text(text: &str, path: &Path) -> Result<Self, EmbedError> {
        let ids: HashMap<String, u32> = text
            .lines()
            .enumerate()
            .map(|(i, t)| (t.trim_end_matches('\r').to_string(), i as u32))
            .collect();
        let special = |name: &'static str| {
            ids.get(name).copied().ok_or_else(|| EmbedError::Vocab {
                path: path.to_path_buf(),
                reason: format!("no {name} token"),
            })
        };
        Ok(WordPiece {
            cls: special("[CLS]")?,
            sep: special("[SEP]")?,
            unk: special("[UNK]")?,
            ids,
        })
    }

    /// Number of tokens in the vocabulary.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Whether the vocabulary is empty (never, once loaded: it holds the special tokens).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Token ids of `text`: [CLS], word pieces, [SEP], at most [`MAX_TOKENS`] in all.
    pub fn encode(&self, text: &str) -> Vec<u32> {
        let mut out = vec![self.cls];
        'words: for word in basic_tokens(text) {
            for id in self.word_pieces(&word) {
                if out.len() == MAX_TOKENS - 1 {
                    break 'words;
                }
                out.push(id);
            }
        }
        out.push(self.sep);
        out
    }

    /// Greedy longest-match-first pieces of one word; [UNK] when a part matches nothing.
    fn word_pieces(&self, word: &str) -> Vec<u32> {
        let chars: Vec<char> = word.chars().collect();
        if chars.len() > MAX_WORD_CHARS {
            return vec![self.unk];
        }
        let mut pieces = Vec::new();
        let mut start = 0;
        while start < chars.len() {
            let mut end = chars.len();
            let mut found = None;
            while start < end {
                let mut piece: String = chars[start..end].iter().collect();
                if start > 0 {
                    piece.insert_str(0, "##");
                }
                if let Some(&id) = self.ids.get(&piece) {
                    found = Some(id);
                    break;
                }
                end -= 1;
            }
            match found {
                Some(id) => pieces.push(id),
                None => return vec![self.unk],
            }
            start = end;
        }
        pieces
    }
}

/// BERT's basic tokenization: drop control characters, lower-case, strip accents, split on
/// whitespace and around every punctuation character and CJK ideograph.
pub fn basic_tokens(text: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let flush = |cur: &mut String, words: &mut Vec<String>| {
        if !cur.is_empty() {
            words.push(std::mem::take(cur));
        }
    };
    for c in text.chars() {
        if c == '\0' || c == '\u{fffd}' || (c.is_control() && !c.is_whitespace()) {
            continue;
        }
        if c.is_whitespace() {
            flush(&mut cur, &mut words);
            continue;
        }
        if is_punctuation(c) || is_cjk(c) {
            flush(&mut cur, &mut words);
            words.push(c.to_string());
            continue;
        }
        for l in c.to_lowercase() {
            if let Some(base) = strip_accent(l) {
                cur.push_str(base);
            } else if !is_combining_mark(l) {
                cur.push(l);
            }
        }
    }
    flush(&mut cur, &mut words);
    words
}

/// ASCII punctuation and symbols (BERT's rule), and other non-alphanumeric visible characters.
fn is_punctuation(c: char) -> bool {
    c.is_ascii_punctuation()
        || (!c.is_ascii() && !c.is_alphanumeric() && !c.is_whitespace() && !is_combining_mark(c))
}

fn is_cjk(c: char) -> bool {
    matches!(c as u32,
        0x4E00..=0x9FFF | 0x3400..=0x4DBF | 0x20000..=0x2A6DF | 0x2A700..=0x2B73F
        | 0x2B740..=0x2B81F | 0x2B820..=0x2CEAF | 0xF900..=0xFAFF | 0x2F800..=0x2FA1F)
}

fn is_combining_mark(c: char) -> bool {
    matches!(c as u32, 0x0300..=0x036F | 0x1AB0..=0x1AFF | 0x1DC0..=0x1DFF | 0x20D0..=0x20FF)
}

/// The letter without its accent for the lower-case Latin letters with diacritics (what NFD
/// followed by dropping combining marks gives); None for any other character.
fn strip_accent(c: char) -> Option<&'static str> {
    const TABLE: &[(&str, &str)] = &[
        ("àáâãäåāăą", "a"),
        ("çćĉċč", "c"),
        ("ďđ", "d"),
        ("èéêëēĕėęě", "e"),
        ("ĝğġģ", "g"),
        ("ĥ", "h"),
        ("ìíîïĩīĭįı", "i"),
        ("ĵ", "j"),
        ("ķ", "k"),
        ("ĺļľ", "l"),
        ("ñńņňŉ", "n"),
        ("òóôõöōŏő", "o"),
        ("ŕŗř", "r"),
        ("śŝşš", "s"),
        ("ţť", "t"),
        ("ùúûüũūŭůűų", "u"),
        ("ŵ", "w"),
        ("ýÿŷ", "y"),
        ("źżž", "z"),
    ];
    if c.is_ascii() {
        return None;
    }
    TABLE
        .iter()
        .find(|(set, _)| set.contains(c))
        .map(|(_, base)| *base)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn basic_tokenization_splits_punctuation_and_strips_accents() {
        assert_eq!(
            basic_tokens("A floor-lamp, CAFÉ's étagère!"),
            ["a", "floor", "-", "lamp", ",", "cafe", "'", "s", "etagere", "!"]
        );
    }

    #[test]
    fn word_pieces_on_a_tiny_vocabulary() {
        let vocab = "[PAD]\n[UNK]\n[CLS]\n[SEP]\ncr\n##ede\n##nza\nlamp\n.\n";
        let wp = WordPiece::from_vocab_text(vocab, Path::new("vocab.txt")).unwrap();
        assert_eq!(wp.encode("Credenza lamp."), [2, 4, 5, 6, 7, 8, 3]);
        assert_eq!(wp.encode("xyz"), [2, 1, 3]);
        let long = "lamp ".repeat(300);
        assert_eq!(wp.encode(&long).len(), MAX_TOKENS);
    }
}
