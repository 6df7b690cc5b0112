//! The vector index: built once the dataset passes the row threshold, extended (not rebuilt) by later
//! publishes, and used by a filtered nearest search with prefilter. Fixture entries (not real embeddings): an
//! IVF index needs a few hundred rows to train, more than the photo memories hold.

use raap_pipelines::DatasetLocation;
use raap_pipelines::dataset::{self, IndexKind, IndexPolicy, PublishOptions};
use raap_schemas::MemoryWriter;
use raap_schemas::fixtures::{sample_entry, sample_meta};

fn add(root: &std::path::Path, range: std::ops::Range<u32>) {
    let meta = sample_meta(32);
    let mut w = MemoryWriter::open(root, &meta).unwrap();
    let entries: Vec<_> = range.map(|i| sample_entry(i, 32)).collect();
    w.add_part(&entries).unwrap();
    w.commit().unwrap();
}

#[test]
fn the_vector_index_is_built_at_the_threshold_and_extended_by_later_publishes() {
    // The default kind (IVF_HNSW_SQ, picked by the benchmark) and the other one.
    for kind in [IndexPolicy::default().kind, IndexKind::IvfPq] {
        built_at_the_threshold_and_extended(kind);
    }
}

fn built_at_the_threshold_and_extended(kind: IndexKind) {
    let tmp = tempfile::tempdir().unwrap();
    let memory = tmp.path().join("memory");
    let loc = DatasetLocation::new(tmp.path().join("raap.lance").to_str().unwrap());
    let opts = PublishOptions { index: IndexPolicy { vector_threshold: 500, kind }, ..Default::default() };
    add(&memory, 0..300);
    let small = dataset::publish(&memory, &loc, &opts).unwrap();
    assert!(!small.index.actions.iter().any(|a| a.contains("embedding_idx")), "{:?}", small.index.actions);

    add(&memory, 300..600);
    let big = dataset::publish(&memory, &loc, &opts).unwrap();
    assert!(big.index.actions.iter().any(|a| a.starts_with("created embedding_idx")), "{:?}", big.index.actions);

    add(&memory, 600..700);
    let more = dataset::publish(&memory, &loc, &opts).unwrap();
    assert_eq!(more.rows_added, 100);
    assert!(
        more.index.actions.iter().any(|a| a.starts_with("extended") && a.contains("embedding_idx")),
        "{:?}",
        more.index.actions
    );
    assert!(!more.index.actions.iter().any(|a| a.starts_with("created")), "nothing rebuilt: {:?}", more.index.actions);

    let hits = raap_pipelines::rt::block_on(async {
        let ds = dataset::open(&loc, None).await.unwrap();
        let q = arrow::array::Float32Array::from(sample_entry(650, 32).embedding);
        let mut scan = ds.scan();
        scan.nearest("embedding", &q, 5).unwrap().nprobes(20);
        scan.filter("episode_id >= 'ep_0600'").unwrap().prefilter(true);
        scan.project(&["entry_id", "episode_id"]).unwrap();
        scan.try_into_batch().await.unwrap()
    });
    assert_eq!(hits.num_rows(), 5, "prefiltered search over the index returns k rows");
}
