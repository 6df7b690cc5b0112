//! The synthetic retrieval benchmark: clustered unit vectors over tasks of Zipf-distributed sizes, task
//! filters of several selectivities, exact brute force beside the planner and the forced HNSW path.

use std::time::Instant;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Serialize;

use crate::exact::normalize;
use crate::graph::GraphParams;
use crate::planner::{Plan, PlannerConfig};
use crate::{Index, NewRows, Result};

#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    pub sizes: Vec<usize>,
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
    pub queries: usize,
    pub k: usize,
    pub selectivities: Vec<f64>,
    /// `ef` values of the forced-HNSW rows.
    pub efs: Vec<usize>,
    pub graph: GraphParams,
    pub planner: PlannerConfig,
    /// More planner settings measured beside `planner` on the same build (one row each).
    pub planner_variants: Vec<PlannerConfig>,
    pub seed: u64,
    /// Keep each size's built index under `<snapshot>/n<size>` and reuse it when data and graph settings
    /// match (a 1M build takes most of an hour; query-side settings can then be re-measured in minutes).
    pub snapshot: Option<std::path::PathBuf>,
}

impl Default for BenchConfig {
    fn default() -> Self {
        Self {
            sizes: vec![10_000, 100_000],
            dim: 384,
            tasks: 50,
            zipf_s: 1.5,
            clusters: 256,
            clusters_per_task: 4,
            noise: 0.06,
            intrinsic_dim: 16,
            floor_noise: 0.01,
            queries: 200,
            k: 10,
            selectivities: vec![0.001, 0.01, 0.1, 0.3, 1.0],
            efs: vec![64, 128],
            graph: GraphParams::default(),
            planner: PlannerConfig::default(),
            planner_variants: Vec::new(),
            seed: 7,
            snapshot: None,
        }
    }
}

