//! `objpose/<frame>.json`: per-frame object (part) poses. Files are named `0.json` or `00000.json`; the
//! list is `dataList` or `objects`; each item has `label`, `center{x,y,z}` (translation), `rotation{x,y,z}`
//! (Euler XYZ, rad, as the dataset's own loader reads it) and `dimensions{length,width,height}` (scale).

use std::io::Write;
use std::path::{Path, PathBuf};

use raap_schemas::write_atomic;
use serde::{Deserialize, Serialize};

use crate::EpisodeError;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Xyz {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Dimensions {
    pub length: f64,
    pub width: f64,
    pub height: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjPose {
    pub label: String,
    pub center: Xyz,
    pub rotation: Xyz,
    pub dimensions: Dimensions,
}

/// How the writer names files and which list key it uses (both occur in the release).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ObjPoseStyle {
    /// `0.json` with `dataList`.
    #[default]
    PlainDataList,
    /// `00000.json` with `objects`.
    PaddedObjects,
}

#[derive(Deserialize)]
struct FileBody {
    #[serde(rename = "dataList")]
    data_list: Option<Vec<ObjPose>>,
    objects: Option<Vec<ObjPose>>,
}

/// The pose file of `frame` in `dir` under either naming, if present.
pub fn objpose_path(dir: &Path, frame: usize) -> Option<PathBuf> {
    [format!("{frame}.json"), format!("{frame:05}.json")].into_iter().map(|n| dir.join(n)).find(|p| p.is_file())
}

/// Reads the poses of `frame` (either naming, either list key).
pub fn read_objpose(dir: &Path, frame: usize) -> Result<Vec<ObjPose>, EpisodeError> {
    let d = dir.display().to_string();
    let path = objpose_path(dir, frame)
        .ok_or_else(|| EpisodeError::new(&d, "objpose", format!("neither {frame}.json nor {frame:05}.json")))?;
    let p = path.display().to_string();
    let text = std::fs::read_to_string(&path).map_err(|e| EpisodeError::new(&p, "objpose", e.to_string()))?;
    let body: FileBody =
        serde_json::from_str(&text).map_err(|e| EpisodeError::new(&p, "dataList/objects", e.to_string()))?;
    body.data_list
        .or(body.objects)
        .ok_or_else(|| EpisodeError::new(&p, "dataList/objects", "neither `dataList` nor `objects`"))
}

/// Writes the poses of `frame` into `dir` in `style`, atomically.
pub fn write_objpose(dir: &Path, frame: usize, poses: &[ObjPose], style: ObjPoseStyle) -> std::io::Result<()> {
    let (name, key) = match style {
        ObjPoseStyle::PlainDataList => (format!("{frame}.json"), "dataList"),
        ObjPoseStyle::PaddedObjects => (format!("{frame:05}.json"), "objects"),
    };
    let v = serde_json::json!({ key: poses });
    let bytes = serde_json::to_vec_pretty(&v).map_err(std::io::Error::other)?;
    write_atomic(&dir.join(name), |f| f.write_all(&bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose() -> ObjPose {
        ObjPose {
            label: "Bottle".into(),
            center: Xyz { x: 0.1, y: -0.2, z: 0.7 },
            rotation: Xyz { x: 0.0, y: 1.5, z: 0.25 },
            dimensions: Dimensions { length: 0.07, width: 0.07, height: 0.21 },
        }
    }

    #[test]
    fn both_namings_and_keys_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        write_objpose(dir.path(), 3, &[pose()], ObjPoseStyle::PlainDataList).unwrap();
        write_objpose(dir.path(), 12, &[pose(), pose()], ObjPoseStyle::PaddedObjects).unwrap();
        assert!(dir.path().join("3.json").is_file() && dir.path().join("00012.json").is_file());
        assert_eq!(read_objpose(dir.path(), 3).unwrap(), vec![pose()]);
        assert_eq!(read_objpose(dir.path(), 12).unwrap().len(), 2);
        // A release-style file with extra keys (ignored).
        std::fs::write(
            dir.path().join("00004.json"),
            r#"{"version":"1.0","objects":[{"label":"Bottle","id":1,"center":{"x":1,"y":2,"z":3},
                "rotation":{"x":0,"y":0,"z":0},"dimensions":{"length":1,"width":2,"height":3}}]}"#,
        )
        .unwrap();
        assert_eq!(read_objpose(dir.path(), 4).unwrap()[0].center, Xyz { x: 1.0, y: 2.0, z: 3.0 });
    }

    #[test]
    fn bad_files_are_named() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(read_objpose(dir.path(), 0).unwrap_err().field, "objpose");
        std::fs::write(dir.path().join("0.json"), r#"{"list":[]}"#).unwrap();
        let err = read_objpose(dir.path(), 0).unwrap_err();
        assert!(err.path.ends_with("0.json") && err.field == "dataList/objects", "{err}");
        std::fs::write(dir.path().join("1.json"), r#"{"dataList":[{"label":"x"}]}"#).unwrap();
        assert!(read_objpose(dir.path(), 1).unwrap_err().reason.contains("center"));
    }
}
