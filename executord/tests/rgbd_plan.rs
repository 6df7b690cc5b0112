//! Plans from what a camera saw: the daemon's own camera frame sent back as an `rgbd` plan request with the
//! task, answered by the query engine over a memory of simulated demonstrations (raap-sim → raap-ingest →
//! raap-index → a trained checkpoint), lifted with the frame's depth, planned, dry-run and executed on the
//! MuJoCo backend.

mod common;

use common::*;
use raap_executord::perceive::Perception;
use raap_sim::Task;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Duration;

const DEMOS: usize = 12;
const DEMO_SEED: u64 = 200;

/// A memory of `task`'s demonstrations with its index and checkpoint, made once per build under a lock
/// (nextest runs tests in parallel processes).
fn task_memory(task: Task) -> PathBuf {
    let root =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("executord-memory-{}-{DEMO_SEED}-{DEMOS}", task.id()));
    let lock = std::fs::File::create(root.with_extension("lock")).unwrap();
    lock.lock().unwrap();
    let memory = root.join("memory");
    if root.join("done").exists() {
        return memory;
    }
    let _ = std::fs::remove_dir_all(&root);
    let robot = raap_sim::RobotFiles::locate().expect("robot models (run `make setup`)");
    let cfg = raap_sim::generate::GenerateConfig {
        tasks: vec![task],
        episodes: DEMOS,
        seed: DEMO_SEED,
        out: root.join("sim"),
        layouts: vec![raap_sim::generate::Layout::DroidRaw],
        sheet: false,
        distractors: 0,
    };
    raap_sim::generate::generate(&cfg, &robot, |_| {}).unwrap();
    let raw = root.join("sim/droid_raw/1.0.1");
    let dirs = raap_formats::droid::raw::find_episode_dirs(&raw).unwrap();
    let opts = raap_formats::droid::DroidOptions::default();
    let cands: Vec<_> = dirs
        .iter()
        .map(|d| {
            let id = d.strip_prefix(&raw).unwrap().display().to_string();
            raap_formats::droid::raw::read_episode_candidate(d, &id, &opts)
        })
        .collect();
    let models = raap_ingest::load_models(None, Some(raap_ingest::SegmenterChoice::Saliency)).unwrap();
    let s =
        raap_ingest::ingest(cands, Some(dirs.len() as u64), &models, &memory, &raap_ingest::IngestOptions::default())
            .unwrap();
    assert!(s.entries_written >= DEMOS * 3 / 4, "{s:?}");
    raap_index::build_index(&memory, models.text.as_ref(), &raap_index::BuildOptions::default()).unwrap();
    let req = raap_lab::checkpoint::TrainRequest {
        all: true,
        epochs: 25,
        ..raap_lab::checkpoint::TrainRequest::new(&memory, task.instruction(), memory.join("checkpoint"))
    };
    raap_lab::checkpoint::train_checkpoint(&req, |_| {}, |_, _| {}).unwrap();
    std::fs::write(root.join("done"), b"").unwrap();
    memory
}

/// The daemon's camera frame as an `rgbd` request for `task`, with the simulator's object mask (what
/// raap-exec's trials give the engine; on a robot, its segmenter's).
fn rgbd_request(d: &Daemon, task: &str) -> Value {
    let cam = d.client(Some(&d.read)).get("/v1/camera").unwrap();
    assert_eq!(cam.status, 200, "{}", cam.body);
    let k = &cam.body["intrinsics"];
    json!({
        "source": "rgbd",
        "task": task,
        "rgb_png_base64": cam.body["png_base64"],
        "depth_png_base64": cam.body["depth_png_base64"],
        "mask_png_base64": cam.body["mask_png_base64"],
        "intrinsics": [k["fx"], k["fy"], k["cx"], k["cy"]],
        "world_from_camera": cam.body["world_from_camera"],
    })
}

