//! The oracle narrator: subtitles for a posed tour generated from the ground truth, saying in
//! everyday words which labelled objects each frame sees. It is what a careful human narrator
//! would say, so it is a best case for the subtitle filter, not a real narration.

use std::collections::{BTreeMap, BTreeSet};

use crate::labels::{LabelId, LabelTable};
use crate::scene::Reconstruction;
use crate::subtitles::{to_srt, Cue};

use super::PosedFrames;

/// Final label ids the narrator may name (the paper's 11 labels).
const NAMED_LABELS: std::ops::RangeInclusive<LabelId> = 1..=11;

/// How the narration is timed and what it names.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NarrationOptions {
    /// Frame rate of the folder: frame timestamp = position in the folder / fps, as
    /// `tourlabel new FOLDER --fps F` (default 1) gives its frames.
    pub fps: f64,
    /// A label is named when its points are at least this share of the frame's observed points.
    pub min_share: f64,
    /// Merge consecutive frames that see the same labels into one cue.
    pub merge: bool,
}

impl Default for NarrationOptions {
    fn default() -> Self {
        NarrationOptions {
            fps: 1.0,
            min_share: 0.02,
            merge: true,
        }
    }
}

/// Observed points per final label, per NYU40 class.
pub(crate) type LabelCounts = BTreeMap<LabelId, BTreeMap<u32, usize>>;

/// A noun as a narrator says it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Noun {
    word: &'static str,
    plural: bool,
}

impl Noun {
    const fn one(word: &'static str) -> Self {
        Noun {
            word,
            plural: false,
        }
    }
    const fn many(word: &'static str) -> Self {
        Noun { word, plural: true }
    }
    /// "a bed", "an ottoman", "pillows".
    fn indefinite(self) -> String {
        if self.plural {
            self.word.to_string()
        } else if self.word.starts_with(['a', 'e', 'i', 'o', 'u']) {
            format!("an {}", self.word)
        } else {
            format!("a {}", self.word)
        }
    }
    fn be(self) -> &'static str {
        if self.plural {
            "are"
        } else {
            "is"
        }
    }
}

/// Everyday word of an NYU40 class (the words the keyword step maps back to the same label).
fn nyu40_noun(class: u32) -> Option<Noun> {
    Some(match class {
        3 => Noun::one("cabinet"),
        4 => Noun::one("bed"),
        5 => Noun::one("chair"),
        6 => Noun::one("couch"),
        7 => Noun::one("table"),
        10 => Noun::one("bookshelf"),
        11 => Noun::one("picture"),
        14 => Noun::one("desk"),
        15 => Noun::many("shelves"),
        17 => Noun::one("dresser"),
        18 => Noun::many("pillows"),
        20 => Noun::one("rug"),
        21 => Noun::many("clothes"),
        25 => Noun::one("TV"),
        27 => Noun::one("towel"),
        32 => Noun::one("nightstand"),
        35 => Noun::one("lamp"),
        _ => return None,
    })
}

/// Everyday word of a final label, when no NYU40 class gives a better one.
fn label_noun(label: LabelId) -> Noun {
    match label {
        1 => Noun::one("bed"),
        2 => Noun::one("shelf"),
        3 => Noun::one("table"),
        4 => Noun::one("chair"),
        5 => Noun::one("cabinet"),
        6 => Noun::one("lamp"),
        7 => Noun::one("TV"),
        8 => Noun::one("blanket"),
        9 => Noun::one("picture"),
        10 => Noun::one("clock"),
        _ => Noun::one("rug"),
    }
}

/// The opening of a sentence about one label ("{be}" and "{the}" filled in).
fn lead_phrase(label: LabelId) -> &'static str {
    match label {
        1 => "Here {be} {the}",
        2 => "Over here {be} {the}",
        3 => "This {be} {the}",
        4 => "Here {be} {the}",
        5 => "Next to us {be} {the}",
        6 => "You can see {the}",
        7 => "Here {be} {the}",
        8 => "You can see {the}",
        9 => "Look at {the}",
        10 => "Up there {be} {the}",
        _ => "Underfoot {be} {the}",
    }
}

/// Sentences for two labels seen together; `{a}` / `{b}` are the first / second noun.
const PAIRS: [(LabelId, LabelId, &str); 3] = [
    (1, 8, "Here is the {a} with its {b}."),
    (4, 7, "{A} faces the {b}."),
    (3, 4, "Here is the {a} with {B}."),
];

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or_else(String::new, |f| {
        f.to_uppercase().collect::<String>() + c.as_str()
    })
}

