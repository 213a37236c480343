//! What a cloud file's label ids mean (final ids, NYU40, ScanNet20, ASPRS classes, or the names of
//! a `classes.txt` beside it): turning them into final labels and back, refusing ids outside the
//! chosen table, and telling from the ids, the file name and its header when the meaning is unsure.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::io::asprs::{AsprsError, AsprsTable};
use crate::io::cloud_common::CloudFormat;
use crate::labels::{LabelId, LabelTable, UNLABELED};
use crate::text::singular;

/// NYU40 ids of the ScanNet benchmark's 20 classes, in benchmark order (wall, floor, cabinet,
/// bed, chair, sofa, table, door, window, bookshelf, picture, counter, desk, curtain,
/// refrigerator, shower curtain, toilet, sink, bathtub, otherfurniture).
pub const SCANNET20_TO_NYU40: [u32; 20] = [
    1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14, 16, 24, 28, 33, 34, 36, 39,
];

/// Ids read as "not annotated" in ScanNet20 files: 20 (mmdetection3d's ignore index), 255 and
/// -1 stored as u32 (Pointcept's).
const SCANNET20_IGNORE: [u32; 3] = [20, 255, u32::MAX];

/// Largest NYU40 class id.
const NYU40_MAX: u32 = 40;

/// Errors of label meanings; each names the file and the ids at fault.
#[derive(Debug, thiserror::Error)]
pub enum LabelMeaningError {
    #[error(transparent)]
    Asprs(#[from] AsprsError),
    #[error(
        "{path}: label ids {ids} are not {meaning} ({count} points; {hint}); nothing was re-meant"
    )]
    OutOfTable {
        path: PathBuf,
        meaning: &'static str,
        ids: String,
        count: usize,
        hint: String,
    },
    #[error("{path}: cannot read the class names: {reason}")]
    Names { path: PathBuf, reason: String },
    #[error(
        "{path}: --label-mapping names needs a classes.txt beside the file ({expected}) or, in a \
         LAS file, a Classification Lookup VLR"
    )]
    NoNames { path: PathBuf, expected: PathBuf },
    #[error("{path}: {reason}")]
    CannotWrite { path: PathBuf, reason: String },
}

/// What a file's label ids mean.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
pub enum LabelMapping {
    /// tourlabel's final label ids (the label table).
    #[default]
    Final,
    /// NYU40 class ids (ScanNet), mapped with the label table's [nyu40] section.
    Nyu40,
    /// The ScanNet benchmark's 20 classes numbered 0-19 in benchmark order (mmdetection3d and
    /// Pointcept files); 20, 255 and -1 are not annotated. Mapped through their NYU40 ids.
    ScanNet20,
    /// ASPRS LAS classes, mapped with the ASPRS table.
    Asprs,
    /// The file's own class names: a `classes.txt` beside it, or a LAS Classification Lookup VLR.
    Names,
}

impl LabelMapping {
    pub const ALL: [LabelMapping; 5] = [
        LabelMapping::Final,
        LabelMapping::Nyu40,
        LabelMapping::ScanNet20,
        LabelMapping::Asprs,
        LabelMapping::Names,
    ];

    /// A short description for menus and messages.
    pub fn describe(self) -> &'static str {
        match self {
            LabelMapping::Final => "tourlabel label ids (0-12)",
            LabelMapping::Nyu40 => "NYU40 class ids (ScanNet, 0-40)",
            LabelMapping::ScanNet20 => "ScanNet20 benchmark classes (0-19)",
            LabelMapping::Asprs => "ASPRS LAS classes",
            LabelMapping::Names => "the file's own class names (classes.txt, LAS lookup)",
        }
    }
}

/// A `classes.txt` beside a cloud: one class a line, either `ID NAME` or `NAME` (ids counted
/// from 0 in line order); blank lines and lines starting with `#` are skipped.
#[derive(Debug, Clone, PartialEq)]
pub struct NameTable {
    pub path: PathBuf,
    /// Class id -> (name, final label).
    pub classes: BTreeMap<u32, (String, LabelId)>,
    /// Names that mean no label of the table (read as unlabeled).
    pub unmapped: Vec<String>,
}

/// Whether a file names its own classes: a classes.txt beside it (see [`names_path`]) or, for
/// LAS/LAZ, a Classification Lookup VLR.
pub fn has_names(cloud: &Path) -> bool {
    names_path(cloud).is_some() || las_names(cloud).is_some()
}