/// The whole path from pixels to a judged motion. Success is not asserted: with these 12 demonstrations the
/// transferred contacts and the physical grasp decide it (docs/daemon.md gives the measured rates: the
/// limits of issues #22 and #23); what must hold is that the engine's answer is what gets planned, checked,
/// executed and judged.
#[test]
fn an_rgbd_frame_and_a_task_are_planned_through_the_query_engine_executed_and_judged() {
    let task = Task::PickupMug;
    let perception = Perception::open(&task_memory(task), None, 3).unwrap();
    let seed = std::env::var("RAAP_TEST_SCENE_SEED").map_or(3, |s| s.parse().unwrap());
    let d = Daemon::start_full(None, 30.0, 2.0, Some(perception), task, seed, None);
    let mut c = d.client(Some(&d.command));
    assert_eq!(c.acquire_lease("rgbd").unwrap().status, 200);
    let r = c.post("/v1/plans", &rgbd_request(&d, task.instruction())).unwrap();
    assert_eq!(r.status, 200, "{:#}", r.body);
    let q = &r.body["query"];
    assert_eq!(q["references"].as_array().unwrap().len(), 3, "{q:#}");
    assert_eq!(q["matched_tasks"][0]["label"], task.instruction(), "{q:#}");
    let plan = &r.body["plan"];
    assert_eq!(plan["request"]["source"], "affordance_3d", "{plan:#}");
    assert_eq!(plan["request"]["contact_world_m"], q["contact_world_m"], "the engine's contact is what was planned");
    let id = plan["id"].as_str().unwrap().to_string();
    let dr = dry_run(&c, &id);
    assert_eq!(dr.body["passed"], json!(true), "{:#}", dr.body);
    let r = execute(&c, &id);
    assert_eq!(r.status, 202, "{}", r.body);
    let end =
        d.wait_state(Duration::from_secs(120), |s| s["mode"] != "executing" && s["episode"]["outcome"].is_object());
    let outcome = &end["episode"]["outcome"];
    eprintln!("{outcome:#}");
    assert_eq!(end["mode"], "idle", "{end:#}");
    assert!(outcome["success"].is_boolean() && outcome["reason"].is_string(), "{outcome:#}");
    assert!(Path::new(end["episode"]["mcap"].as_str().unwrap()).exists(), "{end:#}");
}

#[test]
fn an_rgbd_plan_without_a_memory_or_with_a_bad_depth_is_refused_naming_why() {
    let d = Daemon::start(None, 30.0, 2.0);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("rgbd").unwrap();
    let mut req = rgbd_request(&d, "open the drawer");
    let r = c.post("/v1/plans", &req).unwrap();
    assert_eq!(r.status, 422, "{}", r.body);
    assert!(r.body["error"].as_str().unwrap().contains("--memory"), "{}", r.body);
    drop(d);

    let perception = Perception::open(&task_memory(Task::PickupMug), None, 3).unwrap();
    let d = Daemon::start_full(None, 30.0, 2.0, Some(perception), TASK, SEED, None);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("rgbd").unwrap();
    // The colour PNG where the depth belongs: refused, naming the field and the encoding it expects.
    req["depth_png_base64"] = req["rgb_png_base64"].clone();
    let r = c.post("/v1/plans", &req).unwrap();
    assert_eq!(r.status, 400, "{}", r.body);
    let e = r.body["error"].as_str().unwrap();
    assert!(e.contains("depth_png_base64") && e.contains("16-bit"), "{e}");
}

/// The drawer opened through the API with the memory's prediction (issue 21): the camera frame and "open the
/// drawer" in, the engine's contact and direction planned, dry-run, executed on the MuJoCo backend, and the
/// drawer judged open. The scene is one the memory's 12 demonstrations serve: of scenes 1–20 its predictions
/// open 2 (seeds 8 and 13; `raap-exec eval --methods raap` on this memory, crops from the episodes' first
/// frames, docs/BENCHMARKS.md "Executor daemon"; with contact-frame crops it was 1 of 20, seed 15) — elsewhere
/// the transferred contact misses the handle (issue 23). What this test holds is the whole path.
#[test]
fn a_drawer_is_opened_through_the_api_with_the_memorys_prediction() {
    let task = Task::OpenDrawer;
    let perception = Perception::open(&task_memory(task), None, 3).unwrap();
    let seed = std::env::var("RAAP_TEST_SCENE_SEED").map_or(DRAWER_SCENE_SEED, |s| s.parse().unwrap());
    let d = Daemon::start_full(None, 30.0, 2.0, Some(perception), task, seed, None);
    let mut c = d.client(Some(&d.command));
    assert_eq!(c.acquire_lease("drawer").unwrap().status, 200);
    let r = c.post("/v1/plans", &rgbd_request(&d, task.instruction())).unwrap();
    assert_eq!(r.status, 200, "{:#}", r.body);
    assert_eq!(r.body["query"]["matched_tasks"][0]["label"], task.instruction(), "{:#}", r.body["query"]);
    let id = r.body["plan"]["id"].as_str().unwrap().to_string();
    let dr = dry_run(&c, &id);
    assert_eq!(dr.body["passed"], json!(true), "{:#}", dr.body);
    assert_eq!(execute(&c, &id).status, 202);
    let end =
        d.wait_state(Duration::from_secs(120), |s| s["mode"] != "executing" && s["episode"]["outcome"].is_object());
    let outcome = &end["episode"]["outcome"];
    assert_eq!(outcome["success"], json!(true), "the drawer stays shut: {outcome:#}");
    assert!(outcome["object_motion"].as_f64().unwrap() >= 0.1, "{outcome:#}");
}

const DRAWER_SCENE_SEED: u64 = 8;
