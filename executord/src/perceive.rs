//! Planning from what a camera saw: an RGB-D frame and a task → the query engine (retrieval over the memory,
//! contact transfer from the best reference, the alignment model over K references) → a contact and a
//! post-contact direction, lifted with the frame's depth, intrinsics and pose into the world frame. The backend
//! then plans that 3D affordance as it plans any other.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use raap_query::lift3d::DepthInput;
use raap_query::{Engine, EngineOptions, Query, QuerySegmenter, Region};
use raap_schemas::Intrinsics;
use serde_json::{Value, json};

/// The query engine the daemon plans `rgbd` requests with (`--memory`).
pub struct Perception {
    engine: Engine,
    /// References per query when the request does not say.
    pub k: usize,
    pub memory: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum PerceiveError {
    #[error("opening the query engine on {}: {source}", memory.display())]
    Open { memory: PathBuf, source: Box<raap_query::QueryError> },
    /// A field of the request that cannot be used: its name and what was expected.
    #[error("{field}: {reason}")]
    Input { field: &'static str, reason: String },
    #[error("query: {0}")]
    Query(Box<raap_query::QueryError>),
    #[error("the answer could not be lifted to 3D: {0}")]
    Lift(String),
}

/// An `rgbd` plan request's inputs (see [`crate::plan::PlanRequest::Rgbd`]).
pub struct RgbdInput<'a> {
    pub task: &'a str,
    pub rgb_png_base64: &'a str,
    pub depth_png_base64: &'a str,
    pub mask_png_base64: Option<&'a str>,
    pub intrinsics: [f64; 4],
    pub world_from_camera: [[f64; 4]; 4],
    pub k: Option<usize>,
}

/// The lifted affordance and what the engine found (for the response and the log).
pub struct Perceived {
    pub contact_world_m: [f64; 3],
    pub direction_world: [f64; 3],
    pub summary: Value,
}

/// A request's base64 PNG field decoded, or an input error naming the field.
pub fn decode_png_field(field: &'static str, b64: &str) -> Result<image::DynamicImage, PerceiveError> {
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64.trim())
        .map_err(|e| PerceiveError::Input { field, reason: format!("not base64: {e}") })?;
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Png)
        .map_err(|e| PerceiveError::Input { field, reason: format!("not a PNG: {e}") })
}

impl Perception {
    /// Opens the memory's engine; without `checkpoint` the memory's registry picks each task's model, and
    /// `<memory>/checkpoint` serves the tasks it does not cover.
    pub fn open(memory: &Path, checkpoint: Option<&Path>, k: usize) -> Result<Self, PerceiveError> {
        let opts = EngineOptions {
            memory: memory.to_path_buf(),
            checkpoint: checkpoint.map_or_else(|| memory.join("checkpoint"), Path::to_path_buf),
            use_registry: checkpoint.is_none(),
            models: None,
            segmenter: QuerySegmenter::Saliency,
            task_groups: None,
            task_threshold: None,
            dense_size_px: None,
        };
        let engine =
            Engine::open(&opts).map_err(|e| PerceiveError::Open { memory: memory.into(), source: Box::new(e) })?;
        Ok(Self { engine, k, memory: memory.into() })
    }

    pub fn perceive(&self, r: &RgbdInput) -> Result<Perceived, PerceiveError> {
        let image = decode_png_field("rgb_png_base64", r.rgb_png_base64)?.into_rgb8();
        let (w, h) = image.dimensions();
        let depth = decode_png_field("depth_png_base64", r.depth_png_base64)?;
        if !matches!(depth.color(), image::ColorType::L16) {
            return Err(PerceiveError::Input {
                field: "depth_png_base64",
                reason: format!("a {:?} PNG; expected 16-bit grey, depth in mm (0 = no reading)", depth.color()),
            });
        }
        let depth = depth.into_luma16();
        if depth.dimensions() != (w, h) {
            return Err(PerceiveError::Input {
                field: "depth_png_base64",
                reason: format!("{}x{}, the image is {w}x{h}", depth.width(), depth.height()),
            });
        }
        let region = match r.mask_png_base64 {
            Some(m) => Region::Mask(decode_png_field("mask_png_base64", m)?.into_luma8()),
            None => Region::Segment,
        };
        let [fx, fy, cx, cy] = r.intrinsics;
        let intrinsics = Intrinsics { fx, fy, cx, cy, width: w, height: h };
        if !intrinsics.is_finite() || fx <= 0.0 || fy <= 0.0 {
            return Err(PerceiveError::Input {
                field: "intrinsics",
                reason: format!("{:?}: expected fx, fy > 0 (px)", r.intrinsics),
            });
        }
        let q = Query {
            image,
            task: r.task.to_string(),
            k: r.k.unwrap_or(self.k),
            region,
            depth: Some(DepthInput {
                depth_m: depth.as_raw().iter().map(|&mm| f32::from(mm) / 1000.0).collect(),
                width: w,
                height: h,
                intrinsics,
                world_from_camera: Some(r.world_from_camera),
            }),
        };
        let (a, _) = self.engine.query(&q).map_err(|e| PerceiveError::Query(Box::new(e)))?;
        let lifted = a.lifted.as_ref().ok_or_else(|| PerceiveError::Lift(a.lift_error.clone().unwrap_or_default()))?;
        let (Some(contact_world_m), Some(direction_world)) = (lifted.contact_world_m, lifted.direction_world) else {
            return Err(PerceiveError::Lift("no world frame".into()));
        };
        let summary = json!({
            "memory": self.memory,
            "contact_px": a.contact_px,
            "direction_px": a.direction,
            "angle_deg": a.angle_deg,
            "contact_score": a.contact_score,
            "matched_tasks": a.matched_tasks,
            "references": a.references,
            "contact_world_m": contact_world_m,
            "direction_world": direction_world,
            "direction_source": lifted.source,
            "timings_ms": a.timings_ms,
        });
        Ok(Perceived { contact_world_m, direction_world, summary })
    }
}
