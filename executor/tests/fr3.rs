//! The Franka FR3 + Franka Hand beside the UR5e: its MuJoCo model agrees with the FR3's DH chain (the real
//! arm's kinematics, `raap_lift::kinematics::Chain::fr3`), and the hand grasps physically — a mug lifted and
//! held, a drawer opened with the ground-truth affordance and not with it reversed.

use nalgebra::Vector3;
use raap_executor::{Affordance2d, Recorder, TrialOptions, ground_truth, run_trial, setup};
use raap_lift::kinematics::Chain;
use raap_sim::robot::{Arm, ArmQ};
use raap_sim::{RobotFiles, SceneSpec, Sim, Task};
use rand::SeedableRng;

fn fr3() -> RobotFiles {
    RobotFiles::locate_arm(Arm::Fr3).expect("the FR3 model (run `make setup`)")
}

#[test]
fn fr3_dh_tcp_matches_the_mujoco_pinch_site() {
    let mut sim = Sim::new(SceneSpec::generate(Task::OpenDrawer, 0), &fr3()).unwrap();
    assert_eq!(sim.idx.dof(), 7);
    let chain = Chain::fr3();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for _ in 0..20 {
        let q = ArmQ::from_slice(&chain.random_q(&mut rng));
        sim.set_arm(&q);
        sim.data.forward();
        let flange = chain.fk(&q);
        // Franka's TCP: 0.1034 m along the flange's z, where the model's pinch site sits between the pads.
        let tcp = flange.translation.vector + flange.rotation * Vector3::new(0.0, 0.0, 0.1034);
        let pinch = sim.pinch();
        assert!((pinch.pos - tcp).norm() < 1e-3, "q {q:?}: MuJoCo {:?} vs DH {tcp:?}", pinch.pos);
        // The approach axis (the pinch frame's z) is the flange's z.
        let z = flange.rotation * Vector3::z();
        assert!((pinch.rot * Vector3::z()).angle(&z) < 1e-3, "q {q:?}");
    }
}

fn trial(task: Task, seed: u64, reverse: bool) -> raap_executor::TrialReport {
    let mut renderer = None;
    let mut scene = setup(task, seed, &fr3(), &mut renderer).unwrap();
    let gt = ground_truth(&scene).unwrap();
    let aff = if reverse {
        Affordance2d { contact_px: gt.contact_px, direction_px: [-gt.direction_px[0], -gt.direction_px[1]] }
    } else {
        gt
    };
    let mut rec = Recorder::new(None);
    let opts = TrialOptions::for_arm(Arm::Fr3);
    run_trial(&mut scene, if reverse { "reversed" } else { "gt" }, aff, &opts, &mut rec).unwrap()
}

#[test]
fn franka_hand_lifts_a_mug_by_friction() {
    let r = trial(Task::PickupMug, MUG_SEED, false);
    assert!(r.outcome.success && r.outcome.held_at_end, "{:?}", r.outcome);
    let load = r.outcome.grip_at_close;
    assert!(load.left.normal_n > 5.0 && load.right.normal_n > 5.0, "both fingers press: {load:?}");
}

#[test]
fn fr3_opens_a_drawer_with_ground_truth_and_not_reversed() {
    let ok = trial(Task::OpenDrawer, DRAWER_SEED, false);
    assert!(ok.outcome.success, "{:?}", ok.outcome);
    let bad = trial(Task::OpenDrawer, DRAWER_SEED, true);
    assert!(!bad.outcome.success, "{:?}", bad.outcome);
    assert!(bad.outcome.object_motion < 0.02, "{:?}", bad.outcome);
}

const MUG_SEED: u64 = 9500;
const DRAWER_SEED: u64 = 9500;
