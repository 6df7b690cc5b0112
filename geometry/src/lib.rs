//! Pure code that several crates share, written once and low in the graph: no models, no datasets, no
//! simulator. Frames and units are in the names: `world_from_camera`, `camera_from_pixel`, `_px`, `_m`.
//!
//! - [`camera`]: the calibrated pinhole camera (OpenCV frame) and its projections.
//! - [`direction`]: the one fit of a post-contact path's dominant direction, with its orientation rule.
//! - [`angle`], [`stats`]: angles between directions, quantiles, means, easing.
//! - [`crop`]: the segmented object crop around a contact.
//! - [`png`], [`draw`]: PNG bytes and the overlay strokes every picture uses.

pub mod angle;
pub mod camera;
pub mod crop;
pub mod direction;
pub mod draw;
pub mod png;
pub mod stats;

pub use angle::{angle_deg, angle_deg_f64};
pub use camera::PinholeCamera;
pub use direction::{DirectionFit, DirectionParams, DirectionReject, dominant_direction, fit_direction};
pub use stats::{mean, quantile, smoothstep};
