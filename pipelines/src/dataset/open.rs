//! Opening a dataset (local or object store) and reading what it already holds.

use std::collections::HashSet;

use arrow::array::{Array, StringArray};
use futures::TryStreamExt;
use lance::Dataset;
use lance::dataset::builder::DatasetBuilder;

use crate::error::{PipelineError, Result};
use crate::location::DatasetLocation;

/// Opens the latest version, or `version` when given.
pub async fn open(loc: &DatasetLocation, version: Option<u64>) -> Result<Dataset> {
    let mut b = DatasetBuilder::from_uri(&loc.uri).with_storage_options(loc.storage_options.clone());
    if let Some(v) = version {
        b = b.with_version(v);
    }
    b.load().await.map_err(PipelineError::lance(&loc.uri))
}

/// `None` when nothing has been published there yet.
pub async fn open_if_exists(loc: &DatasetLocation) -> Result<Option<Dataset>> {
    match open(loc, None).await {
        Ok(ds) => Ok(Some(ds)),
        Err(PipelineError::Lance { source, .. }) if matches!(*source, lance::Error::DatasetNotFound { .. }) => Ok(None),
        Err(e) => Err(e),
    }
}

/// Every value of the string column `column` (the dedupe keys: `entry_id`, `task_key`).
pub async fn existing_entry_ids(ds: &Dataset, column: &str) -> Result<HashSet<String>> {
    let uri = ds.uri().to_string();
    let mut scan = ds.scan();
    scan.project(&[column]).map_err(PipelineError::lance(&uri))?;
    let mut stream = scan.try_into_stream().await.map_err(PipelineError::lance(&uri))?;
    let mut ids = HashSet::new();
    while let Some(batch) = stream.try_next().await.map_err(PipelineError::lance(&uri))? {
        let col = batch.column(0).as_any().downcast_ref::<StringArray>().ok_or_else(|| PipelineError::Arrow {
            uri: uri.clone(),
            what: format!("column {column} is {:?}, expected Utf8", batch.column(0).data_type()),
        })?;
        ids.extend(col.iter().flatten().map(str::to_string));
    }
    Ok(ids)
}
