//! Which queries make the latency tail, and does it repeat? Reopens a saved `raap-index bench --snapshot`
//! build, runs the bench's kind of queries (noisy copies of allowed rows) several rounds under the default
//! planner and the serial one, and prints pooled quantiles beside the p99 of each query's fastest round:
//! a tail that vanishes in the latter is the machine's noise, one that stays is work.
//!
//! `cargo run --release -p raap-index --example tail_profile -- SNAPSHOT/n1000000 1000000 0.3 5`

use std::time::Instant;

use raap_index::{Index, PlannerConfig, Threads};

// The bench's generator lives in the binary, not the library: include its file.
#[allow(dead_code)] // the bench uses more of it than this example
#[path = "../src/bin/raap-index/bench/data.rs"]
mod data;

use data::{DataConfig, pick_tasks, synth_with_queries};
use raap_geometry::quantile;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [dir, n, sel, rounds] = args.as_slice() else {
        eprintln!("usage: tail_profile SNAPSHOT_DIR ROWS SELECTIVITY ROUNDS   (e.g. snap/n1000000 1000000 0.3 5)");
        std::process::exit(2);
    };
    let n: usize = n.parse().expect("ROWS: a whole number");
    let sel: f64 = sel.parse().expect("SELECTIVITY: a fraction, e.g. 0.3");
    let rounds: usize = rounds.parse().expect("ROUNDS: a whole number");
    let cfg = DataConfig::default();
    // The queries need the generator's clusters; the rows themselves come from the snapshot.
    let (_, maker) = synth_with_queries(n, &cfg);
    let t = Instant::now();
    let mut index = Index::open_detached(std::path::Path::new(dir)).expect("a snapshot written by raap-index bench");
    eprintln!("opened in {:.1} s", t.elapsed().as_secs_f64());
    let tasks = pick_tasks(&index, sel * n as f64);
    let allowed: Vec<u32> = tasks.iter().flat_map(|&t| index.task_rows_of(t).iter().copied()).collect();
    let queries = maker.sample(&index, &allowed, 400, &cfg, 99);
    let variants = [
        ("default", PlannerConfig::default()),
        ("serial walks", PlannerConfig { threads: Threads::Serial, ..PlannerConfig::default() }),
    ];
    for (name, planner) in variants {
        index.planner = planner;
        let mut ms = vec![vec![0f64; queries.len()]; rounds];
        let mut scored = vec![0u64; queries.len()];
        for round in ms.iter_mut() {
            for (i, q) in queries.iter().enumerate() {
                let t = Instant::now();
                let (_, stats) = index.search_rows(q, &tasks, 10, None);
                round[i] = t.elapsed().as_secs_f64() * 1e3;
                scored[i] = stats.rows_scored;
            }
        }
        let pooled = sorted(ms.iter().flatten().copied().collect());
        let fastest = sorted((0..queries.len()).map(|i| ms.iter().map(|r| r[i]).fold(f64::MAX, f64::min)).collect());
        let per_round: Vec<String> = ms.iter().map(|r| format!("{:.3}", quantile(&sorted(r.clone()), 0.99))).collect();
        let rows = sorted(scored.iter().map(|&s| s as f64).collect());
        println!(
            "{name}: pooled p50 {:.3} p99 {:.3} max {:.3} ms; p99 per round {}; p99 of each query's fastest {:.3} ms; \
             rows scored p50 {:.0} p99 {:.0}",
            quantile(&pooled, 0.5),
            quantile(&pooled, 0.99),
            pooled[pooled.len() - 1],
            per_round.join(" "),
            quantile(&fastest, 0.99),
            quantile(&rows, 0.5),
            quantile(&rows, 0.99),
        );
    }
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(f64::total_cmp);
    v
}
