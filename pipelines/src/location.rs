//! Where a dataset lives: a local folder or an object-store URI (`s3://bucket/raap.lance`), with the storage
//! options Lance passes to its object store.
//!
//! S3 credentials and region come from the usual AWS environment variables (`AWS_ACCESS_KEY_ID`,
//! `AWS_SECRET_ACCESS_KEY`, `AWS_REGION`, `AWS_ENDPOINT_URL`), which Lance reads itself; `--endpoint` overrides
//! the endpoint (an S3-compatible server such as MinIO or moto) and allows plain HTTP when the URL says so.

use std::collections::HashMap;
use std::sync::Arc;

use lance::io::{ObjectStoreParams, StorageOptionsAccessor};

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DatasetLocation {
    /// The memory table's dataset: what `lance.dataset(uri)` opens.
    pub uri: String,
    /// Options for the object store (`aws_endpoint`, `aws_allow_http`, `aws_region`, ...).
    pub storage_options: HashMap<String, String>,
}

impl DatasetLocation {
    /// A local path (made absolute, so the URI printed for analysts works from any folder) or a URI with a scheme.
    pub fn new(dataset: &str) -> Self {
        let uri = if dataset.contains("://") {
            dataset.trim_end_matches('/').to_string()
        } else {
            std::path::absolute(dataset).map(|p| p.display().to_string()).unwrap_or_else(|_| dataset.to_string())
        };
        Self { uri, storage_options: HashMap::new() }
    }

    /// Adds an S3 endpoint override; `http://` endpoints (local servers) also need `aws_allow_http`.
    pub fn with_endpoint(mut self, endpoint: &str) -> Self {
        self.storage_options.insert("aws_endpoint".into(), endpoint.to_string());
        if endpoint.starts_with("http://") {
            self.storage_options.insert("aws_allow_http".into(), "true".into());
        }
        self
    }

    pub fn with_option(mut self, key: &str, value: &str) -> Self {
        self.storage_options.insert(key.to_string(), value.to_string());
        self
    }

    /// The task table's dataset beside the memory's: `raap.lance` → `raap.tasks.lance`.
    pub fn tasks(&self) -> Self {
        let uri = match self.uri.strip_suffix(".lance") {
            Some(stem) => format!("{stem}.tasks.lance"),
            None => format!("{}.tasks.lance", self.uri),
        };
        Self { uri, storage_options: self.storage_options.clone() }
    }

    pub fn is_local(&self) -> bool {
        !self.uri.contains("://") || self.uri.starts_with("file://")
    }

    pub(crate) fn store_params(&self) -> Option<ObjectStoreParams> {
        if self.storage_options.is_empty() {
            return None;
        }
        Some(ObjectStoreParams {
            storage_options_accessor: Some(Arc::new(StorageOptionsAccessor::with_static_options(
                self.storage_options.clone(),
            ))),
            ..Default::default()
        })
    }

    /// The Python an analyst types to open this dataset (pylance).
    pub fn pylance_command(&self) -> String {
        if self.storage_options.is_empty() {
            format!("python -c \"import lance; ds = lance.dataset('{}'); print(ds.count_rows(), ds.schema)\"", self.uri)
        } else {
            let opts: Vec<String> = {
                let mut o: Vec<_> = self.storage_options.iter().collect();
                o.sort();
                o.into_iter().map(|(k, v)| format!("'{k}': '{v}'")).collect()
            };
            format!(
                "python -c \"import lance; ds = lance.dataset('{}', storage_options={{{}}}); print(ds.count_rows())\"",
                self.uri,
                opts.join(", ")
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_table_sits_beside_the_memory_table() {
        assert_eq!(DatasetLocation::new("s3://b/raap.lance").tasks().uri, "s3://b/raap.tasks.lance");
        assert_eq!(DatasetLocation::new("s3://b/mem/").tasks().uri, "s3://b/mem.tasks.lance");
        let local = DatasetLocation::new("rel/raap.lance");
        assert!(local.uri.starts_with('/'), "{}", local.uri);
        assert!(local.is_local());
    }

    #[test]
    fn an_http_endpoint_allows_http() {
        let l = DatasetLocation::new("s3://b/raap.lance").with_endpoint("http://127.0.0.1:9000");
        assert_eq!(l.storage_options["aws_allow_http"], "true");
        assert!(l.pylance_command().contains("storage_options"));
        assert!(!l.is_local());
    }
}
