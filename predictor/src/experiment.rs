//! One task's data as the paper's protocol uses it: samples from a memory folder (tokens from the cache),
//! the seeded 70/30 split, evaluation of a trained model, and the RAM-style single-reference baseline.

use raap_models::ImageEncoder;
use raap_schemas::{MemoryDir, MemoryEntry, task_key};

use crate::cache::{TokenCache, decode_crop};
use crate::dense::{DenseFeatures, TransferOptions, transfer_contact};
use crate::model::{AlignmentModel, WeightMode};
use crate::predict::{RefInput, unit};
use crate::rng::Rng;
use crate::train::{Sample, candidates};
use crate::{PredictorError, Result};

/// The entries of one task (plus merged tasks, which only ever serve as training references).
pub struct TaskData {
    pub task_key: String,
    pub entries: Vec<MemoryEntry>,
    pub samples: Vec<Sample>,
    /// Indices of entries of the task itself (the ones split into train/test).
    pub own: Vec<usize>,
    /// Pooled tokens per image and their width.
    pub n_tokens: usize,
    pub token_dim: usize,
}

/// Loads `task` and the `merged` tasks from `memory`, with pooled tokens from (or into) its token cache.
pub fn load_task(
    memory: &MemoryDir,
    task: &str,
    merged: &[String],
    encoder: &dyn ImageEncoder,
    pool: usize,
    progress: impl FnMut(usize),
) -> Result<TaskData> {
    let key = task_key(task);
    let keys: Vec<String> = std::iter::once(key.clone()).chain(merged.iter().map(|t| task_key(t))).collect();
    let entries: Vec<MemoryEntry> = memory.entries()?.into_iter().filter(|e| keys.contains(&e.task_key)).collect();
    if entries.is_empty() {
        return Err(PredictorError::Input(format!("{}: no entry has task {key:?}", memory.root().display())));
    }
    // Grid and width from one real encoding, so the cache layout follows the encoder.
    let probe = encoder.encode(&[&decode_crop(&entries[0])?])?.remove(0);
    let cache = TokenCache::open(memory.root(), &encoder.info().id, pool, probe.grid, probe.token_dim)?;
    let toks = cache.get_or_build(&entries, encoder, progress)?;
    let samples = entries
        .iter()
        .zip(toks)
        .map(|(e, t)| Sample {
            id: e.entry_id.clone(),
            group: "task".into(), // one merge group: the task and its merged tasks
            tokens: t.tokens,
            tokens_flip: t.tokens_flip,
            direction: e.direction,
            embedding: e.embedding.clone(),
        })
        .collect();
    let own = (0..entries.len()).filter(|&i| entries[i].task_key == key).collect();
    let [r, c] = cache.info.grid;
    Ok(TaskData { task_key: key, entries, samples, own, n_tokens: r * c, token_dim: cache.info.token_dim })
}

/// Seeded 70/30 split of the task's own entries; merged-task entries all join the training side.
pub fn split(data: &TaskData, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut own = data.own.clone();
    Rng::new(seed).shuffle(&mut own);
    let n_train = ((own.len() as f32) * 0.7).round() as usize;
    let test = own.split_off(n_train.min(own.len()));
    let merged = (0..data.entries.len()).filter(|i| !data.own.contains(i));
    (own.into_iter().chain(merged).collect(), test)
}

