//! The dataset's indices: scalar ones for the columns analysts filter on, and one vector index on the embedding
//! once the dataset is big enough for an approximate index to pay (below that a flat scan is exact and fast).
//! Later publishes extend the existing indices with the new rows (`optimize_indices`), never rebuild them.

use std::collections::HashMap;
use std::sync::Arc;

use lance::Dataset;
use lance::index::DatasetIndexExt;
use lance::index::vector::VectorIndexParams;
use lance_index::IndexType;
use lance_index::optimize::OptimizeOptions;
use lance_index::scalar::{BuiltinIndexType, ScalarIndexParams};
use lance_index::vector::hnsw::builder::HnswBuildParams;
use lance_index::vector::ivf::IvfBuildParams;
use lance_index::vector::sq::builder::SQBuildParams;
use lance_linalg::distance::DistanceType;
use serde::Serialize;

use crate::error::{PipelineError, Result};
use crate::props;

/// The approximate vector index built on `embedding` (cosine).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum IndexKind {
    /// IVF partitions, product-quantised residuals: smallest index, cheapest to build.
    IvfPq,
    /// IVF partitions, an HNSW graph per partition over 8-bit scalar-quantised vectors.
    IvfHnswSq,
}

/// When and how indices are built.
#[derive(Debug, Clone, Copy)]
pub struct IndexPolicy {
    /// Build the vector index when the dataset first holds at least this many rows.
    pub vector_threshold: usize,
    pub kind: IndexKind,
}

impl Default for IndexPolicy {
    fn default() -> Self {
        // IVF_HNSW_SQ: at 100k rows it built 4x faster than IVF_PQ (10 s vs 40 s) and its recall@10 was 0.96
        // (0.74 filtered to 1%) against IVF_PQ's 0.46 (0.38), at the same latency (docs/BENCHMARKS.md, "Lance
        // dataset").
        Self { vector_threshold: 5_000, kind: IndexKind::IvfHnswSq }
    }
}

/// Index names as analysts see them in `ds.list_indices()`.
pub const VECTOR_INDEX: &str = "embedding_idx";
const SCALAR: [(&str, BuiltinIndexType); 3] = [
    ("task_key", BuiltinIndexType::BTree),
    ("episode_id", BuiltinIndexType::BTree),
    // A handful of distinct values: a bitmap per value beats a B-tree.
    ("source", BuiltinIndexType::Bitmap),
];

#[derive(Debug, Clone, Default, Serialize)]
pub struct IndexReport {
    /// What was done, e.g. `created task_key_idx (btree)`, `extended 4 indices`.
    pub actions: Vec<String>,
    pub seconds: f64,
}

/// Vector index parameters for `rows` vectors of `dim` dimensions.
pub fn vector_params(kind: IndexKind, rows: usize, dim: usize) -> VectorIndexParams {
    // ~sqrt(n) partitions (Lance's and FAISS's rule of thumb), at least 1, each partition >= ~256 rows to train.
    let partitions = ((rows as f64).sqrt() as usize).clamp(1, (rows / 256).max(1));
    match kind {
        // 8 dims per sub-vector: 48 sub-vectors for DINOv2's 384.
        IndexKind::IvfPq => VectorIndexParams::ivf_pq(partitions, 8, (dim / 8).max(1), DistanceType::Cosine, 50),
        IndexKind::IvfHnswSq => VectorIndexParams::with_ivf_hnsw_sq_params(
            DistanceType::Cosine,
            // HNSW inside each partition: fewer, larger partitions than IVF_PQ.
            IvfBuildParams::new((partitions / 4).max(1)),
            HnswBuildParams::default(),
            SQBuildParams::default(),
        ),
    }
}

/// Creates the missing indices and extends the existing ones with unindexed rows. `run_id` goes into each
/// index commit's transaction properties.
pub async fn ensure_indices(
    ds: &mut Dataset,
    policy: &IndexPolicy,
    dim: usize,
    run_id: &str,
    appended: bool,
) -> Result<IndexReport> {
    let uri = ds.uri().to_string();
    let t0 = std::time::Instant::now();
    let mut report = IndexReport::default();
    let existing: Vec<String> =
        ds.load_indices().await.map_err(PipelineError::lance(&uri))?.iter().map(|i| i.name.clone()).collect();
    let props = |action: &str| {
        HashMap::from([
            (props::RUN_ID.to_string(), run_id.to_string()),
            (props::KIND.to_string(), "index".to_string()),
            (props::INDEX_ACTION.to_string(), action.to_string()),
        ])
    };
    // Extend first: indices created below cover every row already.
    if appended && !existing.is_empty() {
        let action = format!("extended {}", existing.join(", "));
        let mut options = OptimizeOptions::append();
        options.transaction_properties = Some(Arc::new(props(&action)));
        ds.optimize_indices(&options).await.map_err(PipelineError::lance(&uri))?;
        report.actions.push(action);
    }
    for (column, kind) in SCALAR {
        let name = format!("{column}_idx");
        if existing.contains(&name) {
            continue;
        }
        let action = format!("created {name} ({})", kind.as_str());
        let index_type = if kind == BuiltinIndexType::Bitmap { IndexType::Bitmap } else { IndexType::BTree };
        let params = ScalarIndexParams::for_builtin(kind);
        ds.create_index_builder(&[column], index_type, &params)
            .name(name)
            .transaction_properties(props(&action))
            .await
            .map_err(PipelineError::lance(&uri))?;
        report.actions.push(action);
    }
    let rows = ds.count_rows(None).await.map_err(PipelineError::lance(&uri))?;
    if !existing.iter().any(|n| n == VECTOR_INDEX) && rows >= policy.vector_threshold {
        let action = format!("created {VECTOR_INDEX} ({:?}, cosine) over {rows} rows", policy.kind);
        let params = vector_params(policy.kind, rows, dim);
        ds.create_index_builder(&["embedding"], IndexType::Vector, &params)
            .name(VECTOR_INDEX.to_string())
            .transaction_properties(props(&action))
            .await
            .map_err(PipelineError::lance(&uri))?;
        report.actions.push(action);
    }
    report.seconds = t0.elapsed().as_secs_f64();
    Ok(report)
}
