//! CLIP's byte-level BPE tokenizer from a `vocab.json` (token -> id) and `merges.txt` (ranked
//! pairs), as shipped with openai/clip-vit-base-patch16: lower-cased words, `</w>` end-of-word
//! marks, `<|startoftext|>`/`<|endoftext|>` around the text, padding with end-of-text. Nothing else.

use std::collections::HashMap;
use std::path::Path;

use super::SegmentError;

/// Start and end markers of CLIP's vocabulary.
pub const START_OF_TEXT: &str = "<|startoftext|>";
pub const END_OF_TEXT: &str = "<|endoftext|>";

/// A loaded CLIP tokenizer.
#[derive(Debug, Clone)]
pub struct ClipTokenizer {
    vocab: HashMap<String, i64>,
    ranks: HashMap<(String, String), usize>,
    byte_chars: [char; 256],
    start: i64,
    end: i64,
}

/// GPT-2/CLIP's reversible byte -> printable character table.
fn bytes_to_unicode() -> [char; 256] {
    let mut table = ['\0'; 256];
    let mut printable: Vec<u32> = (b'!' as u32..=b'~' as u32).collect();
    printable.extend(0xA1..=0xAC);
    printable.extend(0xAE..=0xFF);
    let mut n = 0;
    for b in 0..256u32 {
        let c = if printable.contains(&b) {
            b
        } else {
            n += 1;
            255 + n
        };
        table[b as usize] = char::from_u32(c).unwrap_or('?');
    }
    table
}

/// CLIP's pre-tokeniser: special tokens, contractions, letter runs, single digits and runs of other
/// non-space characters (the regex `'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+`).
fn pre_tokenize(text: &str) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let rest: String = chars[i..].iter().take(16).collect();
        if rest.starts_with(START_OF_TEXT) || rest.starts_with(END_OF_TEXT) {
            let t = if rest.starts_with(START_OF_TEXT) {
                START_OF_TEXT
            } else {
                END_OF_TEXT
            };
            out.push(t.to_string());
            i += t.chars().count();
            continue;
        }
        if c == '\'' {
            if let Some(s) = ["'s", "'t", "'re", "'ve", "'m", "'ll", "'d"]
                .iter()
                .find(|s| rest.starts_with(**s))
            {
                out.push((*s).to_string());
                i += s.len();
                continue;
            }
        }
        if c.is_whitespace() {
            i += 1;
        } else if c.is_alphabetic() {
            let j = (i..chars.len())
                .find(|&j| !chars[j].is_alphabetic())
                .unwrap_or(chars.len());
            out.push(chars[i..j].iter().collect());
            i = j;
        } else if c.is_numeric() {
            out.push(c.to_string());
            i += 1;
        } else {
            let j = (i..chars.len())
                .find(|&j| {
                    let d = chars[j];
                    d.is_whitespace() || d.is_alphabetic() || d.is_numeric() || (j > i && d == '\'')
                })
                .unwrap_or(chars.len());
            out.push(chars[i..j].iter().collect());
            i = j;
        }
    }
    out
}

impl ClipTokenizer {
    /// Load `vocab.json` and `merges.txt`.
    pub fn load(vocab_path: &Path, merges_path: &Path) -> Result<Self, SegmentError> {
        let read = |p: &Path| {
            std::fs::read_to_string(p).map_err(|source| SegmentError::Read {
                path: p.to_path_buf(),
                source,
            })
        };
        let vocab: HashMap<String, i64> =
            serde_json::from_str(&read(vocab_path)?).map_err(|e| SegmentError::Tokenizer {
                path: vocab_path.to_path_buf(),
                reason: format!("not a JSON object of token -> id: {e}"),
            })?;
        Self::from_parts(vocab, &read(merges_path)?, vocab_path, merges_path)
    }

    /// Build from a vocabulary and merges text (first line may be a `#version` comment).
    pub fn from_parts(
        vocab: HashMap<String, i64>,
        merges: &str,
        vocab_path: &Path,
        merges_path: &Path,
    ) -> Result<Self, SegmentError> {
        let mut ranks = HashMap::new();
        for (n, line) in merges.lines().enumerate() {
            if line.starts_with("#version") || line.trim().is_empty() {
                continue;
            }
            let mut parts = line.split_whitespace();
            match (parts.next(), parts.next(), parts.next()) {
                (Some(a), Some(b), None) => {
                    let rank = ranks.len();
                    ranks.entry((a.to_string(), b.to_string())).or_insert(rank);
                }
                _ => {
                    return Err(SegmentError::Tokenizer {
                        path: merges_path.to_path_buf(),
                        reason: format!("line {}: expected two symbols, found {line:?}", n + 1),
                    })
                }
            }
        }
        let special = |t: &str| {
            vocab
                .get(t)
                .copied()
                .ok_or_else(|| SegmentError::Tokenizer {
                    path: vocab_path.to_path_buf(),
                    reason: format!("the vocabulary has no {t} token"),
                })
        };
        let start = special(START_OF_TEXT)?;
        let end = special(END_OF_TEXT)?;
        Ok(Self {
            vocab,
            ranks,
            byte_chars: bytes_to_unicode(),
            start,
            end,
        })
    }

