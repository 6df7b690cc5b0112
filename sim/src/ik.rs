//! Damped-least-squares inverse kinematics of the arm's pinch site over its joints (6 or 7), within limits.

use crate::error::{Result, SimError};
use crate::robot::{ArmQ, ArmSpec};
use mujoco_rs::prelude::*;
use nalgebra::{Matrix3, Matrix6, Matrix6xX, Rotation3, Vector3, Vector6};
use std::sync::Arc;

/// Indices of the arm and gripper in a compiled scene.
#[derive(Debug, Clone)]
pub struct ArmIndex {
    pub spec: &'static ArmSpec,
    pub qpos: Vec<usize>,
    pub dof: Vec<usize>,
    pub act: Vec<usize>,
    pub range: Vec<[f64; 2]>,
    pub pinch_site: usize,
    pub gripper_act: usize,
    pub gripper_qpos: usize,
}

fn id(model: &MjModel, ty: MjtObjBase, kind: &'static str, name: &str) -> Result<usize> {
    model.name_to_id(ty, name).ok_or_else(|| SimError::MissingName { kind, name: name.into() })
}

impl ArmIndex {
    pub fn new(model: &MjModel, spec: &'static ArmSpec) -> Result<Self> {
        let mut idx = ArmIndex {
            spec,
            qpos: Vec::new(),
            dof: Vec::new(),
            act: Vec::new(),
            range: Vec::new(),
            pinch_site: id(model, MjtObjBase::mjOBJ_SITE, "site", spec.pinch_site)?,
            gripper_act: id(model, MjtObjBase::mjOBJ_ACTUATOR, "actuator", spec.gripper_actuator)?,
            gripper_qpos: model.jnt_qposadr()[id(model, MjtObjBase::mjOBJ_JOINT, "joint", spec.gripper_joint)?]
                as usize,
        };
        for (joint, actuator) in spec.joints.iter().zip(spec.actuators) {
            let j = id(model, MjtObjBase::mjOBJ_JOINT, "joint", joint)?;
            idx.qpos.push(model.jnt_qposadr()[j] as usize);
            idx.dof.push(model.jnt_dofadr()[j] as usize);
            idx.range.push(model.jnt_range()[j]);
            idx.act.push(id(model, MjtObjBase::mjOBJ_ACTUATOR, "actuator", actuator)?);
        }
        Ok(idx)
    }

    pub fn dof(&self) -> usize {
        self.qpos.len()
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
    pub fn new(model: Arc<MjModel>, spec: &'static ArmSpec) -> Result<Self> {
        let idx = ArmIndex::new(&model, spec)?;
        Ok(Ik { data: MjData::new(model), idx })
    }

    /// Forward kinematics of the pinch site.
    pub fn fk(&mut self, q: &[f64]) -> Pose {
        for (&adr, &qi) in self.idx.qpos.iter().zip(q) {
            self.data.qpos_mut()[adr] = qi;
        }
        self.data.kinematics();
        self.data.com_pos();
        site_pose(&self.data, self.idx.pinch_site)
    }

    /// Joint angles (rad) putting the pinch site at `target`, starting from `seed`.
    pub fn solve(&mut self, seed: &ArmQ, target: &Pose, what: &str) -> Result<ArmQ> {
        let mut q = *seed;
        let n = self.idx.dof();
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
            let mut j = Matrix6xX::<f64>::zeros(n);
            for c in 0..n {
                let d = self.idx.dof[c];
                for r in 0..3 {
                    j[(r, c)] = jp[r * nv + d];
                    j[(r + 3, c)] = jr[r * nv + d];
                }
            }
            let e = Vector6::new(e_p.x, e_p.y, e_p.z, e_r.x, e_r.y, e_r.z);
            let jjt: Matrix6<f64> = &j * j.transpose() + Matrix6::identity() * lambda2;
            let Some(inv) = jjt.try_inverse() else { break };
            let mut dq = j.transpose() * inv * e;
            let step = dq.norm();
            if step > 0.3 {
                dq *= 0.3 / step;
            }
            for i in 0..n {
                let [lo, hi] = self.idx.range[i];
                q[i] = (q[i] + dq[i]).clamp(lo, hi);
            }
        }
        Err(SimError::Ik { what: what.into(), residual_m: ep, residual_rad: er })
    }
}
