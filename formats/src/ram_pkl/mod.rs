//! RAM's released retrieval memory: `assets/data/{droid,HOI4D,customize}/<task_with_underscores>/<task>_new.pkl`,
//! a pickle of a dict of parallel lists `img` (full frames, uint8 H×W×3), `traj` ((x, y) points in crop
//! pixels), `masked_img` and `mask` (crop-sized uint8, background 255), `name` (the source episode).
//!
//! The crop offset is not stored. RAM cut `masked_img` out of `img` (object pixels copied, the rest white),
//! so the offset is recovered by finding where `masked_img`'s object pixels occur in `img`
//! ([`find_crop_offset`]); ties (flat textures) go to the offset that agrees with RAM's 100 px margin rule
//! (crop = mask box ± 100 px, clipped to the image). Channel order is taken as stored (RGB).

use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage};

mod write;

pub use write::{entries_to_value, make_entry, write_ram_pkl};

use crate::pickle::{NdArray, Value, unpickle};
use crate::{Candidate, EpisodeError, FormatError};

/// RAM's crop margin around the mask box (px).
pub const CROP_MARGIN_PX: u32 = 100;
/// Mean absolute difference per channel (0–255) above which `masked_img` is said not to come from `img`.
pub const MAX_MEAN_ABS_DIFF: f64 = 6.0;

pub const KEYS: [&str; 5] = ["img", "traj", "masked_img", "mask", "name"];

/// One entry of a RAM pickle.
#[derive(Debug, Clone, PartialEq)]
pub struct RamEntry {
    pub img: RgbImage,
    /// (x, y) in crop pixels.
    pub traj: Vec<[f64; 2]>,
    pub masked_img: RgbImage,
    pub mask: RgbImage,
    pub name: String,
}

fn rgb_from_array(a: &NdArray) -> Result<RgbImage, String> {
    if a.dtype.code() != "u1" {
        return Err(format!("expected uint8, found {}", a.dtype.code()));
    }
    let (h, w, gray) = match a.shape.as_slice() {
        [h, w, 3] => (*h, *w, false),
        [h, w] | [h, w, 1] => (*h, *w, true),
        other => return Err(format!("expected H×W×3 (or H×W), found shape {other:?}")),
    };
    let data = a.c_order_data();
    let data = if gray { data.iter().flat_map(|&v| [v, v, v]).collect() } else { data };
    RgbImage::from_raw(w as u32, h as u32, data).ok_or_else(|| "buffer size does not match the shape".into())
}

fn image_at(list: &[Value], i: usize) -> Result<RgbImage, String> {
    match &list[i] {
        Value::Array(a) => rgb_from_array(a),
        other => Err(format!("expected a numpy array, found {}", other.type_name())),
    }
}

fn traj_at(list: &[Value], i: usize) -> Result<Vec<[f64; 2]>, String> {
    let points = list[i].as_seq().ok_or_else(|| format!("expected a list of points, found {}", list[i].type_name()))?;
    points
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let xy: Vec<f64> = match p {
                Value::Array(a) => a.to_f64(),
                other => other.as_seq().unwrap_or(&[]).iter().filter_map(Value::as_f64).collect(),
            };
            match xy.as_slice() {
                [x, y] if x.is_finite() && y.is_finite() => Ok([*x, *y]),
                _ => Err(format!("point {j} is not two finite numbers: {p:?}")),
            }
        })
        .collect()
}

/// Decodes the dict into entries; per-entry failures are returned per entry, a wrong top level as `Err`.
pub fn entries_from_value(v: &Value, path: &str) -> Result<Vec<Result<RamEntry, EpisodeError>>, EpisodeError> {
    let mut lists = Vec::new();
    for key in KEYS {
        let list = v.get(key).and_then(Value::as_seq);
        let list =
            list.ok_or_else(|| EpisodeError::new(path, key, format!("missing list `{key}` in the top-level dict")))?;
        lists.push(list);
    }
    let n = lists[0].len();
    if let Some((key, l)) = KEYS.iter().zip(&lists).find(|(_, l)| l.len() != n) {
        return Err(EpisodeError::new(path, *key, format!("has {} items, `img` has {n}", l.len())));
    }
    Ok((0..n)
        .map(|i| {
            let at = format!("{path}#{i}");
            let fail = |key: &str, reason: String| EpisodeError::new(&at, key, reason);
            let name = match &lists[4][i] {
                Value::Str(s) => s.clone(),
                other => return Err(fail("name", format!("expected str, found {}", other.type_name()))),
            };
            Ok(RamEntry {
                img: image_at(lists[0], i).map_err(|e| fail("img", e))?,
                traj: traj_at(lists[1], i).map_err(|e| fail("traj", e))?,
                masked_img: image_at(lists[2], i).map_err(|e| fail("masked_img", e))?,
                mask: image_at(lists[3], i).map_err(|e| fail("mask", e))?,
                name,
            })
        })
        .collect())
}

