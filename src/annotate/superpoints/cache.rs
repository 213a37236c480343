//! The superpoint cache beside a cloud (`scene.ply.superpoints`): the hierarchy with the sha256 of
//! the cloud's positions, colours and the settings it was made with, so reopening the cloud reuses
//! it and any change to the cloud or the settings recomputes it.
//!
//! Layout: `TLSUPER1\n`, 32-byte key, u32 LE points, levels, finest segments; then zlib of the
//! finest segment per point and one finest->level map per level (u32 LE each).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::{SuperpointSettings, Superpoints};

const MAGIC: &[u8; 9] = b"TLSUPER1\n";
const HEADER_LEN: usize = 9 + 32 + 12;

/// Errors reading or writing a superpoint cache.
#[derive(Debug, thiserror::Error)]
pub enum SuperpointCacheError {
    #[error("cannot read superpoint cache {path}: {reason}")]
    Read { path: PathBuf, reason: String },
    #[error("cannot write superpoint cache {path}: {reason}")]
    Write { path: PathBuf, reason: String },
    #[error("superpoint cache {path} is damaged: {reason}")]
    Format { path: PathBuf, reason: String },
}

/// The cache file of a cloud file: `<cloud file name>.superpoints` beside it.
pub fn cache_path(cloud: &Path) -> PathBuf {
    let mut name = cloud.file_name().unwrap_or_default().to_os_string();
    name.push(".superpoints");
    cloud.with_file_name(name)
}

/// The key a cache is stored under: sha256 over the positions, colours and settings.
pub fn cache_key(
    positions: &[[f32; 3]],
    colors: &[[u8; 3]],
    settings: &SuperpointSettings,
) -> [u8; 32] {
    let mut sha = Sha256::new();
    sha.update((positions.len() as u64).to_le_bytes());
    sha.update(bytemuck::cast_slice::<[f32; 3], u8>(positions));
    sha.update((colors.len() as u64).to_le_bytes());
    sha.update(bytemuck::cast_slice::<[u8; 3], u8>(colors));
    sha.update(settings.key_bytes());
    sha.finalize().into()
}

