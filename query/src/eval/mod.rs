//! The query measured against ground truth: benchmark scenes (`raap-sim generate --layout gt`, one
//! `gt/<episode>/` folder each) answered by the engine, scored by contact error (frame px), direction error
//! (degrees) and the same-category precision@K of the retrieval after the task filter; per task, over the
//! articulated tasks (`open …`) and over all.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

use image::{GrayImage, Luma};
use raap_geometry::{angle_deg, quantile};
use raap_schemas::task_key;
use serde::{Deserialize, Serialize};

use crate::engine::ReferenceOut;

pub mod pooling;
pub mod retrieval;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{path}: {reason}")]
    Scene { path: PathBuf, reason: String },
    #[error("{0}: no ground-truth scene (a folder with gt.json, or gt/<episode>/gt.json) under it")]
    NoScenes(PathBuf),
}

/// What a scene's `gt.json` says that the evaluation needs (the file has more).
#[derive(Debug, Clone, Deserialize)]
struct GtFile {
    instruction: String,
    category: String,
    contact_px: [f32; 2],
    direction_px: [f32; 2],
    #[serde(default = "yes")]
    contact_visible: bool,
}

fn yes() -> bool {
    true
}

/// One ground-truth scene.
#[derive(Debug, Clone)]
pub struct Scene {
    pub id: String,
    pub dir: PathBuf,
    /// `task_key` of the scene's instruction ("open drawer", "pick up mug"), as the memory keys tasks.
    pub task: String,
    pub instruction: String,
    pub category: String,
    pub contact_px: [f32; 2],
    pub direction_px: [f32; 2],
    pub contact_visible: bool,
}

impl Scene {
    pub fn load(dir: &Path) -> Result<Self, EvalError> {
        let path = dir.join("gt.json");
        let bad = |reason: String| EvalError::Scene { path: path.clone(), reason };
        let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
        let gt: GtFile = serde_json::from_str(&text).map_err(|e| bad(format!("not a raap-sim gt.json: {e}")))?;
        Ok(Scene {
            id: dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            dir: dir.to_path_buf(),
            task: task_key(&gt.instruction),
            instruction: gt.instruction,
            category: gt.category,
            contact_px: gt.contact_px,
            direction_px: gt.direction_px,
            contact_visible: gt.contact_visible,
        })
    }

    pub fn image_path(&self) -> PathBuf {
        self.dir.join("rgb_0000.png")
    }

    /// The object's ground-truth mask (label 1 of `labels_0000.png`), frame-sized.
    pub fn object_mask(&self) -> Result<GrayImage, EvalError> {
        let path = self.dir.join("labels_0000.png");
        let labels =
            image::open(&path).map_err(|e| EvalError::Scene { path: path.clone(), reason: e.to_string() })?.to_luma8();
        Ok(GrayImage::from_fn(labels.width(), labels.height(), |x, y| {
            Luma([if labels.get_pixel(x, y)[0] == 1 { 255 } else { 0 }])
        }))
    }

    /// Whether a retrieved reference shows the scene's category: its own category when its dataset names
    /// one, else its task (the simulation benchmark has one category per task).
    pub fn same_category(&self, r: &ReferenceOut) -> bool {
        self.is_own(r.object_category.as_deref(), &r.task)
    }

    /// [`Scene::same_category`] of a memory entry.
    pub fn entry_same_category(&self, e: &raap_schemas::MemoryEntry) -> bool {
        self.is_own(e.object_category.as_deref(), &e.task)
    }

    fn is_own(&self, category: Option<&str>, task: &str) -> bool {
        match category {
            Some(c) => c == self.category,
            None => task_key(task) == self.task,
        }
    }
}

/// Every scene under `dir`: `dir` itself, its `gt/` folder, or its sub-folders holding a `gt.json`, sorted.
pub fn load_scenes(dir: &Path) -> Result<Vec<Scene>, EvalError> {
    if dir.join("gt.json").exists() {
        return Ok(vec![Scene::load(dir)?]);
    }
    let root = if dir.join("gt").is_dir() { dir.join("gt") } else { dir.to_path_buf() };
    let read = std::fs::read_dir(&root).map_err(|e| EvalError::Scene { path: root.clone(), reason: e.to_string() })?;
    let mut dirs: Vec<PathBuf> = read.flatten().map(|e| e.path()).filter(|p| p.join("gt.json").is_file()).collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(EvalError::NoScenes(dir.to_path_buf()));
    }
    dirs.iter().map(|d| Scene::load(d)).collect()
}

/// One scene answered one way.
#[derive(Debug, Clone, Serialize)]
pub struct Record {
    pub scene: String,
    pub task: String,
    /// The variant's name (e.g. the contact rule).
    pub variant: String,
    pub contact_error_px: f32,
    pub direction_error_deg: f32,
    /// Share of the top-K references of the scene's category.
    pub precision_at_k: f32,
    pub contact_visible: bool,
    pub total_ms: f64,
}

impl Record {
    pub fn new(scene: &Scene, variant: &str, answer: &crate::Answer) -> Self {
        let dx = answer.contact_px[0] - scene.contact_px[0];
        let dy = answer.contact_px[1] - scene.contact_px[1];
        let refs = &answer.references;
        let same = refs.iter().filter(|r| scene.same_category(r)).count();
        Record {
            scene: scene.id.clone(),
            task: scene.task.clone(),
            variant: variant.into(),
            contact_error_px: dx.hypot(dy),
            direction_error_deg: angle_deg(answer.direction, scene.direction_px),
            precision_at_k: if refs.is_empty() { f32::NAN } else { same as f32 / refs.len() as f32 },
            contact_visible: scene.contact_visible,
            total_ms: answer.timings_ms.values().sum(),
        }
    }
}

