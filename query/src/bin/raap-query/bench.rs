//! `raap-query bench`: the cold start and warm per-stage p50/p99 of repeated queries in one process.

use raap_geometry::quantile;
use std::collections::BTreeMap;
use std::time::Instant;

use anyhow::Result;
use raap_query::{Engine, EngineOptions, QueryFiles};
use serde::Serialize;

#[derive(Serialize)]
pub struct Report {
    pub runs: usize,
    pub k: usize,
    pub cold_start_ms: f64,
    pub load_ms: BTreeMap<&'static str, f64>,
    pub first_query_ms: f64,
    /// stage → (p50, p99) ms over the warm runs; "total" is the whole query.
    pub warm_ms: BTreeMap<String, (f64, f64)>,
}

pub fn run(opts: &EngineOptions, files: &QueryFiles, runs: usize) -> Result<Report> {
    let t = Instant::now();
    let engine = Engine::open(opts)?;
    let q = files.load(engine.max_k())?;
    let cold_start_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    engine.query(&q)?;
    let first_query_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut stages: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for _ in 0..runs {
        let t = Instant::now();
        let (a, _) = engine.query(&q)?;
        stages.entry("total".into()).or_default().push(t.elapsed().as_secs_f64() * 1e3);
        for (k, v) in a.timings_ms {
            stages.entry(k.to_string()).or_default().push(v);
        }
    }
    let warm_ms = stages.into_iter().map(|(k, v)| (k, (quantile(&v, 0.5), quantile(&v, 0.99)))).collect();
    Ok(Report { runs, k: q.k, cold_start_ms, load_ms: engine.load_ms.clone(), first_query_ms, warm_ms })
}

pub fn render(r: &Report) -> String {
    let mut s = format!(
        "K = {}, {} warm runs; cold start {:.0} ms (then first query {:.0} ms)\n",
        r.k, r.runs, r.cold_start_ms, r.first_query_ms
    );
    s += "| stage | p50 ms | p99 ms |\n|---|---:|---:|\n";
    for (k, (p50, p99)) in &r.warm_ms {
        s += &format!("| {k} | {p50:.1} | {p99:.1} |\n");
    }
    s += "load:";
    for (k, v) in &r.load_ms {
        s += &format!(" {k} {v:.0} ms");
    }
    s
}
