//! The grasp as MuJoCo's contacts see it: which finger pads touch the held part, with what normal force, and
//! how much of the friction cone the load uses. Nothing here moves anything; `execute` reads it each step.

use mujoco_rs::prelude::*;
use nalgebra::{UnitQuaternion, Vector3};
use raap_sim::Sim;
use serde::Serialize;
use std::sync::Arc;

/// The gripper's two pad bodies (`ArmSpec::pads`: the 2F-85's `g_left_pad`, `g_right_pad` with two pad boxes
/// each; the Franka Hand's fingers with their fingertip pads).
#[derive(Debug, Clone, Copy)]
pub struct Pads {
    pub left: usize,
    pub right: usize,
}

impl Pads {
    pub fn find(model: &MjModel, names: [&str; 2]) -> Option<Self> {
        let body = |n: &str| model.name_to_id(MjtObjBase::mjOBJ_BODY, n);
        Some(Pads { left: body(names[0])?, right: body(names[1])? })
    }
}

/// One finger's contacts with the part, summed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct PadLoad {
    pub contacts: usize,
    /// Sum of the contact normal forces (N).
    pub normal_n: f64,
    /// Normal-force-weighted friction-cone use: 0 = no tangential load, 1 = at the cone (sliding). The elliptic
    /// cone of a condim-4 contact: √((f₁/μ₁)² + (f₂/μ₂)² + (τ/μ₃)²) / fₙ.
    pub cone_use: f64,
    /// Deepest penetration of a pad into the part (m, ≥ 0).
    pub penetration_m: f64,
}

/// Both fingers' loads on the part at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct GripLoad {
    pub left: PadLoad,
    pub right: PadLoad,
}

impl GripLoad {
    /// Both pads press on the part with at least `min_n` newtons each.
    pub fn pinched(&self, min_n: f64) -> bool {
        self.left.normal_n >= min_n && self.right.normal_n >= min_n
    }

    pub fn cone_use(&self) -> f64 {
        self.left.cone_use.max(self.right.cone_use)
    }

    pub fn penetration_m(&self) -> f64 {
        self.left.penetration_m.max(self.right.penetration_m)
    }
}

/// The pads' contacts with `part` (a body id) in the current `data` (after `forward` or `step`).
pub fn grip_load(model: &MjModel, data: &MjData<Arc<MjModel>>, pads: Pads, part: usize) -> GripLoad {
    let bodies = model.geom_bodyid();
    let mut load = GripLoad::default();
    let mut weighted = [0.0f64; 2];
    for (i, c) in data.contact().iter().enumerate() {
        let (b1, b2) = (bodies[c.geom1 as usize] as usize, bodies[c.geom2 as usize] as usize);
        let pad = if b2 == part {
            b1
        } else if b1 == part {
            b2
        } else {
            continue;
        };
        let (side, slot) = if pad == pads.left {
            (&mut load.left, 0)
        } else if pad == pads.right {
            (&mut load.right, 1)
        } else {
            continue;
        };
        let f = data.contact_force(i);
        let n = f[0].max(0.0);
        // Friction components 1.. (two tangential, then torsion) over their coefficients.
        let dims = (c.dim as usize).clamp(1, 4);
        let t2: f64 = f[1..dims].iter().zip(&c.friction).map(|(fk, mu)| (fk / mu.max(1e-9)).powi(2)).sum();
        side.contacts += 1;
        side.normal_n += n;
        side.penetration_m = side.penetration_m.max(-c.dist);
        if n > 1e-9 {
            weighted[slot] += t2.sqrt();
        }
    }
    for (side, w) in [(&mut load.left, weighted[0]), (&mut load.right, weighted[1])] {
        side.cone_use = if side.normal_n > 1e-9 { w / side.normal_n } else { 0.0 };
    }
    load
}

pub fn body_pose(data: &MjData<Arc<MjModel>>, b: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let q = data.xquat()[b];
    (Vector3::from(data.xpos()[b]), UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3])))
}

/// Settings of the grasp monitor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripCriteria {
    /// Normal force per pad (N) for the pad to count as pressing on the part.
    pub min_pad_n: f64,
    /// Friction-cone use at or above which the contact is sliding.
    pub sliding_cone_use: f64,
    /// How long (s) a pad may be off the part before the grasp counts as slipped.
    pub slip_window_s: f64,
    /// How far (m) the held point may drift from the pinch point (hand frame) before the grasp is lost.
    pub drift_m: f64,
    /// How far (rad) a free part may turn in the hand before the grasp is lost (a part pivoting about a poor
    /// pinch is not moving with the hand). Drawers and doors are not checked: their handles turn in the hand.
    pub twist_rad: f64,
}

impl Default for GripCriteria {
    fn default() -> Self {
        GripCriteria { min_pad_n: 1.0, sliding_cone_use: 0.9, slip_window_s: 0.1, drift_m: 0.02, twist_rad: 0.35 }
    }
}

