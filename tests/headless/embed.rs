//! all-MiniLM-L6-v2 in Rust: the WordPiece tokenizer against ids from Hugging Face's
//! `tokenizers`, embeddings against an independent numpy implementation (embed_reference.py),
//! and the open-vocabulary mapper on house-tour words the label table lacks. The model comes
//! from `tourlabel setup minilm`; without it these tests fail.
#![cfg(feature = "embed")]
#![allow(clippy::unwrap_used)]

use crate::common;

use std::collections::BTreeMap;
use std::process::Command;
use std::sync::OnceLock;

use tourlabel::embed::{cosine, ClassMapper, MiniLm, DEFAULT_THRESHOLD};
use tourlabel::keywords::KeywordExtractor;
use tourlabel::labels::LabelTable;

fn model() -> &'static MiniLm {
    static MODEL: OnceLock<MiniLm> = OnceLock::new();
    MODEL.get_or_init(|| {
        MiniLm::load_installed().unwrap_or_else(|e| {
            panic!("all-MiniLM-L6-v2 is needed here: {e} (run `tourlabel setup minilm` or scripts/setup-test-env)")
        })
    })
}

fn mapper() -> &'static ClassMapper {
    static MAPPER: OnceLock<ClassMapper> = OnceLock::new();
    MAPPER.get_or_init(|| {
        ClassMapper::new(model().clone(), &LabelTable::builtin(), DEFAULT_THRESHOLD).unwrap()
    })
}

/// Ids from Hugging Face `tokenizers` 0.21.1 with the package's tokenizer.json.
const TOKENIZED: &[(&str, &[u32])] = &[
    ("credenza", &[101, 13675, 14728, 16786, 102]),
    (
        "The dining table seats eight.",
        &[101, 1996, 7759, 2795, 4272, 2809, 1012, 102],
    ),
    (
        "A floor-lamp stands in the corner!",
        &[
            101, 1037, 2723, 1011, 10437, 4832, 1999, 1996, 3420, 999, 102,
        ],
    ),
    (
        "chest of drawers, chest, bureau, dresser",
        &[
            101, 3108, 1997, 22497, 1010, 3108, 1010, 4879, 1010, 16641, 102,
        ],
    ),
    (
        "Héllo, naïve CAFÉ's etagère",
        &[
            101, 7592, 1010, 15743, 7668, 1005, 1055, 27859, 4590, 2063, 102,
        ],
    ),
    (
        "unaffable xyzzyq",
        &[101, 14477, 20961, 3468, 1060, 2100, 28753, 4160, 102],
    ),
];

#[test]
fn tokenizer_gives_the_reference_ids() {
    let tok = &model().tokenizer;
    for (text, ids) in TOKENIZED {
        assert_eq!(tok.encode(text), *ids, "{text:?}");
    }
}

