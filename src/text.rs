//! Plain English word forms that more than one layer needs (`io::label_meaning` reads class
//! names, `keywords` finds nouns): the singular of a noun. Below `io` and `keywords`, importing
//! nothing of the crate; `keywords` re-exports [`singular`], its one public path.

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
pub(crate) const NOT_PLURAL: &[&str] = &[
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
