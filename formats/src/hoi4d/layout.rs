//! Where things live: `ZY2021080000{1-4}/H*/C*/N*/S*/s*/T*/` sequence folders and the files inside them.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::FormatError;

/// RGB video of a sequence, relative to its folder.
pub const RGB_VIDEO: &str = "align_rgb/image.mp4";
/// 16-bit depth video (mm), relative to the sequence folder.
pub const DEPTH_VIDEO: &str = "align_depth/depth_video.avi";
/// Action segmentation, relative to the sequence folder.
pub const ACTION_JSON: &str = "action/color.json";
/// Motion-segmentation masks: `2Dseg/<subfolder>/<frame:05d>.png`.
pub const SEG_DIR: &str = "2Dseg";
/// Object poses: `objpose/<frame>.json`.
pub const OBJPOSE_DIR: &str = "objpose";
/// Under the dataset root: `camera_params/<camera>/intrin.npy`.
pub const CAMERA_PARAMS_DIR: &str = "camera_params";
/// Under the dataset root: `definitions/motion segmentation/label.csv` and `definitions/task/task_definitions.csv`.
pub const DEFINITIONS_DIR: &str = "definitions";
pub const LABEL_CSV: &str = "motion segmentation/label.csv";
pub const TASK_CSV: &str = "task/task_definitions.csv";
/// Under the dataset root: `Hand_pose/handpose_{left,right}_hand/<sequence id>/<frame>.pickle`.
pub const HAND_POSE_DIR: &str = "Hand_pose";

/// A sequence's identity: its seven path components, kept as written (`N09`, `s03` are zero-padded in the
/// release, and the id must round-trip).
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SequenceId {
    /// `ZY2021080000X`, the camera.
    pub camera: String,
    pub human: String,
    pub category: String,
    pub instance: String,
    pub room: String,
    pub layout: String,
    pub task: String,
}

impl SequenceId {
    /// An id in the release's spelling: `ZY2021080000{camera}/H{h}/C{c}/N{n:02}/S{s}/s{layout:02}/T{t}`.
    pub fn new(camera: u32, human: u32, category: u32, instance: u32, room: u32, layout: u32, task: u32) -> Self {
        SequenceId {
            camera: format!("ZY2021080000{camera}"),
            human: format!("H{human}"),
            category: format!("C{category}"),
            instance: format!("N{instance:02}"),
            room: format!("S{room}"),
            layout: format!("s{layout:02}"),
            task: format!("T{task}"),
        }
    }

    /// Parses `ZY…/H…/C…/N…/S…/s…/T…` (the form in `release.txt`).
    pub fn parse(s: &str) -> Option<Self> {
        let parts: Vec<&str> = s.trim_matches('/').split('/').collect();
        Self::from_components(&parts)
    }

    /// The id of a folder whose last seven path components follow the layout.
    pub fn from_dir(dir: &Path) -> Option<Self> {
        let comps: Vec<String> = dir.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
        let tail: Vec<&str> = comps.iter().rev().take(7).rev().map(String::as_str).collect();
        Self::from_components(&tail)
    }

    fn from_components(parts: &[&str]) -> Option<Self> {
        let [camera, human, category, instance, room, layout, task] = parts else { return None };
        let ok = camera.strip_prefix("ZY").is_some_and(all_digits)
            && [(human, "H"), (category, "C"), (instance, "N"), (room, "S"), (layout, "s"), (task, "T")]
                .iter()
                .all(|(p, prefix)| p.strip_prefix(prefix).is_some_and(all_digits));
        ok.then(|| SequenceId {
            camera: camera.to_string(),
            human: human.to_string(),
            category: category.to_string(),
            instance: instance.to_string(),
            room: room.to_string(),
            layout: layout.to_string(),
            task: task.to_string(),
        })
    }

    /// `5` for `C5`.
    pub fn category_number(&self) -> u32 {
        self.category[1..].parse().expect("checked digits")
    }

    /// `1` for `T1`.
    pub fn task_number(&self) -> u32 {
        self.task[1..].parse().expect("checked digits")
    }

    /// The sequence folder under a dataset root.
    pub fn dir_under(&self, root: &Path) -> PathBuf {
        root.join(self.to_string())
    }
}

fn all_digits(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit())
}

impl fmt::Display for SequenceId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let SequenceId { camera, human, category, instance, room, layout, task } = self;
        write!(f, "{camera}/{human}/{category}/{instance}/{room}/{layout}/{task}")
    }
}

/// A sequence folder found on disk.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct SequenceDir {
    pub id: SequenceId,
    pub dir: PathBuf,
}

