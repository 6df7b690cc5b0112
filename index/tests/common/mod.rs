//! Shared test helpers: memory folders written with the real `MemoryWriter`, clustered embeddings.
#![allow(dead_code)]

use std::path::Path;

use raap_schemas::fixtures::{sample_entry, sample_meta};
use raap_schemas::{MemoryDir, MemoryEntry, MemoryWriter, task_key};

/// Entry `i` of `task` with `embedding` (ids stable per `i`).
pub fn entry(i: u32, task: &str, embedding: Vec<f32>) -> MemoryEntry {
    let mut e = sample_entry(i, embedding.len());
    e.task = task.to_string();
    e.task_key = task_key(task);
    e.embedding = embedding;
    e
}

/// Clustered embedding: cluster `c` centre (a deterministic pseudo-random direction) plus small noise.
pub fn clustered(c: u32, i: u32, dim: usize) -> Vec<f32> {
    let h = |a: u32, b: u32| {
        let mut x = (u64::from(a) << 32 | u64::from(b)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
        x ^= x >> 29;
        x = x.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x ^= x >> 32;
        (x as f64 / u64::MAX as f64) as f32 - 0.5
    };
    (0..dim as u32).map(|j| h(c, j) + 0.15 * h(1_000_000 + i, j)).collect()
}

/// Appends one part of entries to the memory at `root` (created on first use) and commits.
pub fn add_part(root: &Path, entries: &[MemoryEntry]) -> MemoryDir {
    let dim = entries[0].embedding.len();
    let mut w = MemoryWriter::open(root, &sample_meta(dim)).unwrap();
    w.add_part(entries).unwrap();
    w.commit().unwrap()
}
