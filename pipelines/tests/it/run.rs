//! `raap-pipeline run` on DROID raw episode folders that the MuJoCo benchmark recorded (HDF5 trajectories, H.264
//! MP4s, in the release's layout), the real models and a real Lance dataset: incremental runs, the exit codes, the lock,
//! `--run-id`, SIGTERM, and runs killed at each commit step converging to a clean run's memory and dataset.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::support::{copy_tree, pipeline_bin, sim_episode_dirs, sim_episodes};
use raap_pipelines::run::PipelineLock;
use raap_pipelines::{DatasetLocation, dataset, rt};
use raap_schemas::MemoryDir;

pub(crate) struct Farm {
    pub _tmp: tempfile::TempDir,
    pub root: PathBuf,
    pub raw: PathBuf,
    pub memory: PathBuf,
    pub dataset: PathBuf,
    pub file: PathBuf,
}

/// A pipeline over one DROID raw source holding episodes `episodes` (recorded by raap-sim).
pub(crate) fn farm(episodes: std::ops::Range<usize>) -> Farm {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().to_path_buf();
    let raw = root.join("droid_raw/1.0.1");
    std::fs::create_dir_all(&raw).unwrap();
    let f = Farm {
        raw: raw.clone(),
        memory: root.join("memory"),
        dataset: root.join("raap.lance"),
        file: root.join("nightly.toml"),
        root,
        _tmp: tmp,
    };
    add_episodes(&f, episodes);
    write_file(&f, &[("droid-raw", "droid_raw/1.0.1")]);
    f
}

/// Copies simulated episodes `episodes` (of [`sim_episode_dirs`]) into the farm's source, in the release's layout.
pub(crate) fn add_episodes(f: &Farm, episodes: std::ops::Range<usize>) -> Vec<PathBuf> {
    let all = sim_episode_dirs();
    let root = sim_episodes();
    episodes
        .map(|i| {
            let to = f.raw.join(all[i].strip_prefix(&root).unwrap());
            copy_tree(&all[i], &to);
            to
        })
        .collect()
}

pub(crate) fn write_file(f: &Farm, sources: &[(&str, &str)]) {
    let mut text = String::from("memory = \"memory\"\ndataset = \"raap.lance\"\nsegmenter = \"saliency\"\n");
    for (kind, path) in sources {
        text += &format!("\n[[sources]]\nkind = \"{kind}\"\npath = \"{path}\"\n");
    }
    std::fs::write(&f.file, text).unwrap();
}

