//! DROID RLDS: TFDS folders written by our writer with the exact DROID keys, read back; contact within
//! 2 px of the truth, the contact frame is the contact step's, the path goes the way the lift goes; bad
//! shards, missing keys and broken JPEGs are per-episode errors and the rest of the batch is read.

mod common;

use std::path::Path;

use common::*;
use raap_formats::droid::keys::rlds as k;
use raap_formats::droid::rlds::{
    RldsWriter, episode_to_example, list_shards, read_candidates, read_episodes, write_rlds,
};
use raap_formats::droid::{DroidOptions, ExteriorCamera, RotationConvention, zed2_fallback_intrinsics};
use raap_formats::example::Example;

/// The readers' contact-frame option: these tests check that the frame returned is the contact step's.
fn contact_opts() -> DroidOptions {
    DroidOptions { crop_frame: raap_formats::droid::CropFrame::Contact, ..DroidOptions::default() }
}

fn dist(a: [f32; 2], b: [f64; 2]) -> f64 {
    ((a[0] as f64 - b[0]).powi(2) + (a[1] as f64 - b[1]).powi(2)).sqrt()
}

#[test]
fn writes_the_tfds_layout_and_reads_contact_and_path() {
    let dir = tempfile::tempdir().unwrap();
    let mut b = episode(320, 180, "", None);
    b.language_instruction_2 = "put the marker in the cup".into();
    let eps = [episode(320, 180, "pick up the red block", None), b, episode(320, 180, "  ", None)];
    let shards = write_rlds(dir.path(), &eps, 2).unwrap();
    let names: Vec<String> = shards.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["droid_101-train.tfrecord-00000-of-00002", "droid_101-train.tfrecord-00001-of-00002"]);
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("dataset_info.json")).unwrap()).unwrap();
    assert_eq!((info["name"].as_str(), info["version"].as_str()), (Some("droid"), Some("1.0.1")));
    assert_eq!(info["splits"][0]["shardLengths"], serde_json::json!(["2", "1"]));
    let features: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("features.json")).unwrap()).unwrap();
    let obs = &features["featuresDict"]["features"]["steps"]["sequence"]["feature"]["featuresDict"]["features"]["observation"];
    assert_eq!(
        obs["featuresDict"]["features"]["exterior_image_1_left"]["image"]["shape"]["dimensions"],
        serde_json::json!(["180", "320", "3"])
    );

    // Every key FORMATS.md lists is in the record.
    let (_, ep0) = read_episodes(dir.path(), ExteriorCamera::One).unwrap().next().unwrap().unwrap();
    assert_eq!(ep0.images_jpeg.len(), STEPS);
    let raw = raap_formats::tfrecord::TfRecordReader::open(&shards[0]).unwrap().next().unwrap().unwrap();
    let ex = Example::decode_bytes(&raw).unwrap();
    for key in [
        k::IS_FIRST,
        k::IS_LAST,
        k::IS_TERMINAL,
        k::LANGUAGE_INSTRUCTION,
        k::LANGUAGE_INSTRUCTION_2,
        k::LANGUAGE_INSTRUCTION_3,
        k::EXTERIOR_IMAGE_1_LEFT,
        k::EXTERIOR_IMAGE_2_LEFT,
        k::WRIST_IMAGE_LEFT,
        k::CARTESIAN_POSITION,
        k::GRIPPER_POSITION,
        k::JOINT_POSITION,
        k::ACTION_CARTESIAN_POSITION,
        k::ACTION_CARTESIAN_VELOCITY,
        k::ACTION_GRIPPER_POSITION,
        k::ACTION_GRIPPER_VELOCITY,
        k::ACTION_JOINT_POSITION,
        k::ACTION_JOINT_VELOCITY,
        k::ACTION,
        k::DISCOUNT,
        k::REWARD,
        k::FILE_PATH,
        k::RECORDING_FOLDERPATH,
        k::BUILDING,
        k::COLLECTOR_ID,
        k::DATE,
        k::EXTRINSICS_WRIST_CAM,
        k::EXTRINSICS_EXTERIOR_CAM_1,
        k::EXTRINSICS_EXTERIOR_CAM_2,
    ] {
        assert!(ex.has(key), "{key} missing");
    }
    assert_eq!(ex.float_list(k::ACTION).unwrap().len(), STEPS * 7);
    assert_eq!(ex.float_list(k::JOINT_POSITION).unwrap().len(), STEPS * 7);

    let got: Vec<_> = read_candidates(dir.path(), &contact_opts()).unwrap().collect();
    assert_eq!(got.len(), 3);
    let kk = zed2_fallback_intrinsics(320, 180);
    for (c, task) in
        [(got[0].as_ref().unwrap(), "pick up the red block"), (got[1].as_ref().unwrap(), "put the marker in the cup")]
    {
        assert_eq!(c.task, task);
        assert_eq!(c.source, raap_schemas::Source::DroidRlds);
        assert!(
            c.episode_id.ends_with("/trajectory.h5") && c.episode_id.contains("Fri_Jul__7_09:42:23_2023"),
            "{}",
            c.episode_id
        );
        assert_eq!(c.frame_index as usize, CONTACT_STEP);
        assert_eq!(c.frame.dimensions(), (320, 180));
        assert_eq!(c.trajectory_px.len(), RELEASE_STEP - CONTACT_STEP);
        let truth = project(&kk, ee_world(CONTACT_STEP));
        assert!(dist(c.trajectory_px[0], truth) < 2.0, "contact {:?} vs truth {truth:?}", c.trajectory_px[0]);
        // The frame returned is the contact step's: its red disk sits on the contact.
        assert!(dist(c.trajectory_px[0], red_centroid(&c.frame)) < 2.0);
        let last = c.trajectory_px[c.trajectory_px.len() - 1];
        let d = [(last[0] - c.trajectory_px[0][0]) as f64, (last[1] - c.trajectory_px[0][1]) as f64];
        assert!(angle_deg(d, expected_direction(&kk)) < 2.0, "path direction {d:?}");
        assert!(d[1] < 0.0, "a lift goes up the image");
        assert_eq!(c.intrinsics, Some(kk));
    }
    let e = got[2].as_ref().unwrap_err().to_string();
    assert!(e.contains("droid_101-train.tfrecord-00001-of-00002#0") || e.contains("-00000-of-00002#"), "{e}");
    assert!(e.contains("steps/language_instruction: empty in all three"), "{e}");

    // The rotation convention is a real option: reading Euler angles as a rotation vector moves the camera.
    let opts = DroidOptions { rotation: RotationConvention::RotationVector, ..contact_opts() };
    let other = read_candidates(dir.path(), &opts).unwrap().next().unwrap();
    match other {
        Ok(c) => assert!(dist(c.trajectory_px[0], project(&kk, ee_world(CONTACT_STEP))) > 20.0),
        Err(e) => assert!(e.to_string().contains("cartesian_position: contact"), "{e}"),
    }
}

