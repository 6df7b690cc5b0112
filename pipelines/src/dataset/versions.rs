//! Every version of the dataset with what it added, read from the transactions themselves (no side files), and
//! the one explicit way old versions go away.

use std::collections::BTreeMap;

use lance::Dataset;
use serde::Serialize;

use crate::error::{PipelineError, Result};
use crate::props;

#[derive(Debug, Clone, Serialize)]
pub struct VersionInfo {
    pub version: u64,
    /// RFC 3339, UTC.
    pub timestamp: String,
    /// Lance's operation: `Append`, `Overwrite` (the first write), `CreateIndex`, ...
    pub operation: String,
    pub rows: u64,
    pub tags: Vec<String>,
    /// The transaction properties raap wrote (run id, source manifest, rows added, ...).
    pub properties: BTreeMap<String, String>,
}

impl VersionInfo {
    pub fn run_id(&self) -> Option<&str> {
        self.properties.get(props::RUN_ID).map(String::as_str)
    }

    /// One line for people: `v3  2026-12-21T16:40:01Z  Append  +120 rows  run-…  [nightly]`.
    pub fn summary(&self) -> String {
        let what = match self.properties.get(props::KIND).map(String::as_str) {
            Some("publish") | Some("tasks") => {
                format!("+{} rows", self.properties.get(props::ROWS_ADDED).map_or("?", String::as_str))
            }
            Some("index") => self.properties.get(props::INDEX_ACTION).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        let tags = if self.tags.is_empty() { String::new() } else { format!("  [{}]", self.tags.join(", ")) };
        format!(
            "v{:<4} {}  {:<12} {:>8} rows  {:<40} {}{}",
            self.version,
            self.timestamp,
            self.operation,
            self.rows,
            what,
            self.run_id().unwrap_or("-"),
            tags
        )
    }
}

/// All versions, oldest first.
pub async fn versions(ds: &Dataset) -> Result<Vec<VersionInfo>> {
    let uri = ds.uri().to_string();
    let tags = ds.tags().list().await.map_err(PipelineError::lance(&uri))?;
    let mut out = Vec::new();
    for v in ds.versions().await.map_err(PipelineError::lance(&uri))? {
        let txn = ds.read_transaction_by_version(v.version).await.map_err(PipelineError::lance(&uri))?;
        let (operation, properties) = match txn {
            Some(t) => (
                t.operation.to_string(),
                t.transaction_properties.map(|p| p.iter().map(|(k, v)| (k.clone(), v.clone())).collect()),
            ),
            None => ("unknown".to_string(), None),
        };
        let mut vtags: Vec<String> =
            tags.iter().filter(|(_, c)| c.version == v.version).map(|(n, _)| n.clone()).collect();
        vtags.sort();
        out.push(VersionInfo {
            version: v.version,
            timestamp: v.timestamp.to_rfc3339_opts(chrono::SecondsFormat::Secs, true),
            operation,
            rows: v.metadata.get("total_rows").and_then(|r| r.parse().ok()).unwrap_or(0),
            tags: vtags,
            properties: properties.unwrap_or_default(),
        });
    }
    Ok(out)
}

#[derive(Debug, Clone, Serialize)]
pub struct CleanupReport {
    pub old_versions_removed: u64,
    pub bytes_removed: u64,
    pub data_files_removed: u64,
}

/// Removes versions older than `older_than` (tagged versions stay) and files no version references (what a
/// killed publish left behind).
pub async fn cleanup(ds: &Dataset, older_than: std::time::Duration) -> Result<CleanupReport> {
    let uri = ds.uri().to_string();
    let older = chrono::Duration::from_std(older_than).map_err(|e| PipelineError::Usage(e.to_string()))?;
    // delete_unverified: files younger than 7 days that no manifest names are kept by default, in case a
    // writer is about to commit them; the pipelines hold a lock, so an explicit cleanup may take them.
    let stats = ds.cleanup_old_versions(older, Some(true), Some(false)).await.map_err(PipelineError::lance(&uri))?;
    Ok(CleanupReport {
        old_versions_removed: stats.old_versions,
        bytes_removed: stats.bytes_removed,
        data_files_removed: stats.data_files_removed,
    })
}
