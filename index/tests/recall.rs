//! Filtered recall against exact search, and "never fewer than k", on 5k clustered 384-d vectors.

use std::sync::{Mutex, OnceLock};

// The bench's generator lives in the binary, not the library: include its file.
#[allow(dead_code)] // the bench uses more of it than these tests
#[path = "../src/bin/raap-index/bench/data.rs"]
mod data;

use data::{DataConfig, pick_tasks, synth_with_queries};
use raap_index::{GraphParams, Index, Plan, PlannerConfig, RefineStart, Threads, WalkCodes};

/// One 5k index for both tests (building it dominates their time).
fn shared() -> &'static Mutex<(Index, Vec<Vec<f32>>)> {
    static CELL: OnceLock<Mutex<(Index, Vec<Vec<f32>>)>> = OnceLock::new();
    CELL.get_or_init(|| Mutex::new(setup()))
}

fn setup() -> (Index, Vec<Vec<f32>>) {
    let cfg = DataConfig::default();
    // Tasks of > 200 rows get their own graph (the default 2 000 would leave only the largest at 5k rows).
    let params = GraphParams { task_graph_min_rows: 200, ..Default::default() };
    let index = Index::from_rows("bench", cfg.dim, synth_with_queries(5_000, &cfg).0, params).unwrap();
    assert!(index.task_graph_count() >= 3);
    // Queries: noisy copies of entries spread over the memory.
    let queries = (0..100u32)
        .map(|i| {
            let v = index.vector(i * 47);
            v.iter()
                .enumerate()
                .map(|(j, x)| x + 0.06 * (((i as usize * 31 + j * 17) % 13) as f32 / 6.0 - 1.0))
                .collect()
        })
        .collect();
    (index, queries)
}

#[test]
fn filtered_recall_and_count_at_several_selectivities() {
    let mut guard = shared().lock().unwrap();
    let (index, queries) = &mut *guard;
    let k = 10;
    for sel in [0.002, 0.01, 0.05, 0.2, 1.0] {
        let tasks = pick_tasks(index, sel * 5_000.0);
        let allowed: usize = tasks.iter().map(|&t| index.tasks()[t as usize].rows).sum();
        // Exercise the graph paths even for small sets: a low exact limit, and each plan forced.
        for (planner, force) in [
            (PlannerConfig { exact_max_rows: 100, ..Default::default() }, None),
            (PlannerConfig { exact_max_rows: 100, task_exact_max_rows: 0, ..Default::default() }, None),
            (PlannerConfig::default(), Some(Plan::Graph)),
            (PlannerConfig { task_exact_max_rows: 0, ..Default::default() }, Some(Plan::TaskGraphs)),
            // Without probes.
            (PlannerConfig { exact_max_rows: 100, task_exact_max_rows: 0, probe_ef: 0, ..Default::default() }, None),
            // f32 walks: descents from the top (no entry table), small tasks scanned in f32.
            (
                PlannerConfig {
                    walk_codes: WalkCodes::F32,
                    exact_max_rows: 100,
                    task_exact_max_rows: 0,
                    ..Default::default()
                },
                None,
            ),
            (PlannerConfig { walk_codes: WalkCodes::F32, ..Default::default() }, Some(Plan::Graph)),
            // Serial walks (the caller alone).
            (
                PlannerConfig { threads: Threads::Serial, task_exact_max_rows: 0, ..Default::default() },
                Some(Plan::TaskGraphs),
            ),
            // Refine walks beside the global walk, of two tasks.
            (
                PlannerConfig { refine_start: RefineStart::BesideGlobal, refine_tasks: 2, ..Default::default() },
                Some(Plan::Graph),
            ),
            // Every walk's rows re-scored.
            (PlannerConfig { rescore: 0, task_exact_max_rows: 0, ..Default::default() }, Some(Plan::TaskGraphs)),
            (PlannerConfig { rescore: 0, ..Default::default() }, Some(Plan::Graph)),
            // 8-bit walks (the default ranks by 4-bit codes).
            (
                PlannerConfig { walk_codes: WalkCodes::Int8, task_exact_max_rows: 0, ..Default::default() },
                Some(Plan::TaskGraphs),
            ),
            (PlannerConfig { walk_codes: WalkCodes::Int8, ..Default::default() }, Some(Plan::Graph)),
        ] {
            index.planner = planner;
            let (mut hit, mut want) = (0, 0);
            for q in queries.iter() {
                let q = index.unit_query(q).unwrap();
                let truth = index.search_rows(&q, &tasks, k, Some(Plan::Exact)).0;
                let (got, stats) = index.search_rows(&q, &tasks, k, force);
                assert_eq!(got.len(), k.min(allowed), "sel {sel}: {stats:?}");
                assert!(got.windows(2).all(|w| w[0].sim >= w[1].sim));
                let mut rows: Vec<u32> = got.iter().map(|s| s.row).collect();
                rows.sort_unstable();
                rows.dedup();
                assert_eq!(rows.len(), got.len(), "a row returned twice (refine merges two searches)");
                assert!(got.iter().all(|s| tasks.contains(&index.row_task_of(s.row))), "a row of a filtered-out task");
                want += truth.len();
                hit += got.iter().filter(|s| truth.iter().any(|t| t.row == s.row)).count();
            }
            let recall = hit as f64 / want as f64;
            assert!(recall >= 0.99, "selectivity {sel} ({allowed} rows) {force:?}: recall@10 {recall}");
        }
    }
}