fn join_list(items: &[String]) -> String {
    match items {
        [] => String::new(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

/// The sentence for labels seen with these point counts (per label, per NYU40 class).
pub(crate) fn sentence(counts: &LabelCounts) -> String {
    let mut items: Vec<(LabelId, usize, Noun)> = counts
        .iter()
        .map(|(&label, classes)| {
            let total = classes.values().sum();
            let noun = classes
                .iter()
                .max_by_key(|(&class, &n)| (n, std::cmp::Reverse(class)))
                .and_then(|(&class, _)| nyu40_noun(class))
                .unwrap_or_else(|| label_noun(label));
            (label, total, noun)
        })
        .collect();
    items.sort_by_key(|&(label, n, _)| (std::cmp::Reverse(n), label));
    let noun_of = |label: LabelId| items.iter().find(|i| i.0 == label).map(|i| i.2);
    let mut text = String::new();
    let mut said = BTreeSet::new();
    if let Some((a, b, template, na, nb)) = PAIRS
        .iter()
        .find_map(|&(a, b, t)| Some((a, b, t, noun_of(a)?, noun_of(b)?)))
    {
        text = template
            .replace("{A}", &capitalise(&na.indefinite()))
            .replace("{B}", &nb.indefinite())
            .replace("{a}", na.word)
            .replace("{b}", nb.word);
        said.extend([a, b]);
    } else if let Some(&(label, _, noun)) = items.first() {
        text = lead_phrase(label)
            .replace("{be}", noun.be())
            .replace("{the}", &format!("the {}", noun.word))
            + ".";
        said.insert(label);
    }
    let rest: Vec<Noun> = items
        .iter()
        .filter(|i| !said.contains(&i.0))
        .map(|i| i.2)
        .collect();
    if let Some(first) = rest.first() {
        let list: Vec<String> = rest.iter().map(|n| n.indefinite()).collect();
        let verb = if first.plural { "are" } else { "is" };
        text.push_str(&format!(" There {verb} also {}.", join_list(&list)));
    }
    text
}

/// One cue per frame that sees a named label (or per run of consecutive frames that see the
/// same labels, with `merge`), spanning the frames' timestamps with half a frame either side.
/// `model` is [`super::build_model`]'s for `frames` (image k = frame k, point3D index i = cloud
/// point i); `nyu40` is the cloud's NYU40 label per point, mapped with the table's
/// `nyu40_to_final`. Frames that see no named label get no cue.
pub fn narration_cues(
    frames: &PosedFrames,
    model: &Reconstruction,
    nyu40: &[u32],
    table: &LabelTable,
    options: &NarrationOptions,
) -> Vec<Cue> {
    let fps = if options.fps.is_finite() && options.fps > 0.0 {
        options.fps
    } else {
        1.0
    };
    // Per frame: final label -> NYU40 class -> observed points.
    let per_frame: Vec<(f64, LabelCounts)> = model
        .images
        .values()
        .zip(&frames.frames)
        .map(|(image, frame)| {
            let mut counts: LabelCounts = BTreeMap::new();
            let mut observed = 0usize;
            for kp in &image.keypoints {
                let Some(index) = kp
                    .point3d_id
                    .and_then(|id| model.points3d.get_index_of(&id))
                else {
                    continue;
                };
                observed += 1;
                let class = nyu40.get(index).copied().unwrap_or(0);
                let label = table.nyu40_to_final(class);
                if NAMED_LABELS.contains(&label) {
                    *counts.entry(label).or_default().entry(class).or_default() += 1;
                }
            }
            let min = options.min_share * observed as f64;
            counts.retain(|_, classes| classes.values().sum::<usize>() as f64 >= min);
            let t = ((frame.position as f64 / fps) * 1e6).round() / 1e6;
            (t, counts)
        })
        .collect();
    cues_from_counts(&per_frame, fps, options.merge)
}

/// One cue per frame with counts (or per run of consecutive frames that see the same labels,
/// with `merge`), spanning the frames' timestamps with half a frame (`0.5 / fps`) either side and
/// naming the labels by [`sentence`]. `per_frame` holds each frame's timestamp and counts of the
/// labels it names; frames without any get no cue.
pub(crate) fn cues_from_counts(
    per_frame: &[(f64, LabelCounts)],
    fps: f64,
    merge: bool,
) -> Vec<Cue> {
    let half = 0.5 / fps;
    let mut cues: Vec<Cue> = Vec::new();
    let mut k = 0;
    while k < per_frame.len() {
        let (t0, counts) = &per_frame[k];
        let labels: BTreeSet<LabelId> = counts.keys().copied().collect();
        let mut end = k + 1;
        let mut total = counts.clone();
        while merge
            && end < per_frame.len()
            && per_frame[end].1.keys().copied().collect::<BTreeSet<_>>() == labels
        {
            for (label, classes) in &per_frame[end].1 {
                for (class, n) in classes {
                    *total.entry(*label).or_default().entry(*class).or_default() += n;
                }
            }
            end += 1;
        }
        if !labels.is_empty() {
            cues.push(Cue {
                index: cues.len() as u32 + 1,
                start: (t0 - half).max(0.0),
                end: per_frame[end - 1].0 + half,
                text: sentence(&total),
            });
        }
        k = end;
    }
    cues
}

/// [`narration_cues`] as SRT text.
pub fn narration_srt(
    frames: &PosedFrames,
    model: &Reconstruction,
    nyu40: &[u32],
    table: &LabelTable,
    options: &NarrationOptions,
) -> String {
    to_srt(&narration_cues(frames, model, nyu40, table, options))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn counts(entries: &[(LabelId, u32, usize)]) -> LabelCounts {
        let mut m: LabelCounts = BTreeMap::new();
        for &(l, c, n) in entries {
            m.entry(l).or_default().insert(c, n);
        }
        m
    }

    #[test]
    fn sentences_read_like_a_tour() {
        assert_eq!(
            sentence(&counts(&[(1, 4, 500), (8, 18, 40)])),
            "Here is the bed with its pillows."
        );
        assert_eq!(
            sentence(&counts(&[(4, 6, 300), (7, 25, 50)])),
            "A couch faces the TV."
        );
        assert_eq!(
            sentence(&counts(&[(2, 10, 300), (3, 7, 100), (5, 32, 90)])),
            "Over here is the bookshelf. There is also a table and a nightstand."
        );
        assert_eq!(
            sentence(&counts(&[(2, 15, 300), (8, 18, 10)])),
            "Over here are the shelves. There are also pillows."
        );
        // The commonest NYU40 class of a label names it.
        assert_eq!(
            sentence(&counts(&[(4, 5, 10), (4, 6, 200)])),
            "Here is the couch."
        );
    }
}
