//! The generator's and the driver's tests (the bin's unit tests run under `cargo test`).

use raap_index::exact::dot;

use super::data::{DataConfig, synth_with_queries, zipf_sizes};
use super::{BenchConfig, SizeReport, run};

#[test]
fn low_rank_rows_lie_at_the_documented_cosine_to_their_centre() {
    // Noise norm σ·√d ≈ 1.18 (+ floor) gives cos ≈ 1/√(1 + σ²d + floor²d) ≈ 0.64; the old generator's
    // √d-too-large noise gave ≈ 0.04.
    let cfg = DataConfig::default();
    let (rows, queries) = synth_with_queries(2_000, &cfg);
    let d = cfg.dim as f32;
    let expected = 1.0 / (1.0 + cfg.noise * cfg.noise * d + cfg.floor_noise * cfg.floor_noise * d).sqrt();
    let mean = rows
        .vectors
        .chunks(cfg.dim)
        .zip(&queries.row_cluster)
        .map(|(v, &c)| dot(v, &queries.model.centres[c]) / dot(v, v).sqrt())
        .sum::<f32>()
        / 2_000.0;
    assert!((mean - expected).abs() < 0.05, "mean cosine to centre {mean}, expected ≈ {expected}");
}

#[test]
fn zipf_sizes_sum_and_decrease() {
    let s = zipf_sizes(10_000, 50, 1.5);
    assert_eq!(s.iter().sum::<usize>(), 10_000);
    assert!(s.windows(2).all(|w| w[0] >= w[1]));
    assert!(s[49] >= 1 && s[0] > 10 * s[49]);
}

#[test]
fn a_snapshot_is_reused_for_the_same_data_only() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = BenchConfig {
        sizes: vec![600],
        data: DataConfig { dim: 32, tasks: 5, clusters: 8, ..Default::default() },
        queries: 5,
        selectivities: vec![1.0],
        efs: vec![],
        snapshot: Some(dir.path().to_path_buf()),
        ..Default::default()
    };
    let first = run(&cfg, |_| {}).unwrap();
    let second = run(&cfg, |_| {}).unwrap();
    assert_eq!(first[0].build_s, second[0].build_s, "the second run reopens the first build");
    let recall = |r: &[SizeReport]| r[0].rows.iter().map(|x| x.recall_at_k).collect::<Vec<_>>();
    assert_eq!(recall(&first), recall(&second));
    let other = BenchConfig { data: DataConfig { seed: 8, ..cfg.data.clone() }, ..cfg.clone() };
    let other = run(&other, |_| {}).unwrap();
    assert_ne!(first[0].build_s, other[0].build_s, "other data is built afresh");
}
