//! The label table: the final labels (ids, names, colours), the 150 ADE20K classes with their
//! names and synonyms and their mapping onto final labels, NYU40 -> final, and keyword synonyms.
//! Loaded from `assets/labels.toml` (built in) or a user-edited copy. One label may be marked
//! `background` (known to be none of the object labels): paintable, never predicted, never scored.
//! Also the record of a ground-truth change ([`Change`]), shared by the undo history, live IoU
//! and the autosave journal, so the journal (io) need not import the labelling code (annotate).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

mod scheme;
pub use scheme::{ColourScheme, COLOUR_BLIND_SAFE, COLOUR_BLIND_SAFE_BACKGROUND, UNLABELLED_GREY};

/// A final label id (0 = unlabeled, 1..=11 the paper's labels in Table 1 order, 12 background).
pub type LabelId = u32;

/// The id written for "no label".
pub const UNLABELED: LabelId = 0;

/// The id of the background label in the built-in table (a point known to be none of the 11
/// object labels: wall, floor, curtain...). Use [`LabelTable::background`] for loaded tables.
pub const BACKGROUND: LabelId = 12;

/// The built-in table text (assets/labels.toml).
pub const BUILTIN_TOML: &str = include_str!("../assets/labels.toml");

/// Errors while loading or checking a label table.
#[derive(Debug, thiserror::Error)]
pub enum LabelTableError {
    #[error("cannot read label table {path}: {source}")]
    /// The table file could not be read.
    Read {
        /// The table file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    #[error("label table {path}: {source}")]
    /// The table file is not valid TOML for a label table.
    Parse {
        /// The table file.
        path: PathBuf,
        /// The TOML error.
        source: Box<toml::de::Error>,
    },
    #[error("label table {path}: {reason}")]
    /// The table parses but breaks a rule (duplicate id, unknown final label, ...).
    Invalid {
        /// The table file.
        path: PathBuf,
        /// The rule broken.
        reason: String,
    },
}

/// One final label.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, serde::Serialize)]
pub struct FinalLabel {
    /// The id written in label files (1..; 0 is unlabeled).
    pub id: LabelId,
    /// The name shown and matched against keywords.
    pub name: String,
    /// The sRGB colour of the label in views and label maps.
    pub color: [u8; 3],
    /// The background label (at most one per table): painted or mapped on points known to be
    /// none of the object labels. Never predicted by a segmenter and never a class in mIoU.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub background: bool,
}

/// One ADE20K class (index 1..=150 in objectInfo150 order).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, serde::Serialize)]
pub struct AdeClass {
    /// The class index, 1..=150.
    pub index: u32,
    /// WordNet names; the first is the class name.
    pub names: Vec<String>,
    /// Name of the final label this class maps to, if any.
    #[serde(default, rename = "final")]
    pub final_label: Option<String>,
}

impl AdeClass {
    /// The class name (its first WordNet name).
    pub fn name(&self) -> &str {
        self.names.first().map(String::as_str).unwrap_or("")
    }
}

#[derive(Debug, Deserialize, serde::Serialize)]
struct AdeSection {
    classes: Vec<AdeClass>,
}

#[derive(Debug, Deserialize, serde::Serialize)]
struct RawTable {
    label: Vec<FinalLabel>,
    ade20k: AdeSection,
    #[serde(default)]
    nyu40: BTreeMap<String, String>,
    #[serde(default)]
    keywords: BTreeMap<String, Vec<String>>,
}

/// The loaded, checked label table.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelTable {
    labels: Vec<FinalLabel>,
    /// Id of the label marked `background`, if any.
    background: Option<LabelId>,
    ade20k: Vec<AdeClass>,
    /// ADE20K index -> final label id (0 when unmapped); index 0 ("other") -> 0.
    ade_to_final: Vec<LabelId>,
    nyu40_to_final: BTreeMap<u32, LabelId>,
    keywords: BTreeMap<String, Vec<String>>,
}

impl LabelTable {
    /// The table shipped in assets/labels.toml.
    pub fn builtin() -> Self {
        // The built-in table is checked by a unit test, so this cannot fail at run time.
        #[allow(clippy::expect_used)]
        Self::parse(BUILTIN_TOML, Path::new("assets/labels.toml"))
            .expect("built-in label table is valid")
    }

