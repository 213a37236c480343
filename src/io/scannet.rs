//! ScanNet's own scene files: the `<scene>_vh_clean_2.ply` mesh (its vertices are the cloud), the
//! `<scene>_vh_clean_2.labels.ply` NYU40 labels on the same vertices, and the over-segmentation
//! `<scene>_vh_clean_2.0.010000.segs.json` with its instances `<scene>.aggregation.json`.
//!
//! segs.json: `{"segIndices": [one segment id per vertex], ...}`; aggregation.json:
//! `{"segGroups": [{"objectId": N, "label": "bed", "segments": [segment ids]}, ...]}`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::io::ply::{read_ply_path, PlyError};

/// Errors reading ScanNet's files; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ScanNetError {
    #[error(transparent)]
    Ply(#[from] PlyError),
    #[error("{path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not ScanNet {what} JSON: {reason}")]
    Json {
        path: PathBuf,
        what: &'static str,
        reason: String,
    },
    #[error("{path}: {found} {what} for a mesh of {vertices} vertices")]
    Count {
        path: PathBuf,
        what: &'static str,
        found: usize,
        vertices: usize,
    },
    #[error("{path}: the labels file has no `label` property")]
    NoLabels { path: PathBuf },
}

/// A ScanNet scene's files found beside a mesh (or its labels file).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanNetFiles {
    pub scene: String,
    pub mesh: PathBuf,
    pub labels: Option<PathBuf>,
    pub segs: Option<PathBuf>,
    pub aggregation: Option<PathBuf>,
}

/// The scene's files when `path` is a `<scene>_vh_clean_2.ply` or `<scene>_vh_clean_2.labels.ply`.
pub fn scannet_files(path: &Path) -> Option<ScanNetFiles> {
    let name = path.file_name()?.to_str()?;
    let scene = name
        .strip_suffix("_vh_clean_2.ply")
        .or_else(|| name.strip_suffix("_vh_clean_2.labels.ply"))?;
    let dir = path.parent().unwrap_or_else(|| Path::new("."));
    let existing = |names: &[String]| names.iter().map(|n| dir.join(n)).find(|p| p.is_file());
    Some(ScanNetFiles {
        scene: scene.to_string(),
        mesh: dir.join(format!("{scene}_vh_clean_2.ply")),
        labels: existing(&[format!("{scene}_vh_clean_2.labels.ply")]),
        segs: existing(&[format!("{scene}_vh_clean_2.0.010000.segs.json")]).or_else(|| {
            // other segmentation thresholds keep the same layout
            std::fs::read_dir(dir)
                .ok()?
                .flatten()
                .map(|e| e.path())
                .find(|p| {
                    p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                        n.starts_with(&format!("{scene}_vh_clean_2.")) && n.ends_with(".segs.json")
                    })
                })
        }),
        aggregation: existing(&[
            format!("{scene}.aggregation.json"),
            format!("{scene}_vh_clean.aggregation.json"),
        ]),
    })
}

/// The NYU40 ids of the labels file, one per mesh vertex.
pub fn read_scannet_labels(path: &Path, vertices: usize) -> Result<Vec<u32>, ScanNetError> {
    let cloud = read_ply_path(path)?;
    let labels = cloud.labels.ok_or_else(|| ScanNetError::NoLabels {
        path: path.to_path_buf(),
    })?;
    if labels.len() != vertices {
        return Err(ScanNetError::Count {
            path: path.to_path_buf(),
            what: "labels",
            found: labels.len(),
            vertices,
        });
    }
    Ok(labels)
}

/// The over-segmentation as superpoint levels: every vertex's segment (ids `0..segments`, in
/// order of first appearance) and, when an aggregation is given, each segment's instance (ids
/// `0..instances`; segments in no instance are instances of their own).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanNetSegments {
    pub segment_of_vertex: Vec<u32>,
    pub instance_of_segment: Option<Vec<u32>>,
    /// The label name of each annotated instance (aggregation order).
    pub instance_labels: Vec<String>,
}

impl ScanNetSegments {
    pub fn segments(&self) -> usize {
        self.segment_of_vertex
            .iter()
            .max()
            .map_or(0, |&m| m as usize + 1)
    }
}

fn read_json(path: &Path, what: &'static str) -> Result<serde_json::Value, ScanNetError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScanNetError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| ScanNetError::Json {
        path: path.to_path_buf(),
        what,
        reason: e.to_string(),
    })
}

/// Read segs.json (and aggregation.json) for a mesh of `vertices` vertices.
pub fn read_scannet_segments(
    segs: &Path,
    aggregation: Option<&Path>,
    vertices: usize,
) -> Result<ScanNetSegments, ScanNetError> {
    let bad = |path: &Path, what: &'static str, reason: &str| ScanNetError::Json {
        path: path.to_path_buf(),
        what,
        reason: reason.to_string(),
    };
    let json = read_json(segs, "segments")?;
    let raw = json
        .get("segIndices")
        .and_then(|v| v.as_array())
        .ok_or_else(|| bad(segs, "segments", "no segIndices array"))?;
    if raw.len() != vertices {
        return Err(ScanNetError::Count {
            path: segs.to_path_buf(),
            what: "segment indices",
            found: raw.len(),
            vertices,
        });
    }
    let mut compact: HashMap<u64, u32> = HashMap::new();
    let mut segment_of_vertex = Vec::with_capacity(vertices);
    for v in raw {
        let id = v
            .as_u64()
            .ok_or_else(|| bad(segs, "segments", "a segment index is not a whole number"))?;
        let next = u32::try_from(compact.len()).unwrap_or(u32::MAX);
        segment_of_vertex.push(*compact.entry(id).or_insert(next));
    }
    let Some(agg) = aggregation else {
        return Ok(ScanNetSegments {
            segment_of_vertex,
            instance_of_segment: None,
            instance_labels: Vec::new(),
        });
    };
    let json = read_json(agg, "aggregation")?;
    let groups = json
        .get("segGroups")
        .and_then(|v| v.as_array())
        .ok_or_else(|| bad(agg, "aggregation", "no segGroups array"))?;
    let mut instance: Vec<Option<u32>> = vec![None; compact.len()];
    let mut instance_labels = Vec::new();
    for g in groups {
        let segments = g
            .get("segments")
            .and_then(|v| v.as_array())
            .ok_or_else(|| bad(agg, "aggregation", "a segGroup has no segments array"))?;
        let id = u32::try_from(instance_labels.len()).unwrap_or(u32::MAX);
        instance_labels.push(
            g.get("label")
                .and_then(|v| v.as_str())
                .unwrap_or("")
                .to_string(),
        );
        for s in segments {
            let s = s
                .as_u64()
                .ok_or_else(|| bad(agg, "aggregation", "a segment id is not a whole number"))?;
            // A segment the mesh does not have is skipped (aggregations of other meshes).
            if let Some(&c) = compact.get(&s) {
                instance[c as usize].get_or_insert(id);
            }
        }
    }
    let mut next = u32::try_from(instance_labels.len()).unwrap_or(u32::MAX);
    let instance_of_segment = instance
        .into_iter()
        .map(|i| {
            i.unwrap_or_else(|| {
                next += 1;
                next - 1
            })
        })
        .collect();
    Ok(ScanNetSegments {
        segment_of_vertex,
        instance_of_segment: Some(instance_of_segment),
        instance_labels,
    })
}
