//! Importing masks made elsewhere (e.g. the original OVSeg or CSAIL Python code): one PNG per
//! frame in a folder, matched to frames by file stem. Grey 8/16-bit PNGs hold class ids (named by
//! an optional `classes.txt`, line i = class i; without it ids are final label ids); colour PNGs
//! hold label colours (nearest label colour, far-off colours -> unlabeled).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::DynamicImage;

use super::{keyword_final_label, Frame, SegmentError, Segmentation, Segmenter, Vocabulary};
use crate::labels::{LabelId, LabelTable, UNLABELED};
use crate::scene::LabelImage;

/// Largest summed per-channel distance at which a mask colour still counts as a label colour.
pub const COLOUR_TOLERANCE: u32 = 48;

/// A folder of per-frame masks, used as a segmenter.
#[derive(Debug, Clone)]
pub struct MaskImporter {
    dir: PathBuf,
    name: String,
    /// Class names from classes.txt (index = class id in grey masks).
    class_names: Option<Vec<String>>,
    class_to_final: Vec<LabelId>,
    files: BTreeMap<String, PathBuf>,
    table: LabelTable,
    settings_hash: String,
}

impl MaskImporter {
    /// Index the PNG files of `dir` by stem and read `classes.txt` if present.
    pub fn open(dir: &Path, table: &LabelTable) -> Result<Self, SegmentError> {
        let entries = std::fs::read_dir(dir).map_err(|source| SegmentError::Read {
            path: dir.to_path_buf(),
            source,
        })?;
        let mut files = BTreeMap::new();
        let mut hash_input = String::new();
        for e in entries.filter_map(Result::ok) {
            let p = e.path();
            if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")) {
                if let Some(stem) = p.file_stem().and_then(|s| s.to_str()) {
                    files.insert(stem.to_string(), p.clone());
                }
            }
        }
        let classes_path = dir.join("classes.txt");
        let class_names = if classes_path.exists() {
            let text =
                std::fs::read_to_string(&classes_path).map_err(|source| SegmentError::Read {
                    path: classes_path.clone(),
                    source,
                })?;
            hash_input.push_str(&text);
            Some(
                text.lines()
                    .map(|l| l.trim().to_string())
                    .collect::<Vec<_>>(),
            )
        } else {
            None
        };
        let class_to_final = class_names
            .as_ref()
            .map(|names| {
                names
                    .iter()
                    .map(|n| {
                        if n.is_empty() {
                            UNLABELED
                        } else {
                            keyword_final_label(n, table)
                        }
                    })
                    .collect()
            })
            .unwrap_or_default();
        let dir_name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("masks")
            .to_string();
        hash_input.push_str(&dir.display().to_string());
        Ok(Self {
            dir: dir.to_path_buf(),
            name: format!("import-{dir_name}"),
            class_names,
            class_to_final,
            files,
            table: table.clone(),
            settings_hash: super::sha256_hex(hash_input.as_bytes()),
        })
    }

    /// Stems of the masks found.
    pub fn stems(&self) -> impl Iterator<Item = &str> {
        self.files.keys().map(String::as_str)
    }

    /// Decode one mask file into a segmentation of `width x height` (nearest-neighbour resized).
    pub fn read_mask(
        &self,
        path: &Path,
        width: u32,
        height: u32,
    ) -> Result<Segmentation, SegmentError> {
        let img = super::labelmap::decode_image(path)?;
        self.mask_from_image(&img, path, width, height)
    }

    /// [`Self::read_mask`] on the bytes of a mask file (`path` only names it in messages).
    pub fn read_mask_bytes(
        &self,
        bytes: &[u8],
        path: &Path,
        width: u32,
        height: u32,
    ) -> Result<Segmentation, SegmentError> {
        let img = super::labelmap::decode_image_bytes(bytes, path)?;
        self.mask_from_image(&img, path, width, height)
    }

    fn mask_from_image(
        &self,
        img: &DynamicImage,
        path: &Path,
        width: u32,
        height: u32,
    ) -> Result<Segmentation, SegmentError> {
        let bad = |reason: String| SegmentError::Mask {
            path: path.to_path_buf(),
            reason,
        };
        let (mw, mh) = (img.width(), img.height());
        let mut source: Vec<u16> = Vec::with_capacity(mw as usize * mh as usize);
        let mut finals: Vec<u8> = Vec::with_capacity(mw as usize * mh as usize);
        let names: Vec<String> = match img {
            DynamicImage::ImageLuma8(_)
            | DynamicImage::ImageLuma16(_)
            | DynamicImage::ImageLumaA8(_)
            | DynamicImage::ImageLumaA16(_) => {
                let g = img.to_luma16();
                let is16 = matches!(
                    img,
                    DynamicImage::ImageLuma16(_) | DynamicImage::ImageLumaA16(_)
                );
                for p in g.pixels() {
                    // to_luma16 scales 8-bit values by 257; undo that for 8-bit masks.
                    let id = if is16 { p.0[0] } else { p.0[0] / 257 };
                    let fin = match &self.class_names {
                        Some(n) => {
                            if (id as usize) >= n.len() {
                                return Err(bad(format!(
                                    "class id {id} but classes.txt lists only {} classes",
                                    n.len()
                                )));
                            }
                            self.class_to_final[id as usize]
                        }
                        None => {
                            if id as u32 > self.table.max_id() {
                                return Err(bad(format!(
                                    "value {id} is not a final label id (0..={}); add a classes.txt naming the class ids",
                                    self.table.max_id()
                                )));
                            }
                            // A mask is a prediction: background (known non-object) is
                            // ground truth only, so it reads as unlabeled here.
                            if Some(id as LabelId) == self.table.background() {
                                UNLABELED
                            } else {
                                id as LabelId
                            }
                        }
                    };
                    source.push(id);
                    finals.push(fin as u8);
                }
                match &self.class_names {
                    Some(n) => n.clone(),
                    None => self.table.labels().iter().map(|l| l.name.clone()).collect(),
                }
            }
            _ => {
                let rgb = img.to_rgb8();
                let labels = self.table.labels();
                for p in rgb.pixels() {
                    let (best, dist) = labels
                        .iter()
                        .filter(|l| !l.background)
                        .map(|l| {
                            let d: u32 = (0..3)
                                .map(|k| (p.0[k] as i32 - l.color[k] as i32).unsigned_abs())
                                .sum();
                            (l.id, d)
                        })
                        .min_by_key(|&(_, d)| d)
                        .unwrap_or((UNLABELED, 0));
                    let id = if dist <= COLOUR_TOLERANCE {
                        best
                    } else {
                        UNLABELED
                    };
                    source.push(id as u16);
                    finals.push(id as u8);
                }
                labels.iter().map(|l| l.name.clone()).collect()
            }
        };
        let (source, finals) = if (mw, mh) != (width, height) {
            let mut s = Vec::with_capacity(width as usize * height as usize);
            let mut f = Vec::with_capacity(width as usize * height as usize);
            for y in 0..height {
                let sy = ((y as u64 * mh as u64) / height as u64) as usize;
                for x in 0..width {
                    let sx = ((x as u64 * mw as u64) / width as u64) as usize;
                    s.push(source[sy * mw as usize + sx]);
                    f.push(finals[sy * mw as usize + sx]);
                }
            }
            (s, f)
        } else {
            (source, finals)
        };
        let n = source.len();
        Ok(Segmentation {
            width,
            height,
            final_labels: LabelImage {
                width,
                height,
                labels: finals,
            },
            source_class: source,
            confidence: vec![1.0; n],
            source_names: names,
            probabilities: None,
        })
    }
}

