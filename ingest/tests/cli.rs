//! The real `raap-ingest` binary on fixtures written with the formats writers, with known truth.

use std::path::Path;
use std::process::{Command, Output};

use image::{GrayImage, Luma};
use raap_formats::pickle::NumpyModule;
use raap_formats::ram_pkl::{make_entry, write_ram_pkl};
use raap_schemas::MemoryDir;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_raap-ingest"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn code(o: &Output) -> i32 {
    o.status.code().unwrap()
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout)
        .unwrap_or_else(|e| panic!("{e}: stdout {} stderr {}", String::from_utf8_lossy(&o.stdout), stderr(o)))
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn angle_err(d: [f32; 2], truth: [f64; 2]) -> f64 {
    let a = f64::from(d[1]).atan2(f64::from(d[0])) - truth[1].atan2(truth[0]);
    let a = a.to_degrees().rem_euclid(360.0);
    a.min(360.0 - a)
}

/// RAM pickles: three entries (known contact, direction and crop box) and one pickle naming a foreign global.
/// `(name, contact, direction, crop box)` of one fixture entry.
type RamTruth = (String, [f64; 2], [f64; 2], [u32; 4]);

/// Returns the truth per entry.
fn ram_fixture(root: &Path) -> Vec<RamTruth> {
    let photo = raap_models::home::raap_home().unwrap().join("data/photos/chelsea.png");
    let img = image::open(photo).unwrap().to_rgb8();
    let img = image::imageops::resize(&img, 360, 240, image::imageops::FilterType::Triangle);
    let mut entries = Vec::new();
    let mut truth = Vec::new();
    for (i, (angle, rect)) in
        [(0.0f64, [150, 90, 230, 170]), (90.0, [40, 30, 120, 100]), (-135.0, [200, 120, 300, 200])]
            .into_iter()
            .enumerate()
    {
        let object = GrayImage::from_fn(360, 240, |x, y| {
            Luma([if x >= rect[0] && x < rect[2] && y >= rect[1] && y < rect[3] { 255 } else { 0 }])
        });
        let contact = [f64::from(rect[0] + rect[2]) / 2.0, f64::from(rect[1] + rect[3]) / 2.0];
        let (s, c) = angle.to_radians().sin_cos();
        let traj: Vec<[f64; 2]> =
            (0..12).map(|k| [contact[0] + 3.0 * c * k as f64, contact[1] + 3.0 * s * k as f64]).collect();
        let name = format!("droid_raw/1.0.1/LAB/success/ep{i}");
        let (entry, crop) = make_entry(img.clone(), &object, &traj, &name).unwrap();
        entries.push(entry);
        truth.push((name, contact, [c, s], crop));
    }
    // RAM's released layout: one demonstration per file.
    for (i, entry) in entries.iter().enumerate() {
        write_ram_pkl(&root.join(format!("open_drawer_{i}/open_drawer_new.pkl")), entry, NumpyModule::Core).unwrap();
    }
    // Protocol 2: GLOBAL 'os system', then STOP: must be refused, never executed.
    std::fs::create_dir_all(root.join("evil")).unwrap();
    std::fs::write(root.join("evil/evil_new.pkl"), b"\x80\x02cos\nsystem\nq\x00.").unwrap();
    truth
}

