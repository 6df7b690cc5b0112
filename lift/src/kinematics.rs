//! Serial-chain kinematics from Denavit–Hartenberg tables, and damped-least-squares IK within joint limits,
//! for the two robots of the paper: the UR5e (simulation) and the Franka Research 3 (real robot).
//!
//! Poses are `base_from_flange` (m, the manufacturer's base frame and flange frame). The tables are the
//! manufacturers' published ones: UR's standard DH parameters, Franka's modified (Craig) DH parameters.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use std::f64::consts::{FRAC_PI_2, PI};

/// Each joint's axis and origin in the base frame.
type JointFrames = Vec<(Vector3<f64>, Vector3<f64>)>;

/// Which DH convention a table uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DhConvention {
    /// `Rz(θ) Tz(d) Tx(a) Rx(α)`; joint i turns about z of frame i−1.
    Standard,
    /// Craig's `Rx(α) Tx(a) Rz(θ) Tz(d)`; joint i turns about z of frame i.
    Modified,
}

/// One revolute joint's DH row (m, rad) and its limits (rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhJoint {
    pub a_m: f64,
    pub d_m: f64,
    pub alpha_rad: f64,
    pub limits_rad: [f64; 2],
}

/// A robot arm as a DH chain ending at its flange.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    pub name: &'static str,
    pub convention: DhConvention,
    pub joints: Vec<DhJoint>,
    /// Fixed transform from the last DH frame to the flange.
    pub last_from_flange: Isometry3<f64>,
}

fn dh(a: f64, d: f64, alpha: f64, lo: f64, hi: f64) -> DhJoint {
    DhJoint { a_m: a, d_m: d, alpha_rad: alpha, limits_rad: [lo, hi] }
}

impl Chain {
    /// UR5e, standard DH (Universal Robots' published table); limits as the Menagerie model (elbow ±π).
    pub fn ur5e() -> Self {
        let full = 2.0 * PI;
        Chain {
            name: "ur5e",
            convention: DhConvention::Standard,
            joints: vec![
                dh(0.0, 0.1625, FRAC_PI_2, -full, full),
                dh(-0.425, 0.0, 0.0, -full, full),
                dh(-0.3922, 0.0, 0.0, -PI, PI),
                dh(0.0, 0.1333, FRAC_PI_2, -full, full),
                dh(0.0, 0.0997, -FRAC_PI_2, -full, full),
                dh(0.0, 0.0996, 0.0, -full, full),
            ],
            last_from_flange: Isometry3::identity(),
        }
    }

