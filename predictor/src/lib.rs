//! RAAP's predictor as a query needs it: the contact from the top-1 reference by dense correspondence
//! ([`dense`]), the direction from the retrieval-augmented alignment model over K references ([`model`],
//! [`predict`]: checkpoints and inference), the frozen-backbone token caches ([`cache`] pooled for the model,
//! [`dense_cache`] full-grid for contact transfer) and the RAM-style
//! direction ([`ram`]), and the memory's checkpoint registry ([`registry`]). Training, experiments and the paper's tables are the lab's (`raap-lab`).

pub mod cache;
pub mod dense;
pub mod dense_cache;
mod error;
pub mod model;
mod nn;
pub mod predict;
pub mod ram;
pub mod registry;

pub use dense::{DenseFeatures, Transfer, TransferOptions, crop_px_to_frame, transfer_contact};
pub use error::{PredictorError, Result};
pub use model::{AlignmentModel, ModelConfig, WeightMode};
pub use predict::{CheckpointConfig, Prediction, RefInput, load_checkpoint, save_checkpoint, unit};
pub use registry::{Registry, RegistryEntry};
