//! Lifting a 2D affordance (contact pixel, image direction) to 3D.
//!
//! The direction rule (the RAAP method, "Execution"): a 2D direction fixes a 3D direction only up to the plane through
//! the camera centre that contains the contact ray and the ray of `contact + ε·a`. The candidates are
//! - the contact's surface normal `±n` (the dominant orientation of the per-point normals within a few
//!   centimetres, so a handle's own curvature does not decide; pulling and pushing act along it), and gravity's axis `±z` (lifting and putting down);
//! - `t*`, the direction in the surface's tangent plane whose projection is exactly `a` (sliding along it).
//!
//! Each candidate is scored by the angle between its image projection at the contact and `a`. The best of
//! `±n, ±z` is taken when that angle is at most `prior_max_deg` (default 30°), otherwise `t*`: a direction
//! that matches neither the normal nor gravity is read as a motion within the surface.

use crate::cloud::{DepthView, ObjectCloud, contact_point, dominant_normal};
use crate::error::{LiftError, Result};
use image::GrayImage;
use nalgebra::{Vector2, Vector3};
use raap_geometry::PinholeCamera;
use serde::Serialize;

/// Settings of the lifting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftOptions {
    /// Search window for a valid depth around the contact pixel (px, Chebyshev radius).
    pub depth_window_px: i64,
    /// Neighbourhood of the contact normal (m).
    pub normal_radius_m: f64,
    /// Largest image-angle error (deg) at which a normal or gravity candidate is preferred to `t*`.
    pub prior_max_deg: f64,
    /// Up (against gravity) in the world frame, unit; `None` when the frame's orientation to gravity is not
    /// known (a bare camera frame): then only the normal and `t*` are candidates.
    pub up_world: Option<[f64; 3]>,
}

impl Default for LiftOptions {
    fn default() -> Self {
        LiftOptions { depth_window_px: 6, normal_radius_m: 0.05, prior_max_deg: 30.0, up_world: Some([0.0, 0.0, 1.0]) }
    }
}

/// Which candidate became the 3D direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DirectionSource {
    Normal,
    AgainstNormal,
    Up,
    Down,
    Tangent,
}

/// One scored candidate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Candidate {
    pub source: DirectionSource,
    pub direction_world: [f64; 3],
    /// Angle between its image projection and the 2D direction (deg).
    pub image_error_deg: f64,
}

/// A 3D affordance in the world frame.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Affordance3d {
    pub contact_world_m: [f64; 3],
    /// The pixel whose depth gave the contact.
    pub contact_depth_px: [u32; 2],
    /// Surface normal at the contact (unit, towards the camera).
    pub normal_world: [f64; 3],
    /// Unit post-contact direction.
    pub direction_world: [f64; 3],
    pub source: DirectionSource,
    pub candidates: Vec<Candidate>,
}

fn angle_deg(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    raap_geometry::angle_deg_f64(a.into(), b.into())
}

/// The direction in the plane ⟂ `normal` whose projection at `p` is the image direction `a`.
pub fn tangent_matching(
    camera: &PinholeCamera,
    p: Vector3<f64>,
    normal: Vector3<f64>,
    a: Vector2<f64>,
) -> Option<Vector3<f64>> {
    let px = camera.project(p)?;
    let r1 = camera.pixel_ray(px.x, px.y);
    let q = px + a.normalize() * 5.0;
    let r2 = camera.pixel_ray(q.x, q.y);
    // The plane of rays projecting onto the image line through p along a.
    let m = r1.cross(&r2);
    let t = m.cross(&normal);
    if t.norm() < 1e-6 {
        return None;
    }
    let t = t.normalize();
    let proj = camera.project_direction(p, t)?;
    Some(if proj.dot(&a) < 0.0 { -t } else { t })
}

