//! The benchmark's synthetic data: clustered unit vectors over tasks of Zipf-distributed sizes, queries made
//! like the rows, and task filters of a given selectivity.
//!
//! Used by `raap-index bench` and, through `#[path]`, by `tests/recall.rs` and `examples/tail_profile.rs`
//! (the library holds no generator), so it reaches the index through the public API only.

use raap_index::exact::normalize;
use raap_index::{Index, NewRows};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Serialize;

/// What the synthetic rows look like.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DataConfig {
    pub dim: usize,
    pub tasks: usize,
    /// Zipf exponent of the task sizes (task of rank r gets a share ∝ r^-s).
    pub zipf_s: f64,
    pub clusters: usize,
    /// Clusters each task draws its entries from.
    pub clusters_per_task: usize,
    /// Per-dimension noise around a cluster centre (cosine to the centre ≈ 1/√(1+σ²d)).
    pub noise: f32,
    /// Dimension of the subspace (random per cluster) the noise lies in; `dim` (or 0) = isotropic noise
    /// in every dimension. The total noise is the same either way.
    pub intrinsic_dim: usize,
    /// Isotropic per-dimension noise added on top of low-rank noise (`intrinsic_dim` < `dim`).
    pub floor_noise: f32,
    pub seed: u64,
}

impl Default for DataConfig {
    fn default() -> Self {
        Self {
            dim: 384,
            tasks: 50,
            zipf_s: 1.5,
            clusters: 256,
            clusters_per_task: 4,
            noise: 0.06,
            intrinsic_dim: 16,
            floor_noise: 0.01,
            seed: 7,
        }
    }
}

impl DataConfig {
    /// Names the synthetic data exactly: a snapshot of other data is not reused (v2: unit noise directions).
    pub fn fingerprint(&self, n: usize) -> String {
        format!(
            "bench-clustered-v2 n={n} dim={} tasks={} zipf={} clusters={}x{} noise={}/{}/{} seed={}",
            self.dim,
            self.tasks,
            self.zipf_s,
            self.clusters,
            self.clusters_per_task,
            self.noise,
            self.intrinsic_dim,
            self.floor_noise,
            self.seed
        )
    }
}

/// Task sizes ∝ rank^-s summing to n, each ≥ 1.
pub fn zipf_sizes(n: usize, tasks: usize, s: f64) -> Vec<usize> {
    let w: Vec<f64> = (1..=tasks).map(|r| (r as f64).powf(-s)).collect();
    let total: f64 = w.iter().sum();
    let mut sizes: Vec<usize> = w.iter().map(|x| ((x / total * n as f64).floor() as usize).max(1)).collect();
    let sum: usize = sizes.iter().sum();
    sizes[0] = (sizes[0] + n).saturating_sub(sum).max(1);
    sizes
}

/// Makes queries like the rows: a unit entry plus its cluster's noise.
pub struct Queries {
    pub(crate) model: Clusters,
    pub(crate) row_cluster: Vec<usize>,
}

impl Queries {
    /// `count` queries, each a noisy copy of a random one of `rows` (uniformly), seeded by `seed`.
    pub fn sample(&self, index: &Index, rows: &[u32], count: usize, cfg: &DataConfig, seed: u64) -> Vec<Vec<f32>> {
        let mut rng = StdRng::seed_from_u64(seed);
        let normal = Normal::new(0.0f32, 1.0).expect("unit normal");
        (0..count)
            .map(|_| {
                let row = rows[rng.random_range(0..rows.len())];
                let mut q = index.vector(row).to_vec();
                self.model.add_noise(&mut q, self.row_cluster[row as usize], cfg, &mut rng, &normal);
                normalize(&mut q, "query").expect("non-zero");
                q
            })
            .collect()
    }
}

/// The cluster model: centres and, for low-rank noise, each cluster's noise directions.
pub(crate) struct Clusters {
    pub(crate) centres: Vec<Vec<f32>>,
    /// Per cluster `intrinsic_dim` random unit directions (empty for isotropic noise).
    bases: Vec<Vec<Vec<f32>>>,
}

