//! `2Dseg/<subfolder>/<frame:05d>.png`: colour-coded motion-segmentation masks. Label index `i` is drawn in
//! the PASCAL VOC colour of `i` (0 = background black, 1 = (128,0,0), 2 = (0,128,0), 3 = (128,128,0), ...);
//! what each index means for a category is in `label.csv`.

use std::path::{Path, PathBuf};

use image::{GrayImage, Luma, Rgb, RgbImage};

use super::layout::SEG_DIR;
use crate::EpisodeError;

/// The VOC colour of label `index`: bits of the index spread over the high bits of R, G, B.
pub fn voc_colour(index: u8) -> [u8; 3] {
    let (mut r, mut g, mut b) = (0u8, 0u8, 0u8);
    let mut c = index;
    for j in 0..8 {
        r |= (c & 1) << (7 - j);
        g |= ((c >> 1) & 1) << (7 - j);
        b |= ((c >> 2) & 1) << (7 - j);
        c >>= 3;
    }
    [r, g, b]
}

/// The label whose VOC colour is `rgb`, if any (the map is a bijection onto its 256 colours).
pub fn voc_index([r, g, b]: [u8; 3]) -> Option<u8> {
    let mut idx = 0u32;
    for j in 0..8 {
        let bit = |v: u8| u32::from((v >> (7 - j)) & 1);
        idx |= (bit(r) | bit(g) << 1 | bit(b) << 2) << (3 * j);
    }
    u8::try_from(idx).ok()
}

/// The mask subfolder of a sequence: `mask` if present, else `shift_mask`, else the first (by name) that
/// holds PNGs.
pub fn seg_subdir(seq_dir: &Path) -> Option<PathBuf> {
    let base = seq_dir.join(SEG_DIR);
    for name in ["mask", "shift_mask"] {
        if base.join(name).is_dir() {
            return Some(base.join(name));
        }
    }
    let mut dirs: Vec<PathBuf> =
        std::fs::read_dir(&base).ok()?.flatten().map(|e| e.path()).filter(|p| p.is_dir()).collect();
    dirs.sort();
    dirs.into_iter().find(|d| {
        std::fs::read_dir(d)
            .is_ok_and(|mut it| it.any(|e| e.is_ok_and(|e| e.path().extension().is_some_and(|x| x == "png"))))
    })
}

/// `<dir>/<frame:05d>.png`.
pub fn mask_path(dir: &Path, frame: usize) -> PathBuf {
    dir.join(format!("{frame:05}.png"))
}

/// Reads a mask PNG as a label map (one byte per pixel, the label index). A colour that is not the VOC
/// colour of a label `0..=max_label` is an error naming the file, the pixel and the colour — unless
/// `lenient`, where it becomes background.
pub fn read_label_png(path: &Path, max_label: u8, lenient: bool) -> Result<GrayImage, EpisodeError> {
    let p = path.display().to_string();
    let img = image::open(path).map_err(|e| EpisodeError::new(&p, "2Dseg", e.to_string()))?.to_rgb8();
    let mut out = GrayImage::new(img.width(), img.height());
    // Masks hold a handful of colours: remember the last lookup.
    let mut last: Option<([u8; 3], u8)> = None;
    for (x, y, Rgb(c)) in img.enumerate_pixels() {
        let label = match last {
            Some((lc, l)) if lc == *c => l,
            _ => {
                let l = match voc_index(*c).filter(|&i| i <= max_label) {
                    Some(i) => i,
                    None if lenient => 0,
                    None => {
                        let what = match voc_index(*c) {
                            Some(i) => format!("VOC label {i}, but this category defines labels 1..={max_label}"),
                            None => "not a VOC colour-map colour".to_string(),
                        };
                        return Err(EpisodeError::new(
                            &p,
                            "2Dseg",
                            format!("pixel ({x}, {y}) has colour {c:?}: {what}"),
                        ));
                    }
                };
                last = Some((*c, l));
                l
            }
        };
        out.put_pixel(x, y, Luma([label]));
    }
    Ok(out)
}

/// Writes a label map as a VOC-coloured RGB PNG (lossless), atomically.
pub fn write_label_png(path: &Path, labels: &GrayImage) -> Result<(), image::ImageError> {
    let rgb = RgbImage::from_fn(labels.width(), labels.height(), |x, y| Rgb(voc_colour(labels.get_pixel(x, y)[0])));
    let bytes = raap_geometry::png::encode(&rgb)?;
    raap_schemas::write_atomic(path, |f| std::io::Write::write_all(f, &bytes)).map_err(image::ImageError::IoError)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn voc_colours_match_the_reference_map() {
        // The first entries of the PASCAL VOC palette.
        let expected = [[0, 0, 0], [128, 0, 0], [0, 128, 0], [128, 128, 0], [0, 0, 128], [128, 0, 128], [0, 128, 128]];
        for (i, c) in expected.iter().enumerate() {
            assert_eq!(voc_colour(i as u8), *c, "label {i}");
        }
        assert_eq!(voc_colour(8), [64, 0, 0]);
        assert_eq!(voc_colour(255), [224, 224, 192]);
        for i in 0..=255u8 {
            assert_eq!(voc_index(voc_colour(i)), Some(i));
        }
        assert_eq!(voc_index([255, 255, 255]), None);
        assert_eq!(voc_index([1, 0, 0]), None);
    }

    #[test]
    fn label_png_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let labels = GrayImage::from_fn(20, 10, |x, _| Luma([(x / 7) as u8]));
        let path = mask_path(dir.path(), 7);
        assert!(path.ends_with("00007.png"));
        write_label_png(&path, &labels).unwrap();
        assert_eq!(read_label_png(&path, 2, false).unwrap(), labels);
        let err = read_label_png(&path, 1, false).unwrap_err();
        assert!(err.reason.contains("VOC label 2") && err.path.ends_with("00007.png"), "{err}");

        let mut bad = RgbImage::new(4, 4);
        bad.put_pixel(2, 3, Rgb([200, 10, 10]));
        let bad_path = dir.path().join("00001.png");
        bad.save(&bad_path).unwrap();
        let err = read_label_png(&bad_path, 5, false).unwrap_err();
        assert!(err.reason.contains("pixel (2, 3)") && err.reason.contains("not a VOC"), "{err}");
        assert_eq!(read_label_png(&bad_path, 5, true).unwrap(), GrayImage::new(4, 4));
    }

    #[test]
    fn prefers_mask_then_shift_mask_then_any() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(seg_subdir(dir.path()), None);
        let other = dir.path().join("2Dseg/other");
        std::fs::create_dir_all(&other).unwrap();
        assert_eq!(seg_subdir(dir.path()), None, "no PNGs yet");
        write_label_png(&mask_path(&other, 0), &GrayImage::new(2, 2)).unwrap();
        assert_eq!(seg_subdir(dir.path()), Some(other));
        std::fs::create_dir_all(dir.path().join("2Dseg/shift_mask")).unwrap();
        assert_eq!(seg_subdir(dir.path()), Some(dir.path().join("2Dseg/shift_mask")));
        std::fs::create_dir_all(dir.path().join("2Dseg/mask")).unwrap();
        assert_eq!(seg_subdir(dir.path()), Some(dir.path().join("2Dseg/mask")));
    }
}