    pub fn end_of_text(&self) -> i64 {
        self.end
    }

    fn bpe(&self, word: &str) -> Vec<String> {
        let mut symbols: Vec<String> = word
            .bytes()
            .map(|b| self.byte_chars[b as usize].to_string())
            .collect();
        if let Some(last) = symbols.last_mut() {
            last.push_str("</w>");
        }
        loop {
            let best = symbols
                .windows(2)
                .enumerate()
                .filter_map(|(i, w)| {
                    self.ranks
                        .get(&(w[0].clone(), w[1].clone()))
                        .map(|&r| (r, i))
                })
                .min();
            let Some((_, at)) = best else { break };
            let (a, b) = (symbols[at].clone(), symbols[at + 1].clone());
            let mut merged = Vec::with_capacity(symbols.len());
            let mut i = 0;
            while i < symbols.len() {
                if i + 1 < symbols.len() && symbols[i] == a && symbols[i + 1] == b {
                    merged.push(format!("{a}{b}"));
                    i += 2;
                } else {
                    merged.push(symbols[i].clone());
                    i += 1;
                }
            }
            symbols = merged;
        }
        symbols
    }

    /// Token ids of `text` without start/end markers; symbols missing from the vocabulary are an error.
    pub fn encode_words(&self, text: &str) -> Result<Vec<i64>, String> {
        let clean = text
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
            .to_lowercase();
        let mut ids = Vec::new();
        for word in pre_tokenize(&clean) {
            if let Some(&id) = self
                .vocab
                .get(&word)
                .filter(|_| word == START_OF_TEXT || word == END_OF_TEXT)
            {
                ids.push(id);
                continue;
            }
            for sym in self.bpe(&word) {
                let id = self.vocab.get(&sym).ok_or_else(|| {
                    format!("symbol {sym:?} of {word:?} is not in the vocabulary")
                })?;
                ids.push(*id);
            }
        }
        Ok(ids)
    }

    /// `<|startoftext|> text <|endoftext|>`, cut or padded (with end-of-text) to `context_length`;
    /// returns the ids and the attention mask.
    pub fn encode(
        &self,
        text: &str,
        context_length: usize,
    ) -> Result<(Vec<i64>, Vec<i64>), String> {
        let mut ids = vec![self.start];
        ids.extend(self.encode_words(text)?);
        ids.truncate(context_length.saturating_sub(1).max(1));
        ids.push(self.end);
        let mut mask = vec![1i64; ids.len()];
        while ids.len() < context_length {
            ids.push(self.end);
            mask.push(0);
        }
        Ok((ids, mask))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> ClipTokenizer {
        let mut vocab = HashMap::new();
        let table = bytes_to_unicode();
        let mut next = 0i64;
        for c in table {
            vocab.insert(c.to_string(), next);
            next += 1;
        }
        for c in table {
            vocab.insert(format!("{c}</w>"), next);
            next += 1;
        }
        for t in [
            "ph",
            "pho",
            "phot",
            "photo</w>",
            "be",
            "bed</w>",
            "of</w>",
            "a</w>",
        ] {
            vocab.insert(t.to_string(), next);
            next += 1;
        }
        vocab.insert(START_OF_TEXT.into(), next);
        vocab.insert(END_OF_TEXT.into(), next + 1);
        let merges = "#version: 0.2\np h\nph o\npho t\nphot o</w>\nb e\nbe d</w>\no f</w>\n";
        ClipTokenizer::from_parts(vocab, merges, Path::new("v.json"), Path::new("m.txt")).unwrap()
    }

    #[test]
    fn pre_tokenizer_splits_like_clip() {
        assert_eq!(
            pre_tokenize("a photo of a bed."),
            vec!["a", "photo", "of", "a", "bed", "."]
        );
        assert_eq!(pre_tokenize("it's 42!!"), vec!["it", "'s", "4", "2", "!!"]);
    }

    #[test]
    fn bpe_merges_by_rank_and_pads_with_end() {
        let t = tiny();
        assert_eq!(t.bpe("photo"), vec!["photo</w>"]);
        assert_eq!(t.bpe("bed"), vec!["bed</w>"]);
        assert_eq!(t.bpe("beds"), vec!["be", "d", "s</w>"]);
        let (ids, mask) = t.encode("A photo of a BED.", 10).unwrap();
        let v = |s: &str| t.vocab[s];
        assert_eq!(
            ids,
            vec![
                v(START_OF_TEXT),
                v("a</w>"),
                v("photo</w>"),
                v("of</w>"),
                v("a</w>"),
                v("bed</w>"),
                v(".</w>"),
                v(END_OF_TEXT),
                v(END_OF_TEXT),
                v(END_OF_TEXT)
            ]
        );
        assert_eq!(mask, vec![1, 1, 1, 1, 1, 1, 1, 1, 0, 0]);
        let (ids, _) = t.encode("a photo of a bed", 4).unwrap();
        assert_eq!(ids.len(), 4);
        assert_eq!(ids[3], v(END_OF_TEXT));
    }
}
