//! `raap-eval`: the paper's evaluation on a memory folder (Table 1, Table 2, K sweep), a drawn fixture
//! memory with known directions, and the training/inference benchmark.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Parser, Subcommand};
use raap_lab::experiment::{
    TaskData, cross_family, cross_split, dense_features, evaluate, load_task, mean, ram_baseline, split,
};
use raap_lab::run::{Protocol, train_model};
use raap_lab::tables::{self, ABLATIONS, Errors, RAM};
use raap_lab::train::{FitOptions, candidates};
use raap_lab::warp_check::{WarpCase, quantile, standard_warps};
use raap_models::{ImageEncoder, OnnxImageEncoder};
use raap_predictor::{DenseFeatures, ModelConfig, RefInput, TransferOptions, WeightMode, transfer_contact};
use raap_schemas::MemoryDir;

#[derive(Debug, Parser)]
#[command(name = "raap-eval", version)]
struct Args {
    #[command(subcommand)]
    cmd: Cmd,
    #[command(flatten)]
    output: raap_cli::OutputArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Write the drawn handle memory ("open drawer" / "close drawer", known directions).
    Fixture {
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 30)]
        per_task: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Table 1, Table 2 and the K sweep over random splits; writes results.md, results.json, k_sweep.png.
    Tables {
        #[arg(long)]
        memory: PathBuf,
        /// Tasks to evaluate (default: every task key in the memory).
        #[arg(long)]
        task: Vec<String>,
        #[arg(long)]
        out_dir: PathBuf,
        #[arg(long, default_value_t = 3)]
        splits: usize,
        #[arg(long, default_value_t = 2)]
        layers: usize,
        #[arg(long, default_value_t = 50)]
        epochs: usize,
        #[arg(long, default_value_t = 64)]
        d_model: usize,
        /// Token pooling (4: 16×16 → 4×4; 2: → 8×8).
        #[arg(long, default_value_t = 4)]
        pool: usize,
        /// Contact transfer (RAM baseline) without the mirrored-reference search.
        #[arg(long)]
        no_mirror: bool,
        /// How train and test are split: unseen object instances of each task (seeded 70/30), or unseen
        /// categories (each task tested on all its entries by models trained on its verb family alone).
        #[arg(long, value_enum, default_value = "unseen-object")]
        protocol: SplitKind,
    },
    /// Contact transfer on photos under known warps (crop, scale, flip), with and without the mirror search.
    Warps {
        /// Folder of the photos (default: $RAAP_HOME/data/photos).
        #[arg(long)]
        photos: Option<PathBuf>,
        #[arg(long, value_delimiter = ',', default_value = "chelsea.png,coffee.png,astronaut.png")]
        names: Vec<String>,
        /// Photos are resized to this width (an object crop's size).
        #[arg(long, default_value_t = 224)]
        width: u32,
        #[arg(long, default_value_t = 6)]
        grid: usize,
        #[arg(long, default_value_t = 4.0)]
        window_px: f32,
        #[arg(long, default_value_t = 0.0)]
        refine_px: f32,
        #[arg(long, default_value_t = 0.02)]
        refine_temperature: f32,
    },
    /// Time training one DROID-sized task (`--train` samples) and one query's inference.
    Bench {
        #[arg(long)]
        memory: PathBuf,
        #[arg(long)]
        task: String,
        #[arg(long, default_value_t = 12)]
        train: usize,
        #[arg(long, default_value_t = 2)]
        layers: usize,
        #[arg(long, default_value_t = 50)]
        epochs: usize,
        #[arg(long, default_value_t = 64)]
        d_model: usize,
        /// Token pooling (4: 16×16 → 4×4; 2: → 8×8).
        #[arg(long, default_value_t = 4)]
        pool: usize,
    },
}

/// The protocol's two kinds of split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
enum SplitKind {
    UnseenObject,
    CrossCategory,
}

fn config(data: &TaskData, k: usize, layers: usize, d_model: usize, weights: WeightMode) -> ModelConfig {
    let (token_dim, n_tokens) = (data.token_dim, data.n_tokens);
    ModelConfig { token_dim, n_tokens, n_layers: layers, d_model, k, weights, ..ModelConfig::cpu_default() }
}

