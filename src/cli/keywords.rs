//! `tourlabel keywords TOUR`: nouns of every cue mapped to labels, per cue and per frame;
//! prints both tables and writes TOUR/keywords.json.

use std::path::PathBuf;

use anyhow::Result;

use tourlabel::keywords::{EmbeddingUse, Keyword, KeywordsFile, MappedBy};
use tourlabel::tour::{StepOutcome, Tour};

#[derive(Debug, Clone, clap::Args)]
pub struct KeywordsArgs {
    /// The tour folder (after `frames` and `subtitles`).
    pub tour: PathBuf,
}

pub fn run(args: &KeywordsArgs) -> Result<()> {
    let tour = Tour::open(&args.tour)?;
    let progress = tourlabel::progress::Progress::new();
    let (outcome, file) = super::watch_progress(&progress, || tour.run_keywords(&progress))?;
    print!("{}", format_tables(&file));
    if let Some(note) = embedding_note(&file) {
        println!("{note}");
    }
    let verb = match outcome {
        StepOutcome::Ran => "wrote",
        StepOutcome::Skipped => "up to date (inputs unchanged):",
    };
    println!("{verb} {}", tour.keywords_json().display());
    Ok(())
}

fn keyword_cell(k: &Keyword) -> String {
    let by = match &k.embedding {
        Some(e) => format!(" (by embedding: {} {:.2})", e.class.name, e.score),
        None => String::new(),
    };
    match &k.label {
        Some(l) => format!("{} -> {}{by}", k.text, l.name),
        None => format!("{} (unmapped{by})", k.text),
    }
}

/// What the step says about unknown words: how many stayed unmapped and why.
pub fn embedding_note(file: &KeywordsFile) -> Option<String> {
    let unknown = file
        .vocabulary
        .keywords
        .iter()
        .filter(|e| e.keyword.ade20k.is_empty())
        .count();
    match file.embedding {
        EmbeddingUse::NotInstalled if unknown > 0 => Some(format!(
            "{unknown} keywords unmapped; `tourlabel setup minilm` maps unknown words"
        )),
        EmbeddingUse::Used { threshold } => {
            let mapped = file
                .vocabulary
                .keywords
                .iter()
                .filter(|e| e.keyword.mapped_by == Some(MappedBy::Embedding))
                .count();
            Some(format!(
                "{mapped} keywords mapped by embedding (cosine >= {threshold:.2}); {unknown} unknown keywords left unmapped"
            ))
        }
        _ => None,
    }
}

/// The per-cue and per-frame tables as text.
pub fn format_tables(file: &KeywordsFile) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "Cues");
    let _ = writeln!(
        s,
        "{:>5}  {:>9}  {:>9}  {:<40}  keywords",
        "cue", "start s", "end s", "text"
    );
    for c in &file.cues {
        let text: String = c.text.replace('\n', " ").chars().take(40).collect();
        let kws: Vec<String> = c.keywords.iter().map(keyword_cell).collect();
        let _ = writeln!(
            s,
            "{:>5}  {:>9.3}  {:>9.3}  {:<40}  {}",
            c.index,
            c.start,
            c.end,
            text,
            kws.join(", ")
        );
    }
    let _ = writeln!(s, "\nFrames (cues within +/- {} s)", file.cue_window_s);
    let _ = writeln!(
        s,
        "{:>6}  {:>9}  {:<12}  {:<36}  unmapped",
        "frame", "time s", "cues", "labels"
    );
    for f in &file.frames {
        let cues: Vec<String> = f
            .cues
            .iter()
            .filter_map(|&p| file.cues.get(p))
            .map(|c| c.index.to_string())
            .collect();
        let labels: Vec<String> = f
            .labels
            .iter()
            .map(|l| format!("{} ({})", l.name, l.id))
            .collect();
        let _ = writeln!(
            s,
            "{:>6}  {:>9.3}  {:<12}  {:<36}  {}",
            f.number,
            f.timestamp,
            cues.join(","),
            labels.join(", "),
            f.unmapped.join(", ")
        );
    }
    let labels: Vec<&str> = file
        .vocabulary
        .labels
        .iter()
        .map(|l| l.name.as_str())
        .collect();
    let _ = writeln!(
        s,
        "\nVideo vocabulary: labels {}; unmapped {}",
        labels.join(", "),
        file.vocabulary.unmapped.join(", ")
    );
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use tourlabel::keywords::{Vocabulary, VocabularyEntry};

    #[test]
    fn the_step_says_how_to_map_unknown_words() {
        let table = tourlabel::labels::LabelTable::builtin();
        let ex = tourlabel::keywords::KeywordExtractor::new(&table);
        let keywords = ex
            .extract("a zorblet and a frobnitz by the bed")
            .into_iter()
            .map(|keyword| VocabularyEntry {
                keyword,
                cue_count: 1,
            })
            .collect();
        let mut file = KeywordsFile {
            version: tourlabel::keywords::KEYWORDS_FILE_VERSION,
            cue_window_s: 2.0,
            cues: vec![],
            frames: vec![],
            vocabulary: Vocabulary {
                keywords,
                labels: vec![],
                unmapped: vec![],
            },
            embedding: EmbeddingUse::NotInstalled,
        };
        assert_eq!(
            embedding_note(&file).unwrap(),
            "2 keywords unmapped; `tourlabel setup minilm` maps unknown words"
        );
        file.embedding = EmbeddingUse::Disabled;
        assert_eq!(embedding_note(&file), None);
    }
}
