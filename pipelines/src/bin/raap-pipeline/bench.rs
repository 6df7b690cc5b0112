//! `raap-pipeline bench`: publish rate, vector-index build, and filtered nearest-neighbour latency and recall
//! through pylance (the analysts' path) beside raap-index (the robot's path), on one synthetic memory and one
//! query set in one run.
//!
//! The memory: `rows` entries over `tasks` equally sized tasks (so one task is 1% at 100 tasks), embeddings
//! around 500 cluster centres (384-d, L2-normalised), 16×16 PNG crops. Queries: stored embeddings plus noise.
//! Exact top-10 by brute force (numpy, in the Python half, over the vectors the dataset holds) is the reference
//! for recall@10.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use raap_index::{BuildOptions, Index, build_index};
use raap_models::{BertTextEncoder, TextEncoder};
use raap_pipelines::DatasetLocation;
use raap_pipelines::dataset::{self, PublishOptions};
use raap_schemas::{CropBox, MemoryEntry, MemoryMeta, MemoryWriter, ModelInfo, Source, entry_id, task_key};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

#[derive(Args)]
pub struct BenchArgs {
    /// Memory sizes to publish (the query comparison runs on the largest).
    #[arg(long, value_delimiter = ',', default_value = "10000,100000")]
    rows: Vec<usize>,
    #[arg(long, default_value_t = 100)]
    tasks: usize,
    #[arg(long, default_value_t = 200)]
    queries: usize,
    /// Work folder (memories and datasets are written here; several GB at 100k rows).
    #[arg(long)]
    work: PathBuf,
    /// pylance's `nprobes` for the IVF searches.
    #[arg(long, default_value_t = 20)]
    nprobes: usize,
}

const DIM: usize = 384;
const K: usize = 10;

#[derive(Serialize)]
struct PublishRow {
    rows: usize,
    seconds: f64,
    rows_per_s: f64,
}

#[derive(Serialize)]
struct QueryRow {
    engine: String,
    selectivity: String,
    p50_ms: f64,
    p99_ms: f64,
    recall_at_10: f64,
}

#[derive(Serialize)]
pub struct BenchReport {
    publish: Vec<PublishRow>,
    index_build_s: Vec<(String, f64)>,
    queries: Vec<QueryRow>,
}

fn unit(v: &mut [f32]) {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt().max(1e-12);
    v.iter_mut().for_each(|x| *x /= n);
}