    /// Franka Research 3, modified DH (Franka's published table and joint limits); the flange sits
    /// 0.107 m along the last z axis.
    pub fn fr3() -> Self {
        Chain {
            name: "fr3",
            convention: DhConvention::Modified,
            joints: vec![
                dh(0.0, 0.333, 0.0, -2.7437, 2.7437),
                dh(0.0, 0.0, -FRAC_PI_2, -1.7837, 1.7837),
                dh(0.0, 0.316, FRAC_PI_2, -2.9007, 2.9007),
                dh(0.0825, 0.0, FRAC_PI_2, -3.0421, -0.1518),
                dh(-0.0825, 0.384, -FRAC_PI_2, -2.8065, 2.8065),
                dh(0.0, 0.0, FRAC_PI_2, 0.5445, 4.5169),
                dh(0.088, 0.0, FRAC_PI_2, -3.0159, 3.0159),
            ],
            last_from_flange: Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.107), UnitQuaternion::identity()),
        }
    }

    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// A uniformly random configuration within the limits.
    pub fn random_q(&self, rng: &mut impl Rng) -> Vec<f64> {
        self.joints.iter().map(|j| rng.random_range(j.limits_rad[0]..j.limits_rad[1])).collect()
    }

    pub fn within_limits(&self, q: &[f64]) -> bool {
        q.iter().zip(&self.joints).all(|(v, j)| *v >= j.limits_rad[0] - 1e-9 && *v <= j.limits_rad[1] + 1e-9)
    }

    /// `base_from_flange`, and for each joint its axis and origin in the base frame (for the Jacobian).
    fn fk_frames(&self, q: &[f64]) -> (Isometry3<f64>, JointFrames) {
        let mut t = Matrix4::identity();
        let mut axes = Vec::with_capacity(q.len());
        for (j, &th) in self.joints.iter().zip(q) {
            let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), j.alpha_rad).to_homogeneous();
            let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), th).to_homogeneous();
            let tx = Translation3::new(j.a_m, 0.0, 0.0).to_homogeneous();
            let tz = Translation3::new(0.0, 0.0, j.d_m).to_homogeneous();
            match self.convention {
                DhConvention::Standard => {
                    axes.push((t.fixed_view::<3, 1>(0, 2).into(), t.fixed_view::<3, 1>(0, 3).into()));
                    t = t * rz * tz * tx * rx;
                }
                DhConvention::Modified => {
                    t = t * rx * tx;
                    axes.push((t.fixed_view::<3, 1>(0, 2).into(), t.fixed_view::<3, 1>(0, 3).into()));
                    t = t * rz * tz;
                }
            }
        }
        let rot = Rotation3::from_matrix(&t.fixed_view::<3, 3>(0, 0).into());
        let pos: Vector3<f64> = t.fixed_view::<3, 1>(0, 3).into();
        let last = Isometry3::from_parts(Translation3::from(pos), UnitQuaternion::from_rotation_matrix(&rot));
        (last * self.last_from_flange, axes)
    }

    /// Forward kinematics: `base_from_flange`.
    pub fn fk(&self, q: &[f64]) -> Isometry3<f64> {
        self.fk_frames(q).0
    }

    /// Geometric Jacobian (6 × dof: linear rows, then angular) of the flange in the base frame.
    pub fn jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        let (flange, axes) = self.fk_frames(q);
        let p = flange.translation.vector;
        let mut j = DMatrix::zeros(6, q.len());
        for (c, (z, o)) in axes.iter().enumerate() {
            let v = z.cross(&(p - o));
            for r in 0..3 {
                j[(r, c)] = v[r];
                j[(r + 3, c)] = z[r];
            }
        }
        j
    }
}

/// IK settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    pub max_iters: usize,
    /// Converged when position error < this (m) and rotation error < `tol_rad`.
    pub tol_m: f64,
    pub tol_rad: f64,
    /// Damping λ of `Jᵀ (J Jᵀ + λ² I)⁻¹`.
    pub damping: f64,
    /// Random restarts after the seed fails (drawn within the limits).
    pub restarts: usize,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions { max_iters: 300, tol_m: 1e-4, tol_rad: 1e-3, damping: 0.02, restarts: 8 }
    }
}

/// An IK answer: joint angles (rad) within limits and the remaining error.
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolution {
    pub q: Vec<f64>,
    pub error_m: f64,
    pub error_rad: f64,
    pub iterations: usize,
}

fn pose_error(target: &Isometry3<f64>, cur: &Isometry3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let e_p = target.translation.vector - cur.translation.vector;
    let e_r = (target.rotation * cur.rotation.inverse()).scaled_axis();
    (e_p, e_r)
}

fn dls(chain: &Chain, seed: &[f64], target: &Isometry3<f64>, o: &IkOptions) -> IkSolution {
    let mut q = seed.to_vec();
    let n = q.len();
    let mut best = IkSolution { q: q.clone(), error_m: f64::INFINITY, error_rad: f64::INFINITY, iterations: 0 };
    for it in 0..o.max_iters {
        let (e_p, e_r) = pose_error(target, &chain.fk(&q));
        if e_p.norm() < best.error_m + 1e-12 || e_p.norm() < o.tol_m {
            best = IkSolution { q: q.clone(), error_m: e_p.norm(), error_rad: e_r.norm(), iterations: it };
        }
        if e_p.norm() < o.tol_m && e_r.norm() < o.tol_rad {
            return best;
        }
        let j = chain.jacobian(&q);
        let e = DVector::from_iterator(6, e_p.iter().chain(e_r.iter()).copied());
        let jjt = &j * j.transpose() + DMatrix::identity(6, 6) * o.damping.powi(2);
        let Some(inv) = jjt.try_inverse() else { break };
        let mut dq = j.transpose() * inv * e;
        // Small steps keep the linearisation valid far from the target.
        let norm = dq.norm();
        if norm > 0.4 {
            dq *= 0.4 / norm;
        }
        for i in 0..n {
            let [lo, hi] = chain.joints[i].limits_rad;
            q[i] = (q[i] + dq[i]).clamp(lo, hi);
        }
    }
    best
}