/// Lifts `(contact_px, direction_px)` with the frame's depth and the object's mask.
pub fn lift(
    depth: &DepthView,
    mask: &GrayImage,
    camera: &PinholeCamera,
    cloud: &ObjectCloud,
    contact_px: [f64; 2],
    direction_px: [f64; 2],
    opts: &LiftOptions,
) -> Result<Affordance3d> {
    let a = Vector2::from(direction_px);
    if a.norm().is_nan() || a.norm() <= 1e-6 {
        return Err(LiftError::Input(format!("direction {direction_px:?} is not a direction")));
    }
    let (p, depth_px) = contact_point(depth, Some(mask), camera, contact_px, opts.depth_window_px)?;
    let n = dominant_normal(cloud, p, opts.normal_radius_m).ok_or_else(|| {
        LiftError::Input(format!("fewer than 5 object points within {} m of the contact", opts.normal_radius_m))
    })?;
    let score = |d: Vector3<f64>| camera.project_direction(p, d).map_or(180.0, |pd| angle_deg(pd, a));
    let mut priors = vec![(DirectionSource::Normal, n), (DirectionSource::AgainstNormal, -n)];
    if let Some(up) = opts.up_world {
        let up = Vector3::from(up).normalize();
        priors.extend([(DirectionSource::Up, up), (DirectionSource::Down, -up)]);
    }
    let mut candidates: Vec<Candidate> = priors
        .iter()
        .map(|&(source, d)| Candidate { source, direction_world: d.into(), image_error_deg: score(d) })
        .collect();
    let tangent = tangent_matching(camera, p, n, a);
    if let Some(t) = tangent {
        candidates.push(Candidate {
            source: DirectionSource::Tangent,
            direction_world: t.into(),
            image_error_deg: score(t),
        });
    }
    let best_prior = candidates[..priors.len()]
        .iter()
        .min_by(|x, y| x.image_error_deg.total_cmp(&y.image_error_deg))
        .copied()
        .expect("the normal priors");
    let chosen = match candidates.get(priors.len()) {
        Some(t) if best_prior.image_error_deg > opts.prior_max_deg => *t,
        _ => best_prior,
    };
    Ok(Affordance3d {
        contact_world_m: p.into(),
        contact_depth_px: depth_px,
        normal_world: n.into(),
        direction_world: chosen.direction_world,
        source: chosen.source,
        candidates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    /// A camera 1 m in front of a wall (plane x = 1), looking along +x from 0.5 m up and to the side.
    fn scene() -> (PinholeCamera, Vec<f32>, GrayImage) {
        let (w, h) = (320u32, 240u32);
        let eye = Vector3::new(0.0, -0.4, 0.9);
        let target = Vector3::new(1.0, 0.0, 0.5);
        let f = (target - eye).normalize();
        let x = f.cross(&Vector3::z()).normalize();
        let y = x.cross(&f);
        // MuJoCo camera axes as columns (x right, y up, −z forward), row-major.
        let m = nalgebra::Matrix3::from_columns(&[x, y, -f]);
        let xmat: [f64; 9] = std::array::from_fn(|i| m[(i / 3, i % 3)]);
        let cam = PinholeCamera::from_mujoco(eye.into(), xmat, 50.0, w, h);
        let mut depth = vec![0f32; (w * h) as usize];
        for v in 0..h {
            for u in 0..w {
                let r = cam.pixel_ray(f64::from(u) + 0.5, f64::from(v) + 0.5);
                if r.x > 1e-6 {
                    let s = (1.0 - eye.x) / r.x;
                    depth[(v * w + u) as usize] = cam.camera_from_world(eye + r * s).z as f32;
                }
            }
        }
        // The object: a 120 px square around the image centre (keeps the debug-build normals cheap).
        let mask =
            GrayImage::from_fn(w, h, |u, v| Luma([if u.abs_diff(160) < 60 && v.abs_diff(120) < 60 { 255 } else { 0 }]));
        (cam, depth, mask)
    }

    #[test]
    fn contact_round_trips_3d_to_2d_to_3d() {
        let (cam, depth, mask) = scene();
        let view = DepthView { depth_m: &depth, width: 320, height: 240 };
        for p in [Vector3::new(1.0, 0.0, 0.5), Vector3::new(1.0, 0.12, 0.41), Vector3::new(1.0, -0.2, 0.63)] {
            let px = cam.project(p).unwrap();
            let (q, _) = contact_point(&view, Some(&mask), &cam, [px.x, px.y], 4).unwrap();
            // Pixel quantisation: within half a pixel's footprint (~3 mm at this range).
            assert!((q - p).norm() < 5e-3, "{p:?} -> {q:?}");
        }
    }

    /// The wall point the direction tests lift at.
    const P: Vector3<f64> = Vector3::new(1.0, 0.05, 0.5);

    /// Lifts, at `P`, the image projection of the 3D direction `d`.
    fn lift_direction(d: Vector3<f64>) -> Affordance3d {
        let (cam, depth, mask) = scene();
        let view = DepthView { depth_m: &depth, width: 320, height: 240 };
        let cloud = ObjectCloud::from_depth(&view, &mask, &cam, 0.02, 3).unwrap();
        let px = cam.project(P).unwrap();
        let a = cam.project_direction(P, d).unwrap();
        lift(&view, &mask, &cam, &cloud, [px.x, px.y], [a.x, a.y], &LiftOptions::default()).unwrap()
    }

    #[test]
    fn directions_round_trip_through_the_image() {
        // Out of the wall (−x, its normal towards the camera), into it, and up.
        for (d, want) in [
            (-Vector3::x(), DirectionSource::Normal),
            (Vector3::x(), DirectionSource::AgainstNormal),
            (Vector3::z(), DirectionSource::Up),
        ] {
            let lifted = lift_direction(d);
            assert_eq!(lifted.source, want, "{d:?}: {:?}", lifted.candidates);
            let got = Vector3::from(lifted.direction_world);
            assert!(got.dot(&d) > 0.999, "{d:?} lifted to {got:?}");
            assert!(Vector3::from(lifted.normal_world).dot(&-Vector3::x()) > 0.999);
        }
    }

    #[test]
    fn a_direction_matching_no_prior_lifts_into_the_surface() {
        let (cam, _, _) = scene();
        let p = P;
        let priors = [-Vector3::x(), Vector3::x(), Vector3::z(), -Vector3::z()];
        // A direction within the wall whose image direction is > 45° from every prior's.
        let d = (0..72)
            .map(|k| f64::from(k) * 5f64.to_radians())
            .map(|th| Vector3::new(0.0, th.cos(), th.sin()))
            .find(|d| {
                let a = cam.project_direction(p, *d).unwrap();
                priors.iter().all(|q| angle_deg(cam.project_direction(p, *q).unwrap(), a) > 45.0)
            })
            .expect("such a direction exists for this view");
        let lifted = lift_direction(d);
        assert_eq!(lifted.source, DirectionSource::Tangent);
        assert!(Vector3::from(lifted.direction_world).dot(&d) > 0.999, "{d:?}: {:?}", lifted.direction_world);
    }

    #[test]
    fn no_depth_near_the_contact_is_an_error() {
        let (cam, _, mask) = scene();
        let empty = vec![0f32; 320 * 240];
        let view = DepthView { depth_m: &empty, width: 320, height: 240 };
        let err = contact_point(&view, Some(&mask), &cam, [100.0, 100.0], 3).unwrap_err().to_string();
        assert!(err.contains("depth"), "{err}");
    }
}