pub(crate) fn run(f: &Farm, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(pipeline_bin());
    c.arg("run").arg(&f.file).args(extra);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

pub(crate) fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

pub(crate) fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The last stdout line, as the issue asks: one JSON object.
pub(crate) fn summary(o: &Output) -> serde_json::Value {
    let out = String::from_utf8_lossy(&o.stdout);
    let last = out.lines().last().unwrap_or_else(|| panic!("no stdout; stderr:\n{}", stderr(o)));
    serde_json::from_str(last).unwrap_or_else(|e| panic!("{e}: {last}"))
}

/// entry_id → (contact, direction, embedding, task): what must agree between a resumed and a clean run
/// (embeddings to 1e-5: the same crops through the same model, maybe in other batches).
pub(crate) fn memory_contents(memory: &Path) -> BTreeMap<String, String> {
    MemoryDir::open(memory)
        .unwrap()
        .entries()
        .unwrap()
        .into_iter()
        .map(|e| {
            let emb: Vec<String> = e.embedding.iter().map(|x| format!("{x:.5}")).collect();
            (e.entry_id.clone(), format!("{:?} {:?} {} {}", e.contact_frame_px, e.direction, emb.join(","), e.task))
        })
        .collect()
}

pub(crate) fn dataset_ids(path: &Path) -> Vec<String> {
    let loc = DatasetLocation::new(path.to_str().unwrap());
    let mut ids: Vec<String> = rt::block_on(async {
        let ds = dataset::open(&loc, None).await.unwrap();
        dataset::existing_entry_ids(&ds, "entry_id").await.unwrap()
    })
    .into_iter()
    .collect();
    ids.sort();
    ids
}

pub(crate) fn dataset_version(path: &Path) -> u64 {
    let loc = DatasetLocation::new(path.to_str().unwrap());
    rt::block_on(async { dataset::open(&loc, None).await.unwrap().version().version })
}

#[test]
fn a_second_run_finds_nothing_and_new_episodes_alone_are_ingested() {
    let f = farm(0..3);
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!(
        (s["outcome"].as_str(), s["new_episodes"].as_u64(), s["entries"].as_u64()),
        (Some("committed"), Some(3), Some(3)),
        "{s:#}"
    );
    let manifest = MemoryDir::open(&f.memory).unwrap();
    assert_eq!(manifest.manifest().ingested_inputs.len(), 3);
    assert_eq!(dataset_ids(&f.dataset).len(), 3);
    let version = dataset_version(&f.dataset);

    // Nothing new: no episode read, memory and dataset untouched; the scheduler's skip code when asked.
    let o = run(&f, &["--nothing-new-exit-code", "99"], &[]);
    assert_eq!(code(&o), 99, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!((s["outcome"].as_str(), s["new_episodes"].as_u64()), (Some("nothing_new"), Some(0)), "{s:#}");
    assert_eq!(MemoryDir::open(&f.memory).unwrap().manifest_sha256(), manifest.manifest_sha256());
    assert_eq!(dataset_version(&f.dataset), version);

    add_episodes(&f, 3..5);
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!(
        (s["new_episodes"].as_u64(), s["entries"].as_u64(), s["memory_rows"].as_u64()),
        (Some(2), Some(2), Some(5)),
        "{s:#}"
    );
    assert_eq!(dataset_ids(&f.dataset), memory_contents(&f.memory).into_keys().collect::<Vec<_>>());
    assert!(s["dataset_version"].as_u64().unwrap() > version);
}

#[test]
fn bad_input_is_named_and_the_good_episodes_still_land() {
    let f = farm(0..2);
    // A bad pipeline file: refused with its key, nothing runs.
    std::fs::write(
        &f.file,
        "memory = \"memory\"\ndataset = \"raap.lance\"\n[[sources]]\nkind = \"droid-raw\"\npath = \"x\"\ncolour = 3\n",
    )
    .unwrap();
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 65, "{}", stderr(&o));
    assert!(stderr(&o).contains("nightly.toml") && stderr(&o).contains("colour"), "{}", stderr(&o));
    assert!(!f.memory.exists());

    // A missing source folder and an episode that does not decode: both named, the rest lands.
    let bad = add_episodes(&f, 2..3).remove(0);
    std::fs::write(bad.join("trajectory.h5"), b"not hdf5").unwrap();
    write_file(&f, &[("droid-raw", "droid_raw/1.0.1"), ("hoi4d", "HOI4D_release")]);
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 65, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!((s["entries"].as_u64(), s["outcome"].as_str()), (Some(2), Some("committed")), "{s:#}");
    assert_eq!(s["rejects"]["source"].as_u64(), Some(1), "{s:#}");
    assert_eq!(s["rejects"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum::<u64>(), 2, "{s:#}");
    assert!(s["sources"][1]["error"].as_str().unwrap().contains("HOI4D_release"), "{s:#}");
    let rejects = std::fs::read_to_string(f.memory.join("rejects.jsonl")).unwrap();
    assert!(rejects.contains("trajectory.h5") || rejects.contains(&bad.display().to_string()), "{rejects}");
    assert_eq!(dataset_ids(&f.dataset).len(), 2);
    // The rejected episode is done too: the next run reads nothing from that source.
    let o = run(&f, &[], &[]);
    assert_eq!(summary(&o)["sources"][0]["new_units"].as_u64(), Some(0), "{}", stderr(&o));
}

#[test]
fn a_held_lock_exits_75_naming_the_holder_and_a_run_id_that_committed_is_a_no_op() {
    let f = farm(0..2);
    let held = PipelineLock::try_acquire(&f.memory, "the-other-run").unwrap();
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 75, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains(&format!("pid {}", std::process::id())) && e.contains("the-other-run"), "{e}");
    assert!(!f.memory.join("manifest.json").exists());
    drop(held);

    let o = run(&f, &["--run-id", "nightly-2026-12-21"], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let version = dataset_version(&f.dataset);
    add_episodes(&f, 2..3);
    let o = run(&f, &["--run-id", "nightly-2026-12-21"], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!((s["outcome"].as_str(), s["new_episodes"].as_u64()), (Some("already_committed"), Some(0)), "{s:#}");
    assert_eq!(dataset_version(&f.dataset), version);
    assert_eq!(MemoryDir::open(&f.memory).unwrap().manifest().rows, 2);
}

#[test]
fn runs_killed_at_each_commit_step_converge_to_a_clean_run() {
    let clean = farm(0..3);
    assert_eq!(code(&run(&clean, &[], &[])), 0);
    let want = memory_contents(&clean.memory);
    assert_eq!(want.len(), 3);
    for point in ["run.after_ingest", "run.after_watermark", "publish.before_commit", "publish.after_commit"] {
        let f = farm(0..3);
        let o = run(&f, &["--part-rows", "1"], &[("RAAP_CRASH_AT", point)]);
        assert!(!o.status.success(), "{point}: the crash point did not fire\n{}", stderr(&o));
        let o = run(&f, &[], &[]);
        assert_eq!(code(&o), 0, "{point}: {}", stderr(&o));
        assert_eq!(memory_contents(&f.memory), want, "{point}");
        assert_eq!(dataset_ids(&f.dataset), want.keys().cloned().collect::<Vec<_>>(), "{point}");
        let o = run(&f, &[], &[]);
        assert_eq!(summary(&o)["outcome"].as_str(), Some("nothing_new"), "{point}: {}", stderr(&o));
    }
}

#[test]
fn sigterm_stops_at_an_episode_boundary_without_committing_and_the_next_run_finishes() {
    let f = farm(0..8);
    let child = Command::new(pipeline_bin())
        .args(["run", f.file.to_str().unwrap(), "--batch", "1", "--part-rows", "1"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The first committed part says the run is inside its ingest loop.
    let t0 = std::time::Instant::now();
    while !f.memory.join("manifest.json").exists() {
        assert!(t0.elapsed().as_secs() < 300, "the run never committed a part");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(code(&o), 75, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!(s["outcome"].as_str(), Some("stopped"), "{s:#}");
    assert!(s["memory_rows"].as_u64().unwrap() < 8, "the signal came after the last episode: {s:#}");
    let m = MemoryDir::open(&f.memory).unwrap();
    assert!(m.manifest().ingested_inputs.is_empty() && m.manifest().last_run_id.is_none());
    assert!(!f.dataset.exists(), "a stopped run published");

    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(summary(&o)["memory_rows"].as_u64(), Some(8));
    assert_eq!(dataset_ids(&f.dataset).len(), 8);
    let _ = &f.root;
}

#[test]
fn a_lerobot_source_grows_by_episode_index() {
    use raap_formats::lerobot::fixture::{FixtureLayout, pyarrow_python, write_fixture};
    let f = farm(0..0);
    let root = f.root.join("droid_lerobot");
    let py = pyarrow_python().unwrap_or_else(|e| panic!("{e}"));
    let episodes: Vec<_> = (0..2).map(|i| raap_ingest::synth::droid_episode(i, 18).episode).collect();
    write_fixture(&root, &episodes, &FixtureLayout::default(), &py).unwrap();
    write_file(&f, &[("lerobot", "droid_lerobot")]);
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(summary(&o)["entries"].as_u64(), Some(2), "{}", stderr(&o));

    // The port gains episodes 2 and 3 (LeRobot never renumbers): only they are read.
    std::fs::remove_dir_all(&root).unwrap();
    let episodes: Vec<_> = (0..4).map(|i| raap_ingest::synth::droid_episode(i, 18).episode).collect();
    write_fixture(&root, &episodes, &FixtureLayout::default(), &py).unwrap();
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!(
        (s["new_episodes"].as_u64(), s["entries"].as_u64(), s["memory_rows"].as_u64()),
        (Some(2), Some(2), Some(4)),
        "{s:#}"
    );
    let memory = MemoryDir::open(&f.memory).unwrap();
    let inputs = &memory.manifest().ingested_inputs;
    assert!(inputs.contains("lerobot:3") && inputs.len() == 4, "{inputs:?}");
}
