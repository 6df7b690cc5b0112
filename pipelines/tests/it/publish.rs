//! Publishing real memories (DINOv2 crops, MiniLM tasks) into a real Lance dataset: once, again (nothing new),
//! grown (only the new rows, one new data version), refused when the models or columns disagree, and a
//! publish killed before its commit.

use std::collections::BTreeSet;
use std::process::Command;

use crate::support::{Models, add_part, photo_entries, pipeline_bin};
use raap_models::{ImageEncoder, TextEncoder};
use raap_pipelines::dataset::{self, PublishOptions};
use raap_pipelines::{DatasetLocation, PipelineError, props, rt};
use raap_schemas::{MemoryDir, ModelInfo};

fn ids_in_memory(root: &std::path::Path) -> BTreeSet<String> {
    MemoryDir::open(root).unwrap().entries().unwrap().into_iter().map(|e| e.entry_id).collect()
}

fn ids_in_dataset(loc: &DatasetLocation) -> BTreeSet<String> {
    rt::block_on(async {
        let ds = dataset::open(loc, None).await.unwrap();
        dataset::existing_entry_ids(&ds, "entry_id").await.unwrap().into_iter().collect()
    })
}

fn publish_versions(loc: &DatasetLocation) -> Vec<dataset::VersionInfo> {
    rt::block_on(async {
        let ds = dataset::open(loc, None).await.unwrap();
        dataset::versions(&ds).await.unwrap()
    })
    .into_iter()
    .filter(|v| v.properties.get(props::KIND).map(String::as_str) == Some("publish"))
    .collect()
}

#[test]
fn publish_again_adds_nothing_and_a_grown_memory_adds_only_its_new_rows() {
    let models = Models::load();
    let tmp = tempfile::tempdir().unwrap();
    let memory = tmp.path().join("memory");
    let loc = DatasetLocation::new(tmp.path().join("raap.lance").to_str().unwrap());
    add_part(&models, &memory, &photo_entries(&models, 0..6));

    let first =
        dataset::publish(&memory, &loc, &PublishOptions { tag: Some("first".into()), ..Default::default() }).unwrap();
    assert_eq!((first.rows_added, first.memory_rows, first.tasks_added), (36, 36, 3));
    assert_eq!(ids_in_dataset(&loc), ids_in_memory(&memory));
    // Scalar indices from the first publish on; the vector index waits for the row threshold.
    assert_eq!(first.index.actions.len(), 3, "{:?}", first.index.actions);

    let again = dataset::publish(&memory, &loc, &PublishOptions::default()).unwrap();
    assert_eq!((again.rows_added, again.version, again.tasks_added), (0, None, 0));
    assert_eq!(again.latest_version, first.latest_version, "a publish with nothing new commits nothing");

    add_part(&models, &memory, &photo_entries(&models, 6..9));
    let grown =
        dataset::publish(&memory, &loc, &PublishOptions { run_id: Some("grow-1".into()), ..Default::default() })
            .unwrap();
    assert_eq!((grown.rows_added, grown.already_published, grown.memory_rows), (18, 36, 54));
    assert_eq!(ids_in_dataset(&loc), ids_in_memory(&memory));

    let publishes = publish_versions(&loc);
    assert_eq!(publishes.len(), 2, "one data version per publish that added rows: {publishes:?}");
    assert_eq!(publishes[1].version, grown.version.unwrap());
    let p = &publishes[1].properties;
    assert_eq!(p[props::RUN_ID], "grow-1");
    assert_eq!(p[props::ROWS_ADDED], "18");
    assert_eq!(p[props::MEMORY_MANIFEST], MemoryDir::open(&memory).unwrap().manifest_sha256());
    assert_eq!(publishes[0].tags, vec!["first".to_string()]);
    assert_eq!(publishes[0].rows, 36);
    assert_eq!(publishes[1].rows, 54);
}

