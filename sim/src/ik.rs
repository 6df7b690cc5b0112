//! Damped-least-squares inverse kinematics of the `g_pinch` site over the UR5e's six joints, within limits.

use crate::error::{Result, SimError};
use crate::robot::{ARM_ACTUATORS, ARM_JOINTS, GRIPPER_ACTUATOR, GRIPPER_DRIVER_JOINT, PINCH_SITE};
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};
use std::sync::Arc;

/// Indices of the arm and gripper in a compiled scene.
#[derive(Debug, Clone)]
pub struct ArmIndex {
    pub qpos: [usize; 6],
    pub dof: [usize; 6],
    pub act: [usize; 6],
    pub range: [[f64; 2]; 6],
    pub pinch_site: usize,
    pub gripper_act: usize,
    pub gripper_qpos: usize,
}

fn id(model: &MjModel, ty: MjtObjBase, kind: &'static str, name: &str) -> Result<usize> {
    model.name_to_id(ty, name).ok_or_else(|| SimError::MissingName { kind, name: name.into() })
}

impl ArmIndex {
    pub fn new(model: &MjModel) -> Result<Self> {
        let mut idx = ArmIndex {
            qpos: [0; 6],
            dof: [0; 6],
            act: [0; 6],
            range: [[0.0; 2]; 6],
            pinch_site: id(model, MjtObjBase::mjOBJ_SITE, "site", PINCH_SITE)?,
            gripper_act: id(model, MjtObjBase::mjOBJ_ACTUATOR, "actuator", GRIPPER_ACTUATOR)?,
            gripper_qpos: model.jnt_qposadr()[id(model, MjtObjBase::mjOBJ_JOINT, "joint", GRIPPER_DRIVER_JOINT)?]
                as usize,
        };
        for i in 0..6 {
            let j = id(model, MjtObjBase::mjOBJ_JOINT, "joint", ARM_JOINTS[i])?;
            idx.qpos[i] = model.jnt_qposadr()[j] as usize;
            idx.dof[i] = model.jnt_dofadr()[j] as usize;
            idx.range[i] = model.jnt_range()[j];
            idx.act[i] = id(model, MjtObjBase::mjOBJ_ACTUATOR, "actuator", ARM_ACTUATORS[i])?;
        }
        Ok(idx)
    }
}

/// A pose of the pinch point: position (m) and orientation in world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub pos: Vector3<f64>,
    pub rot: Rotation3<f64>,
}

pub fn site_pose<M: mujoco_rs::wrappers::mj_model::traits::ModelType>(data: &MjData<M>, site: usize) -> Pose {
    let p = data.site_xpos()[site];
    let m = data.site_xmat()[site];
    Pose { pos: Vector3::from(p), rot: Rotation3::from_matrix_unchecked(Matrix3::from_row_slice(&m)) }
}

/// IK solver working on its own copy of the model's data (the simulation's state is untouched).
pub struct Ik {
    data: MjData<Arc<MjModel>>,
    pub idx: ArmIndex,
}

impl Ik {
    pub fn new(model: Arc<MjModel>) -> Result<Self> {
        let idx = ArmIndex::new(&model)?;
        Ok(Ik { data: MjData::new(model), idx })
    }

    /// Forward kinematics of the pinch site.
    pub fn fk(&mut self, q: &[f64; 6]) -> Pose {
        for (&adr, &qi) in self.idx.qpos.iter().zip(q) {
            self.data.qpos_mut()[adr] = qi;
        }
        self.data.kinematics();
        self.data.com_pos();
        site_pose(&self.data, self.idx.pinch_site)
    }

    /// Joint angles (rad) putting the pinch site at `target`, starting from `seed`.
    pub fn solve(&mut self, seed: &[f64; 6], target: &Pose, what: &str) -> Result<[f64; 6]> {
        let mut q = *seed;
        let lambda2 = 0.03f64.powi(2);
        let (mut ep, mut er) = (f64::INFINITY, f64::INFINITY);
        for _ in 0..500 {
            let cur = self.fk(&q);
            let e_p = target.pos - cur.pos;
            let e_r = (target.rot * cur.rot.inverse()).scaled_axis();
            ep = e_p.norm();
            er = e_r.norm();
            if ep < 1e-3 && er < 1e-2 {
                return Ok(q);
            }
            let (jp, jr) = self.data.jac_site(true, true, self.idx.pinch_site);
            let nv = jp.len() / 3;
            let mut j = Matrix6::zeros();
            for c in 0..6 {
                let d = self.idx.dof[c];
                for r in 0..3 {
                    j[(r, c)] = jp[r * nv + d];
                    j[(r + 3, c)] = jr[r * nv + d];
                }
            }
            let e = Vector6::new(e_p.x, e_p.y, e_p.z, e_r.x, e_r.y, e_r.z);
            let jjt = j * j.transpose() + Matrix6::identity() * lambda2;
            let Some(inv) = jjt.try_inverse() else { break };
            let mut dq = j.transpose() * inv * e;
            let n = dq.norm();
            if n > 0.3 {
                dq *= 0.3 / n;
            }
            for i in 0..6 {
                let [lo, hi] = self.idx.range[i];
                q[i] = (q[i] + dq[i]).clamp(lo, hi);
            }
        }
        Err(SimError::Ik { what: what.into(), residual_m: ep, residual_rad: er })
    }
}
