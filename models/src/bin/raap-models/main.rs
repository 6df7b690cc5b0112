//! `raap-models`: check the installed models and run them on images and texts.
//!
//! Exit codes: 0 ok, 1 failure (missing or corrupt model, unreadable image), 2 usage.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use raap_cli::{OutputArgs, emit, run_main};
use raap_models::{
    BertTextEncoder, ImageEncoder, ModelsConfig, OnnxImageEncoder, OnnxSegmenter, Segmenter, TextEncoder, manifest,
    similarity::cosine,
};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

mod bench;

#[derive(Parser)]
#[command(name = "raap-models", version, about = "Check the installed models and run them on images and texts")]
struct Cli {
    /// Models config (TOML, see docs/MODELS.md); default: the offline models set-up installs.
    #[arg(long, global = true)]
    models: Option<PathBuf>,
    #[command(flatten)]
    out: OutputArgs,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Verify every installed artifact's checksum and load the three models.
    Check,
    /// Time the models on a real photo (build with --release for meaningful numbers).
    Bench {
        /// Timed runs per row (after one warm-up).
        #[arg(long, default_value_t = 10)]
        runs: usize,
    },
    /// Embed images and print their pairwise cosine similarities.
    EmbedImage { images: Vec<PathBuf> },
    /// Embed texts and print their pairwise cosine similarities.
    EmbedText { texts: Vec<String> },
    /// Segment the salient object of an image and write its mask as a PNG.
    Segment {
        image: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// Foreground probability threshold.
        #[arg(long, default_value_t = 0.5)]
        threshold: f32,
    },
}

#[derive(Serialize)]
struct CheckReport {
    artifacts: Vec<ArtifactStatus>,
    models: Vec<ModelStatus>,
}

#[derive(Serialize)]
struct ArtifactStatus {
    name: String,
    path: PathBuf,
    ok: bool,
    error: Option<String>,
}

#[derive(Serialize)]
struct ModelStatus {
    role: &'static str,
    id: String,
    dim: usize,
    load_ms: u128,
}

#[derive(Serialize)]
struct SimilarityReport {
    model: String,
    dim: usize,
    labels: Vec<String>,
    cosine: Vec<Vec<f32>>,
    ms_per_item: f64,
}

#[derive(Serialize)]
struct SegmentReport {
    model: String,
    mask: PathBuf,
    foreground_fraction: f64,
    bbox: Option<[u32; 4]>,
    ms: u128,
}

fn check(cfg: &ModelsConfig) -> Result<CheckReport> {
    let home = raap_models::home::raap_home()?;
    let artifacts: Vec<_> = manifest::artifacts()
        .into_iter()
        .map(|a| {
            let path = home.join(&a.dest);
            let res = manifest::verify_file(&path, &a.sha256, &a.name);
            ArtifactStatus { name: a.name, path, ok: res.is_ok(), error: res.err().map(|e| e.to_string()) }
        })
        .collect();
    if let Some(bad) = artifacts.iter().find(|a| !a.ok) {
        anyhow::bail!("{}", bad.error.clone().unwrap_or_default());
    }
    let t = Instant::now();
    let image = OnnxImageEncoder::new(cfg.image.clone())?;
    let image_ms = t.elapsed().as_millis();
    let t = Instant::now();
    let text = BertTextEncoder::new(cfg.text.clone())?;
    let text_ms = t.elapsed().as_millis();
    let t = Instant::now();
    let seg = OnnxSegmenter::new(cfg.segmenter.clone())?;
    let seg_ms = t.elapsed().as_millis();
    let models = vec![
        ModelStatus { role: "image", id: image.info().id, dim: image.dim(), load_ms: image_ms },
        ModelStatus { role: "text", id: text.info().id, dim: text.dim(), load_ms: text_ms },
        ModelStatus { role: "segmenter", id: seg.info().id, dim: 1, load_ms: seg_ms },
    ];
    Ok(CheckReport { artifacts, models })
}

fn matrix(vectors: &[Vec<f32>]) -> Vec<Vec<f32>> {
    vectors.iter().map(|a| vectors.iter().map(|b| cosine(a, b)).collect()).collect()
}