#[test]
fn camera_two_and_given_intrinsics() {
    let dir = tempfile::tempdir().unwrap();
    let k2 = raap_schemas::Intrinsics { fx: 200.0, fy: 210.0, cx: 150.0, cy: 95.0, width: 320, height: 180 };
    let mut ep = episode(320, 180, "open the drawer", Some(k2));
    // Camera 1 elsewhere (blank frames, a different pose); camera 2 holds the scene.
    for s in &mut ep.steps {
        s.exterior_image_2 = Some(std::mem::replace(&mut s.exterior_image_1, image::RgbImage::new(320, 180)));
    }
    ep.extrinsics_exterior_1 = [0.0, 0.0, 2.0, 0.0, 0.0, 0.0];
    write_rlds(dir.path(), &[ep], 10).unwrap();
    let opts = DroidOptions { camera: ExteriorCamera::Two, intrinsics: Some(k2), ..contact_opts() };
    let c = read_candidates(dir.path(), &opts).unwrap().next().unwrap().unwrap();
    assert!(dist(c.trajectory_px[0], project(&k2, ee_world(CONTACT_STEP))) < 2.0);
    assert!(dist(c.trajectory_px[0], red_centroid(&c.frame)) < 2.0);
}

fn shard_paths(dir: &Path) -> Vec<std::path::PathBuf> {
    list_shards(dir).unwrap()
}

