//! DROID, in its RLDS (TFDS TFRecord) and raw (metadata + `trajectory.h5` + MP4) releases: keys, readers
//! that turn episodes into [`crate::Candidate`]s, and writers of the same layouts.

pub mod episode;
pub mod extract;
pub mod keys;
pub mod pose;
pub mod raw;
mod raw_write;
pub mod rlds;
mod rlds_features;
mod rlds_write;

use std::path::Path;

use raap_schemas::Intrinsics;

pub use episode::{DROID_FPS, DroidEpisode, DroidStep, RecordedAt};
pub use pose::RotationConvention;

use crate::FormatError;

/// Which exterior camera the trajectory is projected into (both are static, left eye).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ExteriorCamera {
    #[default]
    One,
    Two,
}

/// Which frame of an episode the memory's crop (and its contact and path pixels) comes from. The exterior
/// camera is static, so the contact and the post-contact path project to the same pixels in either.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CropFrame {
    /// The contact frame: the gripper is on the part and hides the contact (the choice until issue 23).
    Contact,
    /// The episode's first frame: the object at rest before the robot reaches it, as a query sees one (the
    /// default since issue 23: same-category precision@3 0.43 → 0.75 and the median contact error 30 → 20 px
    /// on the simulation benchmark, docs/BENCHMARKS.md "Contacts and retrieval").
    #[default]
    First,
}

impl CropFrame {
    /// The step the crop comes from, given the contact step.
    pub fn step(self, contact_step: usize) -> usize {
        match self {
            CropFrame::Contact => contact_step,
            CropFrame::First => 0,
        }
    }
}

#[derive(Debug, Clone)]
pub struct DroidOptions {
    pub camera: ExteriorCamera,
    pub rotation: RotationConvention,
    /// Intrinsics of the chosen camera (from a file or flag), scaled to the frame size read; `None` = the
    /// ZED 2 fallback [`zed2_fallback_intrinsics`].
    pub intrinsics: Option<Intrinsics>,
    /// Contact = first step above `open + fraction · (closed − open)`; see [`extract`].
    pub contact_fraction: f64,
    /// End the post-contact path when the gripper opens again (else run to the episode's end).
    pub stop_when_gripper_opens: bool,
    /// The frame the crop comes from.
    pub crop_frame: CropFrame,
}

impl Default for DroidOptions {
    fn default() -> Self {
        Self {
            camera: ExteriorCamera::One,
            rotation: RotationConvention::EulerXyz,
            intrinsics: None,
            contact_fraction: extract::DEFAULT_CONTACT_FRACTION,
            stop_when_gripper_opens: true,
            crop_frame: CropFrame::default(),
        }
    }
}

/// The commonly used ZED 2 left-eye intrinsics at 1280×720 (FORMATS.md; DROID's release has none reliably).
pub const ZED2_1280X720: Intrinsics =
    Intrinsics { fx: 733.37, fy: 733.37, cx: 625.26, cy: 361.92, width: 1280, height: 720 };

/// Intrinsics rescaled to another image size of the same camera (a resize, no crop): focal lengths scale by
/// the size ratio, principal points by the pixel-centre rule `(c + 0.5)·s − 0.5` (pixel centres at integers).
pub fn scale_intrinsics(k: &Intrinsics, width: u32, height: u32) -> Intrinsics {
    let sx = width as f64 / k.width as f64;
    let sy = height as f64 / k.height as f64;
    Intrinsics { fx: k.fx * sx, fy: k.fy * sy, cx: (k.cx + 0.5) * sx - 0.5, cy: (k.cy + 0.5) * sy - 0.5, width, height }
}

/// The ZED 2 fallback at a given image size (RLDS's 320×180 frames are 1280×720 resized by 1/4).
pub fn zed2_fallback_intrinsics(width: u32, height: u32) -> Intrinsics {
    scale_intrinsics(&ZED2_1280X720, width, height)
}

/// Intrinsics from a JSON file `{"fx":…, "fy":…, "cx":…, "cy":…, "width":…, "height":…}` (pixels).
pub fn load_intrinsics_json(path: &Path) -> Result<Intrinsics, FormatError> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, e))?;
    let k: Intrinsics = serde_json::from_str(&text)
        .map_err(|e| FormatError::layout(path, format!("intrinsics JSON (fx, fy, cx, cy, width, height): {e}")))?;
    if !k.is_finite() || k.fx <= 0.0 || k.fy <= 0.0 || k.width == 0 || k.height == 0 {
        return Err(FormatError::layout(path, "intrinsics must be finite with positive fx, fy, width, height"));
    }
    Ok(k)
}

/// The first non-empty instruction, trimmed (DROID leaves any of its three instructions empty).
pub fn first_instruction<S: AsRef<str>>(texts: &[S]) -> Option<&str> {
    texts.iter().map(|s| s.as_ref().trim()).find(|s| !s.is_empty())
}

/// What a DROID reader knows once contact and path are found: the candidate, the same for every release.
pub(crate) struct Found<'a> {
    pub source: raap_schemas::Source,
    pub episode_id: String,
    pub episode_path: &'a str,
    pub task: String,
    /// The crop's frame and its step.
    pub frame: image::RgbImage,
    pub crop_step: usize,
    pub intrinsics: Intrinsics,
    pub world_from_camera: &'a nalgebra::Isometry3<f64>,
    pub extracted: extract::Extracted,
}

impl Found<'_> {
    pub(crate) fn candidate(self) -> crate::Candidate {
        crate::Candidate {
            source: self.source,
            episode_id: self.episode_id,
            episode_path: self.episode_path.to_string(),
            task: self.task,
            object_category: None,
            frame_index: self.crop_step as u32,
            frame: self.frame,
            depth_mm: None,
            intrinsics: Some(self.intrinsics),
            world_from_camera: Some(pose::row_major_4x4(self.world_from_camera)),
            trajectory_px: self.extracted.trajectory_px,
            mask: None,
            crop_hint: None,
        }
    }
}

/// The intrinsics to use for a frame of `width × height`.
pub(crate) fn intrinsics_for(opts: &DroidOptions, width: u32, height: u32) -> Intrinsics {
    match &opts.intrinsics {
        Some(k) if k.width == width && k.height == height => *k,
        Some(k) => scale_intrinsics(k, width, height),
        None => zed2_fallback_intrinsics(width, height),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fallback_scales_to_rlds_size() {
        let k = zed2_fallback_intrinsics(320, 180);
        assert!((k.fx - 183.3425).abs() < 1e-9 && (k.fy - 183.3425).abs() < 1e-9);
        assert!((k.cx - ((625.26 + 0.5) / 4.0 - 0.5)).abs() < 1e-9);
        assert_eq!((k.width, k.height), (320, 180));
        assert_eq!(zed2_fallback_intrinsics(1280, 720), ZED2_1280X720);
    }

    #[test]
    fn intrinsics_json_is_checked() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("k.json");
        std::fs::write(&p, r#"{"fx":500,"fy":500,"cx":320,"cy":240,"width":640,"height":480}"#).unwrap();
        assert_eq!(load_intrinsics_json(&p).unwrap().fx, 500.0);
        std::fs::write(&p, r#"{"fx":500}"#).unwrap();
        let e = load_intrinsics_json(&p).unwrap_err().to_string();
        assert!(e.contains("k.json") && e.contains("missing field"), "{e}");
    }
}