impl Clusters {
    /// Adds cluster `c`'s noise to `v`: σ·N(0, I), or σ·√(d/r)·Σ z_j b_j + floor·N(0, I) with unit b_j (same
    /// expected norm σ·√d).
    fn add_noise(&self, v: &mut [f32], c: usize, cfg: &DataConfig, r: &mut StdRng, normal: &Normal<f32>) {
        if self.bases[c].is_empty() {
            for x in v.iter_mut() {
                *x += cfg.noise * normal.sample(r);
            }
            return;
        }
        let scale = cfg.noise * (cfg.dim as f32 / cfg.intrinsic_dim as f32).sqrt();
        for b in &self.bases[c] {
            let z = scale * normal.sample(r);
            for (x, y) in v.iter_mut().zip(b) {
                *x += z * y;
            }
        }
        for x in v.iter_mut() {
            *x += cfg.floor_noise * normal.sample(r);
        }
    }
}

/// The synthetic rows (row i of task `tasks[i]`, a noisy copy of one of its task's cluster centres) and the
/// query maker of their clusters.
pub fn synth_with_queries(n: usize, cfg: &DataConfig) -> (NewRows, Queries) {
    let mut rng = StdRng::seed_from_u64(cfg.seed ^ n as u64);
    let normal = Normal::new(0.0f32, 1.0).expect("unit normal");
    let centres: Vec<Vec<f32>> = (0..cfg.clusters)
        .map(|_| {
            let mut c: Vec<f32> = (0..cfg.dim).map(|_| normal.sample(&mut rng)).collect();
            normalize(&mut c, "centre").expect("non-zero");
            c
        })
        .collect();
    let task_clusters: Vec<Vec<usize>> = (0..cfg.tasks)
        .map(|_| (0..cfg.clusters_per_task).map(|_| rng.random_range(0..cfg.clusters)).collect())
        .collect();
    let mut row_task: Vec<usize> =
        zipf_sizes(n, cfg.tasks, cfg.zipf_s).iter().enumerate().flat_map(|(t, &s)| std::iter::repeat_n(t, s)).collect();
    row_task.shuffle(&mut rng);
    let low_rank = cfg.intrinsic_dim > 0 && cfg.intrinsic_dim < cfg.dim;
    let bases = (0..cfg.clusters)
        .map(|_| {
            let r = if low_rank { cfg.intrinsic_dim } else { 0 };
            // Unit directions: N(0, I) ones (norm ≈ √d) made the noise √d times σ·√d, so every cluster was
            // a whole 15-sphere around the origin (cosine to its centre ≈ 0.04, not the documented value).
            (0..r)
                .map(|_| {
                    let mut b: Vec<f32> = (0..cfg.dim).map(|_| normal.sample(&mut rng)).collect();
                    normalize(&mut b, "noise direction").expect("non-zero");
                    b
                })
                .collect()
        })
        .collect();
    let model = Clusters { centres, bases };
    let mut row_cluster = vec![0usize; n];
    let mut vectors = vec![0.0f32; n * cfg.dim];
    vectors.par_chunks_mut(cfg.dim).zip(row_cluster.par_iter_mut()).enumerate().for_each(|(i, (v, cluster))| {
        let mut r = StdRng::seed_from_u64(cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i as u64);
        let cl = &task_clusters[row_task[i]];
        *cluster = cl[r.random_range(0..cl.len())];
        v.copy_from_slice(&model.centres[*cluster]);
        model.add_noise(v, *cluster, cfg, &mut r, &normal);
    });
    let rows = NewRows {
        ids: (0..n).map(|i| format!("{i:032x}")).collect(),
        tasks: row_task.iter().map(|t| format!("task {t:02}")).collect(),
        vectors,
    };
    (rows, Queries { model, row_cluster })
}

/// Tasks whose sizes add up closest to `target` rows (largest first while they fit; else the smallest).
pub fn pick_tasks(index: &Index, target: f64) -> Vec<u32> {
    let mut order: Vec<(usize, u32)> = index.tasks().iter().enumerate().map(|(t, i)| (i.rows, t as u32)).collect();
    order.sort_by(|a, b| b.cmp(a));
    let mut picked = Vec::new();
    let mut sum = 0usize;
    for (rows, t) in &order {
        if (sum + rows) as f64 <= target * 1.1 {
            sum += rows;
            picked.push(*t);
        }
    }
    if picked.is_empty() {
        picked.push(order.last().expect("tasks").1);
    }
    picked.sort_unstable();
    picked
}
