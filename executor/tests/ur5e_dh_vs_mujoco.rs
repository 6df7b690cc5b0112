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