#[test]
fn a_dataset_of_other_models_or_columns_is_refused_naming_both() {
    let models = Models::load();
    let tmp = tempfile::tempdir().unwrap();
    let memory = tmp.path().join("memory");
    let loc = DatasetLocation::new(tmp.path().join("raap.lance").to_str().unwrap());
    add_part(&models, &memory, &photo_entries(&models, 0..2));
    dataset::publish(&memory, &loc, &PublishOptions::default()).unwrap();

    // The same rows, relabelled as another image model of the same width.
    let other = tmp.path().join("other");
    let mut entries = photo_entries(&models, 2..3);
    let info = ModelInfo { id: "siglip-so400m-export".into(), ..models.image.info() };
    for e in &mut entries {
        e.embedding_model = info.id.clone();
    }
    let meta = raap_schemas::MemoryMeta::new(info, Some(models.text.info()));
    let mut w = raap_schemas::MemoryWriter::open(&other, &meta).unwrap();
    w.add_part(&entries).unwrap();
    w.commit().unwrap();
    let err = dataset::publish(&other, &loc, &PublishOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, PipelineError::Mismatch { .. }), "{msg}");
    assert!(msg.contains("siglip-so400m-export") && msg.contains(&models.image.info().id), "{msg}");
    assert!(msg.contains("image model"), "{msg}");

    // A dataset someone else wrote, with other columns.
    let foreign = DatasetLocation::new(tmp.path().join("foreign.lance").to_str().unwrap());
    rt::block_on(async {
        use arrow::array::{Int32Array, RecordBatch};
        use arrow::datatypes::{DataType, Field, Schema};
        let schema = std::sync::Arc::new(Schema::new(vec![Field::new("id", DataType::Int32, false)]));
        let batch =
            RecordBatch::try_new(schema.clone(), vec![std::sync::Arc::new(Int32Array::from(vec![1, 2]))]).unwrap();
        let reader = arrow::array::RecordBatchIterator::new(vec![Ok(batch)], schema);
        lance::Dataset::write(reader, &foreign.uri, None).await.unwrap();
    });
    let msg = dataset::publish(&memory, &foreign, &PublishOptions::default()).unwrap_err().to_string();
    assert!(msg.contains("columns") && msg.contains("id") && msg.contains("entry_id"), "{msg}");
    assert!(msg.contains("foreign.lance"), "{msg}");
}

#[test]
fn a_publish_killed_before_its_commit_leaves_the_previous_version_and_the_next_completes_it() {
    let models = Models::load();
    let tmp = tempfile::tempdir().unwrap();
    let memory = tmp.path().join("memory");
    let ds_path = tmp.path().join("raap.lance");
    let loc = DatasetLocation::new(ds_path.to_str().unwrap());
    add_part(&models, &memory, &photo_entries(&models, 0..3));
    let publish = |crash: Option<&str>| {
        let mut cmd = Command::new(pipeline_bin());
        cmd.args(["--json", "publish", "--memory"]).arg(&memory).arg("--dataset").arg(&ds_path);
        if let Some(point) = crash {
            cmd.env("RAAP_CRASH_AT", point);
        }
        cmd.output().unwrap()
    };
    assert!(publish(None).status.success());
    let before = rt::block_on(async { dataset::open(&loc, None).await.unwrap().latest_version_id().await.unwrap() });

    add_part(&models, &memory, &photo_entries(&models, 3..5));
    let killed = publish(Some("publish.before_commit"));
    assert!(!killed.status.success(), "the crash point aborts the process");
    let after = rt::block_on(async { dataset::open(&loc, None).await.unwrap().latest_version_id().await.unwrap() });
    assert_eq!(after, before, "nothing committed");
    assert_eq!(ids_in_dataset(&loc).len(), 18, "readers see the previous version only");

    let done = publish(None);
    assert!(done.status.success(), "{}", String::from_utf8_lossy(&done.stderr));
    let report: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
    assert_eq!(report["rows_added"], 12);
    assert_eq!(ids_in_dataset(&loc), ids_in_memory(&memory));

    // The killed publish's data files are orphans no version names; the explicit cleanup removes them (and
    // the old versions), and the latest version still reads whole.
    let run = |args: &[&str]| {
        let out =
            Command::new(pipeline_bin()).arg("--json").args(args).arg("--dataset").arg(&ds_path).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap()
    };
    let versions = run(&["versions"]);
    let last = versions.as_array().unwrap().last().unwrap().clone();
    let cleaned = run(&["cleanup", "--older-than-days", "0"]);
    assert!(cleaned["data_files_removed"].as_u64().unwrap() >= 1, "{cleaned}");
    assert!(cleaned["old_versions_removed"].as_u64().unwrap() >= 1, "{cleaned}");
    assert_eq!(ids_in_dataset(&loc), ids_in_memory(&memory));
    let after = run(&["versions"]);
    assert_eq!(after.as_array().unwrap().last().unwrap()["version"], last["version"]);
}