/// One measured line.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub selectivity: f64,
    pub allowed_rows: usize,
    pub method: String,
    pub recall_at_k: f64,
    pub p50_ms: f64,
    pub p99_ms: f64,
    pub qps: f64,
    pub queries: usize,
    /// Queries planned to the global graph, to the task graphs, to an exact scan; and those where a graph
    /// came up short and its fallback answered.
    pub global: usize,
    pub task_graphs: usize,
    pub exact: usize,
    pub fallback: usize,
    pub min_hits: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct SizeReport {
    pub n: usize,
    pub generate_s: f64,
    pub build_s: f64,
    /// Seconds to reopen the saved index (checksums, hnsw_rs load, link copy) when a snapshot was reused.
    pub open_s: Option<f64>,
    pub task_graphs: usize,
    pub rss_growth_mb: f64,
    pub matrix_mb: f64,
    pub rows: Vec<BenchRow>,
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

/// The synthetic rows: row i of task `tasks[i]`, a noisy copy of one of its task's cluster centres.
pub fn synth(n: usize, cfg: &BenchConfig) -> NewRows {
    synth_with_queries(n, cfg).0
}

/// Makes queries like the rows: a unit entry plus its cluster's noise.
pub struct Queries {
    model: Clusters,
    row_cluster: Vec<usize>,
}

impl Queries {
    /// `count` queries, each a noisy copy of a random one of `rows` (uniformly), seeded by `seed`.
    pub fn sample(&self, index: &Index, rows: &[u32], count: usize, cfg: &BenchConfig, seed: u64) -> Vec<Vec<f32>> {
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
struct Clusters {
    centres: Vec<Vec<f32>>,
    /// Per cluster `intrinsic_dim` random unit directions (empty for isotropic noise).
    bases: Vec<Vec<Vec<f32>>>,
}

impl Clusters {
    /// Adds cluster `c`'s noise to `v`: σ·N(0, I), or σ·√(d/r)·Σ z_j b_j + floor·N(0, I) with unit b_j (same
    /// expected norm σ·√d).
    fn add_noise(&self, v: &mut [f32], c: usize, cfg: &BenchConfig, r: &mut StdRng, normal: &Normal<f32>) {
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

/// [`synth`] and the query maker of its clusters.
pub fn synth_with_queries(n: usize, cfg: &BenchConfig) -> (NewRows, Queries) {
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

/// What building one size's index cost (kept beside a snapshot, since a reused one is not rebuilt).
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize)]
struct BuildCost {
    build_s: f64,
    rss_growth_mb: f64,
}

/// Names the synthetic data exactly: a snapshot of other data is not reused (v2: unit noise directions).
fn fingerprint(n: usize, cfg: &BenchConfig) -> String {
    format!(
        "bench-clustered-v2 n={n} dim={} tasks={} zipf={} clusters={}x{} noise={}/{}/{} seed={}",
        cfg.dim,
        cfg.tasks,
        cfg.zipf_s,
        cfg.clusters,
        cfg.clusters_per_task,
        cfg.noise,
        cfg.intrinsic_dim,
        cfg.floor_noise,
        cfg.seed
    )
}

/// Builds the index of `rows`, or reopens the snapshot of the same data and graph settings.
fn build_or_reuse(n: usize, rows: NewRows, cfg: &BenchConfig) -> Result<(Index, BuildCost, Option<f64>)> {
    let id = fingerprint(n, cfg);
    let root = cfg.snapshot.as_ref().map(|d| d.join(format!("n{n}")));
    let cost_file = root.as_ref().map(|r| r.join("build-cost.json"));
    if let (Some(root), Some(cost_file)) = (&root, &cost_file) {
        let cost = std::fs::read(cost_file).ok().and_then(|b| serde_json::from_slice::<BuildCost>(&b).ok());
        let t = Instant::now();
        match (Index::open_detached(root), cost) {
            (Ok(index), Some(cost)) if index.model_id() == id && index.graph_params() == cfg.graph => {
                let open_s = t.elapsed().as_secs_f64();
                tracing::info!(path = %root.display(), open_s, "reusing the snapshot of this size");
                return Ok((index, cost, Some(open_s)));
            }
            (Ok(_), _) => tracing::info!(path = %root.display(), "snapshot of other data or settings: rebuilding"),
            (Err(e), _) => tracing::info!(path = %root.display(), error = %e, "no usable snapshot: building"),
        }
    }
    let rss0 = rss_mb();
    let t = Instant::now();
    let index = Index::from_rows(&id, cfg.dim, rows, cfg.graph)?;
    let cost = BuildCost { build_s: t.elapsed().as_secs_f64(), rss_growth_mb: rss_mb() - rss0 };
    if let (Some(root), Some(cost_file)) = (&root, &cost_file) {
        index.save_detached(root)?;
        let json = serde_json::to_vec(&cost).expect("cost serialises");
        std::fs::write(cost_file, json).map_err(crate::IndexError::io(cost_file))?;
    }
    Ok((index, cost, None))
}

/// A planner variant's row label: its settings.
pub fn planner_label(p: &PlannerConfig) -> String {
    format!(
        "planner exact≤{} task exact≤{}{} dense≥{} ef={}/{} upper ef {}/{}{}{}{}{}{} refine {}{}{}{} ef {} probe {}{}{}",
        p.exact_max_rows,
        p.task_exact_max_rows,
        if p.task_int8_scan { " (int8 scan)" } else { "" },
        p.graph_min_fraction,
        p.ef,
        p.task_ef,
        p.upper_ef,
        p.task_upper_ef,
        match (p.int8_walk, p.walk_bits) {
            (true, 4) => " int8/4-bit",
            (true, _) => " int8",
            (false, _) => "",
        },
        match (p.int8_walk, p.rescore) {
            (true, 0) => String::new(),
            (true, r) => format!(" rescore {r}"),
            (false, _) => String::new(),
        },
        if p.prefetch { " prefetch" } else { "" },
        match (p.entry_table, p.task_entry_table) {
            (true, true) => " table+tasks",
            (true, false) => " table",
            (false, true) => " task table",
            (false, false) => "",
        },
        match (p.parallel_walks, p.inline_walks) {
            (true, true) => " parallel inline",
            (true, false) => " parallel",
            _ => "",
        },
        p.refine_tasks,
        if p.refine_seeded { " seeded" } else { "" },
        if p.refine_ahead { " ahead" } else { "" },
        if p.refine_int8_scan { " int8 scan" } else { "" },
        p.refine_ef,
        p.probe_ef,
        if p.probe_from_table { " from table" } else { "" },
        if p.entry_table || p.task_entry_table {
            format!(" table {}/{}", p.table_stride, p.table_max)
        } else {
            String::new()
        },
    )
}

fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// The `q` quantile (0–1) of ascending `sorted_ms`, nearest rank.
pub fn quantile(sorted_ms: &[f64], q: f64) -> f64 {
    sorted_ms[((sorted_ms.len() - 1) as f64 * q).round() as usize]
}

/// Runs every size; `progress` gets one line per measured row.
pub fn run(cfg: &BenchConfig, mut progress: impl FnMut(&str)) -> Result<Vec<SizeReport>> {
    let mut reports = Vec::new();
    for &n in &cfg.sizes {
        let t0 = Instant::now();
        let (rows, query_maker) = synth_with_queries(n, cfg);
        let generate_s = t0.elapsed().as_secs_f64();
        let (mut index, BuildCost { build_s, rss_growth_mb }, open_s) = build_or_reuse(n, rows, cfg)?;
        let task_graphs = index.task_graph_count();
        progress(&format!(
            "n={n}: generated in {generate_s:.1} s, built in {build_s:.1} s ({task_graphs} task graphs), RSS +{rss_growth_mb:.0} MB"
        ));
        index.planner = cfg.planner;
        let every_row: Vec<u32> = (0..n as u32).collect();
        let any_queries = query_maker.sample(&index, &every_row, cfg.queries, cfg, cfg.seed + 1);
        let mut out = Vec::new();
        for (si, &sel) in cfg.selectivities.iter().enumerate() {
            let tasks = pick_tasks(&index, sel * n as f64);
            let allowed: usize = tasks.iter().map(|&t| index.tasks()[t as usize].rows).sum();
            // A query retrieves from its own task (and related ones): copies of allowed entries. The last
            // row measures queries of any task, most of them far from every allowed row.
            let allowed_list: Vec<u32> = tasks.iter().flat_map(|&t| index.task_rows_of(t).iter().copied()).collect();
            let own_queries = query_maker.sample(&index, &allowed_list, cfg.queries, cfg, cfg.seed + 2 + si as u64);
            let truth_of = |qs: &[Vec<f32>]| -> Vec<Vec<u32>> {
                qs.iter()
                    .map(|q| index.search_rows(q, &tasks, cfg.k, Some(Plan::Exact)).0.iter().map(|s| s.row).collect())
                    .collect()
            };
            let (own_truth, any_truth) = (truth_of(&own_queries), truth_of(&any_queries));
            let mut methods: Vec<(String, PlannerConfig, Option<Plan>, bool)> =
                vec![("exact (brute force)".into(), cfg.planner, Some(Plan::Exact), false)];
            for &ef in &cfg.efs {
                let planner = PlannerConfig { ef, task_ef: ef, ..cfg.planner };
                methods.push((format!("global graph ef={ef}"), planner, Some(Plan::Graph), false));
                methods.push((format!("task graphs ef={ef}"), planner, Some(Plan::TaskGraphs), false));
            }
            methods.push(("planner".into(), cfg.planner, None, false));
            for v in &cfg.planner_variants {
                methods.push((planner_label(v), *v, None, false));
            }
            if sel < 1.0 {
                methods.push(("planner, queries of any task".into(), cfg.planner, None, true));
            }
            for (method, planner, force, any) in methods {
                let (queries, truth) = if any { (&any_queries, &any_truth) } else { (&own_queries, &own_truth) };
                index.planner = planner;
                let (mut lat, mut hit, mut global, mut task_graphs, mut exact, mut fallback, mut min_hits) =
                    (Vec::new(), 0usize, 0, 0, 0, 0, usize::MAX);
                // The global graph over a sparse set widens its beam to ef_max and falls back: measure it on
                // fewer queries.
                let nq =
                    if force == Some(Plan::Graph) && allowed * 20 < n { queries.len().min(20) } else { queries.len() };
                let start = Instant::now();
                for (q, want) in queries.iter().zip(truth.iter()).take(nq) {
                    let t = Instant::now();
                    let (got, stats) = index.search_rows(q, &tasks, cfg.k, force);
                    lat.push(t.elapsed().as_secs_f64() * 1e3);
                    hit += got.iter().filter(|s| want.contains(&s.row)).count();
                    min_hits = min_hits.min(got.len());
                    match stats.plan {
                        Plan::Exact => exact += 1,
                        Plan::Graph => global += 1,
                        Plan::TaskGraphs => task_graphs += 1,
                    }
                    fallback += usize::from(stats.exact_fallback);
                }
                let total = start.elapsed().as_secs_f64();
                lat.sort_by(f64::total_cmp);
                let wanted: usize = truth.iter().take(nq).map(Vec::len).sum();
                let row = BenchRow {
                    selectivity: allowed as f64 / n as f64,
                    allowed_rows: allowed,
                    method,
                    recall_at_k: if wanted == 0 { 1.0 } else { hit as f64 / wanted as f64 },
                    p50_ms: quantile(&lat, 0.5),
                    p99_ms: quantile(&lat, 0.99),
                    qps: nq as f64 / total,
                    queries: nq,
                    global,
                    task_graphs,
                    exact,
                    fallback,
                    min_hits,
                };
                progress(&format!(
                    "n={n} sel={:.4} allowed={allowed} {}: recall {:.4} p50 {:.3} ms p99 {:.3} ms",
                    row.selectivity, row.method, row.recall_at_k, row.p50_ms, row.p99_ms
                ));
                out.push(row);
            }
        }
        index.planner = cfg.planner;
        reports.push(SizeReport {
            n,
            generate_s,
            build_s,
            open_s,
            task_graphs,
            rss_growth_mb,
            matrix_mb: (n * cfg.dim * 4) as f64 / 1e6,
            rows: out,
        });
    }
    Ok(reports)
}

/// The reports as Markdown tables.
pub fn markdown(reports: &[SizeReport], cfg: &BenchConfig) -> String {
    let noise = if cfg.intrinsic_dim > 0 && cfg.intrinsic_dim < cfg.dim {
        format!(
            "noise σ={} per dim in a random {}-d subspace per cluster + σ={} isotropic",
            cfg.noise, cfg.intrinsic_dim, cfg.floor_noise
        )
    } else {
        format!("isotropic noise σ={} per dim", cfg.noise)
    };
    let mut s = String::new();
    s += &format!(
        "{} clustered {}-d unit vectors ({} clusters, {noise}, {} clusters per task) over {} tasks of Zipf(s={}) \
         sizes; {} queries per selectivity (noisy copies, same noise, of random allowed entries; \"any task\": of random \
         entries), k={}; HNSW M={} ef_construction={}, own \
         graphs for tasks of > {} rows; planner exact_max_rows={} task_exact_max_rows={} graph_min_fraction={} ef={} \
         task_ef={} upper_ef={} task_upper_ef={} refine_tasks={} ef_max={} walk_bits={}.\n\n",
        cfg.sizes.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" / "),
        cfg.dim,
        cfg.clusters,
        cfg.clusters_per_task,
        cfg.tasks,
        cfg.zipf_s,
        cfg.queries,
        cfg.k,
        cfg.graph.m,
        cfg.graph.ef_construction,
        cfg.graph.task_graph_min_rows,
        cfg.planner.exact_max_rows,
        cfg.planner.task_exact_max_rows,
        cfg.planner.graph_min_fraction,
        cfg.planner.ef,
        cfg.planner.task_ef,
        cfg.planner.upper_ef,
        cfg.planner.task_upper_ef,
        cfg.planner.refine_tasks,
        cfg.planner.ef_max,
        cfg.planner.walk_bits,
    );
    for r in reports {
        s += &format!(
            "### n = {}\n\nbuild (normalise + parallel HNSW insert: global graph + {} task graphs) {:.1} s; RSS growth \
             {:.0} MB (f32 matrix {:.0} MB, the rest is the graphs and their own copies of the vectors)\n\n",
            r.n, r.task_graphs, r.build_s, r.rss_growth_mb, r.matrix_mb
        );
        if let Some(open_s) = r.open_s {
            s += &format!("(this run reopened the saved build: `Index::open_detached` in {open_s:.1} s)\n\n");
        }
        s += "| selectivity | allowed rows | method | queries | recall@k | p50 ms | p99 ms | QPS | global / task graphs / exact / fallback | min hits |\n";
        s += "|---|---|---|---|---|---|---|---|---|---|\n";
        for row in &r.rows {
            s += &format!(
                "| {:.2}% | {} | {} | {} | {:.4} | {:.3} | {:.3} | {:.0} | {} / {} / {} / {} | {} |\n",
                row.selectivity * 100.0,
                row.allowed_rows,
                row.method,
                row.queries,
                row.recall_at_k,
                row.p50_ms,
                row.p99_ms,
                row.qps,
                row.global,
                row.task_graphs,
                row.exact,
                row.fallback,
                row.min_hits
            );
        }
        s += "\n";
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn low_rank_rows_lie_at_the_documented_cosine_to_their_centre() {
        use crate::exact::dot;
        // Noise norm σ·√d ≈ 1.18 (+ floor) gives cos ≈ 1/√(1 + σ²d + floor²d) ≈ 0.64; the old generator's
        // √d-too-large noise gave ≈ 0.04.
        let cfg = BenchConfig::default();
        let (rows, queries) = synth_with_queries(2_000, &cfg);
        let d = cfg.dim as f32;
        let expected = 1.0 / (1.0 + cfg.noise * cfg.noise * d + cfg.floor_noise * cfg.floor_noise * d).sqrt();
        let mean = rows
            .vectors
            .chunks(cfg.dim)
            .zip(&queries.row_cluster)
            .map(|(v, &c)| dot(v, &queries.model.centres[c]) / dot(v, v).sqrt())
            .sum::<f32>()
            / 2_000.0;
        assert!((mean - expected).abs() < 0.05, "mean cosine to centre {mean}, expected ≈ {expected}");
    }

    #[test]
    fn zipf_sizes_sum_and_decrease() {
        let s = zipf_sizes(10_000, 50, 1.5);
        assert_eq!(s.iter().sum::<usize>(), 10_000);
        assert!(s.windows(2).all(|w| w[0] >= w[1]));
        assert!(s[49] >= 1 && s[0] > 10 * s[49]);
    }

    #[test]
    fn a_snapshot_is_reused_for_the_same_data_only() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = BenchConfig {
            sizes: vec![600],
            dim: 32,
            tasks: 5,
            clusters: 8,
            queries: 5,
            selectivities: vec![1.0],
            efs: vec![],
            snapshot: Some(dir.path().to_path_buf()),
            ..Default::default()
        };
        let first = run(&cfg, |_| {}).unwrap();
        let second = run(&cfg, |_| {}).unwrap();
        assert_eq!(first[0].build_s, second[0].build_s, "the second run reopens the first build");
        let recall = |r: &[SizeReport]| r[0].rows.iter().map(|x| x.recall_at_k).collect::<Vec<_>>();
        assert_eq!(recall(&first), recall(&second));
        let other = run(&BenchConfig { seed: 8, ..cfg.clone() }, |_| {}).unwrap();
        assert_ne!(first[0].build_s, other[0].build_s, "other data is built afresh");
    }
}
