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
    pub queries: usize,
    pub k: usize,
    pub selectivities: Vec<f64>,
    /// `ef` values of the forced-HNSW rows.
    pub efs: Vec<usize>,
    pub graph: GraphParams,
    pub planner: PlannerConfig,
    pub seed: u64,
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
            queries: 200,
            k: 10,
            selectivities: vec![0.001, 0.01, 0.1, 0.3, 1.0],
            efs: vec![64, 128],
            graph: GraphParams::default(),
            planner: PlannerConfig::default(),
            seed: 7,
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
    /// Queries answered by the graph, by an exact scan, and by the exact fallback.
    pub graph: usize,
    pub exact: usize,
    pub fallback: usize,
    pub min_hits: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct SizeReport {
    pub n: usize,
    pub generate_s: f64,
    pub build_s: f64,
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
    let mut vectors = vec![0.0f32; n * cfg.dim];
    vectors.par_chunks_mut(cfg.dim).enumerate().for_each(|(i, v)| {
        let mut r = StdRng::seed_from_u64(cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i as u64);
        let cl = &task_clusters[row_task[i]];
        let c = &centres[cl[r.random_range(0..cl.len())]];
        for (x, m) in v.iter_mut().zip(c) {
            *x = m + cfg.noise * normal.sample(&mut r);
        }
    });
    NewRows {
        ids: (0..n).map(|i| format!("{i:032x}")).collect(),
        tasks: row_task.iter().map(|t| format!("task {t:02}")).collect(),
        vectors,
    }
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

fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

fn quantile(sorted_ms: &[f64], q: f64) -> f64 {
    sorted_ms[((sorted_ms.len() - 1) as f64 * q).round() as usize]
}

/// Runs every size; `progress` gets one line per measured row.
pub fn run(cfg: &BenchConfig, mut progress: impl FnMut(&str)) -> Result<Vec<SizeReport>> {
    let mut reports = Vec::new();
    for &n in &cfg.sizes {
        let t0 = Instant::now();
        let rows = synth(n, cfg);
        let generate_s = t0.elapsed().as_secs_f64();
        let rss0 = rss_mb();
        let t1 = Instant::now();
        let mut index = Index::from_rows("bench-clustered", cfg.dim, rows, cfg.graph)?;
        let build_s = t1.elapsed().as_secs_f64();
        let rss_growth_mb = rss_mb() - rss0;
        progress(&format!(
            "n={n}: generated in {generate_s:.1} s, built in {build_s:.1} s, RSS +{rss_growth_mb:.0} MB"
        ));
        index.planner = cfg.planner;
        let mut rng = StdRng::seed_from_u64(cfg.seed + 1);
        let normal = Normal::new(0.0f32, 1.0).expect("unit normal");
        let queries: Vec<Vec<f32>> = (0..cfg.queries)
            .map(|_| {
                let base = index.vector(rng.random_range(0..n) as u32);
                let mut q: Vec<f32> = base.iter().map(|x| x + cfg.noise * normal.sample(&mut rng)).collect();
                normalize(&mut q, "query").expect("non-zero");
                q
            })
            .collect();
        let mut out = Vec::new();
        for &sel in &cfg.selectivities {
            let tasks = pick_tasks(&index, sel * n as f64);
            let allowed: usize = tasks.iter().map(|&t| index.tasks()[t as usize].rows).sum();
            let truth: Vec<Vec<u32>> = queries
                .iter()
                .map(|q| index.search_rows(q, &tasks, cfg.k, Some(Plan::Exact)).0.iter().map(|s| s.row).collect())
                .collect();
            let mut methods: Vec<(String, PlannerConfig, Option<Plan>)> =
                vec![("exact (brute force)".into(), cfg.planner, Some(Plan::Exact))];
            for &ef in &cfg.efs {
                methods.push((format!("hnsw ef={ef}"), PlannerConfig { ef, ..cfg.planner }, Some(Plan::Graph)));
            }
            methods.push(("planner".into(), cfg.planner, None));
            for (method, planner, force) in methods {
                index.planner = planner;
                let (mut lat, mut hit, mut graph, mut exact, mut fallback, mut min_hits) =
                    (Vec::new(), 0usize, 0, 0, 0, usize::MAX);
                // A filtered graph walk over a sparse set visits most of the graph (~40 ms a query at 10k):
                // measure it on fewer queries.
                let nq =
                    if force == Some(Plan::Graph) && allowed * 20 < n { queries.len().min(20) } else { queries.len() };
                let start = Instant::now();
                for (q, want) in queries.iter().zip(&truth).take(nq) {
                    let t = Instant::now();
                    let (got, stats) = index.search_rows(q, &tasks, cfg.k, force);
                    lat.push(t.elapsed().as_secs_f64() * 1e3);
                    hit += got.iter().filter(|s| want.contains(&s.row)).count();
                    min_hits = min_hits.min(got.len());
                    match (stats.plan, stats.exact_fallback) {
                        (Plan::Exact, _) => exact += 1,
                        (Plan::Graph, true) => fallback += 1,
                        (Plan::Graph, false) => graph += 1,
                    }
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
                    graph,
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
            rss_growth_mb,
            matrix_mb: (n * cfg.dim * 4) as f64 / 1e6,
            rows: out,
        });
    }
    Ok(reports)
}

/// The reports as Markdown tables.
pub fn markdown(reports: &[SizeReport], cfg: &BenchConfig) -> String {
    let mut s = String::new();
    s += &format!(
        "{} clustered {}-d unit vectors ({} clusters, σ={} per dim, {} clusters per task) over {} tasks of Zipf(s={}) \
         sizes; {} queries (noisy copies of random entries), k={}; HNSW M={} ef_construction={}; planner \
         exact_max_rows={} graph_min_fraction={} ef={} ef_max={}.\n\n",
        cfg.sizes.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" / "),
        cfg.dim,
        cfg.clusters,
        cfg.noise,
        cfg.clusters_per_task,
        cfg.tasks,
        cfg.zipf_s,
        cfg.queries,
        cfg.k,
        cfg.graph.m,
        cfg.graph.ef_construction,
        cfg.planner.exact_max_rows,
        cfg.planner.graph_min_fraction,
        cfg.planner.ef,
        cfg.planner.ef_max,
    );
    for r in reports {
        s += &format!(
            "### n = {}\n\nbuild (normalise + parallel HNSW insert) {:.1} s; RSS growth {:.0} MB (f32 matrix {:.0} MB, the rest is \
             the graph and its own copy of the vectors)\n\n",
            r.n, r.build_s, r.rss_growth_mb, r.matrix_mb
        );
        s += "| selectivity | allowed rows | method | queries | recall@k | p50 ms | p99 ms | QPS | graph / exact / fallback | min hits |\n";
        s += "|---|---|---|---|---|---|---|---|---|---|\n";
        for row in &r.rows {
            s += &format!(
                "| {:.2}% | {} | {} | {:.4} | {:.3} | {:.3} | {:.0} | {} / {} / {} | {} |\n",
                row.selectivity * 100.0,
                row.allowed_rows,
                row.method,
                row.recall_at_k,
                row.p50_ms,
                row.p99_ms,
                row.qps,
                row.graph,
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
    fn zipf_sizes_sum_and_decrease() {
        let s = zipf_sizes(10_000, 50, 1.5);
        assert_eq!(s.iter().sum::<usize>(), 10_000);
        assert!(s.windows(2).all(|w| w[0] >= w[1]));
        assert!(s[49] >= 1 && s[0] > 10 * s[49]);
    }
}
