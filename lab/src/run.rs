//! Training one model on one split: the shared core of `raap-train` and `raap-eval`.

use serde::{Deserialize, Serialize};

use crate::train::{FitOptions, FitReport, Sample, build_episodes, fit};
use raap_predictor::Result;
use raap_predictor::model::{AlignmentModel, ModelConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The protocol's knobs beside the model config.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Protocol {
    /// Retrieved candidates per training query (paper: 10–20).
    pub candidates: usize,
    /// Samplings of K references per query (paper: 5).
    pub samplings: usize,
    /// Horizontal-flip augmentation of image and direction.
    pub flip: bool,
    pub fit: FitOptions,
}

impl Default for Protocol {
    fn default() -> Self {
        Protocol { candidates: 15, samplings: 5, flip: true, fit: FitOptions::default() }
    }
}

/// Builds the episodes of `train` and fits a fresh model (`seed` drives init, episodes and order).
pub fn train_model(
    samples: &[Sample],
    train: &[usize],
    config: &ModelConfig,
    protocol: &Protocol,
    seed: u64,
    on_epoch: impl FnMut(usize, f32),
) -> Result<(AlignmentModel, FitReport)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let episodes =
        build_episodes(samples, train, config.k, protocol.candidates, protocol.samplings, protocol.flip, &mut rng);
    let model = AlignmentModel::new(config.clone(), seed)?;
    let fit_opts = FitOptions { seed, ..protocol.fit.clone() };
    let report = fit(&model, samples, &episodes, &fit_opts, on_epoch)?;
    Ok((model, report))
}
