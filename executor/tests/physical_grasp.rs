//! Physical grasping with real contacts (real MuJoCo): the 2F-85's pads squeeze the part with the gripper's own
//! actuator and only friction holds it. A well-placed grasp holds, a poor one slips, a heavy part lifts.

use nalgebra::Vector3;
use raap_executor::execute::{ExecOptions, Outcome};
use raap_executor::{Recorder, TrialScene, run_grasp, scene_grasp, setup};
use raap_lift::grasp::Grasp;
use raap_sim::objects::Placement;
use raap_sim::{RobotFiles, SceneSpec, Task};

fn robot() -> RobotFiles {
    RobotFiles::locate().expect("robot files (run `make setup`)")
}

fn scene(task: Task, seed: u64) -> TrialScene {
    let mut renderer = None;
    setup(task, seed, &robot(), &mut renderer).unwrap()
}

fn lift(scene: &mut TrialScene, grasp: &Grasp, hold_s: f64) -> Outcome {
    let o = ExecOptions { hold_s, ..ExecOptions::default() };
    run_grasp(scene, grasp, Vector3::z(), &o, &mut Recorder::new(None)).unwrap().expect("a collision-free plan")
}

fn param(spec: &SceneSpec, key: &str) -> f64 {
    spec.object.params[key].as_f64().unwrap_or_else(|| panic!("param {key}"))
}

/// The first wide, heavy mug from `seed` on.
fn wide_mug(seed: u64) -> u64 {
    (seed..seed + 400)
        .find(|&s| {
            let spec = SceneSpec::generate(Task::PickupMug, s);
            param(&spec, "radius_m") > 0.046 && param(&spec, "height_m") > 0.1
        })
        .unwrap()
}

/// The first mug from `seed` on whose body fits between the open pads with room to spare.
fn narrow_mug(seed: u64) -> u64 {
    (seed..seed + 200).find(|&s| param(&SceneSpec::generate(Task::PickupMug, s), "radius_m") < 0.038).unwrap()
}

fn placement(spec: &SceneSpec) -> Placement {
    serde_json::from_value(spec.object.params["placement"].clone()).unwrap()
}

fn top_down(pinch: Vector3<f64>, closing: Vector3<f64>, width_m: f64) -> Grasp {
    Grasp {
        pinch_m: pinch.into(),
        approach: [0.0, 0.0, -1.0],
        closing: closing.normalize().into(),
        width_m,
        distance_to_contact_m: 0.0,
        antipodal_cos: 1.0,
    }
}

#[test]
fn mug_held_by_a_centred_grasp_stays_held_and_one_at_the_rim_edge_slips() {
    let seed = narrow_mug(9300);
    // Centred: the pads across the body, the pinch on the mug's axis (no torque from the centre of mass).
    let mut s = scene(Task::PickupMug, seed);
    let (p, radius, height) = (placement(&s.sim.spec), param(&s.sim.spec, "radius_m"), param(&s.sim.spec, "height_m"));
    let centred = top_down(p.point(Vector3::new(0.0, 0.0, height * 0.6)), p.vector(Vector3::y()), 2.0 * radius);
    let held = lift(&mut s, &centred, 3.0);
    eprintln!("centred: {}", serde_json::to_string_pretty(&held).unwrap());
    assert!(held.grasped && held.held_at_end && held.success, "{held:?}");
    assert!(held.object_motion >= 0.1, "lifted only {:.3} m", held.object_motion);
    assert!(held.max_drift_m < 0.005, "the mug moved {:.4} m in the hand", held.max_drift_m);
    assert!(held.max_cone_use < 0.5 && held.sliding_s == 0.0, "a centred grasp needs little friction: {held:?}");
    assert!(held.grip_at_close.left.normal_n > 1.0 && held.grip_at_close.right.normal_n > 1.0, "{held:?}");

    // Rim edge: one pad inside, one outside the wall, the wall's top 1.5 mm between the pads' tips. What holds
    // the mug's weight moment about the rim (m g r) is the friction couple of the two pads across the wall
    // (≈ μ N t, t = 4 mm): on a wide, heavy mug the moment is larger and the mug turns out of the pinch.
    let seed = wide_mug(9300);
    let mut s = scene(Task::PickupMug, seed);
    let (p, radius, height) = (placement(&s.sim.spec), param(&s.sim.spec, "radius_m"), param(&s.sim.spec, "height_m"));
    let mass =
        s.sim.model.body_mass()[s.sim.model.name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, "obj_mug").unwrap()];
    let wall = raap_sim::objects::mug::WALL_M;
    let tip = pad_tip_below_pinch_m();
    let rim = p.point(Vector3::new(-(radius - wall / 2.0), 0.0, height + tip - 0.0015));
    let edge = top_down(rim, p.vector(Vector3::x()), wall);
    let slipped = lift(&mut s, &edge, 3.0);
    eprintln!("rim edge: {}", serde_json::to_string_pretty(&slipped).unwrap());
    assert!(slipped.grasped, "the pads should first close on the rim: {slipped:?}");
    let grip_n = slipped.grip_at_close.left.normal_n.min(slipped.grip_at_close.right.normal_n);
    let (moment, couple) = (mass * 9.81 * radius, 0.9 * grip_n * wall);
    eprintln!("rim edge: weight moment {moment:.3} N·m vs friction couple ≈ {couple:.3} N·m ({mass:.3} kg)");
    assert!(moment > couple, "this mug is light enough to hang from its rim");
    assert!(!slipped.held_at_end && !slipped.success && slipped.reason == "slipped", "{slipped:?}");
    // The hand went up all the same; the mug did not come with it.
    assert!(slipped.progress_m > 0.2, "the hand stopped at {:.3} m", slipped.progress_m);
    assert!(slipped.object_motion < 0.05, "the mug rose {:.3} m", slipped.object_motion);
    assert!(slipped.max_cone_use >= 0.9, "slip without friction at the cone: {slipped:?}");
}

