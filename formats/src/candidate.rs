use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use raap_schemas::{Intrinsics, Source};

/// A 16-bit depth image in millimetres (0 = no reading).
pub type DepthMm = ImageBuffer<Luma<u16>, Vec<u16>>;

/// One interaction read from a dataset, before segmentation, direction fitting and embedding.
#[derive(Debug, Clone)]
pub struct Candidate {
    pub source: Source,
    /// Stable id of the episode within its source (a path relative to the dataset root, or the dataset's id).
    pub episode_id: String,
    /// Where it was read from, for error messages and the manifest.
    pub episode_path: String,
    pub task: String,
    pub object_category: Option<String>,
    /// Index of the contact frame within the episode.
    pub frame_index: u32,
    /// The full frame at contact (RGB).
    pub frame: RgbImage,
    pub depth_mm: Option<DepthMm>,
    pub intrinsics: Option<Intrinsics>,
    /// Row-major 4×4, metres.
    pub world_from_camera: Option<[f64; 16]>,
    /// The contact's 2D path after contact, frame pixels (x right, y down), in time order; the first point
    /// is the contact.
    pub trajectory_px: Vec<[f32; 2]>,
    /// The object's mask in frame pixels when the dataset has one (HOI4D); else ingest segments the frame.
    pub mask: Option<GrayImage>,
    /// A crop box already given by the source (RAM's crops), frame pixels `[x0, y0, x1, y1)`.
    pub crop_hint: Option<[u32; 4]>,
}

/// Why one episode could not be read: names the file, the field and what was expected. One bad episode
/// never stops a batch; ingest records it in the rejects file and goes on.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{path}: {field}: {reason}")]
pub struct EpisodeError {
    pub path: String,
    pub field: String,
    pub reason: String,
}

impl EpisodeError {
    pub fn new(path: impl Into<String>, field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self { path: path.into(), field: field.into(), reason: reason.into() }
    }
}
