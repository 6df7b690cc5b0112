//! Object masses as MuJoCo compiles them (shell inertia, real densities) fall in the ranges docs/sim.md states
//! for real objects, and the hollow mug's centre of mass sits low in its body, not at half height.

use mujoco_rs::prelude::*;
use raap_sim::{RobotFiles, SceneSpec, Sim, Task};

fn masses(task: Task, body: &str, seeds: std::ops::Range<u64>) -> Vec<(u64, f64)> {
    let robot = RobotFiles::locate().expect("robot models installed by `make setup`");
    seeds
        .map(|s| {
            let sim = Sim::new(SceneSpec::generate(task, s), &robot).unwrap();
            let b = sim.model.name_to_id(MjtObjBase::mjOBJ_BODY, body).unwrap_or_else(|| panic!("{body}"));
            (s, sim.model.body_mass()[b])
        })
        .collect()
}

#[test]
fn masses_are_those_of_real_objects() {
    for (task, body, lo, hi) in [
        (Task::PickupMug, "obj_mug", 0.2, 0.5),
        (Task::PickupKettle, "obj_kettle", 0.4, 1.0),
        (Task::PickupBottle, "obj_bottle", 0.15, 0.8),
        (Task::OpenDrawer, "obj_drawer", 1.5, 4.5),
        (Task::OpenCabinet, "obj_door", 1.0, 5.0),
    ] {
        let ms = masses(task, body, 0..12);
        let (min, max) = ms.iter().fold((f64::INFINITY, 0.0f64), |(a, b), (_, m)| (a.min(*m), b.max(*m)));
        eprintln!("{task}: {body} {min:.3}–{max:.3} kg over {} seeds", ms.len());
        for (seed, m) in ms {
            assert!((lo..hi).contains(&m), "{task} seed {seed}: {body} weighs {m:.3} kg, not {lo}–{hi} kg");
        }
    }
}

#[test]
fn hollow_mug_has_its_mass_in_the_wall_and_bottom() {
    let robot = RobotFiles::locate().expect("robot models installed by `make setup`");
    let spec = SceneSpec::generate(Task::PickupMug, 5);
    let height = spec.object.params["height_m"].as_f64().unwrap();
    let sim = Sim::new(spec, &robot).unwrap();
    let b = sim.model.name_to_id(MjtObjBase::mjOBJ_BODY, "obj_mug").unwrap();
    // Mass in a thin wall sits farther from the axes than in a solid cylinder of the same mass and size: the
    // sum of the principal moments is larger (handle and bottom included).
    let radius = sim.spec.object.params["radius_m"].as_f64().unwrap();
    let m = sim.model.body_mass()[b];
    let solid_trace = m * (3.0 * radius * radius + height * height) / 6.0 + 0.5 * m * radius * radius;
    let i = sim.model.body_inertia()[b];
    assert!(i.iter().sum::<f64>() > 1.15 * solid_trace, "I {i:?} vs a solid cylinder's trace {solid_trace}");
    // The centre of mass (body frame, z up from the foot) is below half height: the bottom is thicker.
    let com_z = sim.model.body_ipos()[b][2];
    assert!(com_z > 0.0 && com_z < 0.5 * height, "centre of mass at {com_z} of {height}");
}