/// How far below the pinch point the pads' lower edges reach (m), from the compiled 2F-85 with its fingers
/// closed: what a rim-edge grasp overlaps.
fn pad_tip_below_pinch_m() -> f64 {
    use mujoco_rs::prelude::*;
    let mut sim = raap_sim::Sim::new(SceneSpec::generate(Task::PickupMug, 0), &robot()).unwrap();
    sim.set_arm(&raap_sim::robot::HOME_Q);
    sim.data.forward();
    // Close the fingers on nothing (this scene has no robot–object contacts) and let them settle.
    for _ in 0..400 {
        sim.command(&raap_sim::robot::HOME_Q, 1.0);
        sim.data.step();
    }
    sim.data.forward();
    let pinch = sim.pinch();
    let a = pinch.rot * Vector3::z();
    let m = sim.model.clone();
    let mut deepest = f64::NEG_INFINITY;
    for g in 0..m.ffi().ngeom as usize {
        let name = m.id_to_name(MjtObjBase::mjOBJ_GEOM, g).unwrap_or("");
        if !name.contains("_pad") {
            continue;
        }
        let c = Vector3::from(sim.data.geom_xpos()[g]);
        let r = sim.data.geom_xmat()[g];
        let half = m.geom_size()[g];
        // The box corner farthest along the approach axis.
        let along: f64 = (0..3).map(|k| half[k] * (r[k] * a.x + r[3 + k] * a.y + r[6 + k] * a.z).abs()).sum();
        deepest = deepest.max((c - pinch.pos).dot(&a) + along);
    }
    assert!(deepest.is_finite() && deepest > 0.0 && deepest < 0.05, "pad tips {deepest} m past the pinch");
    deepest
}

#[test]
fn kettle_is_lifted_by_its_handle() {
    // One kettle of each handle kind: an arch over the lid and a side handle.
    let mut kinds = std::collections::BTreeSet::new();
    for seed in 9400..9440 {
        let spec = SceneSpec::generate(Task::PickupKettle, seed);
        let kind = spec.object.params["handle"].as_str().unwrap().to_string();
        if !kinds.insert(kind.clone()) {
            continue;
        }
        let mut s = scene(Task::PickupKettle, seed);
        let mass = s.sim.model.body_mass()
            [s.sim.model.name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, "obj_kettle").unwrap()];
        assert!((0.4..1.2).contains(&mass), "an empty kettle weighs 0.4–1.2 kg, this one {mass:.3} kg");
        let g = scene_grasp(&s);
        let out = lift(&mut s, &g, 1.0);
        eprintln!("{kind} handle, seed {seed}, {mass:.3} kg: {}", serde_json::to_string_pretty(&out).unwrap());
        assert!(out.success && out.held_at_end, "{kind} handle: {out:?}");
        assert!(out.object_motion >= 0.10, "{kind} handle: lifted {:.3} m", out.object_motion);
        if kinds.len() == 2 {
            return;
        }
    }
    panic!("no seed with both handle kinds: {kinds:?}");
}

#[test]
fn bottles_the_sampler_missed_are_lifted_by_the_neck_on_its_axis() {
    // Seeds whose sampled grasp (on the visible side of the neck) closed on nothing in the benchmark
    // (docs/BENCHMARKS.md, issue 22): the demonstration's grasp, on the neck's axis, lifts them.
    for seed in [9502, 9506, 9511] {
        let mut s = scene(Task::PickupBottle, seed);
        let g = scene_grasp(&s);
        let out = lift(&mut s, &g, 1.0);
        assert!(out.success && out.held_at_end, "bottle {seed}: {out:?}");
    }
}