fn is_object(p: &image::Rgb<u8>) -> bool {
    p.0 != [255, 255, 255]
}

/// Where `masked_img` sits in `img`: the `(x0, y0)` whose pixels match `masked_img`'s non-white (object)
/// pixels best, in frame pixels.
pub fn find_crop_offset(img: &RgbImage, masked_img: &RgbImage) -> Result<(u32, u32), String> {
    let (w, h) = masked_img.dimensions();
    let (fw, fh) = img.dimensions();
    if w > fw || h > fh || w == 0 || h == 0 {
        return Err(format!("masked_img {w}×{h} does not fit in img {fw}×{fh}"));
    }
    let object: Vec<(u32, u32, [u8; 3])> =
        masked_img.enumerate_pixels().filter(|(_, _, p)| is_object(p)).map(|(x, y, p)| (x, y, p.0)).collect();
    if object.is_empty() {
        return Err("masked_img has no object (all pixels are background white)".into());
    }
    let stride = (object.len() / 256).max(1);
    let samples: Vec<_> = object.iter().step_by(stride).copied().collect();
    let (mut best, mut ties) = (u64::MAX, Vec::new());
    for oy in 0..=fh - h {
        for ox in 0..=fw - w {
            let mut sad = 0u64;
            for &(x, y, p) in &samples {
                let q = img.get_pixel(ox + x, oy + y).0;
                sad += (0..3).map(|c| u64::from(p[c].abs_diff(q[c]))).sum::<u64>();
                if sad > best {
                    break;
                }
            }
            if sad < best {
                (best, ties) = (sad, vec![(ox, oy)]);
            } else if sad == best {
                ties.push((ox, oy));
            }
        }
    }
    let mean = best as f64 / (samples.len() * 3) as f64;
    if mean > MAX_MEAN_ABS_DIFF {
        return Err(format!(
            "masked_img does not occur in img (best mean abs difference {mean:.1} > {MAX_MEAN_ABS_DIFF})"
        ));
    }
    let (bx0, by0) = object.iter().fold((u32::MAX, u32::MAX), |(a, b), &(x, y, _)| (a.min(x), b.min(y)));
    let (bx1, by1) = object.iter().fold((0, 0), |(a, b), &(x, y, _)| (a.max(x + 1), b.max(y + 1)));
    let margin_ok = |&(ox, oy): &(u32, u32)| {
        let axis = |o: u32, b0: u32, b1: u32, size: u32, full: u32| {
            let expect0 = (o + b0).saturating_sub(CROP_MARGIN_PX);
            let expect1 = (o + b1 + CROP_MARGIN_PX).min(full);
            expect0 == o && expect1 == o + size
        };
        axis(ox, bx0, bx1, w, fw) && axis(oy, by0, by1, h, fh)
    };
    Ok(ties.iter().find(|t| margin_ok(t)).copied().unwrap_or(ties[0]))
}

/// The mask in frame pixels (255 = object): RAM's `mask`, its polarity chosen to agree with `masked_img`.
fn frame_mask(entry: &RamEntry, offset: (u32, u32)) -> GrayImage {
    let on = |p: &image::Rgb<u8>| p.0[0] > 127;
    let agree = entry.mask.pixels().zip(entry.masked_img.pixels()).filter(|(m, o)| on(m) == is_object(o)).count();
    let invert = agree * 2 < (entry.mask.width() * entry.mask.height()) as usize;
    let mut out = GrayImage::new(entry.img.width(), entry.img.height());
    for (x, y, p) in entry.mask.enumerate_pixels() {
        if on(p) != invert {
            out.put_pixel(offset.0 + x, offset.1 + y, image::Luma([255]));
        }
    }
    out
}

