//! The UR5e DH chain (the real robot's kinematics) agrees with the Menagerie MuJoCo model the simulation runs.

use mujoco_rs::prelude::*;
use nalgebra::Vector3;
use raap_lift::kinematics::Chain;
use raap_sim::{RobotFiles, SceneSpec, Sim, Task};
use rand::SeedableRng;

#[test]
fn dh_flange_matches_the_mujoco_attachment_site() {
    let robot = RobotFiles::locate().expect("robot files (run `make setup`)");
    let mut sim = Sim::new(SceneSpec::generate(Task::OpenDrawer, 0), &robot).unwrap();
    let site = sim.model.name_to_id(MjtObjBase::mjOBJ_SITE, "attachment_site").expect("attachment_site");
    let chain = Chain::ur5e();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..20 {
        let q: [f64; 6] = chain.random_q(&mut rng).try_into().unwrap();
        sim.set_arm(&q);
        sim.data.forward();
        let mj = Vector3::from(sim.data.site_xpos()[site]);
        // The Menagerie base frame is UR's DH base frame; its link lengths are rounded to the millimetre.
        let dh = chain.fk(&q).translation.vector;
        assert!((mj - dh).norm() < 2.5e-3, "q {q:?}: MuJoCo {mj:?} vs DH {dh:?}");
    }
}

/// The DROID export is in the real robot's base frame: each exported end-effector pose (the pinch point) is
/// where the DH chain puts the tool for the exported joint positions — flange plus the gripper's length along
/// the flange's z axis, approach axis = flange z. A half-turned base frame would mirror x and y.
#[test]
fn exported_droid_poses_agree_with_dh_of_the_exported_joints() {
    let robot = RobotFiles::locate().expect("robot files (run `make setup`)");
    let mut renderer = None;
    let chain = Chain::ur5e();
    for (task, seed) in [(Task::OpenDrawer, 41), (Task::PickupBottle, 42)] {
        let ep = raap_sim::run_episode(task, seed, &robot, &mut renderer).unwrap();
        // The tool length (attachment site to pinch point) from the compiled model at the first frame.
        let mut sim = Sim::new(SceneSpec::generate(task, seed), &robot).unwrap();
        sim.set_arm(&ep.states[0].joint_position_rad);
        sim.data.forward();
        let site = sim.model.name_to_id(MjtObjBase::mjOBJ_SITE, "attachment_site").expect("attachment_site");
        let tool_m = (sim.pinch().pos - Vector3::from(sim.data.site_xpos()[site])).norm();
        assert!((0.14..0.17).contains(&tool_m), "tool length {tool_m}");
        let droid = raap_sim::export::droid_episode(&ep);
        for step in &droid.steps {
            let q: [f64; 6] = step.joint_position[..6].try_into().unwrap();
            let flange = chain.fk(&q);
            let z = flange.rotation * Vector3::z();
            let want = flange.translation.vector + z * tool_m;
            let p = &step.cartesian_position;
            let got = Vector3::new(p[0], p[1], p[2]);
            assert!((got - want).norm() < 3e-3, "{task}: exported {got:?} vs DH {want:?}");
            // DROID's euler_xyz (nalgebra roll/pitch/yaw): the pose's z column is the approach axis.
            let approach = nalgebra::Rotation3::from_euler_angles(p[3], p[4], p[5]) * Vector3::z();
            assert!(approach.angle(&z).to_degrees() < 1.0, "{task}: approach {approach:?} vs DH flange z {z:?}");
        }
    }
}
