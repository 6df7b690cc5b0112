//! `raap-query`: an RGB image and a task in, an affordance out — the contact point (frame px) from the top-1
//! reference by dense correspondence and the post-contact direction from the alignment model over the K
//! task-filtered nearest references — with the references, per-stage timings and a picture.
//!
//! With the frame's depth and intrinsics ([`lift3d`]) the answer is also lifted to 3D: the contact in
//! metres and the unit 3D direction, in the camera frame and, given `world_from_camera`, the world frame.
//!
//! [`Engine`] keeps the memory, index, models and checkpoint loaded; `raap-query serve` holds one behind a
//! Unix socket so repeated queries skip the start-up ([`serve`]).

pub mod contact;
mod engine;
pub mod eval;
pub mod lift3d;
pub mod request;
pub mod serve;
pub mod viz;

pub use contact::ContactMode;
pub use engine::{
    Answer, DirectionMethod, Engine, EngineOptions, QueryError, QueryOptions, QuerySegmenter, ReferenceOut,
};
pub use request::{Query, QueryFiles, Region, RequestError};

/// Renders the overlay PNG of an answer (query with contact + arrow, reference crops with theirs).
pub fn picture(engine: &Engine, query: &image::RgbImage, answer: &Answer) -> Result<image::RgbImage, QueryError> {
    let crops = engine.reference_crops(answer)?;
    let tiles: Vec<viz::RefTile> = answer
        .references
        .iter()
        .zip(&crops)
        .map(|(r, c)| viz::RefTile {
            crop: c,
            contact_px: r.contact_crop_px,
            direction: r.direction,
            label: format!("sim {:.2}  w {:.2}", r.similarity, r.weight),
        })
        .collect();
    let caption = format!("{}: {:.0}°  (contact score {:.2})", answer.task, answer.angle_deg, answer.contact_score);
    let lifted = answer.lifted.as_ref().map(|l| l.direction_reprojected_px.map(|v| v as f32));
    Ok(viz::overlay(query, answer.contact_px, answer.direction, lifted, &caption, &tiles))
}