/// Serialise `superpoints` under `key`.
pub fn to_bytes(superpoints: &Superpoints, key: &[u8; 32]) -> Vec<u8> {
    let (finest, maps) = superpoints.parts();
    let mut out = Vec::with_capacity(HEADER_LEN + finest.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(key);
    let finest_count = maps.first().map_or(0, Vec::len);
    for v in [finest.len(), maps.len(), finest_count] {
        out.extend_from_slice(&(v as u32).to_le_bytes());
    }
    let mut enc = flate2::write::ZlibEncoder::new(out, flate2::Compression::fast());
    // Writing into a Vec cannot fail.
    let _ = enc.write_all(bytemuck::cast_slice(finest));
    for map in maps {
        let _ = enc.write_all(bytemuck::cast_slice(map));
    }
    enc.finish().unwrap_or_default()
}

/// Parse a cache. `Ok(None)` when it holds another key (a stale cache); errors when damaged.
/// Sizes are checked against the file's length before anything large is allocated.
pub fn from_bytes(
    bytes: &[u8],
    key: &[u8; 32],
    path: &Path,
) -> Result<Option<Superpoints>, SuperpointCacheError> {
    let bad = |reason: String| SuperpointCacheError::Format {
        path: path.to_path_buf(),
        reason,
    };
    if bytes.len() < HEADER_LEN || &bytes[..MAGIC.len()] != MAGIC {
        return Err(bad("missing TLSUPER1 header".into()));
    }
    if &bytes[9..41] != key {
        return Ok(None);
    }
    let word = |i: usize| {
        let mut b = [0u8; 4];
        b.copy_from_slice(&bytes[41 + 4 * i..45 + 4 * i]);
        u32::from_le_bytes(b) as u64
    };
    let (points, levels, finest_count) = (word(0), word(1), word(2));
    if levels == 0 || levels > 16 {
        return Err(bad(format!("header says {levels} levels (1..=16)")));
    }
    let words = points + levels * finest_count;
    // zlib cannot compress better than about 1032:1: a larger claim is a lie.
    if words * 4 > (bytes.len() as u64).saturating_mul(1100) + 1024 {
        return Err(bad(format!(
            "header says {points} points and {finest_count} segments, more than its {} bytes can hold",
            bytes.len()
        )));
    }
    let mut data = Vec::with_capacity((words * 4) as usize);
    flate2::read::ZlibDecoder::new(&bytes[HEADER_LEN..])
        .take(words * 4 + 1)
        .read_to_end(&mut data)
        .map_err(|e| bad(format!("compressed data: {e}")))?;
    if data.len() as u64 != words * 4 {
        return Err(bad(format!(
            "{} bytes of segments where the header needs {}",
            data.len(),
            words * 4
        )));
    }
    let all: Vec<u32> = data
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    let (finest, rest) = all.split_at(points as usize);
    let maps = rest
        .chunks(finest_count.max(1) as usize)
        .take(levels as usize)
        .map(<[u32]>::to_vec)
        .collect::<Vec<_>>();
    let maps = if finest_count == 0 {
        vec![Vec::new(); levels as usize]
    } else {
        maps
    };
    Superpoints::from_parts(finest.to_vec(), maps)
        .map(Some)
        .ok_or_else(|| bad("a segment id is out of range".into()))
}

/// Read the cache of `cloud` if it exists and matches `key`: `Ok(None)` when missing or stale.
pub fn load(cloud: &Path, key: &[u8; 32]) -> Result<Option<Superpoints>, SuperpointCacheError> {
    let path = cache_path(cloud);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(SuperpointCacheError::Read {
                path,
                reason: e.to_string(),
            })
        }
    };
    from_bytes(&bytes, key, &path)
}

/// Write the cache of `cloud` atomically.
pub fn store(
    cloud: &Path,
    key: &[u8; 32],
    superpoints: &Superpoints,
) -> Result<(), SuperpointCacheError> {
    let path = cache_path(cloud);
    crate::io::atomic::write_bytes_atomic(&path, &to_bytes(superpoints, key)).map_err(|e| {
        SuperpointCacheError::Write {
            path: path.clone(),
            reason: e.to_string(),
        }
    })
}

/// The superpoints of the cloud in `cloud` (a file path): the cache beside it when it holds these
/// positions, colours and settings, else computed and stored there. A cache that cannot be read
/// or written is logged and bypassed: it never stops the computation.
pub fn load_or_compute(
    cloud: &Path,
    positions: &[[f32; 3]],
    colors: &[[u8; 3]],
    settings: &SuperpointSettings,
    progress: &crate::progress::Progress,
) -> Result<(Superpoints, CacheUse), super::SuperpointError> {
    // ScanNet's own segments (segs.json beside a *_vh_clean_2.ply) are the superpoints there.
    if let Some(files) = crate::io::scannet::scannet_files(cloud) {
        if let Some(segs) = &files.segs {
            let s = crate::io::scannet::read_scannet_segments(
                segs,
                files.aggregation.as_deref(),
                positions.len(),
            )?;
            if let Some(sp) = Superpoints::from_scannet(&s) {
                return Ok((sp, CacheUse::ScanNet));
            }
        }
    }
    let key = cache_key(positions, colors, settings);
    match load(cloud, &key) {
        Ok(Some(sp)) if sp.len() == positions.len() => return Ok((sp, CacheUse::Reused)),
        Ok(_) => {}
        Err(e) => log::warn!("{e}; computing the superpoints again"),
    }
    let sp = super::compute(positions, colors, settings, progress)?;
    if let Err(e) = store(cloud, &key, &sp) {
        log::warn!("{e}");
    }
    Ok((sp, CacheUse::Computed))
}