    /// Load a user-edited table.
    pub fn load(path: &Path) -> Result<Self, LabelTableError> {
        let text = std::fs::read_to_string(path).map_err(|source| LabelTableError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parse and check table text; `path` is only used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, LabelTableError> {
        let raw: RawTable = toml::from_str(text).map_err(|e| LabelTableError::Parse {
            path: path.to_path_buf(),
            source: Box::new(e),
        })?;
        let invalid = |reason: String| LabelTableError::Invalid {
            path: path.to_path_buf(),
            reason,
        };
        let mut labels = raw.label;
        labels.sort_by_key(|l| l.id);
        if labels.first().map(|l| l.id) != Some(UNLABELED) {
            return Err(invalid(
                "there must be a label with id 0 (unlabeled)".into(),
            ));
        }
        for w in labels.windows(2) {
            if w[0].id == w[1].id {
                return Err(invalid(format!("label id {} is used twice", w[0].id)));
            }
            if w[0].name == w[1].name {
                return Err(invalid(format!("label name {:?} is used twice", w[0].name)));
            }
        }
        let marked: Vec<&FinalLabel> = labels.iter().filter(|l| l.background).collect();
        if let [first, second, ..] = marked[..] {
            return Err(invalid(format!(
                "labels {:?} and {:?} are both marked background; at most one may be",
                first.name, second.name
            )));
        }
        let background = marked.first().map(|l| l.id);
        if background == Some(UNLABELED) {
            return Err(invalid(
                "label 0 (unlabeled) cannot be the background label".into(),
            ));
        }
        let by_name = |name: &str| labels.iter().find(|l| l.name == name).map(|l| l.id);
        let mut ade20k = raw.ade20k.classes;
        ade20k.sort_by_key(|c| c.index);
        let max_index = ade20k.last().map(|c| c.index).unwrap_or(0) as usize;
        let mut ade_to_final = vec![UNLABELED; max_index + 1];
        for c in &ade20k {
            if c.names.is_empty() {
                return Err(invalid(format!("ADE20K class {} has no name", c.index)));
            }
            if let Some(f) = &c.final_label {
                let id = by_name(f).ok_or_else(|| {
                    invalid(format!(
                        "ADE20K class {} ({}) maps to unknown label {f:?}",
                        c.index,
                        c.name()
                    ))
                })?;
                if Some(id) == background {
                    return Err(invalid(format!(
                        "ADE20K class {} ({}) maps to the background label {f:?}: segmenters \
                         never predict background, leave the class unmapped",
                        c.index,
                        c.name()
                    )));
                }
                ade_to_final[c.index as usize] = id;
            }
        }
        let mut nyu40_to_final = BTreeMap::new();
        for (k, v) in &raw.nyu40 {
            let class: u32 = k
                .parse()
                .map_err(|_| invalid(format!("nyu40 key {k:?} is not a class id")))?;
            let id = by_name(v)
                .ok_or_else(|| invalid(format!("nyu40 class {k} maps to unknown label {v:?}")))?;
            nyu40_to_final.insert(class, id);
        }
        for (word, classes) in &raw.keywords {
            for c in classes {
                if !ade20k.iter().any(|a| a.name() == c) {
                    return Err(invalid(format!(
                        "keyword {word:?} names unknown ADE20K class {c:?}"
                    )));
                }
            }
        }
        Ok(LabelTable {
            labels,
            background,
            ade20k,
            ade_to_final,
            nyu40_to_final,
            keywords: raw.keywords,
        })
    }

    /// Final labels sorted by id, unlabeled first.
    pub fn labels(&self) -> &[FinalLabel] {
        &self.labels
    }

    /// Id of the background label, `None` when the table has none.
    pub fn background(&self) -> Option<LabelId> {
        self.background
    }

    /// Whether `id` is an object label scored in mIoU: in the table, not unlabeled (0), not
    /// the background label.
    pub fn is_scored(&self, id: LabelId) -> bool {
        id != UNLABELED && Some(id) != self.background && self.label(id).is_some()
    }

    /// The object labels (scored in mIoU, predicted by segmenters), by id: the 11 of the paper
    /// in the built-in table.
    pub fn scored_labels(&self) -> impl Iterator<Item = &FinalLabel> + '_ {
        self.labels.iter().filter(|l| self.is_scored(l.id))
    }

    /// Labels a user can paint, by id: the object labels, then background (unlabeled is erasing).
    pub fn paintable_labels(&self) -> impl Iterator<Item = &FinalLabel> + '_ {
        self.scored_labels()
            .chain(self.background.and_then(|b| self.label(b)))
    }

