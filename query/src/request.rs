//! What a query asks, read and checked from files or a serve request.

use image::{GrayImage, RgbImage};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Errors in a query's inputs: each names the file or field and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum RequestError {
    #[error("{path}: cannot read image: {reason}")]
    Image { path: PathBuf, reason: String },
    #[error("--box {value:?}: expected x0,y0,x1,y1 in frame pixels with x0 < x1 and y0 < y1{extra}")]
    Box { value: String, extra: String },
    #[error("{path}: mask is {mask_w}x{mask_h}, the image is {img_w}x{img_h}")]
    MaskSize { path: PathBuf, mask_w: u32, mask_h: u32, img_w: u32, img_h: u32 },
    #[error("{path}: mask has no foreground pixel")]
    EmptyMask { path: PathBuf },
    #[error("-k {0}: expected 0..={1}")]
    K(usize, usize),
    #[error("task is empty")]
    EmptyTask,
    #[error(transparent)]
    Depth(#[from] crate::lift3d::DepthInputError),
    #[error("--depth needs --intrinsics (and --intrinsics and --world-from-camera need --depth)")]
    DepthArgs,
}

/// How the object in the query image is found.
#[derive(Debug, Clone)]
pub enum Region {
    /// Segment the image (the engine's segmenter), keep the largest component.
    Segment,
    /// A given mask (non-zero = object), frame-sized.
    Mask(GrayImage),
    /// A given box `[x0, y0, x1, y1)` in frame pixels.
    Box([u32; 4]),
}

/// One query.
#[derive(Debug, Clone)]
pub struct Query {
    pub image: RgbImage,
    pub task: String,
    pub k: usize,
    pub region: Region,
    /// Depth, intrinsics and pose: with them the answer is also lifted to 3D.
    pub depth: Option<crate::lift3d::DepthInput>,
}

/// A query as JSON over the serve socket (paths on this machine).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QueryFiles {
    pub image: PathBuf,
    pub task: String,
    #[serde(default = "default_k")]
    pub k: usize,
    #[serde(default)]
    pub mask: Option<PathBuf>,
    #[serde(default, rename = "box")]
    pub bbox: Option<String>,
    #[serde(default)]
    pub viz: Option<PathBuf>,
    /// 16-bit PNG depth (mm), frame-sized: lifts the answer to 3D (needs `intrinsics`).
    #[serde(default)]
    pub depth: Option<PathBuf>,
    /// Intrinsics JSON (px).
    #[serde(default)]
    pub intrinsics: Option<PathBuf>,
    /// Row-major 4×4 `world_from_camera` JSON: the 3D answer also in the world (robot base) frame.
    #[serde(default)]
    pub world_from_camera: Option<PathBuf>,
}

pub fn default_k() -> usize {
    3
}

pub fn read_rgb(path: &Path) -> Result<RgbImage, RequestError> {
    image::open(path)
        .map(|i| i.to_rgb8())
        .map_err(|e| RequestError::Image { path: path.to_path_buf(), reason: e.to_string() })
}

/// Parses `x0,y0,x1,y1` and checks it lies in a `w`×`h` image.
pub fn parse_box(value: &str, w: u32, h: u32) -> Result<[u32; 4], RequestError> {
    let bad = |extra: String| RequestError::Box { value: value.to_string(), extra };
    let v: Vec<u32> = value
        .split(',')
        .map(|s| s.trim().parse::<u32>())
        .collect::<Result<_, _>>()
        .map_err(|e| bad(format!(" ({e})")))?;
    let [x0, y0, x1, y1] = <[u32; 4]>::try_from(v).map_err(|v| bad(format!(" (got {} numbers)", v.len())))?;
    if x0 >= x1 || y0 >= y1 {
        return Err(bad(String::new()));
    }
    if x1 > w || y1 > h {
        return Err(bad(format!(" inside the {w}x{h} image")));
    }
    Ok([x0, y0, x1, y1])
}

impl QueryFiles {
    /// Reads the files and checks every field.
    pub fn load(&self, max_k: usize) -> Result<Query, RequestError> {
        if self.task.trim().is_empty() {
            return Err(RequestError::EmptyTask);
        }
        if self.k > max_k {
            return Err(RequestError::K(self.k, max_k));
        }
        let image = read_rgb(&self.image)?;
        let region = match (&self.mask, &self.bbox) {
            (Some(m), _) => {
                let mask = image::open(m)
                    .map_err(|e| RequestError::Image { path: m.clone(), reason: e.to_string() })?
                    .to_luma8();
                if mask.dimensions() != image.dimensions() {
                    return Err(RequestError::MaskSize {
                        path: m.clone(),
                        mask_w: mask.width(),
                        mask_h: mask.height(),
                        img_w: image.width(),
                        img_h: image.height(),
                    });
                }
                if mask.pixels().all(|p| p[0] == 0) {
                    return Err(RequestError::EmptyMask { path: m.clone() });
                }
                Region::Mask(mask)
            }
            (None, Some(b)) => Region::Box(parse_box(b, image.width(), image.height())?),
            (None, None) => Region::Segment,
        };
        let depth = match (&self.depth, &self.intrinsics, &self.world_from_camera) {
            (None, None, None) => None,
            (Some(d), Some(k), t) => Some(crate::lift3d::DepthInput::load(d, k, t.as_deref(), image.dimensions())?),
            _ => return Err(RequestError::DepthArgs),
        };
        Ok(Query { image, task: self.task.clone(), k: self.k, region, depth })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_are_checked() {
        assert_eq!(parse_box("1,2,30,40", 100, 100).unwrap(), [1, 2, 30, 40]);
        for bad in ["1,2,3", "a,b,c,d", "30,2,1,40", "1,2,300,40"] {
            let e = parse_box(bad, 100, 100).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn missing_image_names_the_file() {
        let q = QueryFiles {
            image: "/nonexistent/q.png".into(),
            task: "open drawer".into(),
            k: 3,
            mask: None,
            bbox: None,
            viz: None,
            depth: None,
            intrinsics: None,
            world_from_camera: None,
        };
        assert!(q.load(8).unwrap_err().to_string().contains("/nonexistent/q.png"));
    }
}
