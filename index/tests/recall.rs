//! Filtered recall against exact search, and "never fewer than k", on 5k clustered 384-d vectors.

use std::sync::{Mutex, OnceLock};

use raap_index::bench::{BenchConfig, pick_tasks, synth};
use raap_index::{GraphParams, Index, Plan, PlannerConfig};

/// One 5k index for both tests (building it dominates their time).
fn shared() -> &'static Mutex<(Index, Vec<Vec<f32>>)> {
    static CELL: OnceLock<Mutex<(Index, Vec<Vec<f32>>)>> = OnceLock::new();
    CELL.get_or_init(|| Mutex::new(setup()))
}

fn setup() -> (Index, Vec<Vec<f32>>) {
    let cfg = BenchConfig { queries: 100, ..Default::default() };
    let index = Index::from_rows("bench", cfg.dim, synth(5_000, &cfg), GraphParams::default()).unwrap();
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
        // Exercise the graph path even for small sets: a low exact limit.
        for (planner, force) in [
            (PlannerConfig { exact_max_rows: 100, graph_min_fraction: 0.0, ..Default::default() }, None),
            (PlannerConfig::default(), Some(Plan::Graph)),
        ] {
            index.planner = planner;
            let (mut hit, mut want) = (0, 0);
            for q in queries.iter() {
                let q = index.unit_query(q).unwrap();
                let truth = index.search_rows(&q, &tasks, k, Some(Plan::Exact)).0;
                let (got, stats) = index.search_rows(&q, &tasks, k, force);
                assert_eq!(got.len(), k.min(allowed), "sel {sel}: {stats:?}");
                assert!(got.windows(2).all(|w| w[0].sim >= w[1].sim));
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
    // Narrowest graph search on the smallest task. (hnsw_rs's filtered walk keeps going until it holds `ef`
    // allowed rows, so the exact fallback is the backstop for unreachable graph parts, not the usual path.)
    index.planner = PlannerConfig { exact_max_rows: 0, graph_min_fraction: 0.0, ef: 10, ef_max: 10 };
    let smallest = (0..index.tasks().len() as u32).min_by_key(|&t| index.tasks()[t as usize].rows).unwrap();
    let rows = index.tasks()[smallest as usize].rows;
    for k in [1, 5, rows, rows + 5] {
        for q in queries.iter().take(20) {
            let q = index.unit_query(q).unwrap();
            let (got, stats) = index.search_rows(&q, &[smallest], k, None);
            assert_eq!(got.len(), k.min(rows), "k={k}: {stats:?}");
            assert_eq!(stats.plan, Plan::Graph);
        }
    }
    let all = index.filter_all();
    let (hits, _) = index.search_planned(&queries[0], &all, 25, None).unwrap();
    assert_eq!(hits.len(), 25);
    index.planner = PlannerConfig::default();
    assert!(index.search(&queries[0], &all, 0).unwrap().is_empty());
    let err = index.search(&[1.0, 2.0], &all, 3).unwrap_err().to_string();
    assert!(err.contains("2 values, expected 384"), "{err}");
}