impl SequenceDir {
    /// The dataset root: the folder holding `ZY…` (seven levels up).
    pub fn dataset_root(&self) -> PathBuf {
        self.dir.ancestors().nth(7).map(Path::to_path_buf).unwrap_or_default()
    }
}

/// All sequence folders under `root` (or `root` itself when it is one), sorted by id. A sequence folder
/// matches the seven-level layout and holds `align_rgb/` or `action/`. `Hand_pose/` trees mirror the
/// layout and are skipped.
pub fn find_sequences(root: &Path) -> Result<Vec<SequenceDir>, FormatError> {
    let root_abs = std::path::absolute(root).map_err(|e| FormatError::io(root, e))?;
    if !root_abs.is_dir() {
        return Err(FormatError::layout(root, "not a directory"));
    }
    let mut out = Vec::new();
    walk(&root_abs, 0, &mut out)?;
    out.sort();
    if out.is_empty() {
        return Err(FormatError::layout(
            root,
            "no HOI4D sequence folders (ZY2021080000X/H*/C*/N*/S*/s*/T* holding align_rgb/ or action/)",
        ));
    }
    Ok(out)
}

fn is_sequence(dir: &Path) -> Option<SequenceId> {
    let id = SequenceId::from_dir(dir)?;
    (dir.join("align_rgb").is_dir() || dir.join("action").is_dir()).then_some(id)
}

fn walk(dir: &Path, depth: usize, out: &mut Vec<SequenceDir>) -> Result<(), FormatError> {
    if let Some(id) = is_sequence(dir) {
        out.push(SequenceDir { id, dir: dir.to_path_buf() });
        return Ok(());
    }
    // The layout is seven levels deep; a few more allow a root above the dataset root.
    if depth > 10 {
        return Ok(());
    }
    let entries = std::fs::read_dir(dir).map_err(|e| FormatError::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| FormatError::io(dir, e))?;
        let name = entry.file_name();
        let skip = [HAND_POSE_DIR, CAMERA_PARAMS_DIR, DEFINITIONS_DIR].iter().any(|s| name == *s);
        if !skip && entry.file_type().map_err(|e| FormatError::io(entry.path(), e))?.is_dir() {
            walk(&entry.path(), depth + 1, out)?;
        }
    }
    Ok(())
}

/// The first `rel` found in `start` or one of its ancestors (at most `levels` up).
pub fn find_upwards(start: &Path, rel: &str, levels: usize) -> Option<PathBuf> {
    start.ancestors().take(levels + 1).map(|a| a.join(rel)).find(|p| p.exists())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_parse_print_and_reject() {
        let s = "ZY20210800004/H4/C8/N14/S71/s03/T2";
        let id = SequenceId::parse(s).unwrap();
        assert_eq!(id.to_string(), s);
        assert_eq!((id.category_number(), id.task_number()), (8, 2));
        assert_eq!(SequenceId::new(4, 4, 8, 14, 71, 3, 2), id);
        assert_eq!(SequenceId::from_dir(Path::new("/data/HOI4D").join(s).as_path()), Some(id));
        for bad in ["ZY1/H1/C1/N1/S1/s1", "XY1/H1/C1/N1/S1/s1/T1", "ZY1/H1/Cx/N1/S1/s1/T1", "ZY1/H1/C1/N1/S1/S1/T1"] {
            assert_eq!(SequenceId::parse(bad), None, "{bad}");
        }
    }

    #[test]
    fn finds_sequences_but_not_hand_pose_mirrors() {
        let dir = tempfile::tempdir().unwrap();
        let a = "ZY20210800001/H1/C5/N10/S100/s02/T1";
        let b = "ZY20210800002/H2/C7/N03/S56/s01/T2";
        for s in [a, b] {
            std::fs::create_dir_all(dir.path().join(s).join("align_rgb")).unwrap();
        }
        std::fs::create_dir_all(dir.path().join("Hand_pose/handpose_right_hand").join(a).join("action")).unwrap();
        std::fs::create_dir_all(dir.path().join("ZY20210800001/H1/C5/N10/S100/s02/T9")).unwrap(); // empty: not one
        let found = find_sequences(dir.path()).unwrap();
        let ids: Vec<String> = found.iter().map(|s| s.id.to_string()).collect();
        assert_eq!(ids, vec![a, b]);
        assert_eq!(std::path::absolute(dir.path()).unwrap(), found[0].dataset_root());
        // A single sequence folder as the root.
        let one = find_sequences(&dir.path().join(b)).unwrap();
        assert_eq!(one.len(), 1);
        let err = find_sequences(&dir.path().join("ZY20210800001/H1/C5/N10/S100/s02/T9")).unwrap_err();
        assert!(err.to_string().contains("no HOI4D sequence"), "{err}");
    }
}
