//! `raap-index bench`: the synthetic retrieval benchmark. Task filters of several selectivities over the
//! generated data ([`data`]), exact brute force beside the planner, its variants and the forced graph
//! paths, on one build per size (optionally saved and reopened: `--snapshot`).

mod args;
pub mod data;
mod report;
#[cfg(test)]
mod tests;

use std::time::Instant;

use anyhow::{Context, Result};
use raap_cli::{OutputArgs, emit};
use raap_index::{GraphParams, Index, NewRows, Plan, PlannerConfig};
use serde::Serialize;

pub use args::BenchArgs;
use data::{DataConfig, pick_tasks, synth_with_queries};
use raap_geometry::quantile;
use report::markdown;

/// `raap-index bench`: runs the configured sizes and prints (and optionally writes) the report.
pub fn command(args: BenchArgs, out: OutputArgs) -> Result<()> {
    let BenchArgs {
        sizes,
        queries,
        efs,
        planner,
        selectivities,
        m,
        ef_construction,
        task_graph_min_rows,
        noise,
        intrinsic_dim,
        snapshot,
        report,
    } = args;
    let graph = GraphParams { m, ef_construction, task_graph_min_rows };
    let mut cfg = BenchConfig { sizes, queries, efs, graph, snapshot, ..Default::default() };
    if let Some(x) = selectivities {
        cfg.selectivities = x;
    }
    if let Some(x) = noise {
        cfg.data.noise = x;
    }
    if let Some(x) = intrinsic_dim {
        cfg.data.intrinsic_dim = x;
    }
    let mut planners = planner.grid();
    cfg.planner = planners.remove(0);
    cfg.planner_variants = planners;
    if cfg!(debug_assertions) {
        tracing::warn!("debug build: benchmark numbers are meaningless; use cargo run --release");
    }
    let reports = run(&cfg, |line| tracing::info!("{line}"))?;
    let md = markdown(&reports, &cfg);
    if let Some(path) = report {
        std::fs::write(&path, &md).with_context(|| format!("writing {}", path.display()))?;
    }
    emit(out, &reports, |_| md.clone())
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    pub sizes: Vec<usize>,
    pub data: DataConfig,
    pub queries: usize,
    pub k: usize,
    pub selectivities: Vec<f64>,
    /// `ef` values of the forced-HNSW rows.
    pub efs: Vec<usize>,
    pub graph: GraphParams,
    pub planner: PlannerConfig,
    /// More planner settings measured beside `planner` on the same build (one row each).
    pub planner_variants: Vec<PlannerConfig>,
    /// Keep each size's built index under `<snapshot>/n<size>` and reuse it when data and graph settings
    /// match (a 1M build takes most of an hour; query-side settings can then be re-measured in minutes).
    pub snapshot: Option<std::path::PathBuf>,
}

impl Default for BenchConfig {
    fn default() -> Self {
        Self {
            sizes: vec![10_000, 100_000],
            data: DataConfig::default(),
            queries: 200,
            k: 10,
            selectivities: vec![0.001, 0.01, 0.1, 0.3, 1.0],
            efs: vec![64, 128],
            graph: GraphParams::default(),
            planner: PlannerConfig::default(),
            planner_variants: Vec::new(),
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

/// What building one size's index cost (kept beside a snapshot, since a reused one is not rebuilt).
#[derive(Debug, Clone, Copy, Serialize, serde::Deserialize)]
struct BuildCost {
    build_s: f64,
    rss_growth_mb: f64,
}

/// Builds the index of `rows`, or reopens the snapshot of the same data and graph settings.
fn build_or_reuse(n: usize, rows: NewRows, cfg: &BenchConfig) -> Result<(Index, BuildCost, Option<f64>)> {
    let id = cfg.data.fingerprint(n);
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
    let index = Index::from_rows(&id, cfg.data.dim, rows, cfg.graph)?;
    let cost = BuildCost { build_s: t.elapsed().as_secs_f64(), rss_growth_mb: rss_mb() - rss0 };
    if let (Some(root), Some(cost_file)) = (&root, &cost_file) {
        index.save_detached(root)?;
        let json = serde_json::to_vec(&cost).expect("cost serialises");
        std::fs::write(cost_file, json).with_context(|| format!("writing {}", cost_file.display()))?;
    }
    Ok((index, cost, None))
}

fn rss_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// Runs every size; `progress` gets one line per measured row.
pub fn run(cfg: &BenchConfig, mut progress: impl FnMut(&str)) -> Result<Vec<SizeReport>> {
    let mut reports = Vec::new();
    for &n in &cfg.sizes {
        let t0 = Instant::now();
        let (rows, query_maker) = synth_with_queries(n, &cfg.data);
        let generate_s = t0.elapsed().as_secs_f64();
        let (mut index, BuildCost { build_s, rss_growth_mb }, open_s) = build_or_reuse(n, rows, cfg)?;
        let task_graphs = index.task_graph_count();
        progress(&format!(
            "n={n}: generated in {generate_s:.1} s, built in {build_s:.1} s ({task_graphs} task graphs), RSS +{rss_growth_mb:.0} MB"
        ));
        index.planner = cfg.planner;
        let every_row: Vec<u32> = (0..n as u32).collect();
        let any_queries = query_maker.sample(&index, &every_row, cfg.queries, &cfg.data, cfg.data.seed + 1);
        let mut out = Vec::new();
        for (si, &sel) in cfg.selectivities.iter().enumerate() {
            let tasks = pick_tasks(&index, sel * n as f64);
            let allowed: usize = tasks.iter().map(|&t| index.tasks()[t as usize].rows).sum();
            // A query retrieves from its own task (and related ones): copies of allowed entries. The last
            // row measures queries of any task, most of them far from every allowed row.
            let allowed_list: Vec<u32> = tasks.iter().flat_map(|&t| index.task_rows_of(t).iter().copied()).collect();
            let own_queries =
                query_maker.sample(&index, &allowed_list, cfg.queries, &cfg.data, cfg.data.seed + 2 + si as u64);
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
                methods.push((report::planner_label(v), *v, None, false));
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
            matrix_mb: (n * cfg.data.dim * 4) as f64 / 1e6,
            rows: out,
        });
    }
    Ok(reports)
}
