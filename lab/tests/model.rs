//! The alignment model's contract on tiny dimensions: it learns, K = 0 works, each weight switch matters,
//! flips are learnt, and checkpoints round-trip exactly.

use raap_lab::train::{FitOptions, Sample, build_episodes, fit};
use raap_predictor::model::{AlignmentModel, ModelConfig, WeightMode};
use raap_predictor::{RefInput, load_checkpoint, save_checkpoint};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn tiny(k: usize) -> ModelConfig {
    ModelConfig {
        token_dim: 8,
        n_tokens: 4,
        d_model: 16,
        n_heads: 2,
        n_layers: 1,
        mlp_ratio: 2,
        max_refs: 4,
        k,
        weights: WeightMode::FULL,
        sim_temperature: 1.0,
        task_dim: 0,
    }
}

/// `n` samples on a 2×2 token grid with random tokens and directions; the mirror swaps the grid's columns.
fn samples(n: usize, seed: u64) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|i| {
            let tokens: Vec<f32> = (0..32).map(|_| rng.sample::<f32, _>(StandardNormal)).collect();
            let mut tokens_flip = tokens.clone();
            for r in 0..2 {
                for t in 0..8 {
                    tokens_flip.swap((r * 2) * 8 + t, (r * 2 + 1) * 8 + t);
                }
            }
            let a = rng.random::<f32>() * std::f32::consts::TAU;
            let mut embedding: Vec<f32> = (0..6).map(|_| rng.sample::<f32, _>(StandardNormal)).collect();
            raap_models::similarity::l2_normalize(&mut embedding);
            Sample {
                id: format!("s{i}"),
                group: "g".into(),
                tokens,
                tokens_flip,
                direction: [a.cos(), a.sin()],
                embedding,
                task_embedding: Vec::new(),
            }
        })
        .collect()
}

fn angle_deg(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] * b[0] + a[1] * b[1]).clamp(-1.0, 1.0).acos().to_degrees()
}

fn refs<'a>(s: &'a [Sample], idx: &[usize]) -> Vec<RefInput<'a>> {
    idx.iter()
        .map(|&i| RefInput { tokens: &s[i].tokens, direction: s[i].direction, similarity: 0.9 - 0.1 * i as f32 })
        .collect()
}

fn opts(epochs: usize) -> FitOptions {
    FitOptions { max_epochs: epochs, patience: 1000, lr: 3e-3, weight_decay: 0.0, batch_size: 8, seed: 1 }
}

fn train_mae(model: &AlignmentModel, s: &[Sample], eps: &[raap_lab::train::Episode]) -> f32 {
    let errs: Vec<f32> = eps
        .iter()
        .filter(|e| !e.flip)
        .map(|e| {
            let r: Vec<RefInput> = e
                .refs
                .iter()
                .map(|&(i, sim)| RefInput { tokens: &s[i].tokens, direction: s[i].direction, similarity: sim })
                .collect();
            angle_deg(model.predict(&s[e.query].tokens, &r).unwrap().direction, s[e.query].direction)
        })
        .collect();
    errs.iter().sum::<f32>() / errs.len() as f32
}

#[test]
fn overfits_a_tiny_set_below_5_degrees() {
    let s = samples(8, 3);
    let all: Vec<usize> = (0..s.len()).collect();
    let eps = build_episodes(&s, &all, 2, 4, 1, false, &mut ChaCha8Rng::seed_from_u64(2));
    let model = AlignmentModel::new(tiny(2), 5).unwrap();
    let before = train_mae(&model, &s, &eps);
    let report = fit(&model, &s, &eps, &opts(300), |_, _| {}).unwrap();
    let after = train_mae(&model, &s, &eps);
    assert!(after < 5.0, "train MAE {after:.2}° (before {before:.1}°), losses {:?}", report.epoch_losses.last());
}

#[test]
fn k0_model_trains_and_predicts_without_references() {
    let s = samples(6, 4);
    let all: Vec<usize> = (0..s.len()).collect();
    let eps = build_episodes(&s, &all, 0, 4, 1, false, &mut ChaCha8Rng::seed_from_u64(2));
    assert!(eps.iter().all(|e| e.refs.is_empty()));
    let model = AlignmentModel::new(tiny(0), 5).unwrap();
    let report = fit(&model, &s, &eps, &opts(200), |_, _| {}).unwrap();
    assert!(report.epoch_losses.last().unwrap() < &(report.epoch_losses[0] * 0.2), "{:?}", report.epoch_losses);
    let p = model.predict(&s[0].tokens, &[]).unwrap();
    assert!(p.gates.is_empty() && p.weights.is_empty());
    assert!((p.direction[0].hypot(p.direction[1]) - 1.0).abs() < 1e-5);
    assert!(train_mae(&model, &s, &eps) < 10.0);
}