#[test]
fn embeddings_match_numpy() {
    let m = model();
    let sentences = [
        "credenza",
        "The dining table seats eight.",
        "chest of drawers, chest, bureau, dresser",
        "A floor lamp stands in the corner of the living room, next to a big grey sofa.",
    ];
    let ids: Vec<Vec<u32>> = sentences.iter().map(|s| m.tokenizer.encode(s)).collect();
    let dir = tempfile::tempdir().unwrap();
    let ids_path = dir.path().join("ids.json");
    let out_path = dir.path().join("out.json");
    std::fs::write(&ids_path, serde_json::to_string(&ids).unwrap()).unwrap();
    let out = Command::new(common::python())
        .arg(common::root().join("tests/embed_reference.py"))
        .arg(m.dir().join("model.safetensors"))
        .arg(&ids_path)
        .arg(&out_path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "embed_reference.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let reference: Vec<Vec<f32>> =
        serde_json::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
    for (s, r) in sentences.iter().zip(&reference) {
        let e = m.embed(s).unwrap();
        assert_eq!(e.len(), 384);
        let max_abs = e
            .iter()
            .zip(r)
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        let cos = cosine(&e, r);
        assert!(
            max_abs < 1e-4 && cos > 1.0 - 1e-4,
            "{s:?}: max |diff| {max_abs:e}, cosine {cos}"
        );
    }
    // Sanity of the model itself: related sentences are closer than unrelated ones.
    let a = m.embed("a sofa in the living room").unwrap();
    let b = m.embed("a couch in the lounge").unwrap();
    let c = m.embed("the stock market fell today").unwrap();
    assert!(cosine(&a, &b) > cosine(&a, &c) + 0.3);
}

fn best_class(word: &str) -> (String, f32) {
    let table = LabelTable::builtin();
    let m = mapper().best(word).unwrap();
    (
        table.ade_class(m.index).unwrap().name().to_string(),
        m.score,
    )
}

/// ottoman and armoire must map to a fitting class; MiniLM does not know "credenza" (word
/// pieces cr ##ede ##nza) nor the furniture sense of "hutch": they may stay unmapped, but a
/// mapping above the threshold must be a fitting class.
#[test]
fn unknown_furniture_words_get_sensible_classes() {
    for (word, allowed, must_map) in [
        (
            "credenza",
            &["buffet", "cabinet", "chest of drawers", "case"][..],
            false,
        ),
        (
            "ottoman",
            &["ottoman", "stool", "seat", "sofa", "cushion"][..],
            true,
        ),
        (
            "armoire",
            &["wardrobe", "cabinet", "chest of drawers"][..],
            true,
        ),
        (
            "hutch",
            &["cabinet", "buffet", "case", "bookcase", "shelf"][..],
            false,
        ),
    ] {
        let (class, score) = best_class(word);
        eprintln!("{word} -> {class} ({score:.3})");
        let mapped = score >= DEFAULT_THRESHOLD;
        assert!(
            mapped || !must_map,
            "{word} -> {class} ({score:.3}) is below the threshold {DEFAULT_THRESHOLD}"
        );
        assert!(
            !mapped || allowed.contains(&class.as_str()),
            "{word} -> {class} ({score:.3}), want one of {allowed:?}"
        );
    }
    for nonsense in ["blorftangle", "zxqvwk"] {
        let m = mapper().map(nonsense).unwrap();
        assert!(m.is_none(), "{nonsense} mapped to {m:?}");
    }
}

/// House-tour words that are not in the label table, with the ADE20K classes that are right
/// for them (empty: no class fits, the word must stay unmapped).
const OPEN_WORDS: &[(&str, &[&str])] = &[
    ("etagere", &["shelf", "bookcase"]),
    ("tallboy", &["chest of drawers", "wardrobe", "cabinet"]),
    ("highboy", &["chest of drawers", "wardrobe", "cabinet"]),
    ("chifforobe", &["wardrobe", "chest of drawers", "cabinet"]),
    ("divan", &["sofa", "bed"]),
    ("chesterfield", &["sofa", "armchair"]),
    ("rocker", &["chair", "armchair", "seat"]),
    ("deckchair", &["chair", "seat", "armchair", "bench"]),
    ("bassinet", &["cradle", "bed"]),
    ("trundle", &["bed", "cradle"]),
    ("torchiere", &["lamp", "light", "chandelier", "sconce"]),
    ("candelabra", &["chandelier", "lamp", "sconce", "light"]),
    ("uplighter", &["lamp", "light", "sconce"]),
    ("downlight", &["light", "lamp", "sconce"]),
    ("coverlet", &["blanket"]),
    ("eiderdown", &["blanket", "pillow", "cushion"]),
    ("bolster", &["pillow", "cushion"]),
    ("kilim", &["rug"]),
    ("hearthrug", &["rug"]),
    ("watercolour", &["painting"]),
    ("lithograph", &["painting", "poster"]),
    ("triptych", &["painting"]),
    ("imac", &["computer", "monitor"]),
    ("chromebook", &["computer"]),
    ("workbench", &["table", "bench", "desk"]),
    ("escritoire", &["desk", "chest of drawers", "cabinet"]),
    ("timepiece", &["clock"]),
    ("houseplant", &["plant"]),
    ("bonsai", &["plant", "tree"]),
    ("skylight", &["windowpane", "light"]),
    ("mantelpiece", &["fireplace", "shelf"]),
    ("banquette", &["seat", "bench", "sofa"]),
    ("labrador", &["animal"]),
    ("thermostat", &[]),
    ("broom", &[]),
    ("toaster", &[]),
    ("router", &[]),
    ("doorstop", &[]),
    ("spatula", &[]),
    ("charger", &[]),
    ("zorblet", &[]),
];

/// Share of `OPEN_WORDS` mapped right at `threshold`, from each word's best (class, score).
fn accuracy(best: &[(String, f32)], threshold: f32) -> f64 {
    let right = OPEN_WORDS
        .iter()
        .zip(best)
        .filter(|((_, allowed), (class, score))| {
            if *score < threshold {
                allowed.is_empty()
            } else {
                allowed.contains(&class.as_str())
            }
        })
        .count();
    right as f64 / OPEN_WORDS.len() as f64
}

#[test]
fn threshold_on_house_tour_words_the_table_lacks() {
    assert!(OPEN_WORDS.len() >= 40);
    let ex = KeywordExtractor::new(&LabelTable::builtin());
    let known: Vec<&str> = OPEN_WORDS
        .iter()
        .map(|(w, _)| *w)
        .filter(|w| {
            let k = ex.extract(w);
            !(k.len() == 1 && k[0].ade20k.is_empty())
        })
        .collect();
    assert!(
        known.is_empty(),
        "not one keyword the label table lacks: {known:?}"
    );
    let best: Vec<(String, f32)> = OPEN_WORDS.iter().map(|(w, _)| best_class(w)).collect();
    for ((w, allowed), (class, score)) in OPEN_WORDS.iter().zip(&best) {
        eprintln!("{w:>14} -> {class:<20} {score:.3}   want {allowed:?}");
    }
    let mut sweep = BTreeMap::new();
    for t in 30..=80 {
        let t = t as f32 / 100.0;
        sweep.insert((t * 100.0).round() as i32, accuracy(&best, t));
    }
    let line: Vec<String> = sweep
        .iter()
        .filter(|(t, _)| *t % 5 == 0)
        .map(|(t, a)| format!("{:.2}: {a:.3}", *t as f32 / 100.0))
        .collect();
    eprintln!("accuracy by threshold: {}", line.join(", "));
    let at_default = accuracy(&best, DEFAULT_THRESHOLD);
    eprintln!(
        "accuracy at the default threshold {DEFAULT_THRESHOLD}: {at_default:.3} ({} words)",
        OPEN_WORDS.len()
    );
    let best_accuracy = sweep.values().cloned().fold(0.0, f64::max);
    assert!(
        at_default >= best_accuracy - 0.03,
        "the default threshold gives {at_default:.3}, the best is {best_accuracy:.3}"
    );
    assert!(at_default >= 0.40, "accuracy {at_default:.3}");
    // Of the words mapped, most get a fitting class.
    let mapped: Vec<_> = OPEN_WORDS
        .iter()
        .zip(&best)
        .filter(|(_, (_, s))| *s >= DEFAULT_THRESHOLD)
        .collect();
    let right = mapped
        .iter()
        .filter(|((_, allowed), (class, _))| allowed.contains(&class.as_str()))
        .count();
    let precision = right as f64 / mapped.len().max(1) as f64;
    eprintln!(
        "{} of {} words mapped, {right} to a fitting class",
        mapped.len(),
        OPEN_WORDS.len()
    );
    assert!(precision >= 0.65, "mapping precision {precision:.3}");
}

#[test]
fn the_keywords_step_maps_unknown_words_unless_switched_off() {
    use tourlabel::keywords::{EmbeddingUse, MappedBy};
    use tourlabel::progress::Progress;
    use tourlabel::tour::{StepOutcome, Tour};
    model(); // fails with the setup command when the model is missing
    let fx = common::tour::video_fixture();
    let tmp = tempfile::tempdir().unwrap();
    let srt = tmp.path().join("tour.srt");
    std::fs::write(
        &srt,
        "1\n00:00:00,500 --> 00:00:03,000\nA coverlet on the bed and a torchiere by the zorblet\n",
    )
    .unwrap();
    let dir = tmp.path().join("t");
    let tour = Tour::create(&fx.images, &dir).unwrap();
    let p = Progress::new();
    tour.run_frames(&p).unwrap();
    tour.run_subtitles(Some(&srt), &p).unwrap();
    let (_, kw) = tour.run_keywords(&p).unwrap();
    assert_eq!(
        kw.embedding,
        EmbeddingUse::Used {
            threshold: DEFAULT_THRESHOLD
        }
    );
    let find = |kw: &tourlabel::keywords::KeywordsFile, text: &str| {
        kw.vocabulary
            .keywords
            .iter()
            .map(|e| e.keyword.clone())
            .find(|k| k.text == text)
            .unwrap_or_else(|| panic!("no keyword {text}: {kw:?}"))
    };
    let coverlet = find(&kw, "coverlet");
    assert_eq!(coverlet.mapped_by, Some(MappedBy::Embedding));
    assert_eq!(
        coverlet.label.as_ref().map(|l| l.name.as_str()),
        Some("cloth")
    );
    let e = coverlet.embedding.as_ref().unwrap();
    assert_eq!(e.class.name, "blanket");
    assert!(e.score >= DEFAULT_THRESHOLD);
    assert_eq!(
        find(&kw, "torchiere").label.map(|l| l.name),
        Some("lamp".to_string())
    );
    assert_eq!(find(&kw, "bed").mapped_by, Some(MappedBy::Table));
    let zorblet = find(&kw, "zorblet");
    assert!(zorblet.label.is_none() && zorblet.embedding.is_none());
    assert_eq!(kw.vocabulary.unmapped, ["zorblet"]);
    assert_eq!(
        tour.load_keywords().unwrap(),
        kw,
        "keywords.json round trip"
    );

    // `[settings.keywords] embedding = false` switches it off (and re-runs the step).
    let mut off = Tour::open(&dir).unwrap();
    off.config.settings.keywords.embedding = false;
    off.save().unwrap();
    let off = Tour::open(&dir).unwrap();
    let (outcome, kw) = off.run_keywords(&p).unwrap();
    assert_eq!(outcome, StepOutcome::Ran);
    assert_eq!(kw.embedding, EmbeddingUse::Disabled);
    assert!(find(&kw, "coverlet").label.is_none());
    let toml = std::fs::read_to_string(dir.join("tour.toml")).unwrap();
    assert!(
        toml.contains("[settings.keywords]") && toml.contains("embedding = false"),
        "{toml}"
    );
}