pub fn angle_deg(a: [f32; 2], b: [f32; 2]) -> f32 {
    let (a, b) = (unit(a), unit(b));
    (a[0] * b[0] + a[1] * b[1]).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Angular errors (degrees) on `test`: each query's top-K training references by retrieval similarity.
pub fn evaluate(
    model: &AlignmentModel,
    samples: &[Sample],
    train: &[usize],
    test: &[usize],
    mode: WeightMode,
) -> Result<Vec<f32>> {
    test.iter()
        .map(|&q| {
            let refs: Vec<RefInput> = candidates(samples, train, q, model.config.k)
                .into_iter()
                .map(|(i, s)| RefInput { tokens: &samples[i].tokens, direction: samples[i].direction, similarity: s })
                .collect();
            Ok(angle_deg(model.predict_with(&samples[q].tokens, &refs, mode)?.direction, samples[q].direction))
        })
        .collect()
}

/// Total-least-squares line through `pts`, oriented by the point order; None when the points do not span a line.
pub fn fit_direction(pts: &[[f32; 2]]) -> Option<[f32; 2]> {
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f32;
    let m = pts.iter().fold([0.0, 0.0], |a, p| [a[0] + p[0] / n, a[1] + p[1] / n]);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - m[0], p[1] - m[1]);
        (sxx, sxy, syy) = (sxx + dx * dx, sxy + dx * dy, syy + dy * dy);
    }
    if sxx + syy < 1e-9 {
        return None;
    }
    // Principal axis of the 2×2 scatter: angle ½·atan2(2sxy, sxx − syy); works for vertical paths too.
    let phi = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let v = [phi.cos(), phi.sin()];
    let along: f32 = pts.windows(2).map(|w| (w[1][0] - w[0][0]) * v[0] + (w[1][1] - w[0][1]) * v[1]).sum();
    Some(if along < 0.0 { [-v[0], -v[1]] } else { v })
}

/// RAM-style baseline on `test`: every trajectory point of the top-1 training reference is transferred into
/// the query crop by dense correspondence, and the direction is the oriented TLS line through them.
/// A degenerate fit counts as a 90° error (no direction is as good as an orthogonal guess).
pub fn ram_baseline(data: &TaskData, dense: &[DenseFeatures], train: &[usize], test: &[usize]) -> Result<Vec<f32>> {
    test.iter()
        .map(|&q| {
            let Some(&(r, _)) = candidates(&data.samples, train, q, 1).first() else { return Ok(90.0) };
            let e = &data.entries[r];
            let [cw, ch] = dense[r].source_size();
            let (sx, sy) = (cw as f32 / e.crop_box.width() as f32, ch as f32 / e.crop_box.height() as f32);
            let pts: Vec<[f32; 2]> = e
                .trajectory_px
                .iter()
                .map(|p| {
                    let c = [(p[0] - e.crop_box.x0 as f32) * sx, (p[1] - e.crop_box.y0 as f32) * sy];
                    transfer_contact(&dense[q], &dense[r], c, &TransferOptions::default()).map(|t| t.query_px)
                })
                .collect::<Result<_>>()?;
            Ok(fit_direction(&pts).map_or(90.0, |d| angle_deg(d, data.samples[q].direction)))
        })
        .collect()
}

/// Full-resolution dense features of every entry's crop (for contact transfer and the RAM baseline), with
/// those of the mirrored crops when `mirror` (mirror-robust transfer, one more backbone pass per crop).
pub fn dense_features(entries: &[MemoryEntry], encoder: &dyn ImageEncoder, mirror: bool) -> Result<Vec<DenseFeatures>> {
    let mut out = Vec::with_capacity(entries.len());
    for chunk in entries.chunks(8) {
        let imgs = chunk.iter().map(decode_crop).collect::<Result<Vec<_>>>()?;
        let refs: Vec<_> = imgs.iter().collect();
        out.extend(DenseFeatures::encode(encoder, &refs, mirror)?);
    }
    Ok(out)
}

pub fn mean(v: &[f32]) -> f32 {
    if v.is_empty() { f32::NAN } else { v.iter().sum::<f32>() / v.len() as f32 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tls_fit_handles_vertical_and_orientation() {
        let down: Vec<[f32; 2]> = (0..5).map(|i| [10.0, 3.0 * i as f32]).collect();
        let d = fit_direction(&down).unwrap();
        assert!(d[0].abs() < 1e-5 && (d[1] - 1.0).abs() < 1e-5, "{d:?}");
        let left: Vec<[f32; 2]> = (0..5).map(|i| [-2.0 * i as f32, 0.5 * i as f32]).collect();
        let d = fit_direction(&left).unwrap();
        assert!(angle_deg(d, [-2.0, 0.5]) < 1e-3, "{d:?}");
        assert!(fit_direction(&[[1.0, 1.0], [1.0, 1.0]]).is_none());
    }
}