    /// The final label of `id`, if the table has it.
    pub fn label(&self, id: LabelId) -> Option<&FinalLabel> {
        self.labels.iter().find(|l| l.id == id)
    }

    /// The label a class or keyword name means for a *prediction* (case-insensitive): unlabeled
    /// or an object label. The background label is not found by name: every caller maps a
    /// segmenter's class name ("background" is class 0 of many models) or a keyword to a predicted
    /// label, and background is never predicted. Look it up with [`LabelTable::background`].
    pub fn label_by_name(&self, name: &str) -> Option<&FinalLabel> {
        self.labels
            .iter()
            .filter(|l| !l.background)
            .find(|l| l.name.eq_ignore_ascii_case(name))
    }

    /// Name of a label id, or "label N" for ids not in the table.
    pub fn name(&self, id: LabelId) -> String {
        self.label(id)
            .map(|l| l.name.clone())
            .unwrap_or_else(|| format!("label {id}"))
    }

    /// Colour of a label id; ids not in the table are drawn black like unlabeled.
    pub fn color(&self, id: LabelId) -> [u8; 3] {
        self.label(id).map(|l| l.color).unwrap_or([0, 0, 0])
    }

    /// Largest label id in the table.
    pub fn max_id(&self) -> LabelId {
        self.labels.last().map(|l| l.id).unwrap_or(0)
    }

    /// ADE20K classes in index order.
    pub fn ade20k(&self) -> &[AdeClass] {
        &self.ade20k
    }

    /// The ADE20K class of `index` (1..=150), if the table has it.
    pub fn ade_class(&self, index: u32) -> Option<&AdeClass> {
        self.ade20k.iter().find(|c| c.index == index)
    }

    /// ADE20K class by any of its names (case-insensitive); the class whose *first* name matches
    /// wins over one that only lists it as a synonym ("screen" is class 131, not "screen door").
    pub fn ade_class_by_name(&self, name: &str) -> Option<&AdeClass> {
        let name = name.trim();
        self.ade20k
            .iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
            .or_else(|| {
                self.ade20k
                    .iter()
                    .find(|c| c.names.iter().any(|n| n.eq_ignore_ascii_case(name)))
            })
    }

    /// Final label of an ADE20K class index (0 = "other" and unmapped classes -> unlabeled).
    /// Never the background label: segmenters do not predict background.
    pub fn ade_to_final(&self, index: u32) -> LabelId {
        self.ade_to_final
            .get(index as usize)
            .copied()
            .filter(|&id| Some(id) != self.background)
            .unwrap_or(UNLABELED)
    }

    /// Final label of an NYU40 class id (unlisted -> unlabeled, i.e. unannotated; known
    /// non-object classes -> background).
    pub fn nyu40_to_final(&self, class: u32) -> LabelId {
        self.nyu40_to_final
            .get(&class)
            .copied()
            .unwrap_or(UNLABELED)
    }

    /// Extra keyword -> ADE20K class names (house-tour words that are not ADE20K names).
    pub fn keyword_synonyms(&self) -> &BTreeMap<String, Vec<String>> {
        &self.keywords
    }

    /// Map ADE20K class `index` onto final label `label` (`None` or unlabeled: unmapped).
    pub fn set_ade_final(
        &mut self,
        index: u32,
        label: Option<LabelId>,
    ) -> Result<(), LabelTableError> {
        let invalid = |reason: String| LabelTableError::Invalid {
            path: PathBuf::from("(edited table)"),
            reason,
        };
        if label.is_some() && label == self.background {
            return Err(invalid(
                "segmenters never predict background: leave the ADE20K class unmapped".into(),
            ));
        }
        let name = match label.filter(|&l| l != UNLABELED) {
            Some(id) => Some(
                self.label(id)
                    .map(|l| l.name.clone())
                    .ok_or_else(|| invalid(format!("no final label with id {id}")))?,
            ),
            None => None,
        };
        let class = self
            .ade20k
            .iter_mut()
            .find(|c| c.index == index)
            .ok_or_else(|| invalid(format!("no ADE20K class {index}")))?;
        class.final_label = name;
        if let Some(slot) = self.ade_to_final.get_mut(index as usize) {
            *slot = label.unwrap_or(UNLABELED);
        }
        Ok(())
    }

