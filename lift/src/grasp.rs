//! Analytic antipodal grasp sampling on the object's single-view point cloud (the paper uses a learned dense
//! sampler; raap uses an analytic one, which needs no weights).
//!
//! Grasp centres are the contact and up to 24 visible points within 3.5 cm of it (nearest first).
//! A grasp is a pinch point, an approach axis `a` (hand → fingertips) and a closing axis `c ⟂ a`. For each
//! candidate the cloud is read in the gripper frame (`c`, `b = a × c`, `a`):
//! - **held points**: inside the closing region (|b| ≤ pad width/2, |a| ≤ pad depth/2, |c| ≤ opening/2); the
//!   grasp is re-centred on their extent along `c`, which must fit the opening with clearance;
//! - **collision / caging**: no point where the fingers sweep in from the full opening to the held extent,
//!   over their length (from 2 cm behind the pads to `tip_m` past them) — this includes the closed fingers'
//!   volume, so a drawer front too close behind a handle fails here —, none in the hand's volume (palm and
//!   finger bases, from `hand_start_m` behind the pinch point), and the fingertips above the table. Beyond the held extent along `±c` there is
//!   free space on both sides, which is what makes the pair of pads antipodal on the visible geometry; a
//!   surface that continues past the pads (a wall, a tabletop) fails here.
//! - **friction cone**: the normals of the outermost held points on each side should face out along `±c`
//!   within the cone (μ); on one 320×240 view a thin handle is 2–4 px tall and its per-point normals are mostly
//!   the view direction, so the cone ranks grasps (`antipodal_cos`) instead of rejecting them; grasps inside
//!   the cone (widened by `view_slack_deg`) come first within a distance bin.
//!
//! The grasps that pass are ranked by distance of the pinch point to the contact (the issue: "the grasp
//! nearest the contact"), then by whether they are inside the friction cone, then by `antipodal_cos`.

use crate::cloud::ObjectCloud;
use nalgebra::{Rotation3, Unit, Vector3};
use serde::Serialize;

/// The gripper's geometry (defaults: Robotiq 2F-85) and the sampler's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperSpec {
    pub max_opening_m: f64,
    pub pad_width_m: f64,
    pub pad_depth_m: f64,
    pub finger_thickness_m: f64,
    pub clearance_m: f64,
    /// How far past the pads the fingertips reach (m).
    pub tip_m: f64,
    /// Half-size of the hand (palm and finger bases) along c and b, where it starts behind the pinch point and
    /// how far back it reaches (m). Between the pads and the palm the fingers leave a gap.
    pub hand_half_m: [f64; 2],
    pub hand_start_m: f64,
    pub hand_depth_m: f64,
    pub friction: f64,
    pub view_slack_deg: f64,
    /// Height of the table plane (world z, m) the fingertips must stay above.
    pub table_z_m: f64,
    /// Grasp centres tried besides the contact: visible points within this radius (m), at most `centres`.
    pub centre_radius_m: f64,
    pub centres: usize,
}

impl Default for GripperSpec {
    fn default() -> Self {
        GripperSpec {
            max_opening_m: 0.085,
            pad_width_m: 0.022,
            pad_depth_m: 0.03,
            finger_thickness_m: 0.012,
            clearance_m: 0.004,
            tip_m: 0.012,
            hand_half_m: [0.05, 0.035],
            hand_start_m: 0.055,
            hand_depth_m: 0.15,
            friction: 0.5,
            view_slack_deg: 40.0,
            table_z_m: 0.0,
            centre_radius_m: 0.035,
            centres: 24,
        }
    }
}

impl GripperSpec {
    /// The Robotiq 2F-85 (the default).
    pub fn robotiq_2f85() -> Self {
        Self::default()
    }

    /// The Franka Hand: 80 mm stroke; fingertip pads 17 × 17 mm (the model's pad boxes); fingers about 10 mm
    /// thick, reaching ~9 mm past the pads' centre; the hand ~200 mm across the closing axis and ~70 mm along
    /// the pads' width, its underside 45 mm behind the pinch (Franka TCP 103.4 mm from the flange, fingers
    /// from 58.4 mm).
    pub fn franka_hand() -> Self {
        GripperSpec {
            max_opening_m: 0.08,
            pad_width_m: 0.017,
            pad_depth_m: 0.017,
            finger_thickness_m: 0.01,
            tip_m: 0.009,
            hand_half_m: [0.1, 0.035],
            hand_start_m: 0.045,
            ..Self::default()
        }
    }
}

