//! Batch generation: episodes per task from consecutive seeds, written into the requested layouts, plus
//! `splits.json` and an optional contact sheet. A failed episode is logged and skipped (the next seed is
//! tried), never fatal; every file is written atomically and `gt.json` last in each episode folder.

use crate::demo::{Episode, RecordOptions, run_episode_with};
use crate::error::{Result, SimError};
use crate::gt::GroundTruth;
use crate::render::Renderer;
use crate::robot::RobotFiles;
use crate::sheet;
use crate::splits;
use crate::task::Task;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Output layouts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Layout {
    /// Ground truth for evaluation: `gt/<episode>/{gt.json, trajectory.json, rgb_0000.png, depth_0000.png, labels_0000.png}`.
    Gt,
    DroidRlds,
    DroidRaw,
    Hoi4d,
}

impl std::str::FromStr for Layout {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "gt" => Ok(Layout::Gt),
            "droid-rlds" => Ok(Layout::DroidRlds),
            "droid-raw" => Ok(Layout::DroidRaw),
            "hoi4d" => Ok(Layout::Hoi4d),
            o => Err(SimError::Other(format!("unknown layout {o:?} (known: gt, droid-rlds, droid-raw, hoi4d)"))),
        }
    }
}

#[derive(Debug, Clone)]
pub struct GenerateConfig {
    pub tasks: Vec<Task>,
    /// Episodes per task.
    pub episodes: usize,
    /// First seed; episode seeds are consecutive from here (per task).
    pub seed: u64,
    pub out: PathBuf,
    pub layouts: Vec<Layout>,
    /// Also write `sheet.png` (first episodes of each task, ground truth drawn).
    pub sheet: bool,
    /// Distractor objects per scene (0: none).
    pub distractors: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct EpisodeSummary {
    pub episode_id: String,
    pub task: String,
    pub seed: u64,
    pub frames: usize,
    pub seconds: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    pub task: String,
    pub seed: u64,
    pub error: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct GenerateReport {
    pub out: PathBuf,
    pub episodes: Vec<EpisodeSummary>,
    pub failures: Vec<Failure>,
    pub seconds_total: f64,
    pub seconds_per_episode: f64,
}

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io { path: path.to_path_buf(), source }
}

/// Writes `bytes` to `path` atomically (creating its folder).
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    }
    raap_schemas::write_atomic(path, |f| f.write_all(bytes)).map_err(io_err(path))
}

pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_vec_pretty(value).map_err(|e| SimError::Other(format!("{}: {e}", path.display())))?;
    write_file(path, &text)
}

pub fn png_bytes<P>(img: &image::ImageBuffer<P, Vec<P::Subpixel>>) -> Result<Vec<u8>>
where
    P: image::Pixel + image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    raap_geometry::png::encode(img).map_err(|e| SimError::Other(format!("PNG encode: {e}")))
}

/// The ground-truth folder of one episode.
pub fn write_gt(dir: &Path, ep: &Episode, gt: &GroundTruth) -> Result<()> {
    let e = dir.join(&gt.episode_id);
    write_file(&e.join("rgb_0000.png"), &png_bytes(&ep.frames[0].rgb)?)?;
    write_file(&e.join("depth_0000.png"), &png_bytes(&ep.frames[0].depth_mm_u16())?)?;
    if let Some(l) = ep.labels.first() {
        write_file(&e.join("labels_0000.png"), &png_bytes(l)?)?;
    }
    write_json(&e.join("trajectory.json"), &ep.states)?;
    write_json(&e.join("gt.json"), gt)
}

/// The recorded pinch path after contact, in pixels.
pub fn gripper_path_px(ep: &Episode) -> Vec<[f64; 2]> {
    ep.states[ep.contact_frame.min(ep.states.len())..]
        .iter()
        .filter_map(|s| ep.camera.project(s.ee_pos_m.into()))
        .map(|p| [p.x, p.y])
        .collect()
}

