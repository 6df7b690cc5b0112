//! DROID's LeRobot v3 port: fixtures in the real layout (Parquet by real pyarrow, video chunks by FFmpeg in
//! AV1 and H.264 holding several episodes each), the same episodes also written as RLDS: both readers give
//! the same candidates. Bad inputs (missing chunk files, a span outside its video, a feature missing from
//! info.json) are per-episode errors naming file and field while the other episodes read.
//!
//! Needs set-up's pyarrow venv (`python3 scripts/setup.py`, or `RAAP_PYARROW_PYTHON`): without it these
//! tests fail, they do not skip.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use raap_formats::droid::{DroidEpisode, DroidOptions, ExteriorCamera, rlds::write_rlds};
use raap_formats::lerobot::fixture::{FixtureLayout, pyarrow_python, write_fixture};
use raap_formats::lerobot::{LerobotDataset, keys, read_candidates};
use raap_formats::video::{VideoCodec, probe};
use raap_formats::{Candidate, EpisodeError};

/// The readers' contact-frame option: these tests check that the frame returned is the contact step's.
fn contact_opts() -> DroidOptions {
    DroidOptions { crop_frame: raap_formats::droid::CropFrame::Contact, ..DroidOptions::default() }
}

fn python() -> PathBuf {
    pyarrow_python().unwrap_or_else(|e| panic!("{e}"))
}

/// `n` episodes of the common synthetic one, each moved sideways (so contacts differ) with its own task;
/// episode 1 has only its second instruction (the fallback rule).
fn episodes(n: usize) -> Vec<DroidEpisode> {
    (0..n)
        .map(|i| {
            let mut ep = episode(320, 180, &format!("task number {i}"), None);
            for s in &mut ep.steps {
                s.cartesian_position[1] += 0.03 * i as f64;
                s.cartesian_position[0] -= 0.01 * i as f64;
            }
            if i == 1 {
                ep.language_instruction = String::new();
                ep.language_instruction_2 = "put the marker in the cup".into();
            }
            ep
        })
        .collect()
}

fn direction(c: &Candidate) -> [f64; 2] {
    let (a, b) = (c.trajectory_px[0], *c.trajectory_px.last().unwrap());
    let (dx, dy) = (f64::from(b[0] - a[0]), f64::from(b[1] - a[1]));
    let n = dx.hypot(dy);
    [dx / n, dy / n]
}

fn ok(all: Vec<Result<Candidate, EpisodeError>>) -> Vec<Candidate> {
    all.into_iter().map(|r| r.unwrap_or_else(|e| panic!("{e}"))).collect()
}

fn write(root: &Path, eps: &[DroidEpisode], layout: &FixtureLayout) {
    write_fixture(root, eps, layout, &python()).unwrap();
}

#[test]
fn lerobot_and_rlds_give_the_same_candidates_av1_and_h264() {
    let dir = tempfile::tempdir().unwrap();
    let eps = episodes(5);
    write_rlds(&dir.path().join("rlds"), &eps, 2).unwrap();
    let rlds =
        ok(raap_formats::droid::rlds::read_candidates(&dir.path().join("rlds"), &contact_opts()).unwrap().collect());
    for (codec, name) in [(VideoCodec::Av1, "av1"), (VideoCodec::H264, "h264")] {
        let root = dir.path().join(name);
        let layout =
            FixtureLayout { codec, episodes_per_data_file: 2, episodes_per_video_file: 3, ..Default::default() };
        write(&root, &eps, &layout);
        // The real layout: several episodes per data file and per video file.
        let video = root.join(format!("videos/{}/chunk-000/file-000.mp4", keys::images::EXTERIOR_1_LEFT));
        let info = probe(&video).unwrap();
        assert_eq!((info.codec.as_str(), info.width, info.height), (name, 320, 180));
        assert_eq!(info.frame_count, Some(3 * STEPS), "{name}: three episodes in the first video file");
        assert!(root.join("data/chunk-000/file-002.parquet").is_file());

        let decoded: Vec<_> = (0..2)
            .map(|n| {
                let file = root.join(format!("videos/{}/chunk-000/file-{n:03}.mp4", keys::images::EXTERIOR_1_LEFT));
                raap_formats::video::read_rgb_frames(&file).unwrap()
            })
            .collect();
        let lr = ok(read_candidates(&root, &contact_opts()).unwrap().collect());
        assert_eq!(lr.len(), 5);
        for (i, (a, b)) in lr.iter().zip(&rlds).enumerate() {
            assert_eq!(a.source, raap_schemas::Source::DroidLerobot);
            assert_eq!(a.episode_id, format!("episode_{i:06}"));
            assert_eq!(a.task, b.task, "{name} episode {i}");
            assert_eq!(a.frame_index, b.frame_index, "{name} episode {i}");
            assert_eq!(a.frame_index as usize, CONTACT_STEP);
            let (ca, cb) = (a.trajectory_px[0], b.trajectory_px[0]);
            let d = f64::from(ca[0] - cb[0]).hypot(f64::from(ca[1] - cb[1]));
            assert!(d < 0.5, "{name} episode {i}: contact {ca:?} vs RLDS {cb:?}");
            let ang = angle_deg(direction(a), direction(b));
            assert!(ang < 0.5, "{name} episode {i}: direction differs by {ang}°");
            assert_eq!(a.trajectory_px.len(), b.trajectory_px.len());
            assert_eq!(a.intrinsics, b.intrinsics);
            let (wa, wb) = (a.world_from_camera.unwrap(), b.world_from_camera.unwrap());
            assert!(wa.iter().zip(&wb).all(|(x, y)| (x - y).abs() < 1e-5), "{wa:?} vs {wb:?}");
            // The frame is the contact step's, found by time in the shared file: exactly what decoding that
            // file from its start gives at the episode's offset plus the contact step.
            let offset = (i % 3) * STEPS + CONTACT_STEP;
            assert!(a.frame == decoded[i / 3][offset], "{name} episode {i}: not frame {offset} of its video file");
            // And (H.264 keeps the small disk sharp; AV1 at CRF 30 may smear it over a neighbour frame) its red
            // disk is where the RLDS contact frame has it.
            if codec == VideoCodec::H264 {
                let ([x, y], [u, v]) = (red_centroid(&a.frame), red_centroid(&b.frame));
                assert!((x - u).hypot(y - v) < 1.0, "{name} episode {i}: red disk {x},{y} vs RLDS {u},{v}");
            }
        }
        assert_eq!(lr[1].task, "put the marker in the cup");
    }
}

