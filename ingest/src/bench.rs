//! `raap-ingest bench`: the whole pipeline on a generated DROID RLDS fixture (synthetic episodes written with
//! the formats crate's RLDS writer, read back by its reader), timed per stage, with the truth checked.

use std::path::{Path, PathBuf};
use std::time::Instant;

use raap_formats::droid::DroidOptions;
use raap_formats::droid::rlds::read_candidates;
use raap_models::{OnnxSegmenter, Segmenter};
use raap_schemas::MemoryDir;
use serde::Serialize;

use crate::synth::droid_episode;
use crate::{IngestOptions, SegmenterChoice, Summary, ingest, load_models};

#[derive(Debug, Clone)]
pub struct BenchConfig {
    pub episodes: usize,
    pub steps: usize,
    pub batch: usize,
    pub segmenter: SegmenterChoice,
    /// Frames to time ISNet on separately (0: skip).
    pub isnet_frames: usize,
    /// Where the fixture and memory go (kept); default a temporary folder (removed).
    pub dir: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub machine: String,
    pub episodes: usize,
    pub steps_per_episode: usize,
    pub fixture_bytes: u64,
    pub generate_s: f64,
    pub summary: Summary,
    pub segmenter_ms_per_frame: f64,
    pub embed_ms_per_crop: f64,
    /// ISNet timed on its own over `isnet_frames` fixture frames (the default segmenter).
    pub isnet_ms_per_frame: Option<f64>,
    pub isnet_frames: usize,
    /// Decode, I/O, crop, PNG and write time as a share of model time (goal ≤ 10%).
    pub non_model_pct_of_model: f64,
    pub goal_met: bool,
    /// Entries checked against their episode's truth.
    pub truth_checked: usize,
    pub contact_err_px_max: f64,
    pub direction_err_deg_max: f64,
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cores}-core {} ({cpu}), no GPU", std::env::consts::ARCH)
}

fn dir_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir).into_iter().flatten().flatten().filter_map(|e| e.metadata().ok()).map(|m| m.len()).sum()
}

/// Writes `n` synthetic episodes ([`droid_episode`]`(0..n)`) as an RLDS folder, `per_shard` episodes per shard.
pub fn write_fixture(dir: &Path, n: usize, steps: usize, per_shard: usize) -> anyhow::Result<()> {
    let mut w = raap_formats::droid::rlds::RldsWriter::create(dir, per_shard)?;
    for i in 0..n {
        w.write_episode(&droid_episode(i, steps).episode)?;
    }
    w.finish()?;
    Ok(())
}

