//! The bench's Markdown report and its planner variants' labels.

use raap_index::{PlannerConfig, RefineStart, WalkCodes};

use super::{BenchConfig, SizeReport};

/// A planner variant's row label: its settings.
pub(super) fn planner_label(p: &PlannerConfig) -> String {
    let quantised = p.walk_codes != WalkCodes::F32;
    format!(
        "planner exact≤{} task exact≤{} dense≥{} ef={}/{} upper ef {}/{} {}{} {} refine {} ef {}{} probe {}{}",
        p.exact_max_rows,
        p.task_exact_max_rows,
        p.graph_min_fraction,
        p.ef,
        p.task_ef,
        p.upper_ef,
        p.task_upper_ef,
        p.walk_codes,
        match (quantised, p.rescore) {
            (true, 0) => " rescore all".to_string(),
            (true, r) => format!(" rescore {r}"),
            (false, _) => String::new(),
        },
        p.threads,
        p.refine_tasks,
        p.refine_ef,
        if p.refine_start == RefineStart::BesideGlobal { " beside global" } else { "" },
        p.probe_ef,
        if quantised { format!(" table {}/{}", p.table_stride, p.table_max) } else { String::new() },
    )
}

/// The reports as Markdown tables.
pub fn markdown(reports: &[SizeReport], cfg: &BenchConfig) -> String {
    let data = &cfg.data;
    let noise = if data.intrinsic_dim > 0 && data.intrinsic_dim < data.dim {
        format!(
            "noise σ={} per dim in a random {}-d subspace per cluster + σ={} isotropic",
            data.noise, data.intrinsic_dim, data.floor_noise
        )
    } else {
        format!("isotropic noise σ={} per dim", data.noise)
    };
    let mut s = String::new();
    s += &format!(
        "{} clustered {}-d unit vectors ({} clusters, {noise}, {} clusters per task) over {} tasks of Zipf(s={}) \
         sizes; {} queries per selectivity (noisy copies, same noise, of random allowed entries; \"any task\": of random \
         entries), k={}; HNSW M={} ef_construction={}, own \
         graphs for tasks of > {} rows; planner exact_max_rows={} task_exact_max_rows={} graph_min_fraction={} ef={} \
         task_ef={} upper_ef={} task_upper_ef={} refine_tasks={} ef_max={} walk_codes={}.\n\n",
        cfg.sizes.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(" / "),
        data.dim,
        data.clusters,
        data.clusters_per_task,
        data.tasks,
        data.zipf_s,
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
        cfg.planner.walk_codes,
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