    /// Make `keyword` mean the ADE20K classes `classes` (by class name); empty removes the entry.
    pub fn set_keyword_classes(
        &mut self,
        keyword: &str,
        classes: Vec<String>,
    ) -> Result<(), LabelTableError> {
        if let Some(c) = classes
            .iter()
            .find(|c| !self.ade20k.iter().any(|a| a.name() == c.as_str()))
        {
            return Err(LabelTableError::Invalid {
                path: PathBuf::from("(edited table)"),
                reason: format!("keyword {keyword:?} names unknown ADE20K class {c:?}"),
            });
        }
        let keyword = keyword.trim().to_lowercase();
        if classes.is_empty() {
            self.keywords.remove(&keyword);
        } else {
            self.keywords.insert(keyword, classes);
        }
        Ok(())
    }

    /// The table as TOML text that [`LabelTable::parse`] reads back to an equal table (the
    /// comments of the built-in file are not kept).
    pub fn to_toml(&self) -> Result<String, LabelTableError> {
        let raw = RawTable {
            label: self.labels.clone(),
            ade20k: AdeSection {
                classes: self.ade20k.clone(),
            },
            nyu40: self
                .nyu40_to_final
                .iter()
                .map(|(k, v)| (k.to_string(), self.name(*v)))
                .collect(),
            keywords: self.keywords.clone(),
        };
        let body = toml::to_string(&raw).map_err(|e| LabelTableError::Invalid {
            path: PathBuf::from("(edited table)"),
            reason: format!("cannot write as TOML: {e}"),
        })?;
        Ok(format!(
            "# tourlabel label table of this tour (edited in the app; see assets/labels.toml for\n\
             # the documented built-in table). Keep label ids stable.\n\n{body}"
        ))
    }
}

// ---- changes of ground-truth labels -------------------------------------------------------

/// New labels of an operation: one label for all points (paint, erase, fill) or one per point
/// (copy prediction, import).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NewLabels {
    /// The same label for every point.
    Uniform(LabelId),
    /// One label per point, in the operation's point order.
    PerPoint(Vec<LabelId>),
}

/// Borrowed labels of a change: one for all points or one per point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelValues<'a> {
    /// The same label for every point.
    Uniform(LabelId),
    /// One label per point, in the change's point order.
    PerPoint(&'a [LabelId]),
}

impl LabelValues<'_> {
    /// Label of the `k`-th changed point.
    #[inline]
    pub fn get(&self, k: usize) -> LabelId {
        match self {
            LabelValues::Uniform(l) => *l,
            LabelValues::PerPoint(v) => v[k],
        }
    }
}

/// Points whose ground-truth label changed: `indices[k]` went from `old.get(k)` to `new.get(k)`.
/// Each index appears at most once in a change, and every entry really changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Change<'a> {
    /// The changed points.
    pub indices: &'a [u32],
    /// Their labels before.
    pub old: LabelValues<'a>,
    /// Their labels after.
    pub new: LabelValues<'a>,
}

