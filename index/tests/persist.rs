//! Build beside a real memory folder, reopen, grow, and refuse damaged or stale indexes.

mod common;

use std::path::Path;

use common::{add_part, clustered, entry};
use raap_index::{BuildMode, BuildOptions, GraphParams, Index, Plan, build_index, index_dir, read_header};
use raap_models::{BertTextEncoder, TextEncoder};

const DIM: usize = 32;
const TASKS: [&str; 3] = ["Open the drawer.", "close drawer", "pick up mug"];

fn part(from: u32, n: u32) -> Vec<raap_schemas::MemoryEntry> {
    (from..from + n).map(|i| entry(i, TASKS[(i % 3) as usize], clustered(i % 7, i, DIM))).collect()
}

fn expect_refused(root: &Path, needle: &str) {
    let err = Index::open(root).err().expect("index should be refused").to_string();
    assert!(err.contains(needle), "{err}");
    assert!(err.contains(&format!("raap-index build --memory {}", root.display())), "{err}");
}

fn gen_file(root: &Path, name: &str) -> std::path::PathBuf {
    index_dir(root).join(read_header(root).unwrap().generation).join(name)
}

#[test]
fn build_open_grow_and_refuse() {
    let text = BertTextEncoder::default_minilm().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let first = part(0, 300);
    let memory = add_part(root, &first);
    expect_refused(root, "header.json");

    // Tasks of 100 rows get their own graphs, so those are written, checked and grown too.
    let opts = BuildOptions { graph: GraphParams { task_graph_min_rows: 50, ..Default::default() }, full: false };
    let r = build_index(root, &text, &opts).unwrap();
    assert_eq!((r.mode, r.rows, r.tasks), (BuildMode::Full, 300, 3));
    let h = read_header(root).unwrap();
    assert_eq!(h.task_graphs, vec![0, 1, 2]);
    assert_eq!((h.count, h.dim, h.model_id.as_str()), (300, DIM, "test-image-model"));
    assert_eq!(h.memory_manifest_sha256, memory.manifest_sha256());
    assert_eq!(h.text_model_id, Some(text.info().id));

    // Reopened (mmap) index answers like exact search over the stored rows.
    let index = Index::open(root).unwrap();
    let all = index.filter_all();
    let q = first[5].embedding.clone();
    let hits = index.search(&q, &all, 4).unwrap();
    assert_eq!(hits[0].entry_id, first[5].entry_id);
    assert!((hits[0].similarity - 1.0).abs() < 1e-5);
    let drawer = index.filter_for_keys(&["open drawer"]).unwrap();
    assert!(index.search(&q, &drawer, 50).unwrap().iter().all(|h| h.task == "open drawer"));
    assert_eq!(build_index(root, &text, &opts).unwrap().mode, BuildMode::UpToDate);

    // Growth: a new part is refused until built, then inserted without a full rebuild.
    let before = read_header(root).unwrap().generation;
    add_part(root, &part(300, 60));
    expect_refused(root, "gained 1 part(s) (60 rows)");
    let r = build_index(root, &text, &opts).unwrap();
    assert_eq!((r.mode, r.rows, r.added_rows), (BuildMode::Incremental, 360, 60));
    let mut index = Index::open(root).unwrap();
    assert_eq!(index.task_graph_count(), 3);
    // Walk the grown task graphs even though these tasks are small enough to scan.
    index.planner.task_exact_max_rows = 0;
    let newest = part(300, 60);
    for e in newest.iter().step_by(7) {
        let q = index.unit_query(&e.embedding).unwrap();
        let task = [index.row_task_of(index.row_of(&e.entry_id).unwrap())];
        for plan in [Plan::Graph, Plan::TaskGraphs] {
            let (hits, stats) = index.search_rows(&q, &task, 1, Some(plan));
            assert_eq!(hits[0].row, index.row_of(&e.entry_id).unwrap(), "a grown entry is found through {plan:?}");
            assert!(!stats.exact_fallback, "{stats:?}");
        }
    }
    assert!(!index_dir(root).join(before).exists(), "the old generation is removed");

    // A flipped byte in any file is refused.
    for name in ["vectors.f32", "graph.hnsw.graph", "task_rows.u32", "task-00001.hnsw.graph", "task-00002.hnsw.data"] {
        let path = gen_file(root, name);
        let good = std::fs::read(&path).unwrap();
        let mut bad = good.clone();
        let at = bad.len() / 2;
        bad[at] ^= 0x40;
        std::fs::write(&path, &bad).unwrap();
        expect_refused(root, "is damaged");
        std::fs::write(&path, &good).unwrap();
    }
    Index::open(root).unwrap();

    // An index of another format version is refused.
    let header_path = index_dir(root).join("header.json");
    let good = std::fs::read_to_string(&header_path).unwrap();
    let v = raap_index::store::FORMAT_VERSION;
    let old = good.replace(&format!("\"format_version\": {v}"), "\"format_version\": 1");
    assert_ne!(old, good);
    std::fs::write(&header_path, old).unwrap();
    expect_refused(root, &format!("format version 1, expected {v}"));
    std::fs::write(&header_path, &good).unwrap();

    // An index claiming another image model is refused.
    std::fs::write(&header_path, good.replace("\"test-image-model\"", "\"clip-vit-b32\"")).unwrap();
    expect_refused(root, "built for image model \"clip-vit-b32\"");
    std::fs::write(&header_path, &good).unwrap();

    // So is one of another dimension under the same model id.
    let wide = good.replace(&format!("\"dim\": {DIM}"), &format!("\"dim\": {}", DIM * 2));
    assert_ne!(wide, good);
    std::fs::write(&header_path, wide).unwrap();
    expect_refused(root, &format!("({}-d), the memory holds \"test-image-model\" ({DIM}-d)", DIM * 2));
    std::fs::write(&header_path, &good).unwrap();

    // A memory rewritten (not just grown) is refused, and a full build fixes it.
    let other = tempfile::tempdir().unwrap();
    add_part(other.path(), &part(1000, 10));
    std::fs::copy(other.path().join("manifest.json"), root.join("manifest.json")).unwrap();
    std::fs::copy(other.path().join("entries/part-00000.parquet"), root.join("entries/part-00000.parquet")).unwrap();
    expect_refused(root, "the memory changed since the index was built");
    assert_eq!(build_index(root, &text, &opts).unwrap().mode, BuildMode::Full);
    assert_eq!(Index::open(root).unwrap().len(), 10);
}
