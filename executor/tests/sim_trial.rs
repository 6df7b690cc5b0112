//! Trials in MuJoCo with ground-truth affordances: they succeed, and the same trial with the direction
//! reversed fails (the success check can fail).

use raap_executor::{Affordance2d, Recorder, TrialOptions, ground_truth, run_trial, setup};
use raap_sim::{RobotFiles, Task};

fn trial(task: Task, seed: u64, reverse: bool) -> raap_executor::TrialReport {
    let robot = RobotFiles::locate().expect("robot files (run `make setup`)");
    let mut renderer = None;
    let mut scene = setup(task, seed, &robot, &mut renderer).unwrap();
    let gt = ground_truth(&scene).unwrap();
    let aff = if reverse {
        Affordance2d { contact_px: gt.contact_px, direction_px: [-gt.direction_px[0], -gt.direction_px[1]] }
    } else {
        gt
    };
    let mut rec = Recorder::new(None);
    run_trial(&mut scene, if reverse { "reversed" } else { "gt" }, aff, &TrialOptions::default(), &mut rec).unwrap()
}

#[test]
fn drawer_with_ground_truth_opens_and_reversed_does_not() {
    let ok = trial(Task::OpenDrawer, 3, false);
    eprintln!("{}", serde_json::to_string_pretty(&ok).unwrap());
    assert!(ok.outcome.success, "{:?}", ok.outcome);
    let bad = trial(Task::OpenDrawer, 3, true);
    eprintln!("{}", serde_json::to_string_pretty(&bad.outcome).unwrap());
    assert!(!bad.outcome.success, "{:?}", bad.outcome);
    assert!(bad.outcome.object_motion < 0.02, "{:?}", bad.outcome);
}

#[test]
fn mug_with_ground_truth_is_lifted_and_reversed_is_not() {
    let ok = trial(Task::PickupMug, 9001, false);
    assert!(ok.outcome.success && ok.outcome.held_at_end, "{:?}", ok.outcome);
    // Pressing the handle down tips the mug about its foot (its origin rises a few cm); it is not lifted.
    let bad = trial(Task::PickupMug, 9001, true);
    assert!(!bad.outcome.success, "{:?}", bad.outcome);
    assert!(bad.outcome.object_motion < 0.1, "{:?}", bad.outcome);
}