#[test]
fn never_fewer_than_k_even_when_the_graph_comes_up_short() {
    let mut guard = shared().lock().unwrap();
    let (index, queries) = &mut *guard;
    // Narrowest graph searches: the global graph post-filtered to the smallest task (~0.1% of the rows) holds
    // too few of its rows at ef 10 and falls back to the task path, an exact scan for a task without a graph.
    index.planner = PlannerConfig {
        exact_max_rows: 0,
        task_exact_max_rows: 0,
        graph_min_fraction: 0.0,
        ef: 10,
        task_ef: 10,
        ef_max: 10,
        walk_codes: WalkCodes::F32,
        threads: Threads::Serial,
        refine_tasks: 0,
        upper_ef: 16,
        task_upper_ef: 16,
        ..PlannerConfig::default()
    };
    let smallest = (0..index.tasks().len() as u32).min_by_key(|&t| index.tasks()[t as usize].rows).unwrap();
    let largest = (0..index.tasks().len() as u32).max_by_key(|&t| index.tasks()[t as usize].rows).unwrap();
    let rows = index.tasks()[smallest as usize].rows;
    let mut fell_back = 0;
    for k in [1, 5, rows, rows + 5] {
        for q in queries.iter().take(20) {
            let q = index.unit_query(q).unwrap();
            let (got, stats) = index.search_rows(&q, &[smallest], k, None);
            assert_eq!(got.len(), k.min(rows), "k={k}: {stats:?}");
            assert_eq!(stats.plan, Plan::Graph);
            fell_back += usize::from(stats.exact_fallback);
            // Two tasks through their own graphs (the largest has one) at several k.
            let pair = [smallest.min(largest), smallest.max(largest)];
            let (got, stats) = index.search_rows(&q, &pair, k + 10, Some(Plan::TaskGraphs));
            assert_eq!(got.len(), k + 10, "k={k}: {stats:?}");
            assert!(got.windows(2).all(|w| w[0].sim >= w[1].sim));
        }
    }
    assert!(fell_back > 0, "the post-filtered global graph never came up short");
    let all = index.filter_all();
    let (hits, _) = index.search_planned(&queries[0], &all, 25, None).unwrap();
    assert_eq!(hits.len(), 25);
    index.planner = PlannerConfig::default();
    assert!(index.search(&queries[0], &all, 0).unwrap().is_empty());
    let err = index.search(&[1.0, 2.0], &all, 3).unwrap_err().to_string();
    assert!(err.contains("2 values, expected 384"), "{err}");
}