pub fn run(cfg: &BenchConfig) -> anyhow::Result<BenchReport> {
    let tmp = tempfile::tempdir()?;
    let root = cfg.dir.clone().unwrap_or_else(|| tmp.path().to_path_buf());
    let (fixture, memory) = (root.join("droid_rlds"), root.join("memory"));
    if memory.exists() {
        std::fs::remove_dir_all(&memory)?;
    }
    let t = Instant::now();
    write_fixture(&fixture, cfg.episodes, cfg.steps, 10)?;
    let generate_s = t.elapsed().as_secs_f64();

    let models = load_models(None, Some(cfg.segmenter))?;
    let opts = IngestOptions {
        batch: cfg.batch,
        source_label: "droid-rlds (synthetic)".into(),
        input_label: fixture.display().to_string(),
        ..Default::default()
    };
    let candidates = read_candidates(&fixture, &DroidOptions::default())?;
    let summary = ingest(candidates, Some(cfg.episodes as u64), &models, &memory, &opts)?;

    // Truth: every entry against the episode it came from (ids follow the recording time, so match by order).
    let entries = MemoryDir::open(&memory)?.entries()?;
    let (mut cmax, mut dmax, mut matched) = (0.0f64, 0.0f64, 0);
    let truth: Vec<_> =
        (0..cfg.episodes).map(|i| droid_episode(i, 6)).map(|s| (s.episode.relative_folder(), s)).collect();
    for e in &entries {
        let Some((_, s)) = truth.iter().find(|(f, _)| e.episode_id.contains(f.as_str())) else { continue };
        matched += 1;
        let [x, y] = e.contact_frame_px.map(f64::from);
        cmax = cmax.max((x - s.contact_px[0]).hypot(y - s.contact_px[1]));
        let a = (f64::from(e.direction[1]).atan2(f64::from(e.direction[0])) - s.direction[1].atan2(s.direction[0]))
            .to_degrees()
            .rem_euclid(360.0);
        dmax = dmax.max(a.min(360.0 - a));
    }

    let isnet_ms_per_frame = if cfg.isnet_frames > 0 && cfg.segmenter != SegmenterChoice::Isnet {
        let isnet = OnnxSegmenter::default_isnet()?;
        let frames: Vec<_> = read_candidates(&fixture, &DroidOptions::default())?
            .filter_map(Result::ok)
            .take(cfg.isnet_frames)
            .collect();
        let t = Instant::now();
        for c in &frames {
            isnet.segment(&c.frame)?;
        }
        Some(1000.0 * t.elapsed().as_secs_f64() / frames.len().max(1) as f64)
    } else if cfg.segmenter == SegmenterChoice::Isnet {
        Some(1000.0 * summary.stages.segment_s / summary.segmented.max(1) as f64)
    } else {
        None
    };
    let pct = 100.0 * summary.non_model_over_model;
    Ok(BenchReport {
        machine: machine(),
        episodes: cfg.episodes,
        steps_per_episode: cfg.steps,
        fixture_bytes: dir_bytes(&fixture),
        generate_s,
        segmenter_ms_per_frame: 1000.0 * summary.stages.segment_s / summary.segmented.max(1) as f64,
        embed_ms_per_crop: 1000.0 * summary.stages.embed_s / summary.embedded.max(1) as f64,
        isnet_ms_per_frame,
        isnet_frames: cfg.isnet_frames,
        non_model_pct_of_model: pct,
        goal_met: pct <= 10.0,
        truth_checked: matched,
        contact_err_px_max: cmax,
        direction_err_deg_max: dmax,
        summary,
    })
}

impl BenchReport {
    pub fn render(&self) -> String {
        let s = &self.summary;
        let st = &s.stages;
        let mut out = format!(
            "ingest bench: {} synthetic DROID RLDS episodes x {} steps ({:.1} MB, written in {:.1} s)\nmachine: {}\n\n",
            self.episodes,
            self.steps_per_episode,
            self.fixture_bytes as f64 / 1e6,
            self.generate_s,
            self.machine
        );
        out += &format!(
            "entries written {} / rejected {} / {:.2} episodes/s ({:.1} s total)\n",
            s.entries_written, s.rejected, s.episodes_per_s, s.elapsed_s
        );
        out += "| stage | s | share of total |\n|---|---:|---:|\n";
        let total = s.model_s + s.non_model_s;
        for (name, v) in [
            ("read + decode (TFRecord, Example, JPEG)", st.read_s),
            ("segment (model)", st.segment_s),
            ("crop (direction, components, crop)", st.crop_s),
            ("embed (model)", st.embed_s),
            ("text (model)", st.text_s),
            ("PNG encode + validate", st.encode_s),
            ("write (Parquet, manifest, rejects)", st.write_s),
        ] {
            out += &format!("| {name} | {v:.3} | {:.1}% |\n", 100.0 * v / total.max(1e-9));
        }
        out += &format!(
            "\nmodel {:.3} s, non-model {:.3} s = {:.1}% of model time (goal <= 10%: {})\n",
            s.model_s,
            s.non_model_s,
            self.non_model_pct_of_model,
            if self.goal_met { "met" } else { "NOT met" }
        );
        out += &format!(
            "per frame: segmenter {} {:.1} ms, embed {:.1} ms per crop",
            s.segmenter, self.segmenter_ms_per_frame, self.embed_ms_per_crop
        );
        if let Some(ms) = self.isnet_ms_per_frame {
            out += &format!(", ISNet {ms:.0} ms per frame (over {} frames)", self.isnet_frames);
        }
        out += &format!(
            "\ntruth ({} entries checked): max contact error {:.2} px, max direction error {:.2} deg\n",
            self.truth_checked, self.contact_err_px_max, self.direction_err_deg_max
        );
        out
    }
}
