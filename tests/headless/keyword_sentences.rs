//! Keywords that read a sentence: a verb after a noun ("the dining table seats eight", "a
//! floor lamp stands in the corner", "posters cover the wall") is not part of the noun. House-
//! tour narration written for this test, each with the final labels and the keyword texts it
//! must give; precision and recall over the whole table must stay >= 0.98.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;

use tourlabel::keywords::KeywordExtractor;
use tourlabel::labels::LabelTable;

/// (sentence, final labels, keyword texts)
type Sentence = (
    &'static str,
    &'static [&'static str],
    &'static [&'static str],
);

const SENTENCES: &[Sentence] = &[
    (
        "The dining table seats eight",
        &["table"],
        &["dining table"],
    ),
    (
        "A floor lamp stands in the corner",
        &["lamp"],
        &["floor lamp"],
    ),
    ("Posters cover the wall", &["painting"], &["poster", "wall"]),
    ("The lamp lights up the room", &["lamp"], &["lamp"]),
    (
        "A rug runs under the table",
        &["rug", "table"],
        &["rug", "table"],
    ),
    ("Shelves line the walls", &["shelf"], &["shelf", "wall"]),
    (
        "The TV sits above the fireplace",
        &["screen"],
        &["tv", "fireplace"],
    ),
    (
        "The chair backs onto the window",
        &["chair"],
        &["chair", "window"],
    ),
    (
        "The sofa faces the TV",
        &["chair", "screen"],
        &["sofa", "tv"],
    ),
    ("The bed sleeps two comfortably", &["bed"], &["bed"]),
    ("A mirror hangs over the sink", &[], &["mirror", "sink"]),
    ("The curtains frame the window", &[], &["curtain", "window"]),
    (
        "Two armchairs face the fireplace",
        &["chair"],
        &["armchair", "fireplace"],
    ),
    (
        "The desk lamp sits on the desk",
        &["lamp", "table"],
        &["desk lamp", "desk"],
    ),
    (
        "Cushions cover the sofa",
        &["chair", "cloth"],
        &["cushion", "sofa"],
    ),
    (
        "A blanket covers the bed",
        &["bed", "cloth"],
        &["blanket", "bed"],
    ),
    (
        "The bookcase holds our books",
        &["shelf"],
        &["bookcase", "book"],
    ),
    (
        "The clock stands on the mantel",
        &["clock"],
        &["clock", "mantel"],
    ),
    ("Paintings line the hallway", &["painting"], &["painting"]),
    (
        "The pendant lights over the island are new",
        &["lamp", "table"],
        &["pendant light", "island"],
    ),
    (
        "The wall lights on either side of the bed are brass",
        &["bed", "lamp"],
        &["wall light", "bed"],
    ),
    (
        "The coffee table stands on a rug",
        &["rug", "table"],
        &["coffee table", "rug"],
    ),
    (
        "The monitor stands on my desk",
        &["screen", "table"],
        &["monitor", "desk"],
    ),
    (
        "The TV stand holds the speakers",
        &["cabinet"],
        &["tv stand", "speaker"],
    ),
    (
        "The bed frame rests against the wall",
        &["bed"],
        &["bed frame", "wall"],
    ),
    (
        "A painting hangs above the sofa",
        &["chair", "painting"],
        &["painting", "sofa"],
    ),
    (
        "The chest of drawers sits by the door",
        &["cabinet"],
        &["chest of drawer", "door"],
    ),
    (
        "The wardrobe takes up the whole wall",
        &["cabinet"],
        &["wardrobe", "wall"],
    ),
    (
        "The ottoman doubles as a coffee table",
        &["chair", "table"],
        &["ottoman", "coffee table"],
    ),
    (
        "The nightstand holds a lamp and an alarm clock",
        &["cabinet", "clock", "lamp"],
        &["nightstand", "lamp", "alarm clock"],
    ),
    ("The rug ties the room together", &["rug"], &["rug"]),
    (
        "The sofa seats five people",
        &["chair"],
        &["sofa", "person"],
    ),
    (
        "The cushions match the curtains",
        &["cloth"],
        &["cushion", "curtain"],
    ),
    (
        "The screen folds away into the wall",
        &["screen"],
        &["screen", "wall"],
    ),
    ("Our desk faces the window", &["table"], &["desk", "window"]),
    (
        "The floor lamp lights the reading corner",
        &["lamp"],
        &["floor lamp"],
    ),
    ("A runner runs down the hallway", &["rug"], &["runner"]),
    (
        "Towels hang by the bathtub",
        &["cloth"],
        &["towel", "bathtub"],
    ),
    (
        "The chandelier hangs over the dining table",
        &["lamp", "table"],
        &["chandelier", "dining table"],
    ),
    (
        "Pillows line the headboard",
        &["bed", "cloth"],
        &["pillow", "headboard"],
    ),
    (
        "The bench sits at the foot of the bed",
        &["bed", "chair"],
        &["bench", "bed"],
    ),
    (
        "The stools tuck under the kitchen island",
        &["chair", "table"],
        &["stool", "kitchen island"],
    ),
    (
        "Framed photos cover the staircase wall",
        &["painting"],
        &["photo", "staircase wall"],
    ),
    (
        "The computer sits on the desk in the office",
        &["screen", "table"],
        &["computer", "desk"],
    ),
    (
        "The sconce lights the stairs",
        &["lamp"],
        &["sconce", "stair"],
    ),
    ("The bed faces the window", &["bed"], &["bed", "window"]),
    (
        "A clock sits on the shelf above the desk",
        &["clock", "shelf", "table"],
        &["clock", "shelf", "desk"],
    ),
    (
        "The throw pillows on the couch are velvet",
        &["chair", "cloth"],
        &["throw pillow", "couch"],
    ),
    (
        "The dresser stands against the wall",
        &["cabinet"],
        &["dresser", "wall"],
    ),
    (
        "The poster above the desk covers a crack",
        &["painting", "table"],
        &["poster", "desk", "crack"],
    ),
    (
        "The kitchen table seats six",
        &["table"],
        &["kitchen table"],
    ),
    (
        "The lamps light the living room nicely",
        &["lamp"],
        &["lamp"],
    ),
    (
        "A big rug covers most of the floor",
        &["rug"],
        &["rug", "floor"],
    ),
    ("The blinds cover the windows", &[], &["blind", "window"]),
    (
        "The pillows stack up on the bed",
        &["bed", "cloth"],
        &["pillow", "bed"],
    ),
    (
        "The cabinet houses the TV",
        &["cabinet", "screen"],
        &["cabinet", "tv"],
    ),
    (
        "The armchair by the window is my favourite spot",
        &["chair"],
        &["armchair", "window"],
    ),
    (
        "The mattress sits on a low platform",
        &["bed"],
        &["mattress", "platform"],
    ),
    (
        "The desk chair rolls over the rug",
        &["chair", "rug"],
        &["desk chair", "rug"],
    ),
    (
        "The shelf above the bed holds plants",
        &["bed", "shelf"],
        &["shelf", "bed", "plant"],
    ),
    (
        "The table lamp sits beside the bed",
        &["bed", "lamp"],
        &["table lamp", "bed"],
    ),
    (
        "The sofa backs onto the kitchen island",
        &["chair", "table"],
        &["sofa", "kitchen island"],
    ),
    (
        "Curtains run along the whole wall",
        &[],
        &["curtain", "wall"],
    ),
    (
        "The desk tucks into the alcove",
        &["table"],
        &["desk", "alcove"],
    ),
    ("The bunk beds sleep four kids", &["bed"], &["bed"]),
    (
        "A wall clock hangs in the kitchen",
        &["clock"],
        &["wall clock"],
    ),
    ("The TV mounts on the wall", &["screen"], &["tv", "wall"]),
    (
        "The pool table takes up the basement",
        &["table"],
        &["pool table"],
    ),
    (
        "The bedspread matches the pillows",
        &["cloth"],
        &["bedspread", "pillow"],
    ),
    (
        "The kids' toys fill the bookshelf",
        &["shelf"],
        &["toy", "bookshelf"],
    ),
    (
        "Bar stools line the counter",
        &["chair"],
        &["bar stool", "counter"],
    ),
    // The noun reading stays where no verb follows.
    ("The duvet cover is linen", &["cloth"], &["duvet cover"]),
    ("The seat cushions are new", &["cloth"], &["seat cushion"]),
];