impl Segmenter for MaskImporter {
    fn name(&self) -> &str {
        &self.name
    }

    fn settings_hash(&self) -> String {
        self.settings_hash.clone()
    }

    fn segment(
        &mut self,
        frame: &Frame,
        _vocabulary: &Vocabulary,
    ) -> Result<Segmentation, SegmentError> {
        let path = self
            .files
            .get(&frame.stem)
            .ok_or_else(|| SegmentError::Frame {
                frame: frame.stem.clone(),
                reason: format!("no mask {}.png in {}", frame.stem, self.dir.display()),
            })?;
        let path = path.clone();
        self.read_mask(&path, frame.image.width(), frame.image.height())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn grey_with_classes_and_colour_masks() {
        let dir = tempfile::tempdir().unwrap();
        let t = LabelTable::builtin();
        std::fs::write(
            dir.path().join("classes.txt"),
            "background\nbed\nsofa\nvase\n",
        )
        .unwrap();
        let g = image::GrayImage::from_fn(4, 2, |x, _| image::Luma([x as u8]));
        g.save(dir.path().join("f1.png")).unwrap();
        let mut imp = MaskImporter::open(dir.path(), &t).unwrap();
        let frame = Frame {
            stem: "f1".into(),
            image: image::RgbImage::new(4, 2),
        };
        let s = imp.segment(&frame, &Vocabulary::default()).unwrap();
        assert_eq!(s.source_class, vec![0, 1, 2, 3, 0, 1, 2, 3]);
        assert_eq!(s.final_labels.labels, vec![0, 1, 4, 0, 0, 1, 4, 0]);
        let missing = Frame {
            stem: "f2".into(),
            image: image::RgbImage::new(4, 2),
        };
        assert!(imp
            .segment(&missing, &Vocabulary::default())
            .unwrap_err()
            .to_string()
            .contains("f2.png"));

        let dir2 = tempfile::tempdir().unwrap();
        let c = image::RgbImage::from_fn(3, 1, |x, _| {
            image::Rgb(match x {
                0 => [250, 5, 3],
                1 => t.color(11),
                _ => [128, 128, 128],
            })
        });
        c.save(dir2.path().join("f1.png")).unwrap();
        let mut imp2 = MaskImporter::open(dir2.path(), &t).unwrap();
        let frame = Frame {
            stem: "f1".into(),
            image: image::RgbImage::new(6, 2),
        };
        let s = imp2.segment(&frame, &Vocabulary::default()).unwrap();
        assert_eq!(&s.final_labels.labels[0..6], &[1, 1, 11, 11, 0, 0]);
    }
}