/// One group's figures.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub n: usize,
    pub contact_median_px: f64,
    pub contact_p90_px: f64,
    /// Share of scenes whose contact is within 10 px.
    pub contact_within_10px: f64,
    pub direction_mae_deg: f64,
    pub precision_at_k: f64,
    pub total_ms_p50: f64,
}

fn summarize(rs: &[&Record]) -> Summary {
    let c: Vec<f64> = rs.iter().map(|r| f64::from(r.contact_error_px)).collect();
    let mean = |v: Vec<f64>| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
    Summary {
        n: rs.len(),
        contact_median_px: quantile(&c, 0.5),
        contact_p90_px: quantile(&c, 0.9),
        contact_within_10px: mean(c.iter().map(|&e| f64::from(u8::from(e <= 10.0))).collect()),
        direction_mae_deg: mean(rs.iter().map(|r| f64::from(r.direction_error_deg)).collect()),
        precision_at_k: mean(rs.iter().map(|r| f64::from(r.precision_at_k)).filter(|p| p.is_finite()).collect()),
        total_ms_p50: quantile(&rs.iter().map(|r| r.total_ms).collect::<Vec<_>>(), 0.5),
    }
}

/// The group names a task counts in besides its own: the articulated ones (`open …`) and all.
pub const ARTICULATED: &str = "articulated (open …)";
pub const ALL: &str = "all";

/// variant → group (each task, then [`ARTICULATED`], then [`ALL`]) → summary.
pub fn summaries(records: &[Record]) -> BTreeMap<String, Vec<(String, Summary)>> {
    let mut out = BTreeMap::new();
    let mut variants: Vec<&str> = records.iter().map(|r| r.variant.as_str()).collect();
    variants.sort();
    variants.dedup();
    for v in variants {
        let of: Vec<&Record> = records.iter().filter(|r| r.variant == v).collect();
        let mut tasks: Vec<&str> = of.iter().map(|r| r.task.as_str()).collect();
        tasks.sort();
        tasks.dedup();
        let mut rows: Vec<(String, Summary)> = tasks
            .iter()
            .map(|t| (t.to_string(), summarize(&of.iter().copied().filter(|r| r.task == *t).collect::<Vec<_>>())))
            .collect();
        let art: Vec<&Record> = of.iter().copied().filter(|r| r.task.starts_with("open")).collect();
        if !art.is_empty() {
            rows.push((ARTICULATED.into(), summarize(&art)));
        }
        rows.push((ALL.into(), summarize(&of)));
        out.insert(v.to_string(), rows);
    }
    out
}

/// The summaries as one Markdown table (a row per variant and group).
pub fn markdown(s: &BTreeMap<String, Vec<(String, Summary)>>, k: usize) -> String {
    let mut md = format!(
        "| variant | task | n | contact median px | contact p90 px | ≤ 10 px | direction MAE° | precision@{k} | query p50 ms |\n|---|---|---:|---:|---:|---:|---:|---:|---:|\n"
    );
    for (v, rows) in s {
        for (g, x) in rows {
            let _ = writeln!(
                md,
                "| {v} | {g} | {} | {:.1} | {:.1} | {:.0} % | {:.1} | {:.2} | {:.0} |",
                x.n,
                x.contact_median_px,
                x.contact_p90_px,
                100.0 * x.contact_within_10px,
                x.direction_mae_deg,
                x.precision_at_k,
                x.total_ms_p50
            );
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(task: &str, variant: &str, c: f32, d: f32, p: f32) -> Record {
        Record {
            scene: format!("{task}_x"),
            task: task.into(),
            variant: variant.into(),
            contact_error_px: c,
            direction_error_deg: d,
            precision_at_k: p,
            contact_visible: true,
            total_ms: 100.0,
        }
    }

    #[test]
    fn groups_pool_tasks_and_variants_stay_apart() {
        let rs = vec![
            rec("open drawer", "top1", 4.0, 10.0, 1.0),
            rec("open drawer", "top1", 30.0, 20.0, 0.0),
            rec("pick up mug", "top1", 8.0, 3.0, 1.0),
            rec("open drawer", "vote", 2.0, 10.0, 1.0),
        ];
        let s = summaries(&rs);
        let top1 = &s["top1"];
        let names: Vec<&str> = top1.iter().map(|(g, _)| g.as_str()).collect();
        assert_eq!(names, ["open drawer", "pick up mug", ARTICULATED, ALL]);
        let all = &top1[3].1;
        assert_eq!(all.n, 3);
        assert_eq!(all.contact_median_px, 8.0);
        assert!((all.contact_within_10px - 2.0 / 3.0).abs() < 1e-9);
        assert!((all.precision_at_k - 2.0 / 3.0).abs() < 1e-9);
        assert_eq!(top1[2].1.n, 2);
        assert_eq!(s["vote"].last().unwrap().1.n, 1);
        assert!(markdown(&s, 3).contains("| vote | open drawer | 1 | 2.0 |"));
    }

    #[test]
    fn a_bad_gt_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("gt.json"), br#"{"category": "drawer"}"#).unwrap();
        let e = Scene::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("gt.json") && e.contains("instruction"), "{e}");
        let empty = tempfile::tempdir().unwrap();
        assert!(load_scenes(empty.path()).unwrap_err().to_string().contains("no ground-truth scene"));
    }
}