#[test]
fn bad_records_are_per_episode_errors_and_the_batch_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let good = episode(320, 180, "stack the cups", None);
    let mut w = RldsWriter::create(dir.path(), 3).unwrap();
    // Shard 0: good, missing gripper key, broken JPEG at the contact step.
    w.write_episode(&good).unwrap();
    let mut missing = episode_to_example(&good, 90).unwrap();
    missing.features.as_mut().unwrap().feature.remove(k::GRIPPER_POSITION);
    w.write_example(&missing).unwrap();
    let mut broken = episode_to_example(&good, 90).unwrap();
    let mut jpegs = broken.bytes_list(k::EXTERIOR_IMAGE_1_LEFT).unwrap().to_vec();
    jpegs[CONTACT_STEP] = b"\xff\xd8\xff\xe0 not really a jpeg".to_vec();
    broken.put_bytes(k::EXTERIOR_IMAGE_1_LEFT, jpegs);
    w.write_example(&broken).unwrap();
    // Shard 1: two good episodes (the first gets a bad CRC); shard 2: one good (it gets truncated).
    for _ in 0..3 {
        w.write_episode(&good).unwrap();
    }
    w.finish().unwrap();
    let shards = shard_paths(dir.path());
    assert_eq!(shards.len(), 2);
    let mut bytes = std::fs::read(&shards[1]).unwrap();
    let second_start = {
        let len = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        16 + len
    };
    bytes[100] ^= 0x55; // inside record 0's data → bad CRC; the shard's framing is lost after it
    std::fs::write(&shards[1], &bytes).unwrap();
    // A third shard, truncated in its second record.
    let extra = dir.path().join("droid_101-train.tfrecord-00002-of-00003");
    let rec = episode_to_example(&good, 90).unwrap().to_bytes();
    let mut tw = raap_formats::tfrecord::TfRecordWriter::new(Vec::new());
    tw.write_record(&rec).unwrap();
    tw.write_record(&rec).unwrap();
    let mut framed = tw.into_inner();
    framed.truncate(framed.len() - 1000);
    std::fs::write(&extra, &framed).unwrap();

    let got: Vec<_> = read_candidates(dir.path(), &contact_opts()).unwrap().collect();
    let errs: Vec<String> = got.iter().filter_map(|r| r.as_ref().err().map(|e| e.to_string())).collect();
    assert_eq!(got.iter().filter(|r| r.is_ok()).count(), 2, "{errs:?}");
    assert_eq!(errs.len(), 4, "{errs:?}");
    assert!(errs[0].contains("-00000-of-00002#1: steps/observation/gripper_position: missing feature"), "{}", errs[0]);
    assert!(errs[1].contains("#2: steps/observation/exterior_image_1_left: step 11: JPEG decode"), "{}", errs[1]);
    assert!(
        errs[2].contains("-00001-of-00002#0: tfrecord:") && errs[2].contains("record 0 at byte 0: bad CRC32C"),
        "{}",
        errs[2]
    );
    assert!(errs[3].contains("-00002-of-00003#1: tfrecord:") && errs[3].contains("truncated"), "{}", errs[3]);
    assert!(errs[3].contains(&format!("at byte {}", rec.len() + 16)), "{}", errs[3]);
    let _ = second_start;
}

#[test]
fn folder_problems_fail_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let e = read_candidates(dir.path(), &contact_opts()).err().unwrap().to_string();
    assert!(e.contains("features.json"), "{e}");
    std::fs::write(dir.path().join("features.json"), "{}").unwrap();
    std::fs::write(dir.path().join("dataset_info.json"), "{\"name\": \"droid\"}").unwrap();
    let e = read_candidates(dir.path(), &contact_opts()).err().unwrap().to_string();
    assert!(e.contains("no `*.tfrecord-NNNNN-of-NNNNN` shards"), "{e}");
    let mut odd = episode(320, 180, "x", None);
    odd.steps[3].wrist_image = Some(image::RgbImage::new(64, 64));
    let e = episode_to_example(&odd, 90).unwrap_err();
    assert!(e.contains("step 3: image is (64, 64)"), "{e}");
    std::fs::write(dir.path().join("dataset_info.json"), "not json").unwrap();
    assert!(read_candidates(dir.path(), &contact_opts()).err().unwrap().to_string().contains("not JSON"));
}