fn render_matrix(r: &SimilarityReport) -> String {
    let mut s = format!("{} ({}-d), {:.1} ms per item; cosine similarities:\n", r.model, r.dim, r.ms_per_item);
    for (i, label) in r.labels.iter().enumerate() {
        let row: Vec<String> = r.cosine[i].iter().map(|c| format!("{c:5.2}")).collect();
        s += &format!("{}  [{i}] {label}\n", row.join(" "));
    }
    s
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        let cfg = ModelsConfig::load(cli.models.as_deref())?;
        match cli.cmd {
            Cmd::Bench { runs } => {
                anyhow::ensure!(runs > 0, raap_cli::UsageError("--runs must be at least 1".into()));
                let rows = bench::run(&cfg, runs)?;
                emit(cli.out, &rows, |r| bench::render(r))
            }
            Cmd::Check => {
                let report = check(&cfg)?;
                emit(cli.out, &report, |r| {
                    let mut s = format!("{} artifacts verified\n", r.artifacts.len());
                    for m in &r.models {
                        s += &format!("{:<10} {:<45} {:>4}-d  loaded in {} ms\n", m.role, m.id, m.dim, m.load_ms);
                    }
                    s
                })
            }
            Cmd::EmbedImage { images } => {
                anyhow::ensure!(!images.is_empty(), raap_cli::UsageError("give at least one image".into()));
                let decoded = images
                    .iter()
                    .map(|p| Ok(image::open(p).with_context(|| format!("reading image {}", p.display()))?.to_rgb8()))
                    .collect::<Result<Vec<_>>>()?;
                let enc = OnnxImageEncoder::new(cfg.image)?;
                let t = Instant::now();
                let feats = enc.encode(&decoded.iter().collect::<Vec<_>>())?;
                let report = SimilarityReport {
                    model: enc.info().id,
                    dim: enc.dim(),
                    labels: images.iter().map(|p| p.display().to_string()).collect(),
                    cosine: matrix(&feats.into_iter().map(|f| f.global).collect::<Vec<_>>()),
                    ms_per_item: t.elapsed().as_secs_f64() * 1e3 / images.len() as f64,
                };
                emit(cli.out, &report, render_matrix)
            }
            Cmd::EmbedText { texts } => {
                anyhow::ensure!(!texts.is_empty(), raap_cli::UsageError("give at least one text".into()));
                let enc = BertTextEncoder::new(cfg.text)?;
                let t = Instant::now();
                let emb = enc.encode(&texts.iter().map(String::as_str).collect::<Vec<_>>())?;
                let report = SimilarityReport {
                    model: enc.info().id,
                    dim: enc.dim(),
                    labels: texts.clone(),
                    cosine: matrix(&emb),
                    ms_per_item: t.elapsed().as_secs_f64() * 1e3 / texts.len() as f64,
                };
                emit(cli.out, &report, render_matrix)
            }
            Cmd::Segment { image, out, threshold } => {
                anyhow::ensure!(
                    (0.0..=1.0).contains(&threshold),
                    raap_cli::UsageError(format!("--threshold {threshold} is not in 0..=1"))
                );
                let img = image::open(&image).with_context(|| format!("reading image {}", image.display()))?.to_rgb8();
                let seg = OnnxSegmenter::new(cfg.segmenter)?;
                let t = Instant::now();
                let prob = seg.segment(&img)?;
                let ms = t.elapsed().as_millis();
                let cut = (threshold * 255.0).round() as u8;
                let mask = image::GrayImage::from_fn(prob.width(), prob.height(), |x, y| {
                    image::Luma([if prob.get_pixel(x, y)[0] >= cut { 255 } else { 0 }])
                });
                mask.save(&out).with_context(|| format!("writing {}", out.display()))?;
                let on: Vec<(u32, u32)> =
                    mask.enumerate_pixels().filter(|p| p.2[0] > 0).map(|(x, y, _)| (x, y)).collect();
                let bbox = (!on.is_empty()).then(|| {
                    let xs = on.iter().map(|p| p.0);
                    let ys = on.iter().map(|p| p.1);
                    [xs.clone().min().unwrap(), ys.clone().min().unwrap(), xs.max().unwrap() + 1, ys.max().unwrap() + 1]
                });
                let report = SegmentReport {
                    model: seg.info().id,
                    mask: out,
                    foreground_fraction: on.len() as f64 / (mask.width() * mask.height()) as f64,
                    bbox,
                    ms,
                };
                emit(cli.out, &report, |r| {
                    format!(
                        "{}: foreground {:.1}% of the image, box {:?}, {} ms -> {}",
                        r.model,
                        r.foreground_fraction * 100.0,
                        r.bbox,
                        r.ms,
                        r.mask.display()
                    )
                })
            }
        }
    })
}
