//! The task filter with the real MiniLM text encoder: threshold, merge groups, the no-match error.

mod common;

use common::{add_part, clustered, entry};
use raap_index::{BuildOptions, Index, IndexError, MatchReason, MergeGroups, TaskFilterConfig, build_index};
use raap_models::BertTextEncoder;

const TASKS: [&str; 6] =
    ["Open the drawer.", "close the drawer", "open microwave", "pick up mug", "pick up bowl", "push button"];

fn keys(f: &raap_index::TaskFilter) -> Vec<&str> {
    f.matches.iter().map(|m| m.task.as_str()).collect()
}

#[test]
fn threshold_groups_and_nearest_tasks() {
    let text = BertTextEncoder::default_minilm().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let entries: Vec<_> = (0..120u32).map(|i| entry(i, TASKS[(i % 6) as usize], clustered(i % 6, i, 16))).collect();
    add_part(dir.path(), &entries);
    build_index(dir.path(), &text, &BuildOptions::default()).unwrap();
    let index = Index::open(dir.path()).unwrap();
    let cfg = TaskFilterConfig::default();

    // Same key (normalised text) always passes; the group adds the microwave; closing is never merged in,
    // although MiniLM scores "open drawer" / "close drawer" 0.83.
    let f = index.allowed_tasks_with(&text, "open the drawer", &cfg).unwrap();
    assert_eq!(keys(&f), vec!["open drawer", "open microwave"]);
    assert_eq!(f.matches[0].reason, MatchReason::SameKey);
    assert!((f.matches[0].score - 1.0).abs() < 1e-4);
    assert_eq!(f.matches[1].reason, MatchReason::MergeGroup("open articulated".into()));
    assert_eq!(f.allowed_rows(), 40);

    // An unseen category reaches its group's tasks.
    let f = index.allowed_tasks_with(&text, "Open the cabinet", &cfg).unwrap();
    assert_eq!(keys(&f), vec!["open drawer", "open microwave"]);
    let f = index.allowed_tasks_with(&text, "pick up the plate", &cfg).unwrap();
    assert_eq!(keys(&f), vec!["pick up mug", "pick up bowl"]);

    // A paraphrase passes on similarity alone (no group names it; MiniLM: 0.90), the opposite action (0.75) not.
    let f = index.allowed_tasks_with(&text, "open the drawers", &cfg).unwrap();
    assert_eq!(keys(&f), vec!["open drawer"]);
    assert_eq!(f.matches[0].reason, MatchReason::Similar);

    // Without groups, the unseen category has nothing; the error names the nearest tasks with scores.
    let none = TaskFilterConfig { groups: MergeGroups::default(), ..cfg.clone() };
    let err = index.allowed_tasks_with(&text, "open the cabinet", &none).unwrap_err();
    assert!(matches!(err, IndexError::NoTask { .. }));
    let msg = err.to_string();
    assert!(msg.contains("\"open drawer\" 0.") && msg.contains("open the cabinet"), "{msg}");

    // A custom group merges what the config says.
    let groups =
        MergeGroups::from_toml("[[group]]\nname = \"buttons\"\ntasks = [\"press the switch\", \"push button\"]", "t")
            .unwrap();
    let f = index.allowed_tasks_with(&text, "press the switch", &TaskFilterConfig { groups, ..cfg.clone() }).unwrap();
    assert_eq!(keys(&f), vec!["push button"]);

    // Search honours the filter.
    let f = index.allowed_tasks_with(&text, "open the drawer", &cfg).unwrap();
    let hits = index.search(&entries[3].embedding, &f, 100).unwrap();
    assert_eq!(hits.len(), 40);
    assert!(hits.iter().all(|h| h.task == "open drawer" || h.task == "open microwave"));
}