#[test]
fn ram_pickles_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("ram");
    let mem = dir.path().join("memory");
    let truth = ram_fixture(&input);
    let (input_s, mem_s) = (input.to_str().unwrap(), mem.to_str().unwrap());

    let o = run(&["ram-pkl", input_s, "--out", mem_s, "--segmenter", "saliency", "--json"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = json(&o);
    assert_eq!(s["entries_written"], 3, "{s:#}");
    assert_eq!(s["rejected"], 1, "{s:#}");
    assert_eq!(s["rejected_by_reason"]["read: pickle"], 1, "{s:#}");
    assert_eq!(s["stages"]["segment_s"], 0.0, "RAM masks are used, the segmenter never runs");

    let entries = MemoryDir::open(&mem).unwrap().entries().unwrap();
    assert_eq!(entries.len(), 3);
    for (name, contact, direction, crop) in &truth {
        let e = entries.iter().find(|e| e.episode_id.ends_with(name.as_str())).unwrap();
        assert_eq!(e.task, "open drawer");
        let [x, y] = e.contact_frame_px.map(f64::from);
        assert!((x - contact[0]).hypot(y - contact[1]) < 2.0, "{name}: {x}, {y} vs {contact:?}");
        assert!(angle_err(e.direction, *direction) < 2.0, "{name}: {:?} vs {direction:?}", e.direction);
        assert_eq!(e.crop_box.to_array(), *crop, "{name}: RAM's crop box is kept");
    }
    let rejects = std::fs::read_to_string(mem.join("rejects.jsonl")).unwrap();
    assert!(rejects.contains("evil_new.pkl") && rejects.contains("os"), "{rejects}");

    // Idempotent: nothing new, exit 0; text summary on stdout.
    let o = run(&["ram-pkl", input_s, "--out", mem_s, "--segmenter", "saliency"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("skipped duplicates 3") && text.contains("entries written    0"), "{text}");
    assert_eq!(MemoryDir::open(&mem).unwrap().entries().unwrap().len(), 3);
}

/// A pickle that Python's `pickle` wrote with numpy arrays in RAM's released layout (a 1280×720 frame) ingests
/// into one entry whose direction, crop contact and frame contact are the fixture's.
#[test]
fn ram_pickle_written_by_python() {
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../formats/tests/fixtures/make_ram_pkl.py");
    let py = raap_formats::test_support::numpy_python();
    let o = Command::new(py).arg(&script).arg(dir.path()).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("truth.json")).unwrap()).unwrap();
    let t = &truth["demonstrations"][0];
    let pkl = dir.path().join(t["file"].as_str().unwrap());
    let mem = dir.path().join("memory");
    let o = run(&["ram-pkl", pkl.to_str().unwrap(), "--out", mem.to_str().unwrap(), "--json"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(json(&o)["entries_written"], 1);
    let entries = MemoryDir::open(&mem).unwrap().entries().unwrap();
    let e = &entries[0];
    let xy = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
    let near = |got: [f32; 2], want: [f64; 2]| (f64::from(got[0]) - want[0]).hypot(f64::from(got[1]) - want[1]) < 0.01;
    assert!(near(e.contact_frame_px, xy(&t["contact_frame"])), "{:?} vs {}", e.contact_frame_px, t["contact_frame"]);
    assert!(near(e.contact_crop_px, xy(&t["contact_crop"])), "{:?} vs {}", e.contact_crop_px, t["contact_crop"]);
    assert!(angle_err(e.direction, xy(&t["direction"])) < 0.5, "{:?} vs {}", e.direction, t["direction"]);
    let crop: Vec<u32> = t["crop"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
    assert_eq!(e.crop_box.to_array().to_vec(), crop);
    assert_eq!(e.task, "pick up the mug");
    assert!(e.episode_id.ends_with(t["name"].as_str().unwrap()), "{}", e.episode_id);
}

#[test]
fn exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let mem = dir.path().join("m");
    let missing = dir.path().join("nope");
    let o = run(&["droid-rlds", missing.to_str().unwrap(), "--out", mem.to_str().unwrap()]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert!(stderr(&o).contains("nope"), "{}", stderr(&o));
    let o = run(&["ram-pkl", missing.to_str().unwrap(), "--out", mem.to_str().unwrap()]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    // Only bad pickles: readable input, nothing usable → 1.
    std::fs::create_dir_all(dir.path().join("in/evil")).unwrap();
    std::fs::write(dir.path().join("in/evil/evil_new.pkl"), b"\x80\x02cos\nsystem\nq\x00.").unwrap();
    let o = run(&[
        "ram-pkl",
        dir.path().join("in").to_str().unwrap(),
        "--out",
        mem.to_str().unwrap(),
        "--segmenter",
        "saliency",
    ]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert!(stderr(&o).contains("rejected"), "{}", stderr(&o));
    // Usage errors.
    assert_eq!(code(&run(&["droid-rlds", "x"])), 2, "--out is required");
    assert_eq!(code(&run(&["droid-rlds", "x", "--out", "m", "--camera", "ext3"])), 2);
    assert_eq!(code(&run(&["droid-rlds", "x", "--out", "m", "--batch", "0"])), 2);
    assert_eq!(code(&run(&["nosuchsource", "x"])), 2);
    let help = String::from_utf8_lossy(&run(&["--help"]).stdout).into_owned();
    assert!(help.contains("Exit codes") && help.contains("rejects.jsonl"), "{help}");
}

mod hoi4d_fixture {
    //! A tiny HOI4D sequence (the formats crate's scene): a still "Bottle" (label 1), a "Right Hand" (label 2)
    //! comes down onto its top edge at frame `TOUCH`; from frame 9 ("Pickup") both move (+2, −1) px per frame.
    use image::{GrayImage, Luma, Rgb, RgbImage};
    use raap_formats::DepthMm;
    use raap_formats::hoi4d::{ActionEvent, Hoi4dSequence, SequenceId};

    pub const W: u32 = 64;
    pub const H: u32 = 48;
    pub const TOUCH: usize = 7;
    const FRAMES: usize = 24;
    const MOVE_FROM: usize = 9;

    pub fn boxes(f: usize) -> ([i32; 4], [i32; 4]) {
        let k = f.saturating_sub(MOVE_FROM) as i32;
        let (dx, dy) = (2 * k, -k);
        let gap = (TOUCH.saturating_sub(f) as i32) * 4;
        ([20 + dx, 24 + dy, 32 + dx, 34 + dy], [23 + dx, 18 + dy - gap, 29 + dx, 24 + dy - gap])
    }

    fn inside(b: [i32; 4], x: u32, y: u32) -> bool {
        let (x, y) = (x as i32, y as i32);
        x >= b[0] && x < b[2] && y >= b[1] && y < b[3]
    }

    pub fn sequence() -> Hoi4dSequence {
        let rgb = (0..FRAMES)
            .map(|f| {
                let (obj, hand) = boxes(f);
                RgbImage::from_fn(W, H, |x, y| {
                    if inside(obj, x, y) {
                        Rgb([200, 30, 30])
                    } else if inside(hand, x, y) {
                        Rgb([230, 180, 150])
                    } else {
                        Rgb([60; 3])
                    }
                })
            })
            .collect();
        let id = SequenceId::new(1, 1, 5, 10, 100, 2, 1);
        let mut s = Hoi4dSequence::new(id, &["Bottle", "Right Hand", "Mug"], "Pick and place", 12.0, rgb);
        s.masks = (0..FRAMES)
            .map(|f| {
                let (obj, hand) = boxes(f);
                GrayImage::from_fn(W, H, |x, y| {
                    Luma([u8::from(inside(obj, x, y)) + 2 * u8::from(inside(hand, x, y) && !inside(obj, x, y))])
                })
            })
            .collect();
        s.depth_mm = (0..FRAMES)
            .map(|f| DepthMm::from_fn(W, H, |x, y| Luma([(700 + 10 * f as u32 + x + 3 * y) as u16])))
            .collect();
        let e = |name: &str, a: f64, b: f64| ActionEvent { event: name.into(), start_s: a, end_s: b };
        s.events =
            vec![e("Reachout", 0.0, 0.5), e("Grasp", 0.5, 0.75), e("Pickup", 0.75, 1.75), e("Putdown", 1.75, 2.0)];
        s.camera_matrix = Some([[50.0, 0.0, 32.0], [0.0, 52.0, 24.0], [0.0, 0.0, 1.0]]);
        s
    }
}

#[test]
fn hoi4d_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("HOI4D");
    hoi4d_fixture::sequence().write(&root).unwrap();
    let mem = dir.path().join("memory");
    let o =
        run(&["hoi4d", root.to_str().unwrap(), "--out", mem.to_str().unwrap(), "--segmenter", "saliency", "--json"]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = json(&o);
    assert_eq!(s["entries_written"], 1, "{s:#}");
    let e = MemoryDir::open(&mem).unwrap().entries().unwrap().remove(0);
    let (obj, hand) = hoi4d_fixture::boxes(hoi4d_fixture::TOUCH);
    // Middle of the hand's bottom edge on the object's top edge.
    let truth = [f64::from(hand[0] + hand[2] - 1) / 2.0, f64::from(obj[1]) - 0.5];
    let [x, y] = e.contact_frame_px.map(f64::from);
    assert!((x - truth[0]).hypot(y - truth[1]) <= 2.0, "{x}, {y} vs {truth:?}");
    let d = 5f64.sqrt();
    assert!(angle_err(e.direction, [2.0 / d, -1.0 / d]) < 2.0, "{:?}", e.direction);
    assert_eq!(e.task, "Pick and place");
    assert!(e.depth_png.is_some() && e.intrinsics.is_some());
    // The dataset mask (the bottle) sets the box: its bbox plus the 8 px margin, clamped, holding the contact.
    assert!(e.crop_box.contains(e.contact_frame_px));
    assert_eq!(
        e.crop_box.to_array(),
        [(obj[0] - 8) as u32, (obj[1] - 8) as u32, (obj[2] + 8) as u32, (obj[3] + 8) as u32]
    );
    assert_eq!(s["stages"]["segment_s"], 0.0);
}

#[test]
fn droid_raw_end_to_end() {
    use raap_ingest::synth::droid_episode;
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("droid_raw/1.0.1");
    let truth: Vec<_> = (0..3).map(|i| droid_episode(i, 18)).collect();
    for s in &truth {
        raap_formats::droid::raw::write_raw_episode(&root, &s.episode).unwrap();
    }
    // A fourth folder whose trajectory.h5 is garbage: rejected, the rest go in.
    let bad = droid_episode(3, 18);
    let bad_dir = raap_formats::droid::raw::write_raw_episode(&root, &bad.episode).unwrap();
    std::fs::write(bad_dir.join("trajectory.h5"), b"not hdf5").unwrap();
    let mem = dir.path().join("memory");
    let o = run(&[
        "droid-raw",
        root.to_str().unwrap(),
        "--out",
        mem.to_str().unwrap(),
        "--segmenter",
        "saliency",
        "--json",
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = json(&o);
    assert_eq!((s["entries_written"].as_u64(), s["rejected"].as_u64()), (Some(3), Some(1)), "{s:#}");
    let entries = MemoryDir::open(&mem).unwrap().entries().unwrap();
    for t in &truth {
        let folder = t.episode.relative_folder();
        let e = entries.iter().find(|e| e.episode_id.contains(&folder)).unwrap_or_else(|| panic!("{folder}"));
        // The crop comes from the episode's first frame (`--crop-frame first`, the default); the contact and
        // path are the contact step's.
        assert_eq!(e.frame_index, 0);
        let [x, y] = e.contact_frame_px.map(f64::from);
        assert!((x - t.contact_px[0]).hypot(y - t.contact_px[1]) < 2.0, "{x}, {y} vs {:?}", t.contact_px);
        assert!(angle_err(e.direction, t.direction) < 2.0, "{:?} vs {:?}", e.direction, t.direction);
        assert!(e.world_from_camera.is_some() && e.intrinsics.is_some());
    }
}

#[test]
fn droid_rlds_end_to_end() {
    use raap_ingest::synth::droid_episode;
    let dir = tempfile::tempdir().unwrap();
    let tfds = dir.path().join("droid_101");
    // 4 episodes, 2 per shard; then the last shard is truncated mid-record: its second episode is lost.
    raap_ingest::bench::write_fixture(&tfds, 4, 15, 2).unwrap();
    let mut shards: Vec<_> = std::fs::read_dir(&tfds)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains(".tfrecord-"))
        .collect();
    shards.sort();
    assert_eq!(shards.len(), 2);
    let bytes = std::fs::read(&shards[1]).unwrap();
    std::fs::write(&shards[1], &bytes[..bytes.len() - 1000]).unwrap();

    let mem = dir.path().join("memory");
    let args = [
        "droid-rlds",
        tfds.to_str().unwrap(),
        "--out",
        mem.to_str().unwrap(),
        "--segmenter",
        "saliency",
        "--batch",
        "2",
    ];
    let o = run(&[&args[..], &["--json", "--camera", "ext1", "--rotation", "euler-xyz"]].concat());
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = json(&o);
    assert_eq!((s["entries_written"].as_u64(), s["rejected"].as_u64()), (Some(3), Some(1)), "{s:#}");
    assert_eq!(s["rejected_by_reason"]["read: tfrecord"], 1, "{s:#}");
    let entries = MemoryDir::open(&mem).unwrap().entries().unwrap();
    for i in 0..3 {
        let t = droid_episode(i, 15);
        let folder = t.episode.relative_folder();
        let e = entries.iter().find(|e| e.episode_id.contains(&folder)).unwrap_or_else(|| panic!("{folder}"));
        // The crop comes from the episode's first frame (`--crop-frame first`, the default); the contact and
        // path are the contact step's.
        assert_eq!(e.frame_index, 0);
        let [x, y] = e.contact_frame_px.map(f64::from);
        assert!((x - t.contact_px[0]).hypot(y - t.contact_px[1]) < 2.0, "{x}, {y} vs {:?}", t.contact_px);
        assert!(angle_err(e.direction, t.direction) < 2.0, "{:?} vs {:?}", e.direction, t.direction);
        assert_eq!(e.embedding.len(), 384);
    }
    let rejects = std::fs::read_to_string(mem.join("rejects.jsonl")).unwrap();
    assert_eq!(rejects.lines().count(), 1, "{rejects}");
    assert!(rejects.contains("00001-of-00002#1"), "{rejects}");

    // Re-run: idempotent, exit 0, nothing new.
    let o = run(&[&args[..], &["--json"]].concat());
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = json(&o);
    assert_eq!((s["entries_written"].as_u64(), s["skipped_duplicates"].as_u64()), (Some(0), Some(3)), "{s:#}");
    assert_eq!(MemoryDir::open(&mem).unwrap().entries().unwrap().len(), 3);
    assert_eq!(std::fs::read_to_string(mem.join("rejects.jsonl")).unwrap().lines().count(), 1);
}

#[test]
fn lerobot_end_to_end_and_incremental_by_episode() {
    use raap_formats::lerobot::fixture::{FixtureLayout, pyarrow_python, write_fixture};
    use raap_ingest::synth::droid_episode;
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("droid_lerobot");
    let truth: Vec<_> = (0..4).map(|i| droid_episode(i, 18)).collect();
    let episodes: Vec<_> = truth.iter().map(|t| t.episode.clone()).collect();
    // Episode 3's span runs past its video: rejected, the rest go in.
    let ext1 = raap_formats::lerobot::keys::images::EXTERIOR_1_LEFT;
    let layout = FixtureLayout {
        overrides: vec![(3, raap_formats::lerobot::keys::episodes::video(ext1, "to_timestamp"), 60.0.into())],
        ..FixtureLayout::default()
    };
    write_fixture(&root, &episodes, &layout, &pyarrow_python().unwrap_or_else(|e| panic!("{e}"))).unwrap();
    let mem = dir.path().join("memory");
    let args = ["lerobot", root.to_str().unwrap(), "--out", mem.to_str().unwrap(), "--segmenter", "saliency", "--json"];

    // First the episodes 0 and 1, then everything: only the new ones are processed.
    let o = run(&[&args[..], &["--episodes", "0..2"]].concat());
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = json(&o);
    assert_eq!((s["episodes_read"].as_u64(), s["entries_written"].as_u64()), (Some(2), Some(2)), "{s:#}");
    let o = run(&args);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = json(&o);
    assert_eq!(
        (s["entries_written"].as_u64(), s["skipped_duplicates"].as_u64(), s["rejected"].as_u64()),
        (Some(1), Some(2), Some(1)),
        "{s:#}"
    );
    let entries = MemoryDir::open(&mem).unwrap().entries().unwrap();
    assert_eq!(entries.len(), 3);
    for (i, t) in truth.iter().take(3).enumerate() {
        let e = entries.iter().find(|e| e.episode_id == format!("episode_{i:06}")).unwrap();
        assert_eq!(e.source, raap_schemas::Source::DroidLerobot);
        // The crop comes from the episode's first frame (`--crop-frame first`, the default); the contact and
        // path are the contact step's.
        assert_eq!(e.frame_index, 0);
        let [x, y] = e.contact_frame_px.map(f64::from);
        assert!((x - t.contact_px[0]).hypot(y - t.contact_px[1]) < 2.0, "{x}, {y} vs {:?}", t.contact_px);
        assert!(angle_err(e.direction, t.direction) < 2.0, "{:?} vs {:?}", e.direction, t.direction);
        assert_eq!(e.task, t.episode.language_instruction);
    }
    let rejects = std::fs::read_to_string(mem.join("rejects.jsonl")).unwrap();
    assert!(rejects.contains("to_timestamp") && rejects.contains("file-001.mp4"), "{rejects}");

    let o = run(&[&args[..], &["--episodes", "3..1"]].concat());
    assert_eq!(code(&o), 2, "{}", stderr(&o));
}
