//! The analysts' side, run as they would: pylance, lancedb and DuckDB (the set-up's venv) open what raap
//! published; pylance's filtered `nearest` with `prefilter=True` gives raap-index's top-10 on small data (both
//! exact there), and checking out the first version gives the first memory's rows.

use std::collections::{BTreeMap, BTreeSet};

use crate::support::{Models, add_part, analyst_check, photo_entries};
use raap_index::{BuildOptions, Index, TaskFilterConfig, build_index};
use raap_pipelines::DatasetLocation;
use raap_pipelines::dataset::{self, PublishOptions};
use raap_schemas::MemoryDir;

#[test]
fn pylance_lancedb_and_duckdb_read_what_raap_published() {
    let models = Models::load();
    let tmp = tempfile::tempdir().unwrap();
    let memory = tmp.path().join("memory");
    let loc = DatasetLocation::new(tmp.path().join("raap.lance").to_str().unwrap());
    add_part(&models, &memory, &photo_entries(&models, 0..6));
    let first = dataset::publish(&memory, &loc, &PublishOptions::default()).unwrap();
    let first_ids: BTreeSet<String> =
        MemoryDir::open(&memory).unwrap().entries().unwrap().into_iter().map(|e| e.entry_id).collect();
    add_part(&models, &memory, &photo_entries(&models, 6..9));
    dataset::publish(&memory, &loc, &PublishOptions::default()).unwrap();

    let entries = MemoryDir::open(&memory).unwrap().entries().unwrap();
    build_index(&memory, &models.text, &BuildOptions::default()).unwrap();
    let index = Index::open(&memory).unwrap();
    let probe = entries.iter().find(|e| e.task == "open the drawer").unwrap();
    let query = index.vector(index.row_of(&probe.entry_id).unwrap()).to_vec();
    let filter = index.allowed_tasks_with(&models.text, "open the drawer", &TaskFilterConfig::default()).unwrap();
    let (hits, stats) = index.search_planned(&query, &filter, 10, None).unwrap();
    assert_eq!(hits.len(), 10, "{stats:?}");
    let task_keys: Vec<String> = filter.matches.iter().map(|m| m.task.clone()).collect();

    let report = analyst_check(
        &serde_json::json!({
            "uri": loc.uri, "vector": query, "task_keys": task_keys, "k": 10,
            "first_version": first.version.unwrap(),
        }),
        tmp.path(),
    );
    assert_eq!(report["rows"], entries.len());
    assert_eq!(report["data_storage_version"], "2.2");
    let ids: BTreeSet<String> = entries.iter().map(|e| e.entry_id.clone()).collect();
    let got: BTreeSet<String> = serde_json::from_value(report["entry_ids"].clone()).unwrap();
    assert_eq!(got, ids);

    let mut per_task: BTreeMap<String, u64> = BTreeMap::new();
    for e in &entries {
        *per_task.entry(e.task_key.clone()).or_default() += 1;
    }
    let duck: BTreeMap<String, u64> = serde_json::from_value(report["per_task"].clone()).unwrap();
    assert_eq!(duck, per_task, "DuckDB's counts per task");

    let ours: Vec<&str> = hits.iter().map(|h| h.entry_id.as_str()).collect();
    let lance_top: Vec<String> = serde_json::from_value(report["nearest"].clone()).unwrap();
    assert_eq!(
        lance_top, ours,
        "pylance nearest (prefilter) vs raap-index search; distances {}",
        report["nearest_distance"]
    );
    let lancedb_top: Vec<String> = serde_json::from_value(report["lancedb_nearest"].clone()).unwrap();
    assert_eq!(lancedb_top, ours, "lancedb search vs raap-index search");

    let first_back: BTreeSet<String> = serde_json::from_value(report["first_version_ids"].clone()).unwrap();
    assert_eq!(first_back, first_ids, "checking out the first version gives the first memory's rows");
    let keys: Vec<String> = serde_json::from_value(report["schema_metadata_keys"].clone()).unwrap();
    for k in ["raap.meta", "raap.schema_version", "raap.memory_manifest_sha256"] {
        assert!(keys.iter().any(|x| x == k), "schema metadata {keys:?} lacks {k}");
    }
    let indices: Vec<String> = serde_json::from_value(report["indices"].clone()).unwrap();
    assert_eq!(indices, ["episode_id_idx", "source_idx", "task_key_idx"]);
}
