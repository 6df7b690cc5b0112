//! RAM's released retrieval memory: `assets/data/{droid,HOI4D,customize}/<task_with_underscores>/<task>_new.pkl`,
//! each a pickle of a dict holding **one demonstration**: `img` (the full frame, uint8 H×W×3), `traj` ((x, y)
//! points in crop pixels), `masked_img` and `mask` (crop-sized uint8 H×W×3, background 255), `name` (the
//! source episode). Dicts of parallel lists are read too ([`layout`]).
//!
//! The crop offset is not stored: it is recovered by finding where `masked_img`'s object pixels occur in
//! `img` ([`find_crop_offset`]). Channel order is taken as stored (RGB).

use std::path::{Path, PathBuf};

use image::RgbImage;

pub mod layout;
mod offset;
mod write;

pub use layout::{Layout, entries_from_value};
pub use offset::find_crop_offset;
pub use write::{entries_to_value, entry_to_value, make_entry, write_ram_pkl, write_ram_pkl_lists};

use crate::pickle::unpickle;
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

/// `<task>_new.pkl` (or its folder) → task text with spaces.
pub fn task_from_path(path: &Path) -> String {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or_default();
    let stem = stem.strip_suffix("_new").unwrap_or(stem);
    stem.replace('_', " ").trim().to_string()
}

/// `at` names the demonstration in errors and in the candidate's `episode_path` (`file.pkl`, or
/// `file.pkl#i` in the lists layout).
pub fn entry_to_candidate(entry: RamEntry, at: &str, pkl: &Path, episode_id: &str) -> Result<Candidate, EpisodeError> {
    if entry.mask.dimensions() != entry.masked_img.dimensions() {
        return Err(EpisodeError::new(
            at,
            "mask",
            format!("{:?} vs masked_img {:?}", entry.mask.dimensions(), entry.masked_img.dimensions()),
        ));
    }
    if entry.traj.is_empty() {
        return Err(EpisodeError::new(at, "traj", "no points"));
    }
    let (ox, oy) =
        find_crop_offset(&entry.img, &entry.masked_img).map_err(|e| EpisodeError::new(at, "masked_img", e))?;
    let (w, h) = entry.masked_img.dimensions();
    let mask = offset::frame_mask(&entry, (ox, oy));
    let trajectory_px = entry.traj.iter().map(|p| [(p[0] + ox as f64) as f32, (p[1] + oy as f64) as f32]).collect();
    Ok(Candidate {
        source: raap_schemas::Source::RamPkl,
        episode_id: episode_id.to_string(),
        episode_path: at.to_string(),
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
pub fn read_entries(path: &Path) -> Result<(Layout, Vec<Result<RamEntry, EpisodeError>>), EpisodeError> {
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
    read_candidates_where(path, &|_| true)
}

/// The `.pkl` files [`read_candidates`] would read under `path`, and the folder their ids are relative to.
pub fn list_pickles(path: &Path) -> Result<(PathBuf, Vec<PathBuf>), FormatError> {
    if path.is_dir() {
        let mut files = Vec::new();
        collect_pkls(path, &mut files)?;
        if files.is_empty() {
            return Err(FormatError::layout(path, "no `*_new.pkl` files"));
        }
        Ok((path.to_path_buf(), files))
    } else if path.is_file() {
        Ok((path.parent().unwrap_or(Path::new("")).to_path_buf(), vec![path.to_path_buf()]))
    } else {
        Err(FormatError::layout(path, "no such file or folder"))
    }
}

/// As [`read_candidates`], for the files `keep` accepts (given their path relative to the root, as in the
/// episode ids), decided before a file is read.
pub fn read_candidates_where(
    path: &Path,
    keep: &dyn Fn(&str) -> bool,
) -> Result<impl Iterator<Item = Result<Candidate, EpisodeError>> + use<>, FormatError> {
    let (root, files) = list_pickles(path)?;
    let files: Vec<PathBuf> =
        files.into_iter().filter(|f| keep(&f.strip_prefix(&root).unwrap_or(f).display().to_string())).collect();
    Ok(files.into_iter().flat_map(move |pkl| {
        let rel = pkl.strip_prefix(&root).unwrap_or(&pkl).display().to_string();
        let items: Vec<Result<Candidate, EpisodeError>> = match read_entries(&pkl) {
            Err(e) => vec![Err(e)],
            Ok((layout, entries)) => entries
                .into_iter()
                .enumerate()
                .map(|(i, entry)| {
                    entry.and_then(|e| {
                        // One demonstration per file: the file names it; in the lists layout, its index too.
                        let (at, id) = match layout {
                            Layout::OneDemonstration => (pkl.display().to_string(), format!("{rel}:{}", e.name)),
                            Layout::ParallelLists => {
                                (format!("{}#{i}", pkl.display()), format!("{rel}#{i}:{}", e.name))
                            }
                        };
                        entry_to_candidate(e, &at, &pkl, &id)
                    })
                })
                .collect(),
        };
        items
    }))
}