/// The grasp from closing on: the part's point that was at the pinch then, followed in the part's frame, and
/// the run of steps in which the contacts said the part was not held.
#[derive(Debug, Clone)]
pub struct GripMonitor {
    pub part: usize,
    pub pads: Pads,
    /// The held point in the part's body frame; the pinch point's offset from it in the hand frame.
    local_m: Vector3<f64>,
    hand_offset_m: Vector3<f64>,
    /// The part's orientation in the hand frame once settled; `None` when twist is not checked.
    hand_from_part: Option<UnitQuaternion<f64>>,
    check_twist: bool,
    /// The part's orientation at closing.
    pub part_rot0: UnitQuaternion<f64>,
    bad_s: f64,
    pub slipped: bool,
    pub last: GripLoad,
    /// Worst values while held.
    pub max_penetration_m: f64,
    pub max_cone_use: f64,
    pub max_drift_m: f64,
    pub max_twist_rad: f64,
    /// Time (s) the friction demand was at the cone.
    pub sliding_s: f64,
    pub criteria: GripCriteria,
}

impl GripMonitor {
    /// Starts watching the grasp of `part` at the current state (fingers closed).
    /// `check_twist`: a free part, which must keep its orientation in the hand.
    pub fn start(sim: &Sim, pads: Pads, part: usize, criteria: GripCriteria, check_twist: bool) -> Self {
        let (p, r) = body_pose(&sim.data, part);
        let pinch = sim.pinch();
        GripMonitor {
            part,
            pads,
            local_m: r.inverse() * (pinch.pos - p),
            hand_offset_m: Vector3::zeros(),
            hand_from_part: None,
            check_twist,
            part_rot0: r,
            bad_s: 0.0,
            slipped: false,
            last: grip_load(&sim.model, &sim.data, pads, part),
            max_penetration_m: 0.0,
            max_cone_use: 0.0,
            max_drift_m: 0.0,
            max_twist_rad: 0.0,
            sliding_s: 0.0,
            criteria,
        }
    }

    /// The part's point that was at the pinch at closing, where it is now (m, world).
    pub fn held_point(&self, sim: &Sim) -> Vector3<f64> {
        let (p, r) = body_pose(&sim.data, self.part);
        p + r * self.local_m
    }

    /// How the part has turned since closing (world frame).
    pub fn part_turn(&self, sim: &Sim) -> UnitQuaternion<f64> {
        let (_, r) = body_pose(&sim.data, self.part);
        r * self.part_rot0.inverse()
    }

    /// Drift of the held point from the pinch point, in the hand frame, since the grasp settled (m).
    fn drift_m(&self, sim: &Sim) -> Vector3<f64> {
        let pinch = sim.pinch();
        pinch.rot.transpose() * (self.held_point(sim) - pinch.pos)
    }

    /// Re-zeroes the drift reference: the pads settle into the part during closing.
    pub fn settle(&mut self, sim: &Sim) {
        self.hand_offset_m = self.drift_m(sim);
        if self.check_twist {
            self.hand_from_part = Some(self.hand_from_part_now(sim));
        }
    }

    fn hand_from_part_now(&self, sim: &Sim) -> UnitQuaternion<f64> {
        let (_, r) = body_pose(&sim.data, self.part);
        UnitQuaternion::from_rotation_matrix(&sim.pinch().rot).inverse() * r
    }

    /// Whether the grasp is held now: both pads pressing and the held point where the hand has it.
    pub fn held(&self) -> bool {
        !self.slipped
    }

    /// One step's check (`dt` s); returns true when the grasp has just been lost.
    pub fn update(&mut self, sim: &Sim, dt: f64) -> bool {
        if self.slipped {
            return false;
        }
        let load = grip_load(&sim.model, &sim.data, self.pads, self.part);
        self.last = load;
        let drift = (self.drift_m(sim) - self.hand_offset_m).norm();
        let twist = self.hand_from_part.map_or(0.0, |r0| r0.angle_to(&self.hand_from_part_now(sim)));
        self.max_twist_rad = self.max_twist_rad.max(twist);
        let sliding = load.cone_use() >= self.criteria.sliding_cone_use;
        self.max_penetration_m = self.max_penetration_m.max(load.penetration_m());
        self.max_cone_use = self.max_cone_use.max(load.cone_use());
        self.max_drift_m = self.max_drift_m.max(drift);
        if sliding {
            self.sliding_s += dt;
        }
        // Lost: a pad off the part for longer than the window, or the part gone from where the hand holds it
        // (beyond `drift_m`, or a free part turned beyond `twist_rad`). Contacts at the cone are sliding — a
        // part settling in the pinch, a handle turning in it — and are reported (`sliding_s`), not a loss.
        let bad = !load.pinched(self.criteria.min_pad_n);
        self.bad_s = if bad { self.bad_s + dt } else { 0.0 };
        if self.bad_s >= self.criteria.slip_window_s || drift > self.criteria.drift_m || twist > self.criteria.twist_rad
        {
            tracing::debug!(?load, drift, twist, bad_s = self.bad_s, "grasp lost");
            self.slipped = true;
            return true;
        }
        false
    }
}
