//! Every fuzz target, bounded: its checked-in seeds (each must still be accepted), then seeded mutations for
//! `RAAP_FUZZ_ITERATIONS` inputs (default 2000) or 30 s, whichever comes first. A panic fails the test with the
//! message and the kept input; a hang or an allocation past the cap aborts it. Longer runs:
//! `raap-fuzz run --all --seconds 600` (docs/RELIABILITY.md).

use std::time::Duration;

use raap_fuzz::{Budget, DriveOptions};

fn fuzz(name: &str) {
    let iterations = std::env::var("RAAP_FUZZ_ITERATIONS").ok().and_then(|v| v.parse().ok()).unwrap_or(2000);
    let opts = DriveOptions {
        budget: Budget { iterations, seconds: 30.0 },
        seed: 20261222,
        corpus: raap_fuzz::targets::default_corpus(),
        findings_dir: Some(std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-findings")),
        hang_limit: Duration::from_secs(20),
        alloc_cap: 256 << 20,
        keep_current: true,
    };
    let target = raap_fuzz::find(name).unwrap();
    let r = raap_fuzz::drive(&target, &opts, &|_| {}).unwrap();
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap());
    assert!(r.stale_seeds.is_empty(), "{name}: seeds the reader refuses (raap-fuzz seeds): {:?}", r.stale_seeds);
    assert!(r.panics.is_empty(), "{name}: panics: {:#?}", r.panics);
    // The mutations reached the reader's error paths: a fuzzer that only ever fed valid files tested nothing.
    assert!(r.refused > 0, "{name}: no mutated input was refused");
    assert!(r.inputs > r.seeds as u64, "{name}: no mutated input ran");
}

macro_rules! targets {
    ($($t:ident),* $(,)?) => {
        $( #[test] fn $t() { fuzz(stringify!($t)); } )*

        /// The list above is every target there is.
        #[test]
        fn every_target_has_a_test() {
            let mut here = vec![$(stringify!($t)),*];
            let mut all: Vec<&str> = raap_fuzz::all().iter().map(|t| t.name).collect();
            here.sort();
            all.sort();
            assert_eq!(here, all);
        }
    };
}

targets!(
    tfrecord,
    rlds_example,
    pickle,
    npy,
    models_config,
    daemon_body,
    envelope,
    droid_raw_metadata,
    droid_raw_trajectory,
    hoi4d_color_json,
    hoi4d_mask,
    hoi4d_intrin_npy,
    memory_manifest,
    memory_part,
    index_header,
    index_ids,
    index_vectors,
);
