//! Keyword extraction on house-tour sentences written for this test: the final labels each
//! sentence must give, unmapped keywords that must be found, and words that must not become
//! keywords (verbs, adjectives, rooms).

#![allow(clippy::unwrap_used)]

use tourlabel::keywords::{singular, FoundBy, KeywordExtractor};
use tourlabel::labels::LabelTable;

struct Case {
    text: &'static str,
    /// Final label names, exactly (sorted, distinct).
    labels: &'static [&'static str],
    /// Keyword texts without a final label that must be present.
    unmapped: &'static [&'static str],
    /// Words that must not appear in any keyword text.
    not: &'static [&'static str],
}

const fn case(
    text: &'static str,
    labels: &'static [&'static str],
    unmapped: &'static [&'static str],
    not: &'static [&'static str],
) -> Case {
    Case {
        text,
        labels,
        unmapped,
        not,
    }
}

const CASES: &[Case] = &[
    case(
        "Here's the master bedroom with a queen bed and two bedside lamps",
        &["bed", "lamp"],
        &[],
        &["master", "bedroom", "here"],
    ),
    case(
        "The TV is mounted above the fireplace",
        &["screen"],
        &["fireplace"],
        &["mounted"],
    ),
    case(
        "We put a rug under the dining table",
        &["rug", "table"],
        &[],
        &["put"],
    ),
    case(
        "This is the living room, with a big comfy sofa and a coffee table",
        &["chair", "table"],
        &[],
        &["living", "room", "big", "comfy"],
    ),
    case("The kid's rug is from IKEA", &["rug"], &[], &[]),
    case(
        "On the left there's a chest of drawers and a mirror",
        &["cabinet"],
        &["mirror"],
        &["left"],
    ),
    case(
        "My desk sits right by the window, with a monitor and a desk lamp",
        &["lamp", "screen", "table"],
        &["window"],
        &["sits"],
    ),
    case(
        "These bookshelves hold all of our books",
        &["shelf"],
        &["book"],
        &["hold"],
    ),
    case(
        "The armchairs in the corner are perfect for reading",
        &["chair"],
        &[],
        &["corner", "reading", "perfect"],
    ),
    case(
        "A pendant light hangs over the kitchen island",
        &["lamp", "table"],
        &[],
        &["hangs"],
    ),
    case(
        "There's a big clock on the wall above the couch",
        &["chair", "clock"],
        &["wall"],
        &[],
    ),
    case(
        "We hung some paintings and a poster in the hallway",
        &["painting"],
        &[],
        &["hung", "hallway"],
    ),
    case(
        "The wardrobe has plenty of space for clothes",
        &["cabinet", "cloth"],
        &[],
        &["space", "plenty"],
    ),
    case(
        "I love these throw pillows on the bed",
        &["bed", "cloth"],
        &[],
        &["love"],
    ),
    case(
        "The bathroom has fresh towels and a bathtub",
        &["cloth"],
        &["bathtub"],
        &["fresh", "bathroom"],
    ),
    case(
        "Next to the sofa is a floor lamp",
        &["chair", "lamp"],
        &[],
        &[],
    ),
    case(
        "The chandelier in the dining room is vintage",
        &["lamp"],
        &[],
        &["vintage", "dining", "room"],
    ),
    case(
        "There are four chairs around the table",
        &["chair", "table"],
        &[],
        &["four"],
    ),
    case(
        "The nightstand has a little alarm clock on it",
        &["cabinet", "clock"],
        &[],
        &["little"],
    ),
    case(
        "Our cat loves to sleep on the ottoman",
        &["chair"],
        &[],
        &["cat", "sleep", "loves"],
    ),
    case(
        "The shelves above the desk are full of plants",
        &["shelf", "table"],
        &["plant"],
        &["full"],
    ),
    case(
        "We mounted a flat-screen TV on the wall",
        &["screen"],
        &["wall"],
        &["mounted"],
    ),
    case(
        "A soft blanket is folded on the armchair",
        &["chair", "cloth"],
        &[],
        &["soft", "folded"],
    ),
    case(
        "The cushions on the couch are new",
        &["chair", "cloth"],
        &[],
        &["new"],
    ),
    case(
        "This cabinet holds all the dishes",
        &["cabinet"],
        &["dish"],
        &["holds"],
    ),
    case(
        "Here you can see the bunk beds in the kids' room",
        &["bed"],
        &[],
        &["kid", "room", "see", "can"],
    ),
    case(
        "We framed a poster of our favourite band",
        &["painting"],
        &[],
        &["framed", "favourite"],
    ),
    case(
        "There's a desk, a swivel chair and a computer by the window",
        &["chair", "screen", "table"],
        &["window"],
        &[],
    ),
    case(
        "The carpet in the bedroom is really soft",
        &["rug"],
        &[],
        &["bedroom", "soft", "really"],
    ),
    case(
        "Above the bed hangs a large painting",
        &["bed", "painting"],
        &[],
        &["hangs", "large"],
    ),
    case(
        "The kitchen has a breakfast bar with three stools",
        &["chair"],
        &["breakfast bar"],
        &["three", "kitchen has"],
    ),
    case(
        "Let me show you the closet, it's a walk-in",
        &["cabinet"],
        &[],
        &["show", "walk-in", "let"],
    ),
    case(
        "The sconces on either side of the mirror are brass",
        &["lamp"],
        &["mirror"],
        &["brass", "side"],
    ),
    case(
        "I keep my laptop on the coffee table",
        &["screen", "table"],
        &[],
        &["keep"],
    ),
    case(
        "The curtains match the cushions on the bench",
        &["chair", "cloth"],
        &["curtain"],
        &["match"],
    ),
    case("Our dresser is an antique", &["cabinet"], &[], &["antique"]),
    case(
        "We're standing in the entryway next to the coat rack",
        &[],
        &["coat rack"],
        &["standing", "entryway", "we're"],
    ),
    case(
        "The monitors on my desk are both 27 inch",
        &["screen", "table"],
        &[],
        &["inch", "both"],
    ),
    case(
        "There is a lamp on the side table and a vase of flowers",
        &["lamp", "table"],
        &["vase", "flower"],
        &[],
    ),
    case(
        "The bed has a wooden headboard and lots of pillows",
        &["bed", "cloth"],
        &[],
        &["wooden", "lots"],
    ),
    case(
        "You can stand here and see the whole room",
        &[],
        &[],
        &["stand", "room", "whole"],
    ),
    case(
        "We light candles in the evening",
        &[],
        &["candle"],
        &["light", "evening"],
    ),
    case(
        "The rugs in the hall are all handmade",
        &["rug"],
        &[],
        &["hall", "handmade"],
    ),
    case(
        "A wall clock and some framed photos hang by the stairs",
        &["clock", "painting"],
        &["stair"],
        &["framed", "hang"],
    ),
    case(
        "There's a TV screen in the guest bedroom too",
        &["screen"],
        &[],
        &["guest bedroom", "too"],
    ),
    case(
        "The children's beds have matching duvets",
        &["bed", "cloth"],
        &[],
        &["matching"],
    ),
    case(
        "In the study there's a bookcase, a desk and an old swivel chair",
        &["chair", "shelf", "table"],
        &[],
        &["study", "old"],
    ),
    case(
        "The benches on the patio fit six people",
        &["chair"],
        &[],
        &["patio", "fit", "six"],
    ),
    case(
        "Check out this credenza with two lamps on top",
        &["cabinet", "lamp"],
        &[],
        &["check", "top"],
    ),
];