/// Precision and recall of `got` against `want` over all sentences (micro-averaged).
fn precision_recall(pairs: &[(BTreeSet<String>, BTreeSet<String>)]) -> (f64, f64) {
    let (mut tp, mut predicted, mut expected) = (0usize, 0usize, 0usize);
    for (got, want) in pairs {
        tp += got.intersection(want).count();
        predicted += got.len();
        expected += want.len();
    }
    let p = if predicted == 0 {
        1.0
    } else {
        tp as f64 / predicted as f64
    };
    let r = if expected == 0 {
        1.0
    } else {
        tp as f64 / expected as f64
    };
    (p, r)
}

#[test]
fn verbs_after_nouns_precision_and_recall() {
    assert!(SENTENCES.len() >= 60, "only {} sentences", SENTENCES.len());
    let ex = KeywordExtractor::new(&LabelTable::builtin());
    let mut label_pairs = Vec::new();
    let mut text_pairs = Vec::new();
    let mut wrong = Vec::new();
    for (text, labels, keywords) in SENTENCES {
        let kws = ex.extract(text);
        let got_labels: BTreeSet<String> = kws
            .iter()
            .filter_map(|k| k.label.as_ref().map(|l| l.name.clone()))
            .collect();
        let got_texts: BTreeSet<String> = kws.iter().map(|k| k.text.clone()).collect();
        let want_labels: BTreeSet<String> = labels.iter().map(|s| s.to_string()).collect();
        let want_texts: BTreeSet<String> = keywords.iter().map(|s| s.to_string()).collect();
        if got_labels != want_labels || got_texts != want_texts {
            wrong.push(format!(
                "{text:?}: labels {got_labels:?} (want {want_labels:?}), keywords {got_texts:?} (want {want_texts:?})"
            ));
        }
        label_pairs.push((got_labels, want_labels));
        text_pairs.push((got_texts, want_texts));
    }
    let (lp, lr) = precision_recall(&label_pairs);
    let (kp, kr) = precision_recall(&text_pairs);
    eprintln!(
        "{} sentences: labels precision {lp:.3} recall {lr:.3}; keyword texts precision {kp:.3} recall {kr:.3}\n{}",
        SENTENCES.len(),
        wrong.join("\n")
    );
    assert!(
        lp >= 0.98 && lr >= 0.98,
        "labels precision {lp:.3}, recall {lr:.3} (need >= 0.98):\n{}",
        wrong.join("\n")
    );
    assert!(
        kp >= 0.95 && kr >= 0.95,
        "keyword texts precision {kp:.3}, recall {kr:.3} (need >= 0.95):\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_three_sentences_of_the_issue() {
    let ex = KeywordExtractor::new(&LabelTable::builtin());
    let texts = |s: &str| -> Vec<String> { ex.extract(s).into_iter().map(|k| k.text).collect() };
    assert_eq!(texts("The dining table seats eight"), ["dining table"]);
    assert_eq!(texts("a floor lamp stands in the corner"), ["floor lamp"]);
    let k = ex.extract("posters cover the wall");
    assert!(
        k.iter()
            .all(|k| k.label.as_ref().is_none_or(|l| l.name != "cloth")),
        "{k:?}"
    );
    assert_eq!(
        k[0].label.as_ref().map(|l| l.name.as_str()),
        Some("painting")
    );
}
