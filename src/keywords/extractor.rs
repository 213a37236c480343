//! The keyword extractor: the lexicon's phrases looked up in each cue's segments, with the
//! rules that tell an object noun from a verb or a place.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use super::grammar::{
    singular, third_person_base, tokenize, verb_bases, Segment, SegmentKind, Token,
    NON_NOUN_ENDINGS, OBJECT_STARTERS, PLACE_PREPOSITIONS, POSITION_VERBS, VERB_CONTEXT,
};
use super::{
    AdeRef, ClassMatch, EmbeddingMatch, Entry, FoundBy, Keyword, LabelRef, Lexicon, MappedBy,
    LEXICON_TEXT,
};
use crate::labels::{LabelTable, UNLABELED};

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