fn extractor() -> KeywordExtractor {
    KeywordExtractor::new(&LabelTable::builtin())
}

#[test]
fn house_tour_sentences_give_expected_labels() {
    assert!(CASES.len() >= 40, "only {} sentences", CASES.len());
    let ex = extractor();
    let mut failures = Vec::new();
    for c in CASES {
        let kws = ex.extract(c.text);
        let mut labels: Vec<&str> = kws
            .iter()
            .filter_map(|k| k.label.as_ref().map(|l| l.name.as_str()))
            .collect();
        labels.sort_unstable();
        labels.dedup();
        let texts: Vec<String> = kws
            .iter()
            .map(|k| format!("{}{}", k.text, if k.label.is_none() { "?" } else { "" }))
            .collect();
        if std::env::var_os("SHOW_KEYWORDS").is_some() {
            eprintln!("{:?} -> {texts:?}", c.text);
        }
        if labels != c.labels {
            failures.push(format!(
                "{:?}: labels {labels:?}, want {:?} (keywords {texts:?})",
                c.text, c.labels
            ));
        }
        for u in c.unmapped {
            if !kws.iter().any(|k| k.label.is_none() && k.text == *u) {
                failures.push(format!(
                    "{:?}: no unmapped keyword {u:?} (keywords {texts:?})",
                    c.text
                ));
            }
        }
        for n in c.not {
            if kws
                .iter()
                .any(|k| k.text.split(' ').any(|w| w == *n) || k.text == *n)
            {
                failures.push(format!(
                    "{:?}: {n:?} must not be a keyword (keywords {texts:?})",
                    c.text
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn compounds_plurals_and_possessives() {
    let ex = extractor();
    let k = ex.extract("two bedside lamps");
    assert_eq!(k.len(), 1);
    assert_eq!(k[0].text, "bedside lamp");
    assert_eq!(k[0].said, "bedside lamps");
    assert_eq!(k[0].label.as_ref().map(|l| l.id), Some(6));
    assert_eq!(
        k[0].ade20k.first().map(|a| (a.index, a.name.as_str())),
        Some((37, "lamp"))
    );
    assert_eq!(k[0].found_by, FoundBy::LabelTable);

    let k = ex.extract("a Chest of Drawers");
    assert_eq!(k.len(), 1);
    assert_eq!(k[0].ade20k[0].name, "chest of drawers");
    assert_eq!(
        k[0].label.as_ref().map(|l| l.name.as_str()),
        Some("cabinet")
    );

    let k = ex.extract("the sofa cushions");
    assert_eq!(k.len(), 1, "{k:?}");
    assert_eq!(k[0].label.as_ref().map(|l| l.name.as_str()), Some("cloth"));

    let k = ex.extract("the kid’s rug");
    assert_eq!(
        k.iter()
            .filter_map(|k| k.label.as_ref())
            .map(|l| l.name.as_str())
            .collect::<Vec<_>>(),
        ["rug"]
    );

    let k = ex.extract("tv screen");
    assert_eq!(k[0].ade20k[0].name, "television receiver");

    for (p, s) in [
        ("bedrooms", "bedroom"),
        ("shelves", "shelf"),
        ("benches", "bench"),
        ("lamps", "lamp"),
    ] {
        assert_eq!(singular(p), s);
    }
}

#[test]
fn unknown_nouns_are_guessed_and_adjectives_are_not() {
    let ex = extractor();
    let k = ex.extract("a gorgeous spacious kitchen with a huge aga");
    let texts: Vec<&str> = k.iter().map(|k| k.text.as_str()).collect();
    assert_eq!(texts, ["aga"]);
    assert_eq!(k[0].found_by, FoundBy::Guess);
    assert!(k[0].label.is_none() && k[0].ade20k.is_empty());
}

#[test]
fn the_tours_own_synonyms_are_used() {
    let text = tourlabel::labels::BUILTIN_TOML
        .replace("[keywords]\n", "[keywords]\n\"aga\" = [\"stove\"]\n");
    let table = LabelTable::parse(&text, std::path::Path::new("tour/labels.toml")).unwrap();
    let ex = KeywordExtractor::new(&table);
    let k = ex.extract("a huge aga");
    assert_eq!(k[0].ade20k[0].name, "stove");
    assert!(k[0].label.is_none());
}
