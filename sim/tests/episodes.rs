//! End-to-end checks of recorded demonstrations against MuJoCo's own geometry (real MuJoCo, real
//! rendering; a few short episodes).

use nalgebra::Vector2;
use raap_geometry::{angle_deg_f64, dominant_direction};
use raap_sim::demo::Sim;
use raap_sim::generate::gripper_path_px;
use raap_sim::raycast::{self, LABEL_OBJECT};
use raap_sim::robot::HOME_Q;
use raap_sim::{GroundTruth, Renderer, RobotFiles, SceneSpec, Task, run_episode};

fn robot() -> RobotFiles {
    RobotFiles::locate().expect("robot models installed by `make setup`")
}

/// The ground-truth 2D direction is the dominant direction of the gripper's recorded (projected) path.
#[test]
fn gt_direction_matches_recorded_gripper_path() {
    let robot = robot();
    let mut renderer = None;
    for (task, seed) in
        [(Task::OpenDrawer, 11), (Task::OpenMicrowave, 12), (Task::OpenCabinet, 13), (Task::PickupKettle, 14)]
            .into_iter()
            // The categories issue 23 added.
            .chain([(Task::OpenFridge, 15), (Task::PickupCan, 16), (Task::PickupCarton, 17), (Task::PickupPan, 18)])
    {
        let ep = run_episode(task, seed, &robot, &mut renderer).unwrap_or_else(|e| panic!("{task} {seed}: {e}"));
        let gt = GroundTruth::from_episode(&ep);
        let path: Vec<Vector2<f64>> = gripper_path_px(&ep).iter().map(|p| Vector2::new(p[0], p[1])).collect();
        assert!(path.len() >= 10, "{task}: {} post-contact frames", path.len());
        let pts: Vec<[f64; 2]> = path.iter().map(|p| [p.x, p.y]).collect();
        let rec = dominant_direction(&pts, 5.0).unwrap_or_else(|| panic!("{task}: gripper path too short: {path:?}"));
        let err = angle_deg_f64(rec, gt.direction_px);
        assert!(err < 5.0, "{task} seed {seed}: recorded {rec:?} vs ground truth {:?}: {err:.2}°", gt.direction_px);
        // The contact pixel is where the gripper is when the fingers close.
        let at_contact = Vector2::from(gt.contact_px) - path[0];
        assert!(at_contact.norm() < 6.0, "{task}: gripper {:.1} px from the contact at closing", at_contact.norm());
        // The held part really moved (drawer out, door open, object lifted).
        let last = ep.states.last().unwrap();
        assert!(last.object_q > 0.05, "{task}: object moved only {}", last.object_q);
        // Closed onto the part: a 2F-85 holding a wide can or box (4–8 cm of its 8.5 cm stroke) stops early.
        let min_closed = if ep.spec.object.grasp.width_m > 0.04 { 0.15 } else { 0.5 };
        assert!(last.gripper_position > min_closed, "{task}: gripper not closed ({})", last.gripper_position);
        assert_eq!(gt.n_frames, ep.frames.len());
        assert!((gt.fps - 15.0).abs() < 1e-12);
    }
}

/// Rendered depth back-projects onto the surfaces MuJoCo's ray caster finds, within 1 cm.
#[test]
fn depth_back_projects_onto_object_surfaces() {
    let robot = robot();
    let mut renderer: Option<Renderer> = None;
    for (task, seed) in [(Task::OpenDrawer, 3), (Task::PickupBowl, 4), (Task::OpenMicrowave, 5)] {
        let mut sim = Sim::new(SceneSpec::generate(task, seed), &robot).unwrap();
        sim.set_arm(&HOME_Q);
        sim.data.forward();
        // The Menagerie `base` body is UR's base_link (Rz π); the documented constant is what MuJoCo compiled.
        let base = sim.model.name_to_id(mujoco_rs::prelude::MjtObjBase::mjOBJ_BODY, "base").unwrap();
        let q = sim.data.xquat()[base];
        let want = raap_sim::robot::world_from_base_link().rotation;
        let dot = q[0] * want.w + q[1] * want.i + q[2] * want.j + q[3] * want.k;
        assert!(dot.abs() > 1.0 - 1e-9 && sim.data.xpos()[base] == [0.0; 3], "base pose {q:?}");
        let r = renderer.get_or_insert_with(|| Renderer::new(&sim.model).unwrap());
        let frame = r.render(&mut sim.data).unwrap();
        let cam = sim.camera();
        let labels = raycast::geom_labels(&sim);
        let (mut n, mut within, mut errs) = (0, 0, Vec::new());
        for v in (0..frame.height).step_by(3) {
            for u in (0..frame.width).step_by(3) {
                let (uc, vc) = (f64::from(u) + 0.5, f64::from(v) + 0.5);
                let Some((g, dist)) = raycast::cast(&mut sim, &cam, uc, vc) else { continue };
                if labels[g] != LABEL_OBJECT {
                    continue;
                }
                let hit = cam.center_m + cam.pixel_ray(uc, vc) * dist;
                let p = cam.back_project(uc, vc, f64::from(frame.depth_at(u, v)));
                let e = (p - hit).norm();
                n += 1;
                within += usize::from(e < 0.01);
                errs.push(e);
            }
        }
        errs.sort_by(f64::total_cmp);
        assert!(n > 100, "{task}: only {n} object pixels sampled");
        let median = errs[errs.len() / 2];
        // Silhouette pixels may rasterise to the background behind; everything else must agree.
        assert!(within as f64 >= 0.97 * n as f64, "{task}: {within}/{n} within 1 cm (median {median:.4} m)");
        assert!(median < 0.001, "{task}: median error {median:.4} m");
    }
}