#[test]
fn lists_episodes_and_reads_a_chosen_subset() {
    let dir = tempfile::tempdir().unwrap();
    let eps = episodes(4);
    let layout = FixtureLayout {
        episodes_per_data_file: 1,
        episodes_per_meta_file: 3,
        files_per_chunk: 2,
        ..Default::default()
    };
    write(dir.path(), &eps, &layout);
    // Two files per chunk: the third data file lands in chunk-001.
    assert!(dir.path().join("meta/episodes/chunk-000/file-001.parquet").is_file());
    assert!(dir.path().join("data/chunk-001/file-000.parquet").is_file());
    let ds = LerobotDataset::open(dir.path()).unwrap();
    assert_eq!(ds.episode_indices(), [0, 1, 2, 3]);
    assert_eq!(ds.tasks.len(), 4);
    let all: Vec<_> = ds.clone().into_candidates(None, &contact_opts()).collect();
    let got: Vec<_> = ds.into_candidates(Some(vec![3, 1, 9]), &contact_opts()).collect();
    assert_eq!(got.len(), 3);
    let (a, b) = (got[0].as_ref().unwrap(), got[1].as_ref().unwrap());
    assert_eq!((a.episode_id.as_str(), b.episode_id.as_str()), ("episode_000003", "episode_000001"));
    assert_eq!(a.trajectory_px, all[3].as_ref().unwrap().trajectory_px);
    let e = got[2].as_ref().unwrap_err();
    assert_eq!(e.field, "episode_index");
    assert!(e.reason.contains("no episode 9"), "{e}");
}

#[test]
fn bad_inputs_are_per_episode_errors_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let eps = episodes(6);
    let ext1 = keys::images::EXTERIOR_1_LEFT;
    let layout = FixtureLayout {
        codec: VideoCodec::H264,
        // Episode 1's span runs past the end of its video file.
        overrides: vec![(1, keys::episodes::video(ext1, "to_timestamp"), serde_json::json!(99.0))],
        ..Default::default()
    };
    write(dir.path(), &eps, &layout);
    // Episodes 2 and 3 lose their video chunk; 4 and 5 their data chunk.
    std::fs::remove_file(dir.path().join(format!("videos/{ext1}/chunk-000/file-001.mp4"))).unwrap();
    std::fs::remove_file(dir.path().join("data/chunk-000/file-002.parquet")).unwrap();
    let got: Vec<_> = read_candidates(dir.path(), &contact_opts()).unwrap().collect();
    assert_eq!(got.len(), 6);
    assert_eq!(got[0].as_ref().unwrap().episode_id, "episode_000000", "the good episode still reads");
    let err = |i: usize| got[i].as_ref().unwrap_err().clone();
    let e = err(1);
    assert!(e.path.ends_with("file-000.mp4") && e.field.ends_with("to_timestamp"), "{e}");
    assert!(e.reason.contains("99.000") && e.reason.contains("long"), "{e}");
    for i in [2, 3] {
        let e = err(i);
        assert!(e.path.ends_with(&format!("{ext1}/chunk-000/file-001.mp4")), "{e}");
        assert_eq!(e.field, format!("videos/{ext1}/file_index"));
        assert!(e.reason.contains("missing"), "{e}");
    }
    for i in [4, 5] {
        let e = err(i);
        assert!(e.path.ends_with("data/chunk-000/file-002.parquet"), "{e}");
        assert_eq!(e.field, "data/file_index");
    }

    // A feature missing from info.json: every episode read with it fails naming it; other cameras read.
    let info_path = dir.path().join(keys::INFO_JSON);
    let mut info: serde_json::Value = serde_json::from_slice(&std::fs::read(&info_path).unwrap()).unwrap();
    info["features"].as_object_mut().unwrap().remove(keys::frames::EXTRINSICS_EXTERIOR_2_LEFT);
    std::fs::write(&info_path, serde_json::to_vec(&info).unwrap()).unwrap();
    let two = DroidOptions { camera: ExteriorCamera::Two, ..contact_opts() };
    let got: Vec<_> = read_candidates(dir.path(), &two).unwrap().collect();
    for r in &got {
        let e = r.as_ref().unwrap_err();
        assert!(e.path.ends_with("meta/info.json"), "{e}");
        assert_eq!(e.field, keys::frames::EXTRINSICS_EXTERIOR_2_LEFT);
        assert!(e.reason.contains("missing from meta/info.json"), "{e}");
    }
    assert!(read_candidates(dir.path(), &contact_opts()).unwrap().next().unwrap().is_ok());

    // Not a dataset at all: a whole-input error naming info.json.
    let e = read_candidates(&dir.path().join("nope"), &contact_opts()).err().unwrap().to_string();
    assert!(e.contains("info.json"), "{e}");
}