/// A sampled grasp (world frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Grasp {
    pub pinch_m: [f64; 3],
    pub approach: [f64; 3],
    pub closing: [f64; 3],
    /// Extent of the held points along the closing axis (m).
    pub width_m: f64,
    /// Distance from the pinch point to the contact (m).
    pub distance_to_contact_m: f64,
    /// min over both sides of cos(angle between the outermost normal and ±c).
    pub antipodal_cos: f64,
}

impl Grasp {
    /// Orientation of the pinch frame: x = c × a... columns (b, c, a) so z is the approach, y the closing axis.
    pub fn rotation(&self) -> Rotation3<f64> {
        let z = Vector3::from(self.approach).normalize();
        let y = Vector3::from(self.closing).normalize();
        let x = y.cross(&z);
        Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x, y, z]))
    }
}

fn orthonormal(v: Vector3<f64>) -> Vector3<f64> {
    let h = if v.z.abs() < 0.9 { Vector3::z() } else { Vector3::x() };
    v.cross(&h).normalize()
}

/// Approach axes to try: into the surface (−n), top-down, and −n tilted 25° towards up, down and the robot.
pub fn approach_candidates(normal: Vector3<f64>, towards_robot: Vector3<f64>) -> Vec<Vector3<f64>> {
    let into = -normal.normalize();
    let mut out = vec![into, -Vector3::z()];
    for toward in [Vector3::z(), -Vector3::z(), towards_robot] {
        let axis = into.cross(&toward);
        if axis.norm() > 1e-6 {
            out.push(Rotation3::from_axis_angle(&Unit::new_normalize(axis), -25f64.to_radians()) * into);
        }
    }
    out
}

/// Why a candidate failed (counted for the diagnostics).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum Reject {
    NothingHeld,
    TooWide,
    FingerSweep,
    Hand,
    Table,
}

/// Evaluates one (approach, closing, pinch) candidate.
fn evaluate(
    cloud: &ObjectCloud,
    local: &[usize],
    g: &GripperSpec,
    a: Vector3<f64>,
    c: Vector3<f64>,
    pinch: Vector3<f64>,
    contact: Vector3<f64>,
) -> Result<Grasp, Reject> {
    let b = a.cross(&c);
    let half_open = g.max_opening_m / 2.0;
    let coords = |p: &Vector3<f64>| {
        let d = p - pinch;
        (d.dot(&c), d.dot(&b), d.dot(&a))
    };
    let in_pad = |y: f64, z: f64| y.abs() <= g.pad_width_m / 2.0 && z.abs() <= g.pad_depth_m / 2.0;
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut lo_i, mut hi_i) = (usize::MAX, usize::MAX);
    // How far the view runs along b, and the held point nearest the camera along it.
    let view = (pinch - cloud.eye_m).try_normalize(1e-9).unwrap_or_else(Vector3::zeros);
    let view_b = view.dot(&b);
    let (mut near_b, mut lo_b, mut hi_b) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &i in local {
        let (x, y, z) = coords(&cloud.points_m[i]);
        if in_pad(y, z) && x.abs() <= half_open {
            near_b = near_b.min(y * view_b.signum());
            (lo_b, hi_b) = (lo_b.min(y), hi_b.max(y));
            if x < lo {
                (lo, lo_i) = (x, i);
            }
            if x > hi {
                (hi, hi_i) = (x, i);
            }
        }
    }
    if lo_i == usize::MAX || hi - lo < 0.004 {
        return Err(Reject::NothingHeld);
    }
    let width = hi - lo;
    if width > g.max_opening_m - 2.0 * g.clearance_m {
        return Err(Reject::TooWide);
    }
    // Re-centre between the outermost held points along c; along b, half the held width behind the held
    // surface's nearest point (at most as deep as the held points reach along b), in proportion to how much
    // the view runs along b: one view sees only the near side, and a round section (a bottle neck, a round
    // handle seen edge-on) has its axis that far behind it. Without
    // it a 22–32 mm neck seen from the side is pinched a radius in front of its axis, at the pads' edge, and
    // the pads close past it. Only for a part that ends within the pads' width (a section seen edge-on): a
    // handle bar running along b through both edges of the pads has no axis to find along it. Not along a:
    // deeper than the visible surface the fingertips meet what the part hides (a drawer front behind its
    // handle), which the collision checks cannot see.
    let half_w = width / 2.0;
    let held = pinch + c * ((lo + hi) / 2.0);
    // How deep the section is along b: a round one shows half its depth from its nearest point to its
    // silhouette, and is as deep as it is wide; a bar closed end to end is wide but shallow.
    let spans_pads = hi_b - lo_b >= g.pad_width_m - 0.002;
    let depth_b = half_w.min(hi_b - lo_b);
    let centre = if spans_pads { held } else { held + b * (view_b.abs() * (near_b + depth_b) * view_b.signum()) };
    let antipodal_cos = cloud.normals[hi_i].dot(&c).min(-cloud.normals[lo_i].dot(&c));
    for &i in local {
        let d = cloud.points_m[i] - centre;
        let (x, y, z) = (d.dot(&c), d.dot(&b), d.dot(&a));
        let finger_x = x.abs() >= half_w + g.clearance_m && x.abs() <= half_open + g.finger_thickness_m;
        // Fingers sweeping in from the full opening, over their whole length.
        if finger_x
            && y.abs() <= g.pad_width_m / 2.0
            && z >= -g.pad_depth_m / 2.0 - 0.02
            && z <= g.pad_depth_m / 2.0 + g.tip_m
        {
            return Err(Reject::FingerSweep);
        }
        // The hand behind the pads.
        if x.abs() <= g.hand_half_m[0] && y.abs() <= g.hand_half_m[1] && z < -g.hand_start_m && z >= -g.hand_depth_m {
            return Err(Reject::Hand);
        }
    }
    for s in [-1.0, 1.0] {
        let tip = centre + c * s * (half_open + g.finger_thickness_m) + a * (g.pad_depth_m / 2.0 + g.tip_m);
        if tip.z < g.table_z_m + 0.005 {
            return Err(Reject::Table);
        }
    }
    Ok(Grasp {
        pinch_m: centre.into(),
        approach: a.into(),
        closing: c.into(),
        width_m: width,
        // From the held surface, not the pinch behind it: the ranking asks which surface is nearest the contact.
        distance_to_contact_m: (held - contact).norm(),
        antipodal_cos,
    })
}