fn synth_memory(root: &Path, rows: usize, tasks: usize, model: &ModelInfo, text: &dyn TextEncoder) -> Result<()> {
    if root.exists() {
        std::fs::remove_dir_all(root)?;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let normal = Normal::new(0.0f32, 1.0).unwrap();
    let centres: Vec<Vec<f32>> = (0..500)
        .map(|_| {
            let mut c: Vec<f32> = (0..DIM).map(|_| normal.sample(&mut rng)).collect();
            unit(&mut c);
            c
        })
        .collect();
    let task_names: Vec<String> = (0..tasks).map(|t| format!("task number {t}")).collect();
    let meta = MemoryMeta::new(model.clone(), Some(text.info()));
    let mut w = MemoryWriter::open(root, &meta)?;
    let bar = raap_cli::bar(rows as u64, "synthetic memory");
    let mut part = Vec::new();
    for i in 0..rows {
        let c = &centres[rng.random_range(0..centres.len())];
        let mut e: Vec<f32> = c.iter().map(|x| x + 0.05 * normal.sample(&mut rng)).collect();
        unit(&mut e);
        let px: Vec<u8> = (0..16 * 16 * 3).map(|_| rng.random()).collect();
        let crop = image::RgbImage::from_raw(16, 16, px).unwrap();
        let task = &task_names[i % tasks];
        let episode = format!("bench/{i:07}");
        part.push(MemoryEntry {
            entry_id: entry_id(Source::Sim, &episode, 0),
            source: Source::Sim,
            episode_id: episode,
            frame_index: 0,
            task: task.clone(),
            task_key: task_key(task),
            object_category: None,
            crop_png: raap_geometry::png::encode(&crop)?,
            crop_box: CropBox { x0: 0, y0: 0, x1: 16, y1: 16 },
            mask_png: None,
            contact_frame_px: [8.0, 8.0],
            contact_crop_px: [8.0, 8.0],
            direction: [1.0, 0.0],
            trajectory_px: vec![[8.0, 8.0], [12.0, 8.0]],
            embedding: e,
            embedding_model: model.id.clone(),
            frame_png: None,
            depth_png: None,
            intrinsics: None,
            world_from_camera: None,
        });
        if part.len() == 10_000 {
            w.add_part(&part)?;
            part.clear();
        }
        bar.inc(1);
    }
    if !part.is_empty() {
        w.add_part(&part)?;
    }
    bar.finish_and_clear();
    w.commit()?;
    Ok(())
}

fn percentile_ms(mut v: Vec<f64>, q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    raap_geometry::stats::quantile(&v, q) * 1e3
}

fn recall(got: &[Vec<String>], truth: &[Vec<String>]) -> f64 {
    let mut hit = 0usize;
    let mut all = 0usize;
    for (g, t) in got.iter().zip(truth) {
        hit += g.iter().filter(|id| t.contains(id)).count();
        all += t.len();
    }
    hit as f64 / all.max(1) as f64
}

pub fn command(args: BenchArgs) -> Result<BenchReport> {
    std::fs::create_dir_all(&args.work)?;
    let text = BertTextEncoder::default_minilm().context("MiniLM (run `make setup`)")?;
    // Synthetic vectors: the model id says so, so this memory is never mistaken for a real one.
    let model = ModelInfo { id: "bench-synthetic-384".into(), dim: DIM, preprocessing: serde_json::Value::Null };
    let mut report = BenchReport { publish: Vec::new(), index_build_s: Vec::new(), queries: Vec::new() };
    let largest = *args.rows.iter().max().context("--rows is empty")?;
    for &n in &args.rows {
        let mem = args.work.join(format!("memory-{n}"));
        synth_memory(&mem, n, args.tasks, &model, &text)?;
        let ds_path = args.work.join(format!("bench-{n}.lance"));
        if ds_path.exists() {
            std::fs::remove_dir_all(&ds_path)?;
        }
        let loc = DatasetLocation::new(ds_path.to_str().unwrap());
        let t0 = Instant::now();
        let r = dataset::publish(&mem, &loc, &PublishOptions { no_index: true, ..Default::default() })?;
        let s = t0.elapsed().as_secs_f64();
        eprintln!("published {} rows in {s:.1} s", r.rows_added);
        report.publish.push(PublishRow { rows: n, seconds: s, rows_per_s: n as f64 / s });
    }

    // Queries on the largest memory.
    let mem = args.work.join(format!("memory-{largest}"));
    let entries = raap_schemas::MemoryDir::open(&mem)?.entries()?;
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let normal = Normal::new(0.0f32, 1.0).unwrap();
    let queries: Vec<(Vec<f32>, String)> = (0..args.queries)
        .map(|_| {
            let e = &entries[rng.random_range(0..entries.len())];
            let mut q: Vec<f32> = e.embedding.iter().map(|x| x + 0.03 * normal.sample(&mut rng)).collect();
            unit(&mut q);
            (q, e.task_key.clone())
        })
        .collect();
    let t0 = Instant::now();
    build_index(&mem, &text, &BuildOptions::default())?;
    report.index_build_s.push(("raap-index (HNSW graphs)".into(), t0.elapsed().as_secs_f64()));
    let index = Index::open(&mem)?;
    let mut raap_runs = Vec::new();
    for per_task in [true, false] {
        let mut times = Vec::new();
        let mut got = Vec::new();
        for (q, t) in &queries {
            let filter = if per_task { index.filter_for_keys(&[t.as_str()])? } else { index.filter_all() };
            let t0 = Instant::now();
            let (hits, _) = index.search_planned(q, &filter, K, None)?;
            times.push(t0.elapsed().as_secs_f64());
            got.push(hits.into_iter().map(|h| h.entry_id).collect::<Vec<_>>());
        }
        raap_runs.push((got, times));
    }

    // pylance: builds each vector index kind on the largest dataset and runs the same queries.
    let req = serde_json::json!({
        "uri": args.work.join(format!("bench-{largest}.lance")),
        "queries": queries.iter().map(|(q, _)| q).collect::<Vec<_>>(),
        "task_keys": queries.iter().map(|(_, t)| t).collect::<Vec<_>>(),
        "k": K,
        "nprobes": args.nprobes,
        "rows": largest,
    });
    let req_path = args.work.join("bench-request.json");
    std::fs::write(&req_path, serde_json::to_vec(&req)?)?;
    let py = std::env::var_os("RAAP_ANALYST_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| raap_models::home::raap_home().unwrap().join("cache/venv-analysts/bin/python"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysts/bench_queries.py");
    let out = Command::new(&py).arg(&script).arg(&req_path).output().with_context(|| format!("{}", py.display()))?;
    anyhow::ensure!(out.status.success(), "bench_queries.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let res: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    // The exact top-10 (brute force over the dataset's own vectors, numpy) is the reference for every engine.
    let truth_1: Vec<Vec<String>> = serde_json::from_value(res["exact"]["1%"].clone())?;
    let truth_all: Vec<Vec<String>> = serde_json::from_value(res["exact"]["100%"].clone())?;
    for ((label, truth), (got, times)) in [("1%", &truth_1), ("100%", &truth_all)].into_iter().zip(raap_runs) {
        report.queries.push(QueryRow {
            engine: "raap-index (in process)".into(),
            selectivity: label.into(),
            p50_ms: percentile_ms(times.clone(), 0.5),
            p99_ms: percentile_ms(times, 0.99),
            recall_at_10: recall(&got, truth),
        });
    }
    for run in res["runs"].as_array().context("runs")? {
        let engine = run["engine"].as_str().unwrap_or("?").to_string();
        if let Some(b) = run["build_s"].as_f64() {
            report.index_build_s.push((engine.clone(), b));
        }
        for (label, truth) in [("1%", &truth_1), ("100%", &truth_all)] {
            let r = &run[label];
            let got: Vec<Vec<String>> = serde_json::from_value(r["ids"].clone())?;
            let times: Vec<f64> = serde_json::from_value(r["seconds"].clone())?;
            report.queries.push(QueryRow {
                engine: engine.clone(),
                selectivity: label.into(),
                p50_ms: percentile_ms(times.clone(), 0.5),
                p99_ms: percentile_ms(times, 0.99),
                recall_at_10: recall(&got, truth),
            });
        }
    }
    Ok(report)
}

pub fn render(r: &BenchReport) -> String {
    let mut s = String::from("| rows | publish s | rows/s |\n|---:|---:|---:|\n");
    for p in &r.publish {
        s += &format!("| {} | {:.1} | {:.0} |\n", p.rows, p.seconds, p.rows_per_s);
    }
    s += "\n| index | build s |\n|---|---:|\n";
    for (e, b) in &r.index_build_s {
        s += &format!("| {e} | {b:.1} |\n");
    }
    s += "\n| engine | selectivity | p50 ms | p99 ms | recall@10 |\n|---|---|---:|---:|---:|\n";
    for q in &r.queries {
        s += &format!(
            "| {} | {} | {:.2} | {:.2} | {:.3} |\n",
            q.engine, q.selectivity, q.p50_ms, q.p99_ms, q.recall_at_10
        );
    }
    s
}
