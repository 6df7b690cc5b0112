//! Keys raap writes into Lance transaction properties and schema metadata, so an analyst (or the next run)
//! reads what each version added without any state outside the dataset.

/// The run that committed the version (`--run-id`, or one made from the time and pid).
pub const RUN_ID: &str = "raap.run_id";
/// What the version is: `publish` (rows appended), `tasks`, `index` (index built or extended).
pub const KIND: &str = "raap.kind";
/// SHA-256 of the source memory's `manifest.json`.
pub const MEMORY_MANIFEST: &str = "raap.memory_manifest_sha256";
/// Rows this version added.
pub const ROWS_ADDED: &str = "raap.rows_added";
/// The source memory folder, as given.
pub const MEMORY_PATH: &str = "raap.memory";
/// Tag given with `--tag`.
pub const TAG: &str = "raap.tag";
/// The index work this version did (`created task_key_idx`, `extended embedding_idx`, ...).
pub const INDEX_ACTION: &str = "raap.index_action";

/// The scale-out plan that created the dataset (empty, so that its shards could append against its schema).
pub const CREATED_BY_PLAN: &str = "raap.created_by_plan";

/// Input units (episodes, sequences, pickles, shards) new to the pipeline run that committed the version.
pub const UNITS_ADDED: &str = "raap.units_added";

/// SHA-256 (hex) of the sorted, newline-joined `kind:id` units new to the run that committed the version: the
/// set itself is in the memory manifest's `ingested_inputs`; this ties the version to exactly that set.
pub const UNITS_SHA256: &str = "raap.units_sha256";

/// The [`UNITS_SHA256`] value of `units`.
pub fn units_digest(units: &[String]) -> String {
    use sha2::{Digest, Sha256};
    let mut sorted: Vec<&str> = units.iter().map(String::as_str).collect();
    sorted.sort_unstable();
    format!("{:x}", Sha256::digest(sorted.join("\n").as_bytes()))
}

/// A run id from the clock and the pid: unique enough for humans, sortable by time.
pub fn new_run_id() -> String {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    format!("run-{}-{}", now.as_secs(), std::process::id())
}
