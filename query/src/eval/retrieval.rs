//! The retrieval study: same-category precision@K of the task-filtered top K under several global
//! embeddings of the crop ([`Pooling`]), every memory crop and every query crop encoded once, exact cosine
//! search among the entries the task filter allows.

use image::GrayImage;
use raap_predictor::cache::decode_crop;
use serde::Serialize;

use super::pooling::{Pooling, embed};
use super::{EvalError, Scene};
use crate::{Engine, Query, QueryError};

/// Precision@K of one pooling, per task and over all scenes.
#[derive(Debug, Clone, Serialize)]
pub struct PoolingResult {
    pub pooling: Pooling,
    /// task → (scenes, mean precision@K).
    pub by_task: std::collections::BTreeMap<String, (usize, f64)>,
    pub overall: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Query(#[from] QueryError),
    #[error(transparent)]
    Eval(#[from] EvalError),
    #[error("memory entry {id}: {reason}")]
    Entry { id: String, reason: String },
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Each scene's query (its image, task and region) and, per pooling, the share of its top `k` allowed
/// entries that show its category. `progress` is called once per encoded crop.
pub fn study(
    engine: &Engine,
    scenes: &[(Scene, Query)],
    poolings: &[Pooling],
    k: usize,
    mut progress: impl FnMut(),
) -> Result<Vec<PoolingResult>, StudyError> {
    let enc = engine.image_encoder();
    // Memory side: one pass per entry, every pooling from it.
    let mut mem: Vec<Vec<Vec<f32>>> = Vec::with_capacity(engine.entries().len());
    for e in engine.entries() {
        let bad = |reason: String| StudyError::Entry { id: e.entry_id.clone(), reason };
        let crop = decode_crop(e).map_err(|x| bad(x.to_string()))?;
        let mask: Option<GrayImage> = match &e.mask_png {
            Some(png) => Some(image::load_from_memory(png).map_err(|x| bad(format!("mask_png: {x}")))?.to_luma8()),
            None => None,
        };
        let f = enc.encode(&[&crop]).map_err(QueryError::from)?.remove(0);
        mem.push(poolings.iter().map(|&p| embed(&f, mask.as_ref(), p)).collect());
        progress();
    }
    let mut hits: Vec<Vec<(String, f64)>> = vec![Vec::new(); poolings.len()];
    for (scene, q) in scenes {
        let crop = engine.object_crop(q)?;
        let f = enc.encode(&[&crop.crop]).map_err(QueryError::from)?.remove(0);
        let allowed: Vec<String> = engine.task_matches(&q.task)?.into_iter().map(|m| m.task).collect();
        let rows: Vec<usize> =
            (0..engine.entries().len()).filter(|&i| allowed.contains(&engine.entries()[i].task_key)).collect();
        for (pi, &p) in poolings.iter().enumerate() {
            let qe = embed(&f, Some(&crop.mask), p);
            let mut scored: Vec<(f32, usize)> = rows.iter().map(|&i| (dot(&qe, &mem[i][pi]), i)).collect();
            scored.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
            let top: Vec<usize> = scored.iter().take(k).map(|&(_, i)| i).collect();
            let same = top.iter().filter(|&&i| scene.entry_same_category(&engine.entries()[i])).count();
            let precision = if top.is_empty() { f64::NAN } else { same as f64 / top.len() as f64 };
            hits[pi].push((scene.task.clone(), precision));
        }
        progress();
    }
    Ok(poolings
        .iter()
        .zip(hits)
        .map(|(&pooling, h)| {
            let mut by_task: std::collections::BTreeMap<String, (usize, f64)> = Default::default();
            for (t, p) in h.iter().filter(|(_, p)| p.is_finite()) {
                let e = by_task.entry(t.clone()).or_insert((0, 0.0));
                e.0 += 1;
                e.1 += p;
            }
            by_task.values_mut().for_each(|(n, s)| *s /= *n as f64);
            let finite: Vec<f64> = h.iter().map(|(_, p)| *p).filter(|p| p.is_finite()).collect();
            let overall = finite.iter().sum::<f64>() / finite.len().max(1) as f64;
            PoolingResult { pooling, by_task, overall }
        })
        .collect())
}

/// One row per pooling, a column per task and the overall mean.
pub fn markdown(results: &[PoolingResult], k: usize) -> String {
    let Some(first) = results.first() else { return String::new() };
    let tasks: Vec<&String> = first.by_task.keys().collect();
    let mut md = format!(
        "| embedding (precision@{k}) | {} | overall |\n|---|{}---:|\n",
        tasks.iter().map(|t| t.as_str()).collect::<Vec<_>>().join(" | "),
        "---:|".repeat(tasks.len())
    );
    for r in results {
        let cells: Vec<String> = tasks.iter().map(|t| format!("{:.2}", r.by_task[*t].1)).collect();
        md += &format!("| {:?} | {} | {:.2} |\n", r.pooling, cells.join(" | "), r.overall);
    }
    md
}
