//! The paper's training protocol on in-memory samples: episodes of a query and K references sampled from
//! its retrieved candidates (never itself), repeated per query, mirrored for the flip augmentation; AdamW,
//! early stop when the epoch's training loss has not improved for `patience` epochs.

use std::time::Instant;

use candle_core::Tensor;
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use serde::{Deserialize, Serialize};

use raap_predictor::Result;
use raap_predictor::model::{AlignmentModel, Batch, loss};
use raap_predictor::predict::tensor;
use rand::SeedableRng;
use rand::seq::{IndexedRandom, SliceRandom};
use rand_chacha::ChaCha8Rng;

/// One memory entry as training sees it: pooled tokens of the crop and of its mirror image.
#[derive(Debug, Clone)]
pub struct Sample {
    pub id: String,
    /// Retrieval group (task key or merge group): candidates come from the same group only.
    pub group: String,
    pub tokens: Vec<f32>,
    pub tokens_flip: Vec<f32>,
    pub direction: [f32; 2],
    /// Unit global embedding used for retrieval.
    pub embedding: Vec<f32>,
    /// The task text's embedding, for a multi-task model (empty otherwise).
    pub task_embedding: Vec<f32>,
}

/// A query and its references (sample index, retrieval similarity); `flip` mirrors the whole episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    pub query: usize,
    pub refs: Vec<(usize, f32)>,
    pub flip: bool,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FitOptions {
    pub max_epochs: usize,
    pub patience: usize,
    pub lr: f64,
    pub weight_decay: f64,
    pub batch_size: usize,
    pub seed: u64,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { max_epochs: 50, patience: 5, lr: 1e-3, weight_decay: 0.01, batch_size: 16, seed: 0 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FitReport {
    pub epoch_losses: Vec<f32>,
    pub epochs: usize,
    pub early_stopped: bool,
    pub episodes: usize,
    pub seconds: f64,
}

/// The `n` most similar samples to `q` among `pool` (same group, not `q` itself), best first.
pub fn candidates(samples: &[Sample], pool: &[usize], q: usize, n: usize) -> Vec<(usize, f32)> {
    let mut c: Vec<(usize, f32)> = pool
        .iter()
        .filter(|&&i| i != q && samples[i].group == samples[q].group && samples[i].id != samples[q].id)
        .map(|&i| (i, raap_models::similarity::cosine(&samples[q].embedding, &samples[i].embedding)))
        .collect();
    c.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    c.truncate(n);
    c
}

/// Training episodes: per query in `train`, `samplings` draws of `k` references from its `n_candidates`
/// nearest training samples; with `flip`, each episode also mirrored.
pub fn build_episodes(
    samples: &[Sample],
    train: &[usize],
    k: usize,
    n_candidates: usize,
    samplings: usize,
    flip: bool,
    rng: &mut ChaCha8Rng,
) -> Vec<Episode> {
    let mut out = Vec::new();
    for &q in train {
        let cands = candidates(samples, train, q, n_candidates);
        for _ in 0..samplings.max(1) {
            let refs: Vec<_> = cands.choose_multiple(rng, k).cloned().collect();
            if flip {
                out.push(Episode { query: q, refs: refs.clone(), flip: true });
            }
            out.push(Episode { query: q, refs, flip: false });
        }
    }
    out
}

fn mirrored(d: [f32; 2], flip: bool) -> [f32; 2] {
    if flip { [-d[0], d[1]] } else { d }
}

fn tokens(s: &Sample, flip: bool) -> &[f32] {
    if flip { &s.tokens_flip } else { &s.tokens }
}

/// Tensors of episodes that all have the same number of references; returns the batch and the targets.
pub fn make_batch(model: &AlignmentModel, samples: &[Sample], eps: &[&Episode]) -> Result<(Batch, Tensor)> {
    let (n, t) = (model.config.n_tokens, model.config.token_dim);
    let b = eps.len();
    let k = eps[0].refs.len();
    let q: Vec<f32> = eps.iter().flat_map(|e| tokens(&samples[e.query], e.flip).iter().copied()).collect();
    let target: Vec<f32> = eps.iter().flat_map(|e| mirrored(samples[e.query].direction, e.flip)).collect();
    let refs = if k == 0 {
        None
    } else {
        let toks =
            eps.iter().flat_map(|e| e.refs.iter().flat_map(|&(r, _)| tokens(&samples[r], e.flip).iter().copied()));
        let dirs = eps.iter().flat_map(|e| e.refs.iter().flat_map(|&(r, _)| mirrored(samples[r].direction, e.flip)));
        let sims = eps.iter().flat_map(|e| e.refs.iter().map(|&(_, s)| s));
        Some((
            tensor(toks.collect(), &[b, k, n, t])?,
            tensor(dirs.collect(), &[b, k, 2])?,
            tensor(sims.collect(), &[b, k])?,
        ))
    };
    let task_dim = model.config.task_dim;
    let task = if task_dim == 0 {
        None
    } else {
        let e: Vec<f32> = eps.iter().flat_map(|e| samples[e.query].task_embedding.iter().copied()).collect();
        Some(tensor(e, &[b, task_dim])?)
    };
    Ok((Batch { query: tensor(q, &[b, n, t])?, refs, task }, tensor(target, &[b, 2])?))
}

/// Trains `model` on `episodes`; `on_epoch(epoch, loss)` is called after every epoch (progress bars).
pub fn fit(
    model: &AlignmentModel,
    samples: &[Sample],
    episodes: &[Episode],
    opts: &FitOptions,
    mut on_epoch: impl FnMut(usize, f32),
) -> Result<FitReport> {
    let start = Instant::now();
    let params = ParamsAdamW { lr: opts.lr, weight_decay: opts.weight_decay, ..ParamsAdamW::default() };
    let mut opt = AdamW::new(model.varmap.all_vars(), params)?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0xE90C);
    let (mut losses, mut best, mut since_best) = (Vec::new(), f32::INFINITY, 0);
    let mut early_stopped = false;
    for epoch in 0..opts.max_epochs {
        let mut order: Vec<usize> = (0..episodes.len()).collect();
        order.shuffle(&mut rng);
        // Batches hold episodes of one K (a query with few candidates may have fewer references).
        order.sort_by_key(|&i| episodes[i].refs.len());
        let (mut sum, mut count) = (0.0f64, 0usize);
        for group in order.chunk_by(|&a, &b| episodes[a].refs.len() == episodes[b].refs.len()) {
            for chunk in group.chunks(opts.batch_size.max(1)) {
                let eps: Vec<&Episode> = chunk.iter().map(|&i| &episodes[i]).collect();
                let (batch, target) = make_batch(model, samples, &eps)?;
                let out = model.forward(&batch, model.config.weights)?;
                let l = loss(&out.raw, &target)?;
                opt.backward_step(&l)?;
                sum += f64::from(l.to_scalar::<f32>()?) * eps.len() as f64;
                count += eps.len();
            }
        }
        let epoch_loss = (sum / count.max(1) as f64) as f32;
        losses.push(epoch_loss);
        tracing::info!(epoch, loss = epoch_loss, elapsed_s = start.elapsed().as_secs_f64(), "epoch");
        on_epoch(epoch, epoch_loss);
        if epoch_loss < best - 1e-6 {
            (best, since_best) = (epoch_loss, 0);
        } else {
            since_best += 1;
            if since_best >= opts.patience {
                early_stopped = true;
                break;
            }
        }
    }
    Ok(FitReport {
        epochs: losses.len(),
        epoch_losses: losses,
        early_stopped,
        episodes: episodes.len(),
        seconds: start.elapsed().as_secs_f64(),
    })
}