/// The class names of a LAS/LAZ file's Classification Lookup VLR.
fn las_names(cloud: &Path) -> Option<BTreeMap<u32, String>> {
    match CloudFormat::of(cloud) {
        Some(CloudFormat::Las | CloudFormat::Laz) => {
            crate::io::las::read_las_class_names(cloud).ok().flatten()
        }
        _ => None,
    }
}

/// Where a cloud's class names are looked for: `<file stem>.classes.txt`, then `classes.txt` in
/// the same folder.
pub fn names_path(cloud: &Path) -> Option<PathBuf> {
    let dir = cloud.parent().unwrap_or_else(|| Path::new("."));
    let stem = cloud.file_stem()?.to_string_lossy();
    [
        dir.join(format!("{stem}.classes.txt")),
        dir.join("classes.txt"),
    ]
    .into_iter()
    .find(|p| p.is_file())
}

/// The final label a class name means: a final label's own name, an ADE20K class or keyword
/// that maps to one, "background" (or a known ADE20K class that is none of the labels) as the
/// background label; `None` when the name is unknown or means "not annotated".
fn label_of_name(name: &str, table: &LabelTable) -> Option<LabelId> {
    let lower = name.trim().to_lowercase();
    if matches!(
        lower.as_str(),
        "unlabeled" | "unlabelled" | "unannotated" | "unknown" | "ignore" | "none" | "void"
    ) {
        return None;
    }
    let background = table.background();
    if lower == "background" {
        return background;
    }
    if let Some(l) = table.label_by_name(&lower) {
        return Some(l.id);
    }
    let one = singular(&lower);
    for candidate in [lower.as_str(), one.as_str()] {
        if let Some(c) = table.ade_class_by_name(candidate) {
            let id = table.ade_to_final(c.index);
            return if id == UNLABELED {
                background
            } else {
                Some(id)
            };
        }
        if let Some(classes) = table.keyword_synonyms().get(candidate) {
            for class in classes {
                if let Some(c) = table.ade_class_by_name(class) {
                    let id = table.ade_to_final(c.index);
                    return if id == UNLABELED {
                        background
                    } else {
                        Some(id)
                    };
                }
            }
        }
    }
    None
}

