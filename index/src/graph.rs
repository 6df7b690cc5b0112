//! The HNSW graph (hnsw_rs) over unit vectors with the dot-product distance `1 - <a, b>`.

use std::path::Path;

use hnsw_rs::prelude::{AnnT, DistDot, Hnsw, HnswIo};
use serde::{Deserialize, Serialize};

use crate::{IndexError, Result};

/// The graph type; data ids are row numbers of the index matrix.
pub type Graph = Hnsw<'static, f32, DistDot>;

/// Basename of the global graph's dump: `graph.hnsw.graph` and `graph.hnsw.data`.
pub const GRAPH_BASENAME: &str = "graph";

/// Basename of the dump of task `t`'s own graph.
pub fn task_basename(t: usize) -> String {
    format!("task-{t:05}")
}

/// The two files hnsw_rs writes for a dump of `basename`.
pub fn files_of(basename: &str) -> [String; 2] {
    [format!("{basename}.hnsw.graph"), format!("{basename}.hnsw.data")]
}

/// Construction parameters, recorded in the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GraphParams {
    /// Links per node and layer (hnsw_rs `max_nb_connection`; layer 0 keeps twice as many).
    pub m: usize,
    pub ef_construction: usize,
    /// Tasks with more rows than this get their own graph besides the global one, so a query filtered to
    /// a few tasks walks only their graphs, unfiltered (smaller tasks are scanned exactly).
    pub task_graph_min_rows: usize,
}

impl Default for GraphParams {
    fn default() -> Self {
        // M=32 (64 links on layer 0), not the usual 16: on clustered data at 100k rows M=16 left parts of
        // clusters unreachable (unfiltered recall@10 0.92 at ef 256, 0.976 at ef 512), M=32 reached 0.9995 at
        // ef 128 (docs/BENCHMARKS.md, Index), for about twice the build time.
        Self { m: 32, ef_construction: 200, task_graph_min_rows: DEFAULT_TASK_GRAPH_MIN_ROWS }
    }
}

/// Measured (docs/BENCHMARKS.md, Index): an exact scan of up to ~8 000 rows is as fast as one graph search.
pub const DEFAULT_TASK_GRAPH_MIN_ROWS: usize = 2_000;

/// hnsw_rs caps layers at 16.
const MAX_LAYER: usize = 16;

/// A new graph over `rows` of `vectors` (row-major, width `dim`), inserted in parallel.
pub fn build(vectors: &[f32], dim: usize, rows: &[u32], params: GraphParams) -> Graph {
    let mut g = Hnsw::new(params.m, rows.len().max(1), MAX_LAYER, params.ef_construction, DistDot);
    insert(&mut g, vectors, dim, rows);
    g
}

/// Inserts `rows` into `graph` (a fresh or a reloaded one: hnsw_rs inserts into either).
pub fn insert(graph: &mut Graph, vectors: &[f32], dim: usize, rows: &[u32]) {
    graph.set_searching_mode(false);
    let data: Vec<(&[f32], usize)> =
        rows.iter().map(|&r| (&vectors[r as usize * dim..(r as usize + 1) * dim], r as usize)).collect();
    graph.parallel_insert_slice(&data);
    graph.set_searching_mode(true);
}

/// Writes the graph into `dir` (which must exist) as `<basename>.hnsw.{graph,data}`.
pub fn dump(graph: &Graph, dir: &Path, basename: &str) -> Result<()> {
    let name = graph
        .file_dump(dir, basename)
        .map_err(|e| IndexError::Graph { path: dir.to_path_buf(), reason: format!("dump failed: {e:#}") })?;
    if name != basename {
        return Err(IndexError::Graph { path: dir.to_path_buf(), reason: format!("dump used basename {name:?}") });
    }
    Ok(())
}

/// Loads `dir/<basename>.hnsw.*`. The caller has verified their checksums: hnsw_rs asserts on malformed files.
pub fn load(dir: &Path, basename: &str) -> Result<Graph> {
    // hnsw_rs's loaded graph borrows its `HnswIo` for the graph's lifetime. Without the data mmap option the
    // io holds only paths and options (~100 bytes), so leaking one per graph opened is the simplest sound owner.
    let io: &'static mut HnswIo = Box::leak(Box::new(HnswIo::new(dir, basename)));
    let mut g: Graph = io.load_hnsw::<f32, DistDot>().map_err(|e| IndexError::Graph {
        path: dir.join(&files_of(basename)[0]),
        reason: format!("load failed: {e:#}"),
    })?;
    g.set_searching_mode(true);
    Ok(g)
}