/// Joint angles putting the flange at `base_from_flange`, from `seed`, then from random restarts; `None` when
/// no start converges (the pose is out of reach within the limits).
pub fn solve(
    chain: &Chain,
    seed: &[f64],
    target: &Isometry3<f64>,
    opts: &IkOptions,
    rng: &mut impl Rng,
) -> Option<IkSolution> {
    let converged = |s: &IkSolution| s.error_m < opts.tol_m && s.error_rad < opts.tol_rad;
    let first = dls(chain, seed, target, opts);
    if converged(&first) {
        return Some(first);
    }
    (0..opts.restarts).map(|_| dls(chain, &chain.random_q(rng), target, opts)).find(converged)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn ur5e_zero_pose_matches_the_published_geometry() {
        // At q = 0 the UR arm lies stretched along −x of its base: x = a2 + a3, y = −(d4 + d6), z = d1 − d5.
        let f = Chain::ur5e().fk(&[0.0; 6]).translation.vector;
        assert!((f - Vector3::new(-0.8172, -0.2329, 0.0628)).norm() < 1e-9, "{f:?}");
    }

    #[test]
    fn fr3_zero_pose_matches_the_published_geometry() {
        // Franka at q = 0 (outside its q4 limit, but a valid FK input): x = a4 + a5 + a7 = 0.088,
        // z = d1 + d3 + d5 − d_flange = 0.333 + 0.316 + 0.384 − 0.107.
        let f = Chain::fr3().fk(&[0.0; 7]).translation.vector;
        assert!((f - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-9, "{f:?}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for chain in [Chain::ur5e(), Chain::fr3()] {
            let q = chain.random_q(&mut rng);
            let j = chain.jacobian(&q);
            let h = 1e-6;
            for c in 0..chain.dof() {
                let mut qp = q.clone();
                qp[c] += h;
                let dp = (chain.fk(&qp).translation.vector - chain.fk(&q).translation.vector) / h;
                for r in 0..3 {
                    assert!((dp[r] - j[(r, c)]).abs() < 1e-4, "{} joint {c} row {r}", chain.name);
                }
            }
        }
    }

    #[test]
    fn ik_reaches_random_reachable_poses_to_under_a_millimetre() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for chain in [Chain::ur5e(), Chain::fr3()] {
            let mut solved = 0;
            let trials = 40;
            for _ in 0..trials {
                let q_true = chain.random_q(&mut rng);
                let target = chain.fk(&q_true);
                // Seed near the answer, as a controller does from the current state.
                let seed: Vec<f64> = q_true
                    .iter()
                    .zip(&chain.joints)
                    .map(|(q, j)| (q + rng.random_range(-0.3..0.3)).clamp(j.limits_rad[0], j.limits_rad[1]))
                    .collect();
                let Some(s) = solve(&chain, &seed, &target, &IkOptions::default(), &mut rng) else { continue };
                let reached = chain.fk(&s.q);
                let err = (reached.translation.vector - target.translation.vector).norm();
                assert!(err < 1e-3, "{}: {err} m", chain.name);
                assert!(reached.rotation.angle_to(&target.rotation) < 1e-2, "{}", chain.name);
                assert!(chain.within_limits(&s.q), "{}: {:?}", chain.name, s.q);
                solved += 1;
            }
            assert!(solved >= trials * 95 / 100, "{}: {solved}/{trials} solved", chain.name);
        }
    }

    #[test]
    fn ik_refuses_an_unreachable_pose() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let far = Isometry3::translation(3.0, 0.0, 0.5);
        let opts = IkOptions { restarts: 2, ..Default::default() };
        assert!(solve(&Chain::ur5e(), &[0.0; 6], &far, &opts, &mut rng).is_none());
        assert!(solve(&Chain::fr3(), &[0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], &far, &opts, &mut rng).is_none());
    }
}
