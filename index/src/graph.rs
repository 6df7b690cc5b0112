//! The HNSW graph (hnsw_rs) over unit vectors with the dot-product distance `1 - <a, b>`.

use std::path::Path;

use hnsw_rs::prelude::{AnnT, DistDot, FilterT, Hnsw, HnswIo};
use serde::{Deserialize, Serialize};

use crate::{IndexError, Result};

/// The graph type; data ids are row numbers of the index matrix.
pub type Graph = Hnsw<'static, f32, DistDot>;

/// Basename of the graph dump: `graph.hnsw.graph` and `graph.hnsw.data`.
pub const GRAPH_BASENAME: &str = "graph";
pub const GRAPH_FILES: [&str; 2] = ["graph.hnsw.graph", "graph.hnsw.data"];

/// Construction parameters, recorded in the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct GraphParams {
    /// Links per node and layer (hnsw_rs `max_nb_connection`; layer 0 keeps twice as many).
    pub m: usize,
    pub ef_construction: usize,
}

impl Default for GraphParams {
    fn default() -> Self {
        // M=16, ef_construction=200: the standard high-recall setting (MODELS.md measured it on hnsw_rs).
        Self { m: 16, ef_construction: 200 }
    }
}

/// hnsw_rs caps layers at 16.
const MAX_LAYER: usize = 16;

/// A new graph over `rows` of `vectors` (row-major, width `dim`), inserted in parallel.
pub fn build(vectors: &[f32], dim: usize, rows: std::ops::Range<usize>, params: GraphParams) -> Graph {
    let mut g = Hnsw::new(params.m, rows.len().max(1), MAX_LAYER, params.ef_construction, DistDot);
    insert(&mut g, vectors, dim, rows);
    g
}

/// Inserts `rows` into `graph` (a fresh or a reloaded one: hnsw_rs inserts into either).
pub fn insert(graph: &mut Graph, vectors: &[f32], dim: usize, rows: std::ops::Range<usize>) {
    graph.set_searching_mode(false);
    let data: Vec<(&[f32], usize)> = rows.map(|r| (&vectors[r * dim..(r + 1) * dim], r)).collect();
    graph.parallel_insert_slice(&data);
    graph.set_searching_mode(true);
}

/// Writes the graph into `dir` (which must exist) as `graph.hnsw.{graph,data}`.
pub fn dump(graph: &Graph, dir: &Path) -> Result<()> {
    let name = graph
        .file_dump(dir, GRAPH_BASENAME)
        .map_err(|e| IndexError::Graph { path: dir.to_path_buf(), reason: format!("dump failed: {e:#}") })?;
    if name != GRAPH_BASENAME {
        return Err(IndexError::Graph { path: dir.to_path_buf(), reason: format!("dump used basename {name:?}") });
    }
    Ok(())
}

/// Loads `dir/graph.hnsw.*`. The caller has verified their checksums: hnsw_rs asserts on malformed files.
pub fn load(dir: &Path) -> Result<Graph> {
    // hnsw_rs's loaded graph borrows its `HnswIo` for the graph's lifetime. Without the data mmap option the
    // io holds only paths and options (~100 bytes), so leaking one per open is the simplest sound owner.
    let io: &'static mut HnswIo = Box::leak(Box::new(HnswIo::new(dir, GRAPH_BASENAME)));
    let mut g: Graph = io
        .load_hnsw::<f32, DistDot>()
        .map_err(|e| IndexError::Graph { path: dir.join(GRAPH_FILES[0]), reason: format!("load failed: {e:#}") })?;
    g.set_searching_mode(true);
    Ok(g)
}

/// Rows nearest to the unit `query` among those `allowed` accepts (all rows when `None`), `ef` wide.
pub fn search(graph: &Graph, query: &[f32], k: usize, ef: usize, allowed: Option<&dyn FilterT>) -> Vec<usize> {
    graph.search_filter(query, k, ef, allowed).into_iter().map(|n| n.d_id).collect()
}