impl NameTable {
    pub fn load(path: &Path, table: &LabelTable) -> Result<Self, LabelMeaningError> {
        let text = std::fs::read_to_string(path).map_err(|e| LabelMeaningError::Names {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        Self::parse(&text, path, table)
    }

    /// A table from `(id, name)` pairs (a LAS Classification Lookup VLR), named after `path`.
    pub fn from_names(path: &Path, names: &BTreeMap<u32, String>, table: &LabelTable) -> Self {
        let mut classes = BTreeMap::new();
        let mut unmapped = Vec::new();
        for (&id, name) in names {
            let label = label_of_name(name, table);
            if label.is_none() {
                unmapped.push(name.clone());
            }
            classes.insert(id, (name.clone(), label.unwrap_or(UNLABELED)));
        }
        Self {
            path: path.to_path_buf(),
            classes,
            unmapped,
        }
    }

    pub fn parse(text: &str, path: &Path, table: &LabelTable) -> Result<Self, LabelMeaningError> {
        let bad = |line: usize, reason: String| LabelMeaningError::Names {
            path: path.to_path_buf(),
            reason: format!("line {line}: {reason}"),
        };
        let rows: Vec<(usize, &str)> = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
            .collect();
        if rows.is_empty() {
            return Err(bad(1, "no class names".into()));
        }
        fn numbered(l: &str) -> Option<(u32, &str)> {
            l.split_once(|c: char| c.is_whitespace() || c == ',' || c == ':')
                .and_then(|(id, name)| Some((id.parse::<u32>().ok()?, name)))
        }
        let with_ids = rows.iter().filter(|(_, l)| numbered(l).is_some()).count();
        if with_ids != 0 && with_ids != rows.len() {
            let (line, _) = rows
                .iter()
                .find(|(_, l)| numbered(l).is_none())
                .copied()
                .unwrap_or((1, ""));
            return Err(bad(
                line,
                "some lines are `ID NAME` and others only `NAME`; use one form".into(),
            ));
        }
        let mut names = BTreeMap::new();
        for (i, (line, l)) in rows.iter().enumerate() {
            let (id, name) = if with_ids > 0 {
                numbered(l).unwrap_or((0, l))
            } else {
                (u32::try_from(i).unwrap_or(u32::MAX), *l)
            };
            let name = name.trim_matches(|c: char| c.is_whitespace() || c == ',' || c == ':');
            if name.is_empty() {
                return Err(bad(*line, format!("class {id} has no name")));
            }
            if names.insert(id, name.to_string()).is_some() {
                return Err(bad(*line, format!("class id {id} appears twice")));
            }
        }
        Ok(Self::from_names(path, &names, table))
    }
}

/// Turns a file's label ids into final label ids and back.
#[derive(Debug, Clone)]
pub struct LabelMapper {
    pub mapping: LabelMapping,
    pub labels: LabelTable,
    pub asprs: Option<AsprsTable>,
    pub names: Option<NameTable>,
}

/// A few of a set of ids, for messages.
fn id_list(ids: &BTreeSet<u32>) -> String {
    let list: Vec<String> = ids.iter().take(8).map(|c| c.to_string()).collect();
    let more = if ids.len() > 8 { ", ..." } else { "" };
    format!("{}{more}", list.join(", "))
}

impl LabelMapper {
    /// A mapper with the built-in ASPRS table, or the one at `asprs_table`.
    pub fn new(
        mapping: LabelMapping,
        labels: LabelTable,
        asprs_table: Option<&Path>,
    ) -> Result<Self, LabelMeaningError> {
        let asprs = match (mapping, asprs_table) {
            (_, Some(p)) => Some(AsprsTable::load(p, &labels)?),
            (LabelMapping::Asprs, None) => Some(AsprsTable::builtin(&labels)?),
            _ => None,
        };
        Ok(Self {
            mapping,
            labels,
            asprs,
            names: None,
        })
    }

    /// This mapper for `file`: loads the `classes.txt` beside it for [`LabelMapping::Names`].
    pub fn for_file(&self, file: &Path) -> Result<Self, LabelMeaningError> {
        let mut m = self.clone();
        if m.mapping == LabelMapping::Names {
            m.names = Some(match (names_path(file), las_names(file)) {
                (Some(path), _) => NameTable::load(&path, &m.labels)?,
                (None, Some(names)) => NameTable::from_names(file, &names, &m.labels),
                (None, None) => {
                    return Err(LabelMeaningError::NoNames {
                        path: file.to_path_buf(),
                        expected: file.with_extension("classes.txt"),
                    })
                }
            });
        }
        Ok(m)
    }

    fn out_of_table(
        &self,
        file: &Path,
        ids: &[u32],
        known: impl Fn(u32) -> bool,
    ) -> Result<(), LabelMeaningError> {
        let bad: BTreeSet<u32> = ids.iter().copied().filter(|&i| !known(i)).collect();
        if bad.is_empty() {
            return Ok(());
        }
        let count = ids.iter().filter(|&&i| !known(i)).count();
        let max = bad.iter().next_back().copied().unwrap_or(0);
        let hint = match self.mapping {
            LabelMapping::Final if max <= NYU40_MAX => {
                "ids up to 40 look like NYU40: try --label-mapping nyu40".to_string()
            }
            LabelMapping::Final => "choose what the ids mean with --label-mapping".to_string(),
            LabelMapping::Names => format!(
                "{} lists no class with these ids",
                self.names
                    .as_ref()
                    .map_or_else(|| "classes.txt".into(), |n| n.path.display().to_string())
            ),
            _ => "choose another --label-mapping".to_string(),
        };
        Err(LabelMeaningError::OutOfTable {
            path: file.to_path_buf(),
            meaning: self.mapping.describe(),
            ids: id_list(&bad),
            count,
            hint,
        })
    }

    /// Final label ids of the ids read from `file`; ids outside the chosen table are an error.
    pub fn to_final(&self, ids: &[u32], file: &Path) -> Result<Vec<LabelId>, LabelMeaningError> {
        match self.mapping {
            LabelMapping::Final => {
                let max = self.labels.max_id();
                self.out_of_table(file, ids, |i| i <= max)?;
                Ok(ids.to_vec())
            }
            LabelMapping::Nyu40 => {
                self.out_of_table(file, ids, |i| i <= NYU40_MAX)?;
                Ok(ids.iter().map(|&i| self.labels.nyu40_to_final(i)).collect())
            }
            LabelMapping::ScanNet20 => {
                let known = |i: u32| (i as usize) < 20 || SCANNET20_IGNORE.contains(&i);
                self.out_of_table(file, ids, known)?;
                Ok(ids
                    .iter()
                    .map(|&i| match SCANNET20_TO_NYU40.get(i as usize) {
                        Some(&nyu) => self.labels.nyu40_to_final(nyu),
                        None => UNLABELED,
                    })
                    .collect())
            }
            LabelMapping::Asprs => match &self.asprs {
                Some(t) => Ok(t.to_final(ids, file)?),
                None => Ok(AsprsTable::builtin(&self.labels)?.to_final(ids, file)?),
            },
            LabelMapping::Names => {
                let loaded;
                let mapper = if self.names.is_some() {
                    self
                } else {
                    loaded = self.for_file(file)?;
                    &loaded
                };
                let names = mapper
                    .names
                    .as_ref()
                    .ok_or_else(|| LabelMeaningError::NoNames {
                        path: file.to_path_buf(),
                        expected: file.with_extension("classes.txt"),
                    })?;
                mapper.out_of_table(file, ids, |i| names.classes.contains_key(&i))?;
                Ok(ids
                    .iter()
                    .map(|i| names.classes.get(i).map_or(UNLABELED, |c| c.1))
                    .collect())
            }
        }
    }

    /// The ids to write into `file` for final labels.
    pub fn from_final(
        &self,
        labels: &[LabelId],
        file: &Path,
    ) -> Result<Vec<u32>, LabelMeaningError> {
        match (self.mapping, &self.asprs) {
            (LabelMapping::Final, _) => Ok(labels.to_vec()),
            (LabelMapping::Asprs, Some(t)) => Ok(t.to_asprs(labels, &self.labels)?),
            (LabelMapping::Asprs, None) => {
                Ok(AsprsTable::builtin(&self.labels)?.to_asprs(labels, &self.labels)?)
            }
            (m, _) => Err(LabelMeaningError::CannotWrite {
                path: file.to_path_buf(),
                reason: format!(
                    "labels are written as final ids or ASPRS classes, not as {} (use \
                     --label-mapping final or asprs)",
                    m.describe()
                ),
            }),
        }
    }
}

/// What can be told about a file's label ids without asking.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MeaningGuess {
    /// The ids can only mean this (every id a final id and nothing says otherwise, a
    /// classes.txt beside the file, a LAS file with only "never classified" / "unclassified").
    Sure(LabelMapping),
    /// Ask the user; `suggested` is the likeliest meaning, `reason` says why it is unsure.
    Ask {
        suggested: LabelMapping,
        reason: String,
    },
}

/// A word in the file name or header that names a label set.
fn hinted_mapping(text: &str) -> Option<LabelMapping> {
    let t = text.to_lowercase();
    if t.contains("scannet20") || t.contains("scannet_20") {
        Some(LabelMapping::ScanNet20)
    } else if t.contains("nyu40") || t.contains("nyu_40") {
        Some(LabelMapping::Nyu40)
    } else {
        None
    }
}

/// The PLY header's text (up to `end_header`, at most 64 KiB), where writers note the label set.
fn ply_header(path: &Path) -> String {
    use std::io::Read;
    let mut head = Vec::new();
    if let Ok(f) = std::fs::File::open(path) {
        let _ = f.take(64 * 1024).read_to_end(&mut head);
    }
    let text = String::from_utf8_lossy(&head);
    text.split("end_header").next().unwrap_or("").to_string()
}

/// Tell what `file`'s label ids mean, or why the user must be asked.
pub fn guess_meaning(file: &Path, ids: &[u32], table: &LabelTable) -> MeaningGuess {
    if has_names(file) {
        return MeaningGuess::Sure(LabelMapping::Names);
    }
    let format = CloudFormat::of(file);
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    // ScanNet's labels file holds NYU40 ids by definition.
    if name.ends_with("_vh_clean_2.labels.ply") {
        return MeaningGuess::Sure(LabelMapping::Nyu40);
    }
    let header = if format == Some(CloudFormat::Ply) {
        ply_header(file)
    } else {
        String::new()
    };
    let max = ids.iter().copied().max().unwrap_or(0);
    if let Some(hinted) = hinted_mapping(&name) {
        return MeaningGuess::Ask {
            suggested: hinted,
            reason: format!("the file name says {}", hinted.describe()),
        };
    }
    if let Some(hinted) = hinted_mapping(&header) {
        return MeaningGuess::Ask {
            suggested: hinted,
            reason: format!("the file's header says {}", hinted.describe()),
        };
    }
    if matches!(format, Some(CloudFormat::Las | CloudFormat::Laz)) {
        if max <= 1 {
            return MeaningGuess::Sure(LabelMapping::Asprs);
        }
        return MeaningGuess::Ask {
            suggested: LabelMapping::Asprs,
            reason: "a LAS classification is usually ASPRS classes, but it may hold other ids"
                .into(),
        };
    }
    if max <= table.max_id() {
        return MeaningGuess::Sure(LabelMapping::Final);
    }
    let suggested = if max <= NYU40_MAX {
        LabelMapping::Nyu40
    } else {
        LabelMapping::Asprs
    };
    MeaningGuess::Ask {
        suggested,
        reason: format!(
            "ids go up to {max}, past the {} final label ids",
            table.max_id()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> LabelTable {
        LabelTable::builtin()
    }

    #[test]
    fn final_ids_past_the_table_are_refused_with_a_hint() {
        let m = LabelMapper::new(LabelMapping::Final, table(), None).unwrap();
        let e = m
            .to_final(&[0, 3, 12, 14, 40], Path::new("a.ply"))
            .unwrap_err();
        let s = e.to_string();
        assert!(
            s.contains("a.ply") && s.contains("14, 40") && s.contains("nyu40"),
            "{s}"
        );
        assert_eq!(
            m.to_final(&[0, 3, 12], Path::new("a.ply")).unwrap(),
            [0, 3, 12]
        );
    }

    #[test]
    fn nyu40_and_scannet20_map_through_the_table() {
        let t = table();
        let nyu = LabelMapper::new(LabelMapping::Nyu40, t.clone(), None).unwrap();
        let bed = t.label_by_name("bed").unwrap().id;
        assert_eq!(
            nyu.to_final(&[4, 1, 0], Path::new("x")).unwrap(),
            [bed, 12, 0]
        );
        assert!(nyu.to_final(&[41], Path::new("x")).is_err());
        let s20 = LabelMapper::new(LabelMapping::ScanNet20, t.clone(), None).unwrap();
        // 3 is bed in benchmark order, 0 wall (background), 20 and 255 not annotated.
        assert_eq!(
            s20.to_final(&[3, 0, 20, 255], Path::new("x")).unwrap(),
            [bed, 12, 0, 0]
        );
        assert!(s20.to_final(&[21], Path::new("x")).is_err());
    }

    #[test]
    fn class_names_map_by_label_ade20k_and_keywords() {
        let t = table();
        let n = NameTable::parse(
            "# sse classes\n0 unlabeled\n1 Bed\n2 wall\n3 sofa\n4 frobnicator\n",
            Path::new("classes.txt"),
            &t,
        )
        .unwrap();
        let id = |name: &str| t.label_by_name(name).unwrap().id;
        assert_eq!(n.classes[&1].1, id("bed"));
        assert_eq!(
            n.classes[&2].1, 12,
            "wall is a known class none of the labels: background"
        );
        assert_eq!(
            n.classes[&3].1,
            id("chair"),
            "sofa maps to chair like ADE20K's sofa"
        );
        assert_eq!(n.classes[&4].1, 0);
        assert_eq!(n.unmapped, ["unlabeled", "frobnicator"]);
        let plain = NameTable::parse("unlabeled\nlamp\n", Path::new("c.txt"), &t).unwrap();
        assert_eq!(plain.classes[&1].1, id("lamp"));
        let mixed = NameTable::parse("0 a\nlamp\n", Path::new("c.txt"), &t).unwrap_err();
        assert!(mixed.to_string().contains("line 2"), "{mixed}");
        let twice = NameTable::parse("1 a\n1 b\n", Path::new("c.txt"), &t).unwrap_err();
        assert!(twice.to_string().contains("twice"), "{twice}");
    }

    #[test]
    fn guesses_ask_when_the_ids_or_the_name_leave_doubt() {
        let t = table();
        let g = |name: &str, ids: &[u32]| guess_meaning(Path::new(name), ids, &t);
        assert_eq!(
            g("room.ply", &[0, 5, 12]),
            MeaningGuess::Sure(LabelMapping::Final)
        );
        assert!(matches!(
            g("room.ply", &[0, 5, 30]),
            MeaningGuess::Ask {
                suggested: LabelMapping::Nyu40,
                ..
            }
        ));
        assert!(matches!(
            g("scene0000_00_nyu40.ply", &[0, 1]),
            MeaningGuess::Ask {
                suggested: LabelMapping::Nyu40,
                ..
            }
        ));
        assert_eq!(
            g("tile.las", &[1, 1]),
            MeaningGuess::Sure(LabelMapping::Asprs)
        );
        assert_eq!(
            g("scene0000_00_vh_clean_2.labels.ply", &[0, 1, 4]),
            MeaningGuess::Sure(LabelMapping::Nyu40)
        );
        assert!(matches!(
            g("tile.laz", &[2, 6]),
            MeaningGuess::Ask {
                suggested: LabelMapping::Asprs,
                ..
            }
        ));
    }
}