/// Frame 0 with the ground truth and the recorded gripper path drawn.
pub fn sheet_tile(ep: &Episode, gt: &GroundTruth) -> image::RgbImage {
    sheet::overlay(&ep.frames[0].rgb, gt, Some(&gripper_path_px(ep)), 45.0)
}

/// Runs the batch; `progress` is called after every attempted episode.
pub fn generate(cfg: &GenerateConfig, robot: &RobotFiles, mut progress: impl FnMut(&str)) -> Result<GenerateReport> {
    std::fs::create_dir_all(&cfg.out).map_err(io_err(&cfg.out))?;
    let started = Instant::now();
    let mut renderer: Option<Renderer> = None;
    let mut ids: BTreeMap<Task, Vec<String>> = BTreeMap::new();
    let mut gts: Vec<GroundTruth> = Vec::new();
    let mut summaries = Vec::new();
    let mut failures = Vec::new();
    let mut tiles = Vec::new();
    let mut sinks = crate::export::Sinks::open(&cfg.out, &cfg.layouts)?;
    let opts = RecordOptions { labels_every_frame: cfg.layouts.contains(&Layout::Hoi4d), distractors: cfg.distractors };
    for &task in &cfg.tasks {
        let mut done = 0;
        let mut seed = cfg.seed;
        // A bounded number of retries keeps a broken task from looping forever.
        while done < cfg.episodes && seed < cfg.seed + 3 * cfg.episodes as u64 + 3 {
            let t0 = Instant::now();
            let result = run_episode_with(task, seed, robot, &mut renderer, opts).and_then(|ep| {
                let gt = GroundTruth::from_episode(&ep);
                if cfg.layouts.contains(&Layout::Gt) {
                    write_gt(&cfg.out.join("gt"), &ep, &gt)?;
                }
                sinks.write(&ep, &gt)?;
                Ok((ep, gt))
            });
            match result {
                Ok((ep, gt)) => {
                    if cfg.sheet && tiles.len() < 24 && done < 3 {
                        tiles.push(sheet_tile(&ep, &gt));
                    }
                    summaries.push(EpisodeSummary {
                        episode_id: gt.episode_id.clone(),
                        task: task.id().into(),
                        seed,
                        frames: ep.frames.len(),
                        seconds: t0.elapsed().as_secs_f64(),
                    });
                    ids.entry(task).or_default().push(gt.episode_id.clone());
                    gts.push(gt);
                    done += 1;
                }
                Err(e) => {
                    tracing::warn!(task = task.id(), seed, "episode skipped: {e}");
                    failures.push(Failure { task: task.id().into(), seed, error: e.to_string() });
                }
            }
            progress(task.id());
            seed += 1;
        }
    }
    sinks.finish()?;
    let splits = splits::build(&ids);
    if cfg.layouts.contains(&Layout::Gt) {
        for gt in &mut gts {
            let test = splits.unseen_object.get(&gt.task).is_some_and(|tt| tt.test.contains(&gt.episode_id));
            gt.split = Some(if test { "test" } else { "train" }.into());
            write_json(&cfg.out.join("gt").join(&gt.episode_id).join("gt.json"), gt)?;
        }
        write_json(&cfg.out.join("gt/index.json"), &gts.iter().map(|g| &g.episode_id).collect::<Vec<_>>())?;
    }
    write_json(&cfg.out.join("splits.json"), &splits)?;
    if cfg.sheet && !tiles.is_empty() {
        let img = sheet::contact_sheet(&tiles, 4);
        write_file(&cfg.out.join("sheet.png"), &png_bytes(&img)?)?;
    }
    let total = started.elapsed().as_secs_f64();
    let n = summaries.len().max(1) as f64;
    let report = GenerateReport {
        out: cfg.out.clone(),
        episodes: summaries,
        failures,
        seconds_total: total,
        seconds_per_episode: total / n,
    };
    write_json(&cfg.out.join("report.json"), &report)?;
    Ok(report)
}
