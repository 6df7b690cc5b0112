//! DROID raw release: episode folders (metadata JSON + trajectory.h5 + MP4) written by our writer, read
//! back through HDF5 and FFmpeg; contact within 2 px, the contact frame is the contact step's; broken
//! folders are per-episode errors and the batch goes on.

mod common;

use common::*;
use raap_formats::droid::keys::h5;
use raap_formats::droid::raw::{find_episode_dirs, read_candidates, read_raw_episode, write_raw_episode};
use raap_formats::droid::{CropFrame, DroidOptions, ExteriorCamera, RecordedAt, zed2_fallback_intrinsics};

/// The readers' contact-frame option: these tests check that the frame returned is the contact step's.
fn contact_opts() -> DroidOptions {
    DroidOptions { crop_frame: raap_formats::droid::CropFrame::Contact, ..DroidOptions::default() }
}

fn dist(a: [f32; 2], b: [f64; 2]) -> f64 {
    ((a[0] as f64 - b[0]).powi(2) + (a[1] as f64 - b[1]).powi(2)).sqrt()
}

#[test]
fn raw_episodes_round_trip_and_bad_ones_are_reported() {
    let root = tempfile::tempdir().unwrap();
    // A: the ZED fallback at 640×360 (no intrinsics file). B: its own intrinsics, written beside the metadata.
    let a = episode(640, 360, "put the lid on the pot", None);
    let kb = raap_schemas::Intrinsics { fx: 420.0, fy: 415.0, cx: 310.0, cy: 170.0, width: 640, height: 360 };
    let mut b = episode(640, 360, "wipe the table", Some(kb));
    b.recorded_at = RecordedAt { year: 2023, month: 8, day: 14, hour: 16, minute: 3, second: 9 };
    b.success = false;
    let dir_a = write_raw_episode(root.path(), &a).unwrap();
    let dir_b = write_raw_episode(root.path(), &b).unwrap();
    assert!(dir_a.ends_with("RAAP/success/2023-07-07/Fri_Jul__7_09:42:23_2023"), "{}", dir_a.display());
    assert!(dir_b.ends_with("RAAP/failure/2023-08-14/Mon_Aug_14_16:03:09_2023"), "{}", dir_b.display());
    assert!(dir_a.join("recordings/MP4/20521388.mp4").is_file());
    assert!(dir_a.join("metadata_RAAP+raap0001+2023-07-07-09h-42m-23s.json").is_file());

    // The h5 holds DROID's dataset paths with T rows.
    let file = hdf5_metno::File::open(dir_a.join("trajectory.h5")).unwrap();
    for path in [
        h5::CARTESIAN_POSITION,
        h5::GRIPPER_POSITION,
        h5::JOINT_POSITIONS,
        h5::JOINT_VELOCITIES,
        h5::ACTION_CARTESIAN_POSITION,
        h5::ACTION_CARTESIAN_VELOCITY,
        h5::ACTION_GRIPPER_POSITION,
        h5::ACTION_GRIPPER_VELOCITY,
        h5::ACTION_JOINT_VELOCITY,
        h5::ACTION_TARGET_CARTESIAN_POSITION,
        h5::ACTION_TARGET_GRIPPER_POSITION,
        h5::ROBOT_TIMESTAMP_SECONDS,
        &h5::camera_extrinsics_left("20521388"),
        &h5::camera_extrinsics_right("20521388"),
        &h5::camera_estimated_capture("24400334"),
    ] {
        assert_eq!(file.dataset(path).unwrap().shape()[0], STEPS, "{path}");
    }
    drop(file);
    let raw = read_raw_episode(&dir_a, ExteriorCamera::One).unwrap();
    assert_eq!(raw.gripper_position[CONTACT_STEP], gripper(CONTACT_STEP));

    // Broken episodes beside them: no metadata; trajectory.h5 without gripper_position; an empty MP4.
    let c_dir = root.path().join("RAAP/success/2023-07-08/Sat_Jul__8_10:00:00_2023");
    std::fs::create_dir_all(&c_dir).unwrap();
    std::fs::copy(dir_a.join("trajectory.h5"), c_dir.join("trajectory.h5")).unwrap();
    let mut d = episode(640, 360, "fold the towel", None);
    d.recorded_at = RecordedAt { year: 2023, month: 7, day: 9, hour: 1, minute: 2, second: 3 };
    let d_dir = write_raw_episode(root.path(), &d).unwrap();
    {
        let f = hdf5_metno::File::open_rw(d_dir.join("trajectory.h5")).unwrap();
        f.unlink(h5::GRIPPER_POSITION).unwrap();
    }
    let mut e = episode(640, 360, "close the box", None);
    e.recorded_at = RecordedAt { year: 2023, month: 7, day: 10, hour: 1, minute: 2, second: 3 };
    let e_dir = write_raw_episode(root.path(), &e).unwrap();
    std::fs::write(e_dir.join("recordings/MP4/20521388.mp4"), b"").unwrap();

    assert_eq!(find_episode_dirs(root.path()).unwrap().len(), 5);
    let got: Vec<_> = read_candidates(root.path(), &contact_opts()).unwrap().collect();
    let errs: Vec<String> = got.iter().filter_map(|r| r.as_ref().err().map(|e| e.to_string())).collect();
    assert_eq!(errs.len(), 3, "{errs:?}");
    assert!(errs.iter().any(|e| e.contains("Sat_Jul__8_10:00:00_2023: metadata: no metadata_<id>.json")), "{errs:?}");
    assert!(errs.iter().any(|e| e.contains("observation/robot_state/gripper_position: missing dataset")), "{errs:?}");
    assert!(errs.iter().any(|e| e.contains("recordings/MP4/20521388.mp4: ") && e.contains("20521388.mp4")), "{errs:?}");

    let oks: Vec<_> = got.into_iter().filter_map(Result::ok).collect();
    assert_eq!(oks.len(), 2);
    for c in &oks {
        let k = if c.task == "wipe the table" { kb } else { zed2_fallback_intrinsics(640, 360) };
        assert_eq!(c.intrinsics, Some(k), "{}", c.task);
        assert_eq!(c.source, raap_schemas::Source::DroidRaw);
        assert!(c.episode_id.starts_with("RAAP/"), "{}", c.episode_id);
        assert_eq!(c.frame_index as usize, CONTACT_STEP);
        assert_eq!(c.frame.dimensions(), (640, 360));
        let truth = project(&k, ee_world(CONTACT_STEP));
        assert!(dist(c.trajectory_px[0], truth) < 2.0, "{}: contact {:?} vs {truth:?}", c.task, c.trajectory_px[0]);
        assert!(dist(c.trajectory_px[0], red_centroid(&c.frame)) < 2.0, "the MP4 frame is the contact step's");
        let last = c.trajectory_px[c.trajectory_px.len() - 1];
        let dir = [(last[0] - c.trajectory_px[0][0]) as f64, (last[1] - c.trajectory_px[0][1]) as f64];
        assert!(angle_deg(dir, expected_direction(&k)) < 2.0);
    }
    // A flag's intrinsics win over the file and the fallback.
    let flag = raap_schemas::Intrinsics { fx: 1000.0, fy: 1000.0, cx: 640.0, cy: 360.0, width: 1280, height: 720 };
    let opts = DroidOptions { intrinsics: Some(flag), ..contact_opts() };
    let c = raap_formats::droid::raw::read_episode_candidate(&dir_b, "b", &opts).unwrap();
    assert_eq!(c.intrinsics.unwrap().fx, 500.0, "scaled from 1280×720 to the 640×360 frames");
    // The crop from the first frame: step 0's pixels (the marker where the gripper starts), the same contact
    // and path, and the entry keyed by frame 0.
    let at_contact = raap_formats::droid::raw::read_episode_candidate(&dir_b, "b", &contact_opts()).unwrap();
    let opts = DroidOptions { crop_frame: CropFrame::First, ..contact_opts() };
    let first = raap_formats::droid::raw::read_episode_candidate(&dir_b, "b", &opts).unwrap();
    assert_eq!(first.frame_index, 0);
    assert_eq!(first.trajectory_px, at_contact.trajectory_px);
    let seen = red_centroid(&first.frame).map(|v| v as f32);
    let start = project(&kb, ee_world(0));
    assert!(dist(seen, start) < 2.0, "{seen:?} vs {start:?}");
    assert!(dist(seen, project(&kb, ee_world(CONTACT_STEP))) > 10.0, "a different frame");
}