/// `<task>_new.pkl` (or its folder) → task text with spaces.
pub fn task_from_path(path: &Path) -> String {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
    let stem = stem.strip_suffix("_new").unwrap_or(stem);
    stem.replace('_', " ").trim().to_string()
}

pub fn entry_to_candidate(
    entry: RamEntry,
    index: usize,
    pkl: &Path,
    episode_id: &str,
) -> Result<Candidate, EpisodeError> {
    let at = format!("{}#{index}", pkl.display());
    if entry.mask.dimensions() != entry.masked_img.dimensions() {
        return Err(EpisodeError::new(
            &at,
            "mask",
            format!("{:?} vs masked_img {:?}", entry.mask.dimensions(), entry.masked_img.dimensions()),
        ));
    }
    if entry.traj.is_empty() {
        return Err(EpisodeError::new(&at, "traj", "no points"));
    }
    let (ox, oy) =
        find_crop_offset(&entry.img, &entry.masked_img).map_err(|e| EpisodeError::new(&at, "masked_img", e))?;
    let (w, h) = entry.masked_img.dimensions();
    let mask = frame_mask(&entry, (ox, oy));
    let trajectory_px = entry.traj.iter().map(|p| [(p[0] + ox as f64) as f32, (p[1] + oy as f64) as f32]).collect();
    Ok(Candidate {
        source: raap_schemas::Source::RamPkl,
        episode_id: episode_id.to_string(),
        episode_path: at,
        task: task_from_path(pkl),
        object_category: None,
        frame_index: 0,
        frame: entry.img,
        depth_mm: None,
        intrinsics: None,
        world_from_camera: None,
        trajectory_px,
        mask: Some(mask),
        crop_hint: Some([ox, oy, ox + w, oy + h]),
    })
}

/// Reads and decodes one pickle file.
pub fn read_entries(path: &Path) -> Result<Vec<Result<RamEntry, EpisodeError>>, EpisodeError> {
    let p = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| EpisodeError::new(&p, "file", e.to_string()))?;
    let value = unpickle(&bytes).map_err(|e| EpisodeError::new(&p, "pickle", e.to_string()))?;
    entries_from_value(&value, &p)
}

fn collect_pkls(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), FormatError> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .map_err(|e| FormatError::io(dir, e))?
        .collect::<Result<_, _>>()
        .map_err(|e| FormatError::io(dir, e))?;
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let path = e.path();
        if path.is_dir() {
            collect_pkls(&path, out)?;
        } else if path.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.ends_with("_new.pkl")) {
            out.push(path);
        }
    }
    Ok(())
}

/// Candidates from one `.pkl` file, or from every `*_new.pkl` under a folder (sorted). A pickle that
/// cannot be read (refused global, truncated, wrong layout) is one error and the rest go on.
pub fn read_candidates(
    path: &Path,
) -> Result<impl Iterator<Item = Result<Candidate, EpisodeError>> + use<>, FormatError> {
    let (root, files) = if path.is_dir() {
        let mut files = Vec::new();
        collect_pkls(path, &mut files)?;
        if files.is_empty() {
            return Err(FormatError::layout(path, "no `*_new.pkl` files"));
        }
        (path.to_path_buf(), files)
    } else if path.is_file() {
        (path.parent().unwrap_or(Path::new("")).to_path_buf(), vec![path.to_path_buf()])
    } else {
        return Err(FormatError::layout(path, "no such file or folder"));
    };
    Ok(files.into_iter().flat_map(move |pkl| {
        let rel = pkl.strip_prefix(&root).unwrap_or(&pkl).display().to_string();
        let items: Vec<Result<Candidate, EpisodeError>> = match read_entries(&pkl) {
            Err(e) => vec![Err(e)],
            Ok(entries) => entries
                .into_iter()
                .enumerate()
                .map(|(i, entry)| {
                    entry.and_then(|e| {
                        let id = format!("{rel}#{i}:{}", e.name);
                        entry_to_candidate(e, i, &pkl, &id)
                    })
                })
                .collect(),
        };
        items
    }))
}
