//! One task's data as the paper's protocol uses it: samples from a memory folder (tokens from the cache),
//! the seeded 70/30 split, evaluation of a trained model, and the RAM-style single-reference baseline.

use raap_geometry::angle_deg;
use raap_models::{ImageEncoder, TextEncoder};
use raap_schemas::{MemoryDir, MemoryEntry, task_key};

use crate::train::{Sample, candidates};
use raap_predictor::cache::{TokenCache, decode_crop};
use raap_predictor::dense::{DenseFeatures, TransferOptions};
use raap_predictor::dense_cache::DenseCache;
use raap_predictor::model::{AlignmentModel, WeightMode};
use raap_predictor::predict::RefInput;
use raap_predictor::ram;
use raap_predictor::{PredictorError, Result};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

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
            task_embedding: Vec::new(),
        })
        .collect();
    let own = (0..entries.len()).filter(|&i| entries[i].task_key == key).collect();
    let [r, c] = cache.info.grid;
    Ok(TaskData { task_key: key, entries, samples, own, n_tokens: r * c, token_dim: cache.info.token_dim })
}

/// Every entry of `tasks` for one multi-task model: each task is its own (split into train and test), its
/// entries retrieve only from its own (as the query engine's task filter does), and each sample carries its
/// task text's embedding from `text`.
pub fn load_tasks_conditioned(
    memory: &MemoryDir,
    tasks: &[String],
    encoder: &dyn ImageEncoder,
    text: &dyn TextEncoder,
    pool: usize,
    progress: impl FnMut(usize),
) -> Result<TaskData> {
    let (first, rest) = tasks
        .split_first()
        .ok_or_else(|| PredictorError::Input("a multi-task model needs at least one task".into()))?;
    let mut data = load_task(memory, first, rest, encoder, pool, progress)?;
    let mut texts: Vec<&str> = data.entries.iter().map(|e| e.task.as_str()).collect();
    texts.sort();
    texts.dedup();
    let embedded: std::collections::HashMap<&str, Vec<f32>> = texts.iter().copied().zip(text.encode(&texts)?).collect();
    for (s, e) in data.samples.iter_mut().zip(&data.entries) {
        s.group = e.task_key.clone();
        s.task_embedding = embedded[e.task.as_str()].clone();
    }
    for t in rest {
        if !data.entries.iter().any(|e| e.task_key == task_key(t)) {
            return Err(PredictorError::Input(format!("{}: no entry has task {t:?}", memory.root().display())));
        }
    }
    data.own = (0..data.entries.len()).collect();
    Ok(data)
}

/// Seeded 70/30 split of the task's own entries; merged-task entries all join the training side.
pub fn split(data: &TaskData, seed: u64) -> (Vec<usize>, Vec<usize>) {
    let mut own = data.own.clone();
    own.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    let n_train = ((own.len() as f32) * 0.7).round() as usize;
    let test = own.split_off(n_train.min(own.len()));
    let merged = (0..data.entries.len()).filter(|i| !data.own.contains(i));
    (own.into_iter().chain(merged).collect(), test)
}

/// The cross-category split: the merged tasks' entries train, every entry of the task itself tests (the
/// task's category is never seen in training nor retrieved from).
pub fn cross_split(data: &TaskData) -> (Vec<usize>, Vec<usize>) {
    let merged = (0..data.entries.len()).filter(|i| !data.own.contains(i)).collect();
    (merged, data.own.clone())
}

/// The tasks a cross-category test of `task` trains on: every other task of `all` with the same verb (the
/// first word of the task key: "open", "pick"), the family the task filter merges them in.
pub fn cross_family(task: &str, all: &[String]) -> Vec<String> {
    let key = task_key(task);
    let verb = |t: &str| t.split_whitespace().next().unwrap_or("").to_string();
    all.iter().filter(|t| task_key(t) != key && verb(&task_key(t)) == verb(&key)).cloned().collect()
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
            let task = Some(samples[q].task_embedding.as_slice());
            let pred = model.predict_for_task(&samples[q].tokens, &refs, task, mode)?;
            Ok(angle_deg(pred.direction, samples[q].direction))
        })
        .collect()
}

/// RAM-style baseline on `test`: the top-1 training reference's trajectory transferred into the query
/// crop ([`raap_predictor::ram`]). A degenerate fit counts as a 90° error (no direction is as good as an
/// orthogonal guess).
pub fn ram_baseline(data: &TaskData, dense: &[DenseFeatures], train: &[usize], test: &[usize]) -> Result<Vec<f32>> {
    test.iter()
        .map(|&q| {
            let Some(&(r, _)) = candidates(&data.samples, train, q, 1).first() else { return Ok(90.0) };
            let pts = ram::transfer_trajectory(&data.entries[r], &dense[q], &dense[r], &TransferOptions::default())?;
            Ok(ram::direction_of(&pts).map_or(90.0, |d| angle_deg(d, data.samples[q].direction)))
        })
        .collect()
}

/// Full-resolution dense features of every entry's crop (for contact transfer and the RAM baseline), with
/// those of the mirrored crops when `mirror` (mirror-robust transfer, as queries use it: from and into the
/// memory's dense token cache, so each entry is encoded once for every run and every query).
pub fn dense_features(
    memory: &MemoryDir,
    entries: &[MemoryEntry],
    encoder: &dyn ImageEncoder,
    mirror: bool,
) -> Result<Vec<DenseFeatures>> {
    if mirror && !entries.is_empty() {
        let probe = encoder.encode(&[&decode_crop(&entries[0])?])?.remove(0);
        let cache = DenseCache::open(memory.root(), &encoder.info().id, probe.grid, probe.token_dim)?;
        return Ok(cache.get_or_build(&entries.iter().collect::<Vec<_>>(), encoder)?.0);
    }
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
    fn the_cross_family_shares_the_verb_and_never_holds_the_task() {
        let all: Vec<String> =
            ["open drawer", "open cabinet", "open microwave", "pick up mug", "pick up kettle"].map(String::from).into();
        assert_eq!(cross_family("open cabinet", &all), ["open drawer", "open microwave"]);
        assert_eq!(cross_family("pick up kettle", &all), ["pick up mug"]);
        assert!(cross_family("push button", &all).is_empty());
    }
}