/// Whether [`load_or_compute`] reused the cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CacheUse {
    Reused,
    Computed,
    /// ScanNet's segs.json (and aggregation.json instances) beside the mesh.
    ScanNet,
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::super::compute;
    use super::*;
    use crate::progress::Progress;

    fn cloud() -> (Vec<[f32; 3]>, Vec<[u8; 3]>) {
        let p: Vec<[f32; 3]> = (0..400)
            .map(|i| [(i % 20) as f32 * 0.01, (i / 20) as f32 * 0.01, 0.0])
            .collect();
        let c = p
            .iter()
            .map(|q| if q[0] < 0.1 { [250, 0, 0] } else { [0, 0, 250] })
            .collect();
        (p, c)
    }

    #[test]
    fn round_trip_and_stale_keys() {
        let (p, c) = cloud();
        let s = SuperpointSettings::default();
        let sp = compute(&p, &c, &s, &Progress::new()).unwrap();
        let key = cache_key(&p, &c, &s);
        let bytes = to_bytes(&sp, &key);
        let path = Path::new("x.ply.superpoints");
        assert_eq!(from_bytes(&bytes, &key, path).unwrap(), Some(sp.clone()));
        // another cloud or other settings give another key: the cache is not used
        let mut moved = p.clone();
        moved[3][2] = 0.5;
        assert_ne!(cache_key(&moved, &c, &s), key);
        let coarser = SuperpointSettings {
            threshold: 2.0,
            ..s
        };
        assert_ne!(cache_key(&p, &c, &coarser), key);
        assert_eq!(
            from_bytes(&bytes, &cache_key(&moved, &c, &s), path).unwrap(),
            None
        );
    }

    #[test]
    fn damaged_caches_are_errors_not_panics() {
        let (p, c) = cloud();
        let s = SuperpointSettings::default();
        let sp = compute(&p, &c, &s, &Progress::new()).unwrap();
        let key = cache_key(&p, &c, &s);
        let bytes = to_bytes(&sp, &key);
        let path = Path::new("x.superpoints");
        for cut in 0..bytes.len() {
            assert!(from_bytes(&bytes[..cut], &key, path).is_err(), "cut {cut}");
        }
        // a header claiming 2^32 points in a few bytes is refused before allocating
        let mut lying = bytes[..HEADER_LEN].to_vec();
        lying[41..45].copy_from_slice(&u32::MAX.to_le_bytes());
        lying.extend_from_slice(&bytes[HEADER_LEN..]);
        let err = from_bytes(&lying, &key, path).unwrap_err();
        assert!(err.to_string().contains("more than its"), "{err}");
    }

    #[test]
    fn store_and_load_beside_the_cloud() {
        let dir = tempfile::tempdir().unwrap();
        let cloud_path = dir.path().join("room.ply");
        assert_eq!(
            cache_path(&cloud_path),
            dir.path().join("room.ply.superpoints")
        );
        let (p, c) = cloud();
        let s = SuperpointSettings::default();
        let key = cache_key(&p, &c, &s);
        assert_eq!(load(&cloud_path, &key).unwrap(), None);
        let sp = compute(&p, &c, &s, &Progress::new()).unwrap();
        store(&cloud_path, &key, &sp).unwrap();
        assert_eq!(load(&cloud_path, &key).unwrap(), Some(sp.clone()));
        let progress = Progress::new();
        let (again, used) = load_or_compute(&cloud_path, &p, &c, &s, &progress).unwrap();
        assert_eq!((again, used), (sp, CacheUse::Reused));
        // the cloud changed: recomputed and stored under the new key
        let mut changed = c.clone();
        changed[0] = [0, 255, 0];
        let (_, used) = load_or_compute(&cloud_path, &p, &changed, &s, &progress).unwrap();
        assert_eq!(used, CacheUse::Computed);
        let (_, used) = load_or_compute(&cloud_path, &p, &changed, &s, &progress).unwrap();
        assert_eq!(used, CacheUse::Reused);
    }
}