/// Every grasp near `contact` that passes, best first.
pub fn sample_grasps(
    cloud: &ObjectCloud,
    contact: Vector3<f64>,
    contact_normal: Vector3<f64>,
    towards_robot: Vector3<f64>,
    g: &GripperSpec,
) -> Vec<Grasp> {
    let local: Vec<usize> = (0..cloud.len()).filter(|&i| (cloud.points_m[i] - contact).norm() <= 0.15).collect();
    let mut out = Vec::new();
    let mut rejects = std::collections::BTreeMap::<Reject, usize>::new();
    // Grasp centres: the contact, and visible points around it (a transferred contact a centimetre off a
    // handle should still find the handle), nearest first, at most `g.centres`.
    let mut around: Vec<usize> =
        local.iter().copied().filter(|&i| (cloud.points_m[i] - contact).norm() <= g.centre_radius_m).collect();
    around.sort_by(|&i, &j| (cloud.points_m[i] - contact).norm().total_cmp(&(cloud.points_m[j] - contact).norm()));
    let stride = (around.len() / g.centres.max(1)).max(1);
    let centres: Vec<Vector3<f64>> =
        std::iter::once(contact).chain(around.iter().step_by(stride).map(|&i| cloud.points_m[i])).collect();
    for a in approach_candidates(contact_normal, towards_robot) {
        let c0 = orthonormal(a);
        for k in 0..12 {
            let rot = Rotation3::from_axis_angle(&Unit::new_normalize(a), k as f64 * std::f64::consts::PI / 12.0);
            let c = rot * c0;
            for centre in &centres {
                for depth in [0.0, 0.008, 0.016] {
                    match evaluate(cloud, &local, g, a, c, centre + a * depth, contact) {
                        Ok(gr) => out.push(gr),
                        Err(r) => *rejects.entry(r).or_default() += 1,
                    }
                }
            }
        }
    }
    tracing::debug!(accepted = out.len(), ?rejects, "grasp candidates");
    let cone = (g.friction.atan().to_degrees() + g.view_slack_deg).to_radians().cos();
    out.sort_by(|x, y| {
        let bin = |g: &Grasp| (g.distance_to_contact_m / 0.005).round();
        let inside = |g: &Grasp| g.antipodal_cos >= cone;
        bin(x).total_cmp(&bin(y)).then(inside(y).cmp(&inside(x))).then(y.antipodal_cos.total_cmp(&x.antipodal_cos))
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A horizontal round bar (radius 8 mm, along y, at x = 0.6, z = 0.4) 4 cm in front of a wall (x = 0.64),
    /// seen from the camera at the origin side: only the faces towards −x are in the cloud.
    fn handle_cloud() -> (ObjectCloud, Vector3<f64>) {
        let mut cloud = ObjectCloud::default();
        let r = 0.008;
        let centre = Vector3::new(0.6, 0.0, 0.4);
        for iy in -30..=30 {
            let y = iy as f64 * 0.004;
            for k in 0..=12 {
                // Front half of the bar: angles from +z over −x to −z.
                let th = std::f64::consts::PI * (0.5 + k as f64 / 12.0);
                let n = Vector3::new(th.cos(), 0.0, th.sin());
                cloud.points_m.push(centre + Vector3::new(0.0, y, 0.0) + n * r);
                cloud.normals.push(n);
                cloud.pixels.push([0, 0]);
            }
            for iz in -25..=25 {
                cloud.points_m.push(Vector3::new(0.64, y, 0.4 + iz as f64 * 0.004));
                cloud.normals.push(-Vector3::x());
                cloud.pixels.push([0, 0]);
            }
        }
        (cloud, centre - Vector3::x() * r)
    }

    #[test]
    fn a_handle_bar_is_grasped_across_its_thickness() {
        let (cloud, contact) = handle_cloud();
        let grasps = sample_grasps(&cloud, contact, -Vector3::x(), -Vector3::x(), &GripperSpec::default());
        let best = grasps.first().expect("a grasp");
        assert!(Vector3::from(best.closing).cross(&Vector3::z()).norm() < 0.3, "closes vertically: {best:?}");
        assert!(Vector3::from(best.approach).dot(&Vector3::x()) > 0.8, "approaches the wall: {best:?}");
        assert!(best.width_m < 0.02 && best.distance_to_contact_m < 0.02, "{best:?}");
        // No grasp closes along the bar (it is longer than the opening).
        assert!(grasps.iter().all(|g| Vector3::from(g.closing).dot(&Vector3::y()).abs() < 0.9));
    }

    /// A bottle neck: a vertical cylinder (radius 13 mm, axis at x = 0.6, y = 0) seen from a camera at
    /// (0, 0, 0.3): only the half facing the camera is in the cloud.
    fn neck_cloud() -> (ObjectCloud, Vector3<f64>) {
        let eye = Vector3::new(0.0, 0.0, 0.3);
        let mut cloud = ObjectCloud { eye_m: eye, ..ObjectCloud::default() };
        let r = 0.013;
        for iz in 0..=50 {
            let z = 0.15 + iz as f64 * 0.002;
            for k in 0..72 {
                let th = k as f64 * std::f64::consts::TAU / 72.0;
                let n = Vector3::new(th.cos(), th.sin(), 0.0);
                let p = Vector3::new(0.6, 0.0, z) + n * r;
                if n.dot(&(eye - p)) > 0.0 {
                    cloud.points_m.push(p);
                    cloud.normals.push(n);
                    cloud.pixels.push([0, 0]);
                }
            }
        }
        (cloud, Vector3::new(0.6 - r, 0.0, 0.2))
    }

    #[test]
    fn a_neck_seen_from_one_side_is_pinched_on_its_axis() {
        let (cloud, contact) = neck_cloud();
        let grasps = sample_grasps(&cloud, contact, -Vector3::x(), -Vector3::x(), &GripperSpec::default());
        assert!(!grasps.is_empty());
        let off_axis = |g: &Grasp| Vector3::new(g.pinch_m[0] - 0.6, g.pinch_m[1], 0.0).norm();
        // Grasps whose pads' width runs along the view (top-down here) are moved a radius behind the visible
        // surface: their pinch is on the axis, not on the near side.
        let along_view: Vec<&Grasp> = grasps
            .iter()
            .filter(|g| {
                let b = Vector3::from(g.approach).cross(&Vector3::from(g.closing));
                let view = (Vector3::from(g.pinch_m) - cloud.eye_m).normalize();
                b.dot(&view).abs() > 0.9
            })
            .collect();
        assert!(!along_view.is_empty(), "a top-down grasp of the neck");
        for g in &along_view {
            assert!(off_axis(g) < 0.004, "pinch {:.1} mm off the axis: {g:?}", off_axis(g) * 1e3);
        }
    }

    #[test]
    fn a_flat_wall_has_no_grasp() {
        let (mut cloud, _) = handle_cloud();
        let keep: Vec<usize> = (0..cloud.len()).filter(|&i| cloud.points_m[i].x > 0.63).collect();
        cloud = ObjectCloud {
            points_m: keep.iter().map(|&i| cloud.points_m[i]).collect(),
            normals: keep.iter().map(|&i| cloud.normals[i]).collect(),
            pixels: keep.iter().map(|&i| cloud.pixels[i]).collect(),
            eye_m: cloud.eye_m,
        };
        let grasps =
            sample_grasps(&cloud, Vector3::new(0.64, 0.0, 0.4), -Vector3::x(), -Vector3::x(), &GripperSpec::default());
        assert!(grasps.is_empty(), "{:?}", grasps.first());
    }
}