#[test]
fn each_weight_switch_changes_the_output_and_weights_follow_the_formula() {
    let s = samples(4, 9);
    let model = AlignmentModel::new(tiny(3), 11).unwrap();
    let r = refs(&s, &[1, 2, 3]);
    let modes = [WeightMode::FULL, WeightMode::NO_GATING, WeightMode::NO_SIMILARITY, WeightMode::UNIFORM];
    let preds: Vec<_> = modes.iter().map(|&m| model.predict_with(&s[0].tokens, &r, m).unwrap()).collect();
    for i in 0..preds.len() {
        for j in i + 1..preds.len() {
            let d = (preds[i].raw[0] - preds[j].raw[0]).abs() + (preds[i].raw[1] - preds[j].raw[1]).abs();
            assert!(d > 1e-6, "modes {:?} and {:?} give the same output", modes[i], modes[j]);
        }
    }
    // ŵ = softmax(s)·w / Σ softmax(s)·w, by hand from the reported gates.
    let g = &preds[0].gates;
    let e: Vec<f32> = r.iter().map(|x| x.similarity.exp()).collect();
    let num: Vec<f32> = (0..3).map(|k| e[k] / e.iter().sum::<f32>() * g[k]).collect();
    for k in 0..3 {
        assert!((preds[0].weights[k] - num[k] / num.iter().sum::<f32>()).abs() < 1e-4, "{:?}", preds[0]);
        assert!((preds[3].weights[k] - 1.0 / 3.0).abs() < 1e-4, "uniform {:?}", preds[3].weights);
    }
    assert!(g.iter().all(|w| *w > 0.0 && *w < 1.0));
}

#[test]
fn flipped_input_gives_the_flipped_direction_after_training_with_flips() {
    let s = samples(6, 21);
    let all: Vec<usize> = (0..s.len()).collect();
    let eps = build_episodes(&s, &all, 2, 4, 1, true, &mut ChaCha8Rng::seed_from_u64(2));
    let model = AlignmentModel::new(tiny(2), 5).unwrap();
    fit(&model, &s, &eps, &opts(300), |_, _| {}).unwrap();
    // Tolerance 10°: the mirrored episodes are training data, so this checks the augmentation is wired right.
    for e in eps.iter().filter(|e| !e.flip) {
        let r: Vec<RefInput> = e
            .refs
            .iter()
            .map(|&(i, sim)| RefInput {
                tokens: &s[i].tokens_flip,
                direction: [-s[i].direction[0], s[i].direction[1]],
                similarity: sim,
            })
            .collect();
        let p = model.predict(&s[e.query].tokens_flip, &r).unwrap();
        let want = [-s[e.query].direction[0], s[e.query].direction[1]];
        assert!(angle_deg(p.direction, want) < 10.0, "query {}: {:?} vs {want:?}", e.query, p.direction);
    }
}

#[test]
fn checkpoint_round_trip_gives_identical_outputs() {
    let s = samples(4, 5);
    let model = AlignmentModel::new(tiny(2), 17).unwrap();
    let cfg = raap_predictor::CheckpointConfig {
        model: model.config.clone(),
        backbone_id: "test-backbone".into(),
        token_pool: 1,
        training: serde_json::json!({"note": "untrained"}),
        text_model_id: None,
    };
    let dir = tempfile::tempdir().unwrap();
    save_checkpoint(dir.path(), &model, &cfg).unwrap();
    let (loaded, cfg2) = load_checkpoint(dir.path()).unwrap();
    assert_eq!(cfg2, cfg);
    let r = refs(&s, &[1, 2]);
    assert_eq!(model.predict(&s[0].tokens, &r).unwrap(), loaded.predict(&s[0].tokens, &r).unwrap());
    // A different seed is a different model, so the equality above is not vacuous.
    let other = AlignmentModel::new(tiny(2), 18).unwrap();
    assert_ne!(model.predict(&s[0].tokens, &r).unwrap(), other.predict(&s[0].tokens, &r).unwrap());
}