impl Change<'_> {
    /// Points changed.
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// Nothing changed.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// (point index, old label, new label) in replay order.
    pub fn iter(&self) -> impl Iterator<Item = (u32, LabelId, LabelId)> + '_ {
        self.indices
            .iter()
            .enumerate()
            .map(|(k, &i)| (i, self.old.get(k), self.new.get(k)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edited_table_round_trips_through_toml() {
        let mut t = LabelTable::builtin();
        let back = LabelTable::parse(&t.to_toml().unwrap(), Path::new("x.toml")).unwrap();
        assert_eq!(back, t);
        // wall (ADE 1) onto painting, a new keyword, and one removed
        t.set_ade_final(1, Some(9)).unwrap();
        t.set_keyword_classes("Mural", vec!["wall".into()]).unwrap();
        t.set_keyword_classes("doormat", Vec::new()).unwrap();
        assert!(t
            .set_keyword_classes("x", vec!["no such class".into()])
            .is_err());
        assert!(t.set_ade_final(1, Some(99)).is_err());
        let back = LabelTable::parse(&t.to_toml().unwrap(), Path::new("x.toml")).unwrap();
        assert_eq!(back, t);
        assert_eq!(back.ade_to_final(1), 9);
        assert_eq!(back.keyword_synonyms()["mural"], vec!["wall".to_string()]);
        assert!(!back.keyword_synonyms().contains_key("doormat"));
        t.set_ade_final(1, None).unwrap();
        assert_eq!(t.ade_to_final(1), UNLABELED);
    }

    #[test]
    fn builtin_table_has_paper_ids_and_distinct_colours() {
        let t = LabelTable::builtin();
        let names: Vec<&str> = t.labels().iter().map(|l| l.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "unlabeled",
                "bed",
                "shelf",
                "table",
                "chair",
                "cabinet",
                "lamp",
                "screen",
                "cloth",
                "painting",
                "clock",
                "rug",
                "background"
            ]
        );
        assert_eq!(t.label_by_name("clock").map(|l| l.id), Some(10));
        // Every pair of object colours differs in direction (cosine < 0.96: adjacent hues are 33 degrees apart).
        let dir = |c: [u8; 3]| {
            let v = glam::Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32);
            v / v.length()
        };
        let objects: Vec<&FinalLabel> = t.scored_labels().collect();
        assert_eq!(objects.len(), 11);
        // The background neutral is far from every object colour, and not black.
        let bg = t.color(BACKGROUND);
        assert!(bg.iter().any(|&c| c > 60), "background too dark: {bg:?}");
        for o in &objects {
            let cos = dir(o.color).dot(dir(bg));
            assert!(
                cos < 0.9,
                "background and {} too similar: cos {cos}",
                o.name
            );
        }
        for a in &objects {
            for b in &objects {
                if a.id < b.id {
                    let cos = dir(a.color).dot(dir(b.color));
                    assert!(
                        cos < 0.96,
                        "{} and {} colours too similar: cos {cos}",
                        a.name,
                        b.name
                    );
                }
            }
        }
        let painting = dir(t.color(9));
        let clock = dir(t.color(10));
        assert!(painting.dot(clock) < 0.5);
    }

    #[test]
    fn ade20k_mapping() {
        let t = LabelTable::builtin();
        assert_eq!(t.ade20k().len(), 150);
        assert_eq!(t.ade_class(8).map(|c| c.name()), Some("bed"));
        assert_eq!(t.ade_class(150).map(|c| c.name()), Some("flag"));
        let f = |n: &str| t.ade_to_final(t.ade_class_by_name(n).map(|c| c.index).unwrap_or(0));
        assert_eq!(f("bookcase"), 2);
        assert_eq!(f("coffee table"), 3);
        assert_eq!(f("swivel chair"), 4);
        assert_eq!(f("chest of drawers"), 5);
        assert_eq!(f("sconce"), 6);
        assert_eq!(f("crt screen"), 7);
        assert_eq!(f("screen"), 7);
        assert_eq!(f("pillow"), 8);
        assert_eq!(f("poster"), 9);
        assert_eq!(f("clock"), 10);
        assert_eq!(f("carpet"), 11);
        assert_eq!(f("curtain"), 0);
        assert_eq!(f("wall"), 0);
        assert_eq!(t.ade_to_final(0), 0);
        let mapped = (1..=150).filter(|&i| t.ade_to_final(i) != 0).count();
        assert_eq!(mapped, 40);
    }

    #[test]
    fn nyu40_mapping() {
        let t = LabelTable::builtin();
        assert_eq!(t.nyu40_to_final(4), 1);
        assert_eq!(t.nyu40_to_final(25), 7);
        // not annotated, and the catch-all classes that may hold a clock or a shelf
        for unannotated in [0, 38, 39, 40, 99] {
            assert_eq!(t.nyu40_to_final(unannotated), UNLABELED, "{unannotated}");
        }
        // wall, floor, door, window, curtain, ceiling, shower curtain, bag: background
        for bg in [1, 2, 8, 9, 16, 22, 28, 37] {
            assert_eq!(t.nyu40_to_final(bg), BACKGROUND, "{bg}");
        }
        // every NYU40 class 1..=37 is either an object label or background
        assert!((1..=37).all(|c| t.nyu40_to_final(c) != UNLABELED));
    }

    #[test]
    fn background_is_paintable_but_never_predicted_or_scored() {
        let t = LabelTable::builtin();
        assert_eq!(t.background(), Some(BACKGROUND));
        assert_eq!(t.label(BACKGROUND).map(|l| l.background), Some(true));
        assert_eq!(t.max_id(), BACKGROUND);
        assert!(!t.is_scored(UNLABELED) && !t.is_scored(BACKGROUND) && !t.is_scored(13));
        // a segmenter class called "background" is not the background label
        assert!(t.label_by_name("Background").is_none());
        assert_eq!(t.label_by_name("unlabeled").map(|l| l.id), Some(UNLABELED));
        assert!((1..=11).all(|id| t.is_scored(id)));
        let scored: Vec<LabelId> = t.scored_labels().map(|l| l.id).collect();
        assert_eq!(scored, (1..=11).collect::<Vec<_>>());
        let paintable: Vec<LabelId> = t.paintable_labels().map(|l| l.id).collect();
        assert_eq!(paintable, (1..=12).collect::<Vec<_>>());
        // no ADE20K class, not even wall or floor, gives background
        assert!((0..=151).all(|i| t.ade_to_final(i) != BACKGROUND));
        let mut edited = t.clone();
        let e = edited.set_ade_final(1, Some(BACKGROUND)).unwrap_err();
        assert!(e.to_string().contains("never predict background"), "{e}");
        assert_eq!(edited, t);
        // the flag survives the TOML round trip
        let back = LabelTable::parse(&t.to_toml().unwrap(), Path::new("x.toml")).unwrap();
        assert_eq!(back.background(), Some(BACKGROUND));
        // a table without a background label still loads
        let plain = LabelTable::parse(
            "label = [{ id = 0, name = \"unlabeled\", color = [0,0,0] }, { id = 1, name = \"bed\", color = [9,0,0] }]\n[ade20k]\nclasses = []",
            Path::new("p.toml"),
        )
        .unwrap();
        assert_eq!(plain.background(), None);
        assert!(plain.is_scored(1));
    }

    #[test]
    fn invalid_tables_name_the_problem() {
        let p = Path::new("my.toml");
        let e = LabelTable::parse(
            "label = [{ id = 1, name = \"bed\", color = [1,2,3] }]\n[ade20k]\nclasses = []",
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("my.toml") && e.contains("id 0"), "{e}");
        let e = LabelTable::parse(
            "label = [{ id = 0, name = \"unlabeled\", color = [0,0,0] }]\n[ade20k]\nclasses = [{ index = 1, names = [\"wall\"], final = \"sofa\" }]",
            p,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("unknown label \"sofa\""), "{e}");
        let two = "label = [{ id = 0, name = \"unlabeled\", color = [0,0,0] }, \
                   { id = 1, name = \"wall\", color = [1,1,1], background = true }, \
                   { id = 2, name = \"floor\", color = [2,2,2], background = true }]\n\
                   [ade20k]\nclasses = []";
        let e = LabelTable::parse(two, p).unwrap_err().to_string();
        assert!(
            e.contains("\"wall\" and \"floor\" are both marked background"),
            "{e}"
        );
        let ade_bg = "label = [{ id = 0, name = \"unlabeled\", color = [0,0,0] }, \
                      { id = 1, name = \"background\", color = [1,1,1], background = true }]\n\
                      [ade20k]\nclasses = [{ index = 1, names = [\"wall\"], final = \"background\" }]";
        let e = LabelTable::parse(ade_bg, p).unwrap_err().to_string();
        assert!(e.contains("never predict background"), "{e}");
        let e = LabelTable::parse("not toml [", p).unwrap_err().to_string();
        assert!(e.contains("my.toml"), "{e}");
    }
}
