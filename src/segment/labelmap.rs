//! Label-map PNG files: `masks/<segmenter>/<frame stem>.png` is an 8-bit greyscale PNG at frame
//! resolution whose value is the final label id (0 = unlabeled, 1..=11); colour previews paint
//! each id with its label colour. Not for source classes or imported foreign formats (see import).

use std::path::Path;

use image::{GrayImage, ImageBuffer, Luma, RgbImage};

use super::SegmentError;
use crate::labels::LabelTable;
use crate::scene::LabelImage;

fn encode_png<P: image::Pixel<Subpixel = u8> + image::PixelWithColorType>(
    img: &ImageBuffer<P, Vec<u8>>,
    path: &Path,
) -> Result<Vec<u8>, SegmentError> {
    let mut bytes = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut bytes),
        image::ImageFormat::Png,
    )
    .map_err(|e| SegmentError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok(bytes)
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SegmentError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| SegmentError::Write {
            path: dir.to_path_buf(),
            reason: e.to_string(),
        })?;
    }
    crate::io::atomic::write_bytes_atomic(path, bytes).map_err(|e| SegmentError::Write {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Write a label map as 8-bit grey PNG (value = final label id), atomically.
pub fn write_label_map(path: &Path, labels: &LabelImage) -> Result<(), SegmentError> {
    let img: GrayImage = ImageBuffer::from_raw(labels.width, labels.height, labels.labels.clone())
        .ok_or_else(|| SegmentError::Write {
            path: path.to_path_buf(),
            reason: "label map size does not match its data".into(),
        })?;
    write_atomic(path, &encode_png(&img, path)?)
}

/// Decoded bytes allowed per byte of an image file. Deflate packs at most 1032:1, and a 1-bit
/// palette PNG expands 24x into RGB, so no real file comes near; a tiny file whose header claims
/// huge dimensions is refused before anything is allocated.
pub const MAX_DECODE_RATIO: u64 = 1 << 15;

/// Decode an image by its content, not its extension (frames and masks may be misnamed).
pub fn decode_image(path: &Path) -> Result<image::DynamicImage, SegmentError> {
    let bytes = std::fs::read(path).map_err(|source| SegmentError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    decode_image_bytes(&bytes, path)
}

/// [`decode_image`] on the bytes of a file (`path` only names it in messages). The decoder may
/// allocate at most [`MAX_DECODE_RATIO`] times the file size (plus 1 MiB).
pub fn decode_image_bytes(bytes: &[u8], path: &Path) -> Result<image::DynamicImage, SegmentError> {
    let image_err = |e: image::ImageError| SegmentError::Image {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|source| SegmentError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    let mut limits = image::Limits::default();
    let bound = (bytes.len() as u64)
        .saturating_mul(MAX_DECODE_RATIO)
        .saturating_add(1 << 20);
    let max_alloc = limits.max_alloc.map_or(bound, |m| m.min(bound));
    limits.max_alloc = Some(max_alloc);
    reader.limits(limits);
    reader.decode().map_err(|e| match e {
        image::ImageError::Limits(_) => {
            let size = image::ImageReader::new(std::io::Cursor::new(bytes))
                .with_guessed_format()
                .ok()
                .and_then(|r| r.into_dimensions().ok())
                .map_or_else(String::new, |(w, h)| format!(" of {w} x {h} pixels"));
            SegmentError::Image {
                path: path.to_path_buf(),
                reason: format!(
                    "the image{size} needs more than {max_alloc} bytes, more than a {}-byte file can hold",
                    bytes.len()
                ),
            }
        }
        e => image_err(e),
    })
}

/// Read a label map written by [`write_label_map`] (any 8-bit grey PNG; ids above the table's
/// largest id are kept as they are and drawn black).
pub fn read_label_map(path: &Path) -> Result<LabelImage, SegmentError> {
    let img = decode_image(path)?;
    match img {
        image::DynamicImage::ImageLuma8(g) => Ok(LabelImage {
            width: g.width(),
            height: g.height(),
            labels: g.into_raw(),
        }),
        other => Err(SegmentError::Mask {
            path: path.to_path_buf(),
            reason: format!(
                "a label map must be 8-bit greyscale, this is {:?}",
                other.color()
            ),
        }),
    }
}

/// Colour preview of a label map: each pixel painted with its label colour (unlabeled black).
pub fn preview(labels: &LabelImage, table: &LabelTable) -> RgbImage {
    let palette: Vec<[u8; 3]> = (0..=255u32).map(|id| table.color(id)).collect();
    let mut data = Vec::with_capacity(labels.labels.len() * 3);
    for &l in &labels.labels {
        data.extend_from_slice(&palette[l as usize]);
    }
    RgbImage::from_raw(labels.width, labels.height, data)
        .unwrap_or_else(|| RgbImage::new(labels.width, labels.height))
}

/// Write the colour preview of a label map as PNG, atomically.
pub fn write_preview(
    path: &Path,
    labels: &LabelImage,
    table: &LabelTable,
) -> Result<(), SegmentError> {
    write_atomic(path, &encode_png(&preview(labels, table), path)?)
}

/// Write any RGB image (overlay frames) as PNG or JPEG by extension, atomically.
pub fn write_rgb(path: &Path, img: &RgbImage) -> Result<(), SegmentError> {
    let format = image::ImageFormat::from_path(path).unwrap_or(image::ImageFormat::Png);
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), format)
        .map_err(|e| SegmentError::Write {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    write_atomic(path, &bytes)
}

/// Pixels per final label id (index = id).
pub fn label_histogram(labels: &LabelImage) -> [usize; 256] {
    let mut h = [0usize; 256];
    for &l in &labels.labels {
        h[l as usize] += 1;
    }
    h
}

/// Decode a frame image by content (frames may carry a misleading extension).
pub fn read_frame(path: &Path) -> Result<RgbImage, SegmentError> {
    let img = decode_image(path)?;
    Ok(img.to_rgb8())
}

/// Grey image of a label map (for callers that want an `image` buffer).
pub fn to_gray(labels: &LabelImage) -> GrayImage {
    ImageBuffer::from_fn(labels.width, labels.height, |x, y| {
        Luma([labels.get(x, y).unwrap_or(0)])
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn label_map_round_trip_and_preview_colours() {
        let dir = tempfile::tempdir().unwrap();
        let mut l = LabelImage::new(5, 3);
        l.set(0, 0, 1);
        l.set(4, 2, 11);
        l.set(2, 1, 7);
        let p = dir.path().join("m/a.png");
        write_label_map(&p, &l).unwrap();
        assert_eq!(read_label_map(&p).unwrap(), l);
        let t = LabelTable::builtin();
        let pv = preview(&l, &t);
        assert_eq!(pv.get_pixel(0, 0).0, t.color(1));
        assert_eq!(pv.get_pixel(4, 2).0, t.color(11));
        assert_eq!(pv.get_pixel(1, 1).0, [0, 0, 0]);
        let h = label_histogram(&l);
        assert_eq!((h[0], h[1], h[7], h[11]), (12, 1, 1, 1));
        std::fs::write(dir.path().join("bad.png"), b"not a png").unwrap();
        let e = read_label_map(&dir.path().join("bad.png"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.png"), "{e}");
    }
}
