//! The RAM-style single-reference direction (the paper's baseline): every trajectory point of the top-1
//! reference is transferred into the query by dense correspondence, and the direction is the one
//! [`raap_geometry::dominant_direction`] of the transferred points.

use raap_schemas::MemoryEntry;

use crate::Result;
use crate::dense::{DenseFeatures, TransferOptions, transfer_contact};

/// Transferred points spanning less than this (px) give no direction.
pub const DEGENERATE_EXTENT_PX: f64 = 1e-3;

/// The reference's trajectory points (frame px) carried into the query: in the pixels of the query
/// crop's dense source image.
pub fn transfer_trajectory(
    reference: &MemoryEntry,
    query: &DenseFeatures,
    reference_dense: &DenseFeatures,
    opts: &TransferOptions,
) -> Result<Vec<[f32; 2]>> {
    let [cw, ch] = reference_dense.source_size();
    let b = &reference.crop_box;
    let (sx, sy) = (cw as f32 / b.width() as f32, ch as f32 / b.height() as f32);
    reference
        .trajectory_px
        .iter()
        .map(|p| {
            let c = [(p[0] - b.x0 as f32) * sx, (p[1] - b.y0 as f32) * sy];
            transfer_contact(query, reference_dense, c, opts).map(|t| t.query_px)
        })
        .collect()
}

/// The direction of transferred points; `None` when they collapse to (almost) one point.
pub fn direction_of(points_px: &[[f32; 2]]) -> Option<[f32; 2]> {
    let pts: Vec<[f64; 2]> = points_px.iter().map(|p| p.map(f64::from)).collect();
    raap_geometry::dominant_direction(&pts, DEGENERATE_EXTENT_PX).map(|d| d.map(|v| v as f32))
}