/// Same seed → identical ground truth and identical first frame; another seed → a different scene.
#[test]
fn deterministic_for_a_seed() {
    let robot = robot();
    let mut renderer = None;
    let a = run_episode(Task::PickupBottle, 21, &robot, &mut renderer).unwrap();
    let b = run_episode(Task::PickupBottle, 21, &robot, &mut renderer).unwrap();
    let c = run_episode(Task::PickupBottle, 22, &robot, &mut renderer).unwrap();
    let ja = serde_json::to_string(&GroundTruth::from_episode(&a)).unwrap();
    let jb = serde_json::to_string(&GroundTruth::from_episode(&b)).unwrap();
    assert_eq!(ja, jb);
    assert_eq!(a.frames[0].rgb.as_raw(), b.frames[0].rgb.as_raw(), "first frame bytes differ");
    assert_ne!(ja, serde_json::to_string(&GroundTruth::from_episode(&c)).unwrap());
    assert_ne!(a.frames[0].rgb.as_raw(), c.frames[0].rgb.as_raw());
    // The contact is in view, on the object, at frame 0.
    let gt = GroundTruth::from_episode(&a);
    let [x, y] = gt.contact_px;
    assert!(x > 0.0 && x < 320.0 && y > 0.0 && y < 240.0, "{x} {y}");
    assert_eq!(a.labels[0].get_pixel(x as u32, y as u32).0[0], LABEL_OBJECT, "contact pixel is not on the bottle");
}

/// Distractors show in the frames but not in the object's mask, and leave the demonstration and its ground
/// truth as they were.
#[test]
fn distractors_show_in_the_frame_but_change_nothing_else() {
    use raap_sim::demo::{RecordOptions, run_episode_with};
    let robot = robot();
    let mut renderer = None;
    for (task, seed) in [(Task::OpenDrawer, 21), (Task::PickupMug, 22), (Task::OpenFridge, 23)] {
        let plain = run_episode_with(task, seed, &robot, &mut renderer, RecordOptions::default()).unwrap();
        let opts = RecordOptions { distractors: 3, ..Default::default() };
        let with = run_episode_with(task, seed, &robot, &mut renderer, opts).unwrap();
        assert!(!with.spec.distractors.is_empty(), "{task}: no distractor placed");
        assert_ne!(plain.frames[0].rgb, with.frames[0].rgb, "{task}: the distractors are not in the frame");
        let object_px = |ep: &raap_sim::Episode| ep.labels[0].pixels().filter(|p| p[0] == LABEL_OBJECT).count();
        assert_eq!(object_px(&plain), object_px(&with), "{task}: a distractor hides part of the object");
        let (a, b) = (GroundTruth::from_episode(&plain), GroundTruth::from_episode(&with));
        assert_eq!(a.contact_px, b.contact_px);
        assert_eq!(a.direction_px, b.direction_px);
        assert!(b.contact_visible);
        assert_eq!(b.params["distractors"].as_array().unwrap().len(), with.spec.distractors.len());
        let last = |ep: &raap_sim::Episode| ep.states.last().unwrap().ee_pos_m;
        assert_eq!(last(&plain), last(&with), "{task}: the demonstration changed");
    }
}
