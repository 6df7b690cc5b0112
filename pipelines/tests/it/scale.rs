//! Scale-out (`plan` → `write-shard` × N → `commit`) on episodes the MuJoCo benchmark recorded in the DROID raw
//! layout, with the real models and a real Lance dataset; the Ray driver on a real local Ray cluster.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::run::{Farm, code, dataset_ids, farm, memory_contents, run, stderr, summary};
use crate::support::{EPISODES_PER_TASK, pipeline_bin};
use raap_pipelines::{DatasetLocation, dataset, rt};
use raap_schemas::MemoryDir;

/// A pipeline over one DROID raw source holding every simulated episode.
fn sim_farm() -> Farm {
    farm(0..2 * EPISODES_PER_TASK)
}

fn pipeline(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(pipeline_bin());
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn plan(f: &Farm, shards: usize) -> PathBuf {
    let out = f.root.join("plan");
    let o = pipeline(
        &["plan", f.file.to_str().unwrap(), "--shards", &shards.to_string(), "--out", out.to_str().unwrap()],
        &[],
    );
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    out.join("plan.json")
}

fn write_shard(plan: &Path, i: usize, env: &[(&str, &str)]) -> Output {
    pipeline(&["write-shard", "--plan", plan.to_str().unwrap(), "--shard", &i.to_string()], env)
}

fn commit(plan: &Path, env: &[(&str, &str)]) -> Output {
    pipeline(&["commit", "--plan", plan.to_str().unwrap()], env)
}

fn dataset_rows(path: &Path) -> usize {
    let loc = DatasetLocation::new(path.to_str().unwrap());
    rt::block_on(async { dataset::open(&loc, None).await.unwrap().count_rows(None).await.unwrap() })
}

/// The single-process run's memory on the same episodes: what every scale-out variant must equal.
fn clean_contents() -> std::collections::BTreeMap<String, String> {
    let f = sim_farm();
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let want = memory_contents(&f.memory);
    assert_eq!(want.len(), 2 * EPISODES_PER_TASK, "one entry per simulated episode");
    want
}

fn ray_python() -> PathBuf {
    let py = std::env::var_os("RAAP_RAY_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| raap_models::home::raap_home().unwrap().join("cache/venv-ray/bin/python"));
    assert!(py.exists(), "{}: the Ray venv is missing (run `make setup`)", py.display());
    py
}

#[test]
fn ray_runs_four_shards_to_the_single_process_rows_and_retries_a_killed_shard() {
    let want = clean_contents();
    let f = sim_farm();
    let driver = Path::new(env!("CARGO_MANIFEST_DIR")).join("ray/raap_ray.py");
    let once = f.root.join("crashed-once");
    let o = Command::new(ray_python())
        .arg(&driver)
        .arg(&f.file)
        .args(["--shards", "4", "--num-cpus", "2", "--max-retries", "2"])
        .arg("--work")
        .arg(f.root.join("plan"))
        .arg("--bin")
        .arg(pipeline_bin())
        // The first shard attempt to finish its data files dies as by `kill -9`; Ray retries it.
        .env("RAAP_CRASH_AT", "shard.after_fragments")
        .env("RAAP_CRASH_ONCE", &once)
        .output()
        .unwrap();
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(once.exists(), "the crash point never fired");
    let s = summary(&o);
    assert_eq!(s["outcome"].as_str(), Some("committed"), "{s:#}");
    assert_eq!(s["shard_files_committed"].as_bool(), Some(true), "{s:#}");
    // The local cluster lived in a loopback-only network namespace: Ray's servers reachable on 127.0.0.1 alone.
    assert_eq!(
        (s["ray"]["loopback_namespace"].as_bool(), s["ray"]["node_address"].as_str()),
        (Some(true), Some("127.0.0.1")),
        "{s:#}"
    );
    let attempts: Vec<u64> =
        s["ray"]["shards"].as_array().unwrap().iter().map(|r| r["attempts"].as_u64().unwrap()).collect();
    assert_eq!(attempts.len(), 4, "{s:#}");
    assert_eq!(attempts.iter().filter(|&&a| a == 2).count(), 1, "one shard retried once: {attempts:?}");

    assert_eq!(memory_contents(&f.memory), want);
    assert_eq!(dataset_ids(&f.dataset), want.keys().cloned().collect::<Vec<_>>());
    assert_eq!(dataset_rows(&f.dataset), want.len(), "no row twice (the killed attempt's files are not in a version)");
    let m = MemoryDir::open(&f.memory).unwrap();
    assert_eq!(m.manifest().ingested_inputs.len(), 2 * EPISODES_PER_TASK);
    // One dataset version carries all shards' rows, with the plan id as its run id.
    let versions = rt::block_on(async {
        let ds = dataset::open(&DatasetLocation::new(f.dataset.to_str().unwrap()), None).await.unwrap();
        dataset::versions(&ds).await.unwrap()
    });
    let plan_id = s["run_id"].as_str().unwrap();
    let rows_added =
        |v: &dataset::VersionInfo| v.properties.get("raap.rows_added").map(|n| n.parse::<usize>().unwrap());
    let publish = |v: &&dataset::VersionInfo| {
        v.run_id() == Some(plan_id) && v.properties.get("raap.kind").map(String::as_str) == Some("publish")
    };
    let with_rows: Vec<_> = versions.iter().filter(publish).collect();
    assert_eq!(with_rows.len(), 1, "{versions:#?}");
    assert_eq!((with_rows[0].operation.as_str(), rows_added(with_rows[0])), ("Append", Some(want.len())));
    // The version names the set of units it added: the digest of the memory manifest's record of them.
    let units: Vec<String> = m.manifest().ingested_inputs.iter().cloned().collect();
    assert_eq!(with_rows[0].properties.get("raap.units_sha256"), Some(&raap_pipelines::props::units_digest(&units)));

    // Afterwards the single-process run finds nothing new.
    let o = run(&f, &[], &[]);
    assert_eq!(summary(&o)["outcome"].as_str(), Some("nothing_new"), "{}", stderr(&o));
}

#[test]
fn a_commit_with_a_missing_receipt_names_it_and_commits_nothing_and_a_shard_reruns_safely() {
    let f = sim_farm();
    let plan = plan(&f, 3);
    for i in [0, 2] {
        let o = write_shard(&plan, i, &[]);
        assert_eq!(code(&o), 0, "shard {i}: {}", stderr(&o));
    }
    let o = commit(&plan, &[]);
    assert_eq!(code(&o), 75, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("shard 1") && e.contains("1 of 3 shards have no receipt"), "{e}");
    assert!(!f.memory.join("manifest.json").exists(), "a refused commit wrote the memory");
    assert_eq!(dataset_rows(&f.dataset), 0, "a refused commit published rows");

    // A shard killed before its receipt, then run again: it starts over; a shard with a receipt is not redone.
    let o = write_shard(&plan, 1, &[("RAAP_CRASH_AT", "shard.after_ingest")]);
    assert!(!o.status.success(), "the crash point did not fire: {}", stderr(&o));
    assert_eq!(code(&commit(&plan, &[])), 75);
    let o = write_shard(&plan, 1, &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(summary(&o)["reused"].as_bool(), Some(false));
    let o = write_shard(&plan, 1, &[]);
    assert_eq!(summary(&o)["reused"].as_bool(), Some(true), "{}", stderr(&o));

    let o = commit(&plan, &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(summary(&o)["entries"].as_u64(), Some(2 * EPISODES_PER_TASK as u64));
    assert_eq!(dataset_rows(&f.dataset), 2 * EPISODES_PER_TASK);
    let o = commit(&plan, &[]);
    assert_eq!(summary(&o)["outcome"].as_str(), Some("already_committed"), "{}", stderr(&o));

    // Nothing new since: the next plan has no shard.
    let o = pipeline(
        &[
            "plan",
            f.file.to_str().unwrap(),
            "--shards",
            "3",
            "--out",
            f.root.join("plan2").to_str().unwrap(),
            "--nothing-new-exit-code",
            "99",
        ],
        &[],
    );
    assert_eq!(code(&o), 99, "{}", stderr(&o));
    assert_eq!(summary(&o)["new_episodes"].as_u64(), Some(0));
}

#[test]
fn commits_killed_at_each_step_converge_to_the_single_process_run() {
    let want = clean_contents();
    for point in ["commit.after_memory", "commit.before_lance", "commit.after_lance"] {
        let f = sim_farm();
        let plan = plan(&f, 2);
        for i in 0..2 {
            assert_eq!(code(&write_shard(&plan, i, &[])), 0);
        }
        let o = commit(&plan, &[("RAAP_CRASH_AT", point)]);
        assert!(!o.status.success(), "{point}: the crash point did not fire\n{}", stderr(&o));
        let o = commit(&plan, &[]);
        assert_eq!(code(&o), 0, "{point}: {}", stderr(&o));
        assert_eq!(memory_contents(&f.memory), want, "{point}");
        assert_eq!(dataset_ids(&f.dataset), want.keys().cloned().collect::<Vec<_>>(), "{point}");
        assert_eq!(dataset_rows(&f.dataset), want.len(), "{point}: a row twice");
        let o = run(&f, &[], &[]);
        assert_eq!(summary(&o)["outcome"].as_str(), Some("nothing_new"), "{point}: {}", stderr(&o));
    }
}

#[test]
fn a_run_between_plan_and_commit_makes_the_commit_publish_from_the_memory() {
    let f = sim_farm();
    let plan = plan(&f, 2);
    for i in 0..2 {
        assert_eq!(code(&write_shard(&plan, i, &[])), 0);
    }
    // The single-process run ingests the same episodes first (nothing stops a scheduler doing both).
    let o = run(&f, &[], &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let o = commit(&plan, &[]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let s = summary(&o);
    assert_eq!((s["entries"].as_u64(), s["shard_files_committed"].as_bool()), (Some(0), Some(false)), "{s:#}");
    assert_eq!(dataset_rows(&f.dataset), 2 * EPISODES_PER_TASK, "rows twice");
}