fn protocol(epochs: usize) -> Protocol {
    Protocol { fit: FitOptions { max_epochs: epochs, ..FitOptions::default() }, ..Protocol::default() }
}

fn main() -> ExitCode {
    raap_cli::run_main(|| {
        let a = Args::parse();
        let encoder = OnnxImageEncoder::default_dinov2().context("load the image backbone")?;
        match a.cmd {
            Cmd::Fixture { out, per_task, seed } => {
                let m = raap_lab::fixture::write_fixture_memory(&out, per_task, seed, &encoder)?;
                let rows = m.manifest().rows;
                raap_cli::emit(a.output, &serde_json::json!({"memory": out, "rows": rows}), |_| {
                    format!("wrote {rows} entries to {}", out.display())
                })
            }
            Cmd::Tables {
                memory,
                task,
                out_dir,
                splits,
                layers,
                epochs,
                d_model,
                pool,
                no_mirror,
                protocol: split_kind,
            } => {
                let memory = MemoryDir::open(&memory).context("open memory")?;
                let tasks: Vec<String> = if task.is_empty() {
                    let mut keys: Vec<String> = memory.entries()?.into_iter().map(|e| e.task_key).collect();
                    keys.sort();
                    keys.dedup();
                    keys
                } else {
                    task.iter().map(|t| raap_schemas::task_key(t)).collect()
                };
                let all_tasks: Vec<String> = {
                    let mut keys: Vec<String> = memory.entries()?.into_iter().map(|e| e.task_key).collect();
                    keys.sort();
                    keys.dedup();
                    keys
                };
                let mut errors = Errors::default();
                let runs = tasks.len() * splits * 8;
                let pb = raap_cli::bar(runs as u64, "models");
                for t in &tasks {
                    let merged = match split_kind {
                        SplitKind::UnseenObject => Vec::new(),
                        SplitKind::CrossCategory => cross_family(t, &all_tasks),
                    };
                    if split_kind == SplitKind::CrossCategory && merged.is_empty() {
                        tracing::warn!(task = %t, "no other task shares its verb: no cross-category test");
                        pb.inc((splits * 8) as u64);
                        continue;
                    }
                    let data = load_task(&memory, t, &merged, &encoder, pool, |_| {})?;
                    let dense = dense_features(&memory, &data.entries, &encoder, !no_mirror)?;
                    for s in 0..splits as u64 {
                        // Cross-category: the test set is the whole task; the seed varies the training alone.
                        let (train, test) = match split_kind {
                            SplitKind::UnseenObject => split(&data, 1000 + s),
                            SplitKind::CrossCategory => cross_split(&data),
                        };
                        errors.push(RAM, t, ram_baseline(&data, &dense, &train, &test)?);
                        let mut variants: Vec<(String, usize, WeightMode)> =
                            (0..=4).map(|k| (format!("RAAP K={k}"), k, WeightMode::FULL)).collect();
                        let modes = [WeightMode::NO_GATING, WeightMode::NO_SIMILARITY, WeightMode::UNIFORM];
                        for (name, mode) in ABLATIONS[1..].iter().zip(modes) {
                            variants.push((tables::ablation_key(name), 3, mode));
                        }
                        for (name, k, mode) in variants {
                            let cfg = config(&data, k, layers, d_model, mode);
                            let (model, _) = train_model(&data.samples, &train, &cfg, &protocol(epochs), s, |_, _| {})?;
                            let e = evaluate(&model, &data.samples, &train, &test, mode)?;
                            tracing::info!(task = %t, split = s, %name, mae = mean(&e), "evaluated");
                            errors.push(&name, t, e);
                            pb.inc(1);
                        }
                    }
                }
                pb.finish_and_clear();
                let tested: Vec<String> = tasks.iter().filter(|t| errors.has_task(t)).cloned().collect();
                let tb = tables::tables(&errors, &tested, splits, 4);
                std::fs::create_dir_all(&out_dir)?;
                let md = format!("Protocol: {split_kind:?}.\n\n{}", tables::markdown(&tb));
                std::fs::write(out_dir.join("results.md"), &md)?;
                std::fs::write(
                    out_dir.join("results.json"),
                    serde_json::to_vec_pretty(
                        &serde_json::json!({"protocol": split_kind, "tables": tb, "errors": errors}),
                    )?,
                )?;
                raap_lab::plot::k_sweep_png(&tb.k_sweep).save(out_dir.join("k_sweep.png"))?;
                raap_cli::emit(a.output, &tb, |_| md.clone())
            }
            Cmd::Warps { photos, names, width, grid, window_px, refine_px, refine_temperature } => {
                let dir = match photos {
                    Some(d) => d,
                    None => raap_models::home::raap_home()?.join("data/photos"),
                };
                let base = TransferOptions { window_px, refine_px, refine_temperature, ..Default::default() };
                let variants = [("plain", TransferOptions { mirror: false, ..base.clone() }), ("mirror", base)];
                let mut rows = Vec::new();
                for name in &names {
                    let img =
                        image::open(dir.join(name)).with_context(|| format!("read {}", dir.join(name).display()))?;
                    let img = img.to_rgb8();
                    let h = (width * img.height() / img.width()).max(1);
                    let img = image::imageops::resize(&img, width, h, image::imageops::FilterType::Triangle);
                    for warp in standard_warps() {
                        let case = WarpCase::new(&encoder, name, &img, warp)?;
                        for (v, opts) in &variants {
                            let t = Instant::now();
                            let e = case.errors(grid, opts)?;
                            let s = t.elapsed().as_secs_f64() / e.errors_px.len().max(1) as f64;
                            tracing::debug!(photo = %e.photo, warp = %e.warp, agreement = ?e.agreement, "warp case");
                            rows.push((v.to_string(), e, s));
                        }
                    }
                }
                let mut md = String::from(
                    "| photo | warp | px / patch | plain median px | plain p90 px | mirror median px | mirror p90 px | mirrored |\n|---|---|---:|---:|---:|---:|---:|---:|\n",
                );
                for pair in rows.chunks(2) {
                    let (p, m) = (&pair[0].1, &pair[1].1);
                    md += &format!(
                        "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {}/{} |\n",
                        std::path::Path::new(&p.photo)
                            .file_stem()
                            .map_or(p.photo.clone(), |s| s.to_string_lossy().into_owned()),
                        p.warp,
                        p.query_px_per_patch,
                        quantile(&p.errors_px, 0.5),
                        quantile(&p.errors_px, 0.9),
                        quantile(&m.errors_px, 0.5),
                        quantile(&m.errors_px, 0.9),
                        m.mirrored,
                        m.errors_px.len()
                    );
                }
                let mut summary = Vec::new();
                for v in ["plain", "mirror"] {
                    for flip in [false, true] {
                        let sel = rows.iter().filter(|r| r.0 == v && r.1.warp.contains("flip") == flip);
                        let (mut px, mut patches, mut secs) = (Vec::new(), Vec::new(), Vec::new());
                        for (_, e, s) in sel {
                            px.extend(&e.errors_px);
                            patches.extend(e.errors_px.iter().map(|x| x / e.query_px_per_patch));
                            secs.push(*s);
                        }
                        let what = if flip { "flip" } else { "non-flip" };
                        md += &format!(
                            "\n{v}, {what} ({} points): median {:.1} px / {:.2} patches, p90 {:.1} px / {:.2} patches; search {:.1} ms per point",
                            px.len(),
                            quantile(&px, 0.5),
                            quantile(&patches, 0.5),
                            quantile(&px, 0.9),
                            quantile(&patches, 0.9),
                            1e3 * mean(&secs.iter().map(|s| *s as f32).collect::<Vec<_>>())
                        );
                        summary.push(serde_json::json!({"variant": v, "flip": flip, "points": px.len(),
                            "median_px": quantile(&px, 0.5), "p90_px": quantile(&px, 0.9),
                            "median_patches": quantile(&patches, 0.5), "p90_patches": quantile(&patches, 0.9)}));
                    }
                }
                let out = serde_json::json!({"summary": summary, "rows": rows.iter().map(|r| serde_json::json!({"variant": r.0, "errors": r.1})).collect::<Vec<_>>()});
                raap_cli::emit(a.output, &out, |_| md.clone())
            }
            Cmd::Bench { memory, task, train, layers, epochs, d_model, pool } => {
                let memory = MemoryDir::open(&memory).context("open memory")?;
                let data = load_task(&memory, &task, &[], &encoder, pool, |_| {})?;
                let (mut tr, mut te) = split(&data, 7);
                tr.append(&mut te);
                let test = tr.split_off(train.min(tr.len()));
                let cfg = config(&data, 3, layers, d_model, WeightMode::FULL);
                let (model, report) = train_model(&data.samples, &tr, &cfg, &protocol(epochs), 0, |_, _| {})?;
                // Per query: backbone on the crop, top-K references, the model, and the contact transfer.
                let q = test[0];
                let img = raap_predictor::cache::decode_crop(&data.entries[q])?;
                let t0 = Instant::now();
                let qf = encoder.encode(&[&img])?.remove(0);
                let t_backbone = t0.elapsed().as_secs_f64();
                let refs = candidates(&data.samples, &tr, q, 3);
                let ri: Vec<RefInput> = refs
                    .iter()
                    .map(|&(i, s)| RefInput {
                        tokens: &data.samples[i].tokens,
                        direction: data.samples[i].direction,
                        similarity: s,
                    })
                    .collect();
                let t1 = Instant::now();
                let n = 20;
                for _ in 0..n {
                    model.predict(&data.samples[q].tokens, &ri)?;
                }
                let t_model = t1.elapsed().as_secs_f64() / n as f64;
                // Contact: the top-1 reference crop encoded alone, then with its mirror (mirror-robust transfer).
                let top = &data.entries[refs[0].0];
                let top_img = raap_predictor::cache::decode_crop(top)?;
                let qd = DenseFeatures::new(&qf)?;
                let t2 = Instant::now();
                let rd = DenseFeatures::encode(&encoder, &[&top_img], false)?.remove(0);
                let t_ref = t2.elapsed().as_secs_f64();
                let t3 = Instant::now();
                let rdm = DenseFeatures::encode(&encoder, &[&top_img], true)?.remove(0);
                let t_ref_mirror = t3.elapsed().as_secs_f64();
                let t4 = Instant::now();
                transfer_contact(&qd, &rd, top.contact_crop_px, &TransferOptions::default())?;
                let t_transfer = t4.elapsed().as_secs_f64();
                let t5 = Instant::now();
                transfer_contact(&qd, &rdm, top.contact_crop_px, &TransferOptions::default())?;
                let t_transfer_mirror = t5.elapsed().as_secs_f64();
                let out = serde_json::json!({
                    "task": data.task_key, "train_samples": tr.len(), "episodes": report.episodes,
                    "epochs": report.epochs, "train_s": report.seconds, "layers": layers, "d_model": cfg.d_model,
                    "backbone_s": t_backbone, "model_s": t_model, "reference_backbone_s": t_ref,
                    "reference_backbone_with_mirror_s": t_ref_mirror, "contact_transfer_s": t_transfer,
                    "contact_transfer_with_mirror_s": t_transfer_mirror,
                });
                raap_cli::emit(a.output, &out, |o| {
                    format!(
                        "train {} samples ({} episodes/epoch), {} epochs, L={layers}: {:.1} s\nper query: backbone {:.3} s, model (K=3) {:.4} s; top-1 reference backbone {:.3} s ({:.3} s with its mirror), contact transfer {:.3} s ({:.3} s with the mirror)",
                        o["train_samples"],
                        o["episodes"],
                        o["epochs"],
                        report.seconds,
                        t_backbone,
                        t_model,
                        t_ref,
                        t_ref_mirror,
                        t_transfer,
                        t_transfer_mirror
                    )
                })
            }
        }
    })
}
